"""Honest summaries, validation before anything is written, and one line for every bad input."""

from __future__ import annotations

import json

import pytest
from conftest import run_main

from data_gen.domain import get_domain
from evals.cli import main as evals_main
from rewards.metbench import summarize


def _one_line_error(capsys, *words: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:"), err
    assert all(w in err[0] for w in words), err[0]
    return err[0]


def test_a_summary_with_no_scored_rows_has_no_accuracy():
    rows = [{"domain": "shell", "target": 1, "error": "APIError"}] * 3
    summary = summarize(rows, get_domain("shell").scorer)
    assert summary["accuracy"] is None and summary["count"] == 0 and summary["errors"] == 3
    assert summary["accuracy_ci_lower"] is None and summary["accuracy_ci_upper"] is None


class _FailingBackend:
    def generate(self, prompts):
        return [{"error": "APIError", "status_code": 500} for _ in prompts]


def test_an_all_error_run_says_no_scored_rows_in_the_summary_and_the_report(tmp_path, capsys):
    from evals.metbench_run import MetbenchOptions, run
    from evals.report import write_report
    from evals.rundir import RunDir

    out = tmp_path / "run"
    with RunDir(out) as rundir:
        rundir.check_config({"model": "x"}, resume=False)
        options = MetbenchOptions(domains=["shell"], actions=[3], limit=5)
        assert run(options, _FailingBackend, rundir) == 1
    summary = json.loads((out / "summary.json").read_text())["shell/text"]
    assert summary["status"] == "no scored rows" and summary["accuracy"] is None
    assert "shell/text: no scored rows" in capsys.readouterr().out
    report = write_report([str(out)]).read_text()
    assert "no scored rows" in report and "0.000 [0.000, 0.000]" not in report


def test_empty_inputs_are_errors(tmp_path, capsys):
    empty = tmp_path / "empty.jsonl"
    empty.write_text("")
    assert evals_main(["metbench", "score", str(empty)]) == 2
    _one_line_error(capsys, "empty.jsonl")
    assert evals_main(["catbench", "score", str(empty)]) == 2
    _one_line_error(capsys, "empty.jsonl")


@pytest.mark.parametrize(
    "argv,words",
    [
        (["catbench", "run", "--questions", "q.jsonl", "--limit", "-5"], ["--limit"]),
        (["metbench", "run", "--limit", str(10**12)], ["--limit"]),
        (["metbench", "run", "--limit", "0"], ["--limit"]),
    ],
)
def test_bad_limits_are_errors_before_anything_is_written(tmp_path, capsys, argv, words):
    out = tmp_path / "out"
    assert evals_main([*argv, "--model", "m", "--output", str(out)]) == 2
    _one_line_error(capsys, *words)
    assert not out.exists()


def test_a_failed_start_leaves_nothing_that_blocks_the_rerun(tmp_path, tiny_model, capsys):
    out = tmp_path / "run"
    argv = ["metbench", "run", "--domains", "shell", "--actions", "3", "--limit", "3"]
    argv += ["--max-tokens", "4", "--output", str(out)]
    assert evals_main([*argv, "--model", str(tmp_path / "missing")]) == 2
    _one_line_error(capsys, "missing")
    assert not out.exists()
    assert evals_main([*argv, "--model", str(tiny_model)]) == 0
    assert json.loads((out / "summary.json").read_text())["shell/text"]["count"] == 3


def test_bad_data_fails_before_the_folder_is_written(tmp_path, tiny_model, capsys):
    bad = tmp_path / "bad.jsonl"
    bad.write_text(json.dumps({"initial_state": 1, "actions": "1 swap 2", "states": [1]}) + "\n")
    out = tmp_path / "run"
    argv = ["metbench", "run", "--model", str(tiny_model), "--domains", "shell", "--limit", "1"]
    assert evals_main([*argv, "--data", f"shell={bad}", "--output", str(out)]) == 2
    _one_line_error(capsys, f"{bad}:1: actions", "list")
    assert not out.exists()


def test_non_utf8_input_names_the_file_and_line(tmp_path, capsys):
    path = tmp_path / "rows.jsonl"
    row = {"domain": "shell", "example_id": "a", "target": 1, "response": "FINAL ANSWER: 1"}
    path.write_bytes(json.dumps(row).encode() + b"\n" + b'{"response": "\xff\xfe"}\n')
    assert evals_main(["metbench", "score", str(path)]) == 2
    _one_line_error(capsys, "rows.jsonl:2", "UTF-8")


def test_a_scored_row_without_an_example_id_names_its_line(tmp_path, capsys):
    path = tmp_path / "rows.jsonl"
    row = {"domain": "shell", "example_id": "a", "target": 1, "response": "FINAL ANSWER: 1"}
    path.write_text(json.dumps(row) + "\n\n" + json.dumps({**row, "example_id": 3}) + "\n")
    assert evals_main(["metbench", "score", str(path)]) == 2
    _one_line_error(capsys, "rows.jsonl:3: example_id")


def test_wrong_json_types_in_a_record_are_one_line_errors(tmp_path, capsys):
    from data_gen.cli import main as data_gen_main

    path = tmp_path / "rows.jsonl"
    path.write_text('["not", "an", "object"]\n')
    assert evals_main(["metbench", "score", str(path)]) == 2
    _one_line_error(capsys, "rows.jsonl:1", "object")
    logs = tmp_path / "logs"
    logs.mkdir()
    header = {"type": "header", "schema": "mclog/1", "initial": {"inventory": [1, 2]}}
    (logs / "ep.jsonl").write_text(json.dumps(header) + "\n")
    code = data_gen_main(
        ["minecraft-questions", "--logs", str(logs), "--out", str(tmp_path / "q.jsonl")]
    )
    assert code == 2
    _one_line_error(capsys, "ep.jsonl:1", "inventory must be a dict")


@pytest.mark.parametrize("kind", ["folder", "unwritable"])
def test_train_config_and_output_dir_errors_are_one_line(tmp_path, kind):
    config = tmp_path / "c.yaml"
    config.write_text("model: {name: embedded}\n")
    from train.main import main

    argv = ["--config", str(config)]
    if kind == "folder":
        argv[-1] = str(tmp_path)
    else:  # under a file: no one, root included, can create it
        argv += ["--output-dir", str(config / "run")]
    proc = run_main(main, *argv)
    assert proc.returncode == 2
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith("error:") and ("folder" in line or "writable" in line)


def test_targets_and_labels_outside_the_domain_name_the_row(tmp_path, capsys):
    path = tmp_path / "shell-text.jsonl"
    rows = [
        {"domain": "shell", "example_id": "shell-test-000001", "target": 2, "response": "x"},
        {"domain": "shell", "example_id": "shell-test-000002", "target": 7, "response": "x"},
    ]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert evals_main(["metbench", "score", str(path)]) == 2
    _one_line_error(capsys, "shell-text.jsonl", "shell-test-000002", "7")
    cat = tmp_path / "cat.jsonl"
    cat.write_text(json.dumps({"label": "maybe", "response": "yes", "title": "t"}) + "\n")
    assert evals_main(["catbench", "score", str(cat), "--setting", "A"]) == 2
    _one_line_error(capsys, "cat.jsonl", "row 1", "0 or 1")
