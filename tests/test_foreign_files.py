"""No command replaces or merges a file it did not write: for each command, a folder (or a
file) of the user's holding a file of each name the command writes is refused in one line
naming it, exit 2, and left byte for byte as it was."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import ROOT, run_main

from common.files import FILES_WRITTEN, OUTPUT_MARKER
from data_gen.cli import main as data_gen
from evals.cli import main as evals
from train.export import main as export
from train.main import main as train

SMOKE = str(ROOT / "configs" / "smoke.yaml")


def _foreign(folder: Path, name: str) -> dict[Path, bytes]:
    """A folder of the user's holding `name`; returns what must survive unchanged."""
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"the user's own " + name.encode() + b"\n")
    return {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _refused(proc, folder: Path, kept: dict[Path, bytes], name: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "not written by this tool" in lines[0], proc.stderr
    assert str(folder) in lines[0] and name.split("/")[0] in lines[0]
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == kept


@pytest.mark.parametrize("name", ["README.md", "config.json", "report.md", "evals/base/x.json"])
def test_training_never_writes_into_a_folder_of_the_users(name, tmp_path):
    out = tmp_path / "mine"
    kept = _foreign(out, name)
    proc = run_main(train, "--config", SMOKE, "--output-dir", str(out))
    _refused(proc, out, kept, name)


def test_the_export_never_replaces_a_train_jsonl_of_the_users(tmp_path):
    out = tmp_path / "mine"
    kept = _foreign(out, "train.jsonl")
    proc = run_main(export, "--config", SMOKE, "--n", "4", "--out", str(out))
    _refused(proc, out, kept, "train.jsonl")


def test_the_export_rewrites_its_own_folder(tmp_path):
    out = tmp_path / "export"
    assert run_main(export, "--config", SMOKE, "--n", "4", "--out", str(out)).returncode == 0
    assert (out / OUTPUT_MARKER).exists()
    assert run_main(export, "--config", SMOKE, "--n", "6", "--out", str(out)).returncode == 0
    assert len((out / "train.jsonl").read_text().splitlines()) == 6


@pytest.mark.parametrize("name", ["summary.json", "config.json", "shell-text.jsonl"])
def test_metbench_run_never_merges_into_a_folder_of_the_users(name, tmp_path, tiny_model):
    out = tmp_path / "mine"
    kept = _foreign(out, name)
    if name == "summary.json":  # the case that used to merge a chess score into the report
        (out / name).write_text(json.dumps({"chess/text": {"accuracy": 0.9}}))
        kept = {out / name: (out / name).read_bytes()}
    proc = run_main(
        evals,
        *["metbench", "run", "--model", str(tiny_model), "--domains", "shell"],
        *["--limit", "2", "--max-tokens", "4", "--output", str(out)],
    )
    _refused(proc, out, kept, name)


def test_catbench_run_never_writes_into_a_folder_of_the_users(tmp_path, tiny_model):
    out = tmp_path / "mine"
    kept = _foreign(out, "summary.json")
    questions = tmp_path / "q.jsonl"
    questions.write_text("")  # refused before the questions are read
    proc = run_main(
        evals,
        *["catbench", "run", "--model", str(tiny_model), "--questions", str(questions)],
        *["--output", str(out)],
    )
    _refused(proc, out, kept, "summary.json")


@pytest.mark.parametrize("name", ["report.md", "curves.png"])
def test_the_report_never_writes_into_a_folder_of_the_users(name, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    summary = {"accuracy": 0.5, "accuracy_ci_lower": 0.3, "accuracy_ci_upper": 0.7, "n": 20}
    (run / "summary.json").write_text(json.dumps({"shell/text@10": summary}))
    assert run_main(evals, "report", str(run), "--out", str(tmp_path / "new")).returncode == 0
    out = tmp_path / "mine"
    kept = _foreign(out, name)
    proc = run_main(evals, "report", str(run), "--out", str(out))
    _refused(proc, out, kept, name)


def test_lm_eval_tasks_never_replace_a_folder_of_the_users(tmp_path):
    out = tmp_path / "mine"
    kept = _foreign(out, "statetrack_shell.yaml")
    proc = run_main(evals, "lm-eval-tasks", "--out", str(out))
    _refused(proc, out, kept, "statetrack_shell.yaml")


@pytest.mark.parametrize(
    "command",
    [["shell", "--split", "test", "--n", "2", "--actions", "3"], ["crafting-deps", "--n", "2"]],
)
def test_data_generation_never_replaces_a_file_of_the_users(command, tmp_path):
    out = tmp_path / "mine"
    kept = _foreign(out, "records.jsonl")
    proc = run_main(data_gen, *command, "--out", str(out / "records.jsonl"))
    _refused(proc, out, kept, "records.jsonl")


def test_minecraft_logs_never_write_into_a_folder_of_the_users(tmp_path):
    out = tmp_path / "mine"
    kept = _foreign(out, "episodes.jsonl")
    proc = run_main(data_gen, "minecraft-logs", "--n", "1", "--out", str(out))
    _refused(proc, out, kept, "episodes.jsonl")


def test_data_generation_replaces_a_file_it_wrote_and_only_that(tmp_path):
    args = ["shell", "--split", "test", "--n", "2", "--actions", "3", "--out"]
    folder = tmp_path / "data"
    folder.mkdir()
    (folder / "notes.jsonl").write_text("mine")
    assert run_main(data_gen, *args, str(folder / "a.jsonl")).returncode == 0
    assert run_main(data_gen, *args, str(folder / "a.jsonl")).returncode == 0  # its own file
    assert (folder / FILES_WRITTEN).read_text().split() == ["a.jsonl"]
    proc = run_main(data_gen, *args, str(folder / "notes.jsonl"))
    assert proc.returncode == 2 and "not written by this tool" in proc.stderr
    assert (folder / "notes.jsonl").read_text() == "mine"
