"""Damaged run folders: every file the report and --resume read from a run folder goes
through one reader, so bad JSON, bad UTF-8, a wrong JSON type or an impossible value is one
line naming the file (exit 2), never a traceback and never printed as if it were a result."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import ROOT, run_main

from common.files import OUTPUT_MARKER
from evals.cli import main as evals
from train.main import main as train

GOOD = {"accuracy": 0.5, "accuracy_ci_lower": 0.3, "accuracy_ci_upper": 0.7, "status": "complete"}


def _run(folder: Path) -> Path:
    """A training run folder with a warm-start and a checkpoint eval, as the hook writes them."""
    for name in ("warm-start", "checkpoint-10"):
        evals_dir = folder / "evals" / name
        evals_dir.mkdir(parents=True)
        (evals_dir / "summary.json").write_text(json.dumps({"shell/text@10": GOOD}))
        row = {"domain": "shell", "modality": "text", "example_id": "shell-test-000000"}
        row |= {"target": 1, "initial_state": 1, "actions": ["1 swap 2"], "response": "x"}
        (evals_dir / "shell-text@10.jsonl").write_text(json.dumps(row) + "\n")
    (folder / "config.json").write_text(json.dumps({"grpo": {"trl": {}}}))
    (folder / OUTPUT_MARKER).touch()
    return folder


DAMAGE = {
    "a garbage rows line": ("evals/checkpoint-10/shell-text@10.jsonl", b"{not json\n", ":1:"),
    "a non-UTF-8 rows line": ("evals/checkpoint-10/shell-text@10.jsonl", b"\xff\xfe\n", ":1:"),
    "a rows line that is a list": ("evals/checkpoint-10/shell-text@10.jsonl", b"[1]\n", ":1:"),
    "a budget that is a list": ("sft-control/budget.json", b"[1, 2]", "expected a JSON object"),
    "a non-UTF-8 budget": ("sft-control/budget.json", b"\xff{}", "not valid JSON"),
    "a budget without counts": ("sft-control/budget.json", b'{"traces": "many"}', "traces"),
    "an accuracy of 2.5": (
        "evals/checkpoint-10/summary.json",
        json.dumps({"shell/text@10": dict(GOOD, accuracy=2.5)}).encode(),
        "accuracy 2.5 is not in [0, 1]",
    ),
    "an interval that misses its estimate": (
        "evals/checkpoint-10/summary.json",
        json.dumps(
            {"shell/text@10": dict(GOOD, accuracy_ci_lower=0.6, accuracy_ci_upper=0.9)}
        ).encode(),
        "does not contain the accuracy 0.5",
    ),
    "a truncated summary": ("evals/warm-start/summary.json", b'{"shell/text@10": {"acc', "JSON"),
    "a compute file of garbage": ("compute.json", b"\x00\x01", "not valid JSON"),
    "compute points that are not points": ("compute.json", b'{"points": [3]}', "points must"),
    "a trainer state that is not an object": ("final/trainer_state.json", b"7", "JSON object"),
}


@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_the_report_names_the_damaged_file_in_one_line(case, tmp_path):
    name, data, message = DAMAGE[case]
    run = _run(tmp_path / "run")
    (run / name).parent.mkdir(parents=True, exist_ok=True)
    (run / name).write_bytes(data)
    proc = run_main(evals, "report", str(run))
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert str(run / name) in lines[0] and message in lines[0], lines[0]
    assert not (run / "report.md").exists()


@pytest.mark.parametrize(("right", "n"), [(0, 500), (100, 100), (0, 1), (1, 3)])
def test_the_intervals_the_runners_write_pass_the_check(right, n, tmp_path):
    """The official Wilson interval's float error at its ends (a lower bound of 4e-19 over no
    successes) is not an interval that misses its estimate."""
    from evals.summaries import load_summary
    from rewards.stats import wilson_interval

    low, high = wilson_interval(right, n)
    entry = {"accuracy": right / n, "accuracy_ci_lower": low, "accuracy_ci_upper": high}
    (tmp_path / "summary.json").write_text(json.dumps({"shell/text@10": entry}))
    assert load_summary(tmp_path / "summary.json")["shell/text@10"]["accuracy"] == right / n


def test_the_undamaged_folder_reports(tmp_path):
    run = _run(tmp_path / "run")
    assert run_main(evals, "report", str(run)).returncode == 0
    assert "shell/text@10" in (run / "report.md").read_text()


@pytest.mark.parametrize("data", [b'{"output_dir": "x", "gr', b"\xff\xfe", b"[]"])
def test_resume_with_a_damaged_config_is_one_line(data, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / OUTPUT_MARKER).touch()
    (out / "config.json").write_bytes(data)
    config = str(ROOT / "configs" / "smoke.yaml")
    proc = run_main(train, "--config", config, "--output-dir", str(out), "--resume")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert str(out / "config.json") in lines[0]
    assert sorted(p.name for p in out.iterdir()) == [OUTPUT_MARKER, "config.json"]
