"""Training seconds: evals and checks left out, resumed runs and the control continue the
run's count, and the table picks each run's last eval within a CPU budget."""

from __future__ import annotations

import json
import time

from evals.training_report import compute_table
from train.compute import CLOCK, Ledger


def _spin(seconds: float) -> None:
    end = time.process_time() + seconds
    while time.process_time() < end:
        pass


def test_paused_seconds_are_not_counted():
    before = CLOCK.read()[0]
    with CLOCK.paused():
        _spin(0.3)
    middle = CLOCK.read()[0]
    _spin(0.3)
    after = CLOCK.read()[0]
    assert middle - before < 0.1
    assert 0.25 < after - middle < 0.6


def test_a_reading_inside_a_pause_stops_where_the_pause_began():
    # the eval hook records a checkpoint's point inside its own paused block
    with CLOCK.paused():
        before = CLOCK.read()[0]
        with CLOCK.paused():
            _spin(0.3)
        _spin(0.2)
        assert CLOCK.read()[0] == before
    _spin(0.2)
    assert 0.15 < CLOCK.read()[0] - before < 0.5


def test_a_resumed_run_and_the_control_continue_the_count(tmp_path):
    run = tmp_path / "run"
    first = Ledger(run)
    first.record("base", "base")
    _spin(0.2)
    warm = first.record("warm-start", "warm-start")
    assert warm["cpu_s"] >= 0.15
    resumed = Ledger(run)  # a new process after a kill: it starts from the last point
    assert resumed.offset == (warm["cpu_s"], warm["wall_s"])
    _spin(0.2)
    assert resumed.record("grpo", "checkpoint-2")["cpu_s"] >= warm["cpu_s"] + 0.15
    control = Ledger(run / "sft-control", start_from=run, label="warm-start")
    assert control.offset[0] == warm["cpu_s"]
    stored = json.loads((run / "compute.json").read_text())["points"]
    assert [p["eval"] for p in stored] == ["base", "warm-start", "checkpoint-2"]


def test_table_takes_each_runs_last_eval_within_the_budget(tmp_path):
    for name, scores in {"a": [0.3, 0.6, 0.9], "b": [0.3, 0.8, 0.85]}.items():
        run = tmp_path / name
        points = []
        for i, (label, acc) in enumerate(zip(["base", "warm-start", "final"], scores, strict=True)):
            (run / "evals" / label).mkdir(parents=True)
            summary = {
                "shell/text": {
                    "accuracy": acc,
                    "accuracy_ci_lower": acc - 0.05,
                    "accuracy_ci_upper": acc + 0.05,
                }
            }
            (run / "evals" / label / "summary.json").write_text(json.dumps(summary))
            cpu = {"a": [0, 300, 900], "b": [0, 500, 1500]}[name][i]
            points.append({"stage": label, "eval": label, "cpu_s": cpu, "wall_s": cpu / 2})
        points.insert(
            1,
            {
                "stage": "warm-start",
                "eval": None,
                "cpu_s": 100,
                "wall_s": 50,
                "step": 50,
                "check_accuracy": {"shell": 0.4},
            },
        )
        (run / "compute.json").write_text(json.dumps({"points": points}))
    lines = compute_table([tmp_path / "a", tmp_path / "b"], budget=20)
    assert "| a | final | 15.0 | 7.5 | 0.900 [0.850, 0.950] |" in lines
    assert "| a | 50 | 1.7 | shell 0.40 |" in lines
    at = lines[lines.index(next(x for x in lines if x.startswith("At 20 CPU"))) :]
    assert "| a | final | 15.0 | 0.900 [0.850, 0.950] |" in at
    assert "| b | warm-start | 8.3 | 0.800 [0.750, 0.850] |" in at  # b's final is past 20
    assert compute_table([tmp_path / "missing"]) == []


def test_a_run_from_a_skills_base_counts_the_seconds_the_base_took(tmp_path):
    run = tmp_path / "run"
    (run / "base-model").mkdir(parents=True)
    (run / "base-model" / "skills.json").write_text(json.dumps({"cpu_s": 40.0, "wall_s": 21.0}))
    point = Ledger(run).record("base", "base")
    assert point["cpu_s"] >= 40.0 and point["wall_s"] >= 21.0
    assert Ledger(tmp_path / "plain").record("base", "base")["cpu_s"] < 1.0
    control = Ledger(run / "sft-control", start_from=run, label="base")
    assert control.offset == (point["cpu_s"], point["wall_s"])  # not counted twice
