"""Perception: name the action one image shows, scored by exact match per field."""

from __future__ import annotations

import json

import pytest

from data_gen.domain import domains, get_domain
from data_gen.records import read_records
from evals.cli import main
from evals.metbench_run import MetbenchOptions, perception_items, plan
from rewards import perception

PERCEIVING = [name for name, spec in domains().items() if spec.perception is not None]


def _rows(name: str, style: str = "paper", limit: int = 3) -> list[dict]:
    options = MetbenchOptions(domains=[name], modalities=["image"], actions=[4], limit=limit)
    (selection,) = plan(options)
    return [row for row, _ in perception_items(selection, style, 0)]


def test_the_image_domains_perceive():
    assert {"shell", "chess"} <= set(PERCEIVING)


@pytest.mark.parametrize("name", PERCEIVING)
def test_the_true_action_scores_one_on_every_field(name):
    spec = get_domain(name)
    rows = _rows(name)
    assert len(rows) == 3 * 4  # every action of every example
    answered = [dict(r, response=f"FINAL ANSWER: {r['action']}") for r in rows]
    summary = perception.summarize(spec.perception, answered)
    assert summary["accuracy"] == 1.0 and summary["invalid_pred_count"] == 0
    assert all(f["accuracy"] == 1.0 for f in summary["fields"].values())
    unread = perception.summarize(
        spec.perception, [dict(r, response="I see a picture") for r in rows]
    )
    assert unread["accuracy"] == 0.0 and unread["invalid_pred_count"] == len(rows)


def test_chess_fields_score_apart():
    spec = get_domain("chess").perception
    row = {"action": "e2e4", "prompt": "paper"}
    scores = perception.example_metrics(spec, dict(row, response="FINAL ANSWER: e2e3"))
    assert scores == {"start": 1, "end": 0, "move": 0, "invalid_pred": 0}
    scores = perception.example_metrics(spec, dict(row, response="FINAL ANSWER: e2-e4"))
    assert scores["move"] == 1
    promoted = {"action": "e7e8q", "prompt": "paper", "response": "FINAL ANSWER: e7e8q"}
    assert perception.example_metrics(spec, promoted)["move"] == 1
    assert (
        perception.example_metrics(spec, dict(promoted, response="FINAL ANSWER: e7e8"))["move"] == 0
    )


def test_the_shell_swap_is_a_pair_in_either_order():
    spec = get_domain("shell").perception
    row = {"action": "3 swap 1", "prompt": "paper"}
    for answer in ("1 swap 3", "3 swap 1", "shells 1 and 3"):
        scores = perception.example_metrics(spec, dict(row, response=f"FINAL ANSWER: {answer}"))
        assert scores["swap"] == 1, answer
    for answer in ("1 swap 2", "3", "1 swap 1"):
        scores = perception.example_metrics(spec, dict(row, response=f"FINAL ANSWER: {answer}"))
        assert scores["swap"] == 0, answer


def test_a_training_prompt_is_read_from_the_traces_first_line():
    """The training-format question is the one-action task from the state before the action;
    the oracle trace of that task names the action, and so scores 1."""
    spec = get_domain("shell")
    options = MetbenchOptions(domains=["shell"], modalities=["image"], actions=[3], limit=2)
    (selection,) = plan(options)
    items = perception_items(selection, "training", 0)
    example = selection.examples[0]
    for k, (row, prompt) in enumerate(items[:3]):
        task = {
            "actions": [example["actions"][k]],
            "states": example["states"][k : k + 2],
            "target": example["states"][k + 1],
        }
        text = "".join(p["text"] for p in prompt()[0]["content"] if p["type"] == "text")
        assert text == f"shell start {example['states'][k]}\n1. \n?\n"
        row = dict(row, response=spec.write_trace(task))
        assert perception.example_metrics(spec.perception, row)["swap"] == 1
        wrong = dict(row, response="1. 1 swap 1: 1 > 1\nFINAL ANSWER: 1")
        assert perception.example_metrics(spec.perception, wrong)["invalid_pred"] == 1


def test_the_runner_writes_perception_rows_and_score_agrees(tiny_vlm, tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["metbench", "run", "--model", str(tiny_vlm), "--domains", "shell", "chess"]
    argv += ["--modalities", "image", "--actions", "3", "--limit", "4", "--max-tokens", "6"]
    argv += ["--tasks", "tracking", "perception", "--perception-limit", "2"]
    assert main([*argv, "--output", str(out)]) in (0, 1)
    summary = json.loads((out / "summary.json").read_text())
    assert {"shell/image", "shell/perception", "chess/image", "chess/perception"} <= set(summary)
    for name, fields in (("shell", {"swap"}), ("chess", {"start", "end", "move"})):
        rows = list(read_records(out / f"{name}-perception.jsonl"))
        assert len(rows) == 2 * 3
        assert [r["action_index"] for r in rows] == [1, 2, 3, 1, 2, 3]
        got = summary[f"{name}/perception"]
        assert set(got["fields"]) == fields and got["status"] == "complete"
        for field in got["fields"].values():
            assert field["accuracy_ci_lower"] <= field["accuracy"] <= field["accuracy_ci_upper"]
        capsys.readouterr()
        assert main(["metbench", "score", str(out / f"{name}-perception.jsonl")]) == 0
        rescored = json.loads(capsys.readouterr().out)
        assert rescored["fields"] == got["fields"]
    # resumed: nothing is asked again, the rows stay
    before = (out / "shell-perception.jsonl").read_text()
    assert main([*argv, "--output", str(out), "--resume"]) in (0, 1)
    assert (out / "shell-perception.jsonl").read_text() == before


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            ["--tasks", "perception"],
            "--tasks perception names action images: add --modalities image",
        ),
        (
            [
                "--modalities",
                "image",
                "--tasks",
                "perception",
                "--prompt",
                "training",
                "--domains",
                "chess",
            ],
            "chess's training trace names no action, so its perception task needs another "
            "--prompt (paper)",
        ),
    ],
)
def test_perception_that_cannot_run_is_one_line(tiny_vlm, tmp_path, capsys, extra, message):
    argv = ["metbench", "run", "--model", str(tiny_vlm), "--limit", "2", *extra]
    if "--domains" not in extra:
        argv += ["--domains", "shell"]
    assert main([*argv, "--output", str(tmp_path / "r")]) == 2
    assert capsys.readouterr().err.strip() == f"error: {message}"
    assert not (tmp_path / "r").exists()
