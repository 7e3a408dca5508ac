"""Verifier-ranked sampling: the top sample by the answer-free score plus log-probability is
the one scored; greedy and every k on the same examples; bad options in one line."""

from __future__ import annotations

import json

from data_gen.domain import get_domain
from evals import rerank
from evals.cli import main

PLAN = get_domain("plan")


def test_the_planning_score_outranks_the_log_probability():
    task = next(PLAN.generate(PLAN.config(), "test", 0, 1))
    row = {k: v for k, v in task.items() if k != "oracle_plan"}
    oracle = PLAN.write_trace(task)
    short = "\n".join([*task["oracle_plan"][:-1], "FINAL ANSWER: done"])
    samples = [
        {"response": short, "mean_logprob": -0.1},
        {"response": oracle, "mean_logprob": -0.9},
        {"response": oracle, "mean_logprob": -0.5},
    ]
    assert rerank.pick(samples, row, PLAN.scorer.rank) == 2
    assert rerank.pick(samples[:1], row, PLAN.scorer.rank) == 0
    ties = [{"response": oracle, "mean_logprob": -0.5}] * 2
    assert rerank.pick(ties, row, PLAN.scorer.rank) == 0


def test_a_run_scores_greedy_and_each_k_on_the_same_examples(tiny_model, tmp_path):
    out = tmp_path / "rr"
    argv = ["rerank", "--model", str(tiny_model), "--output", str(out), "--limit", "3"]
    argv += ["--ks", "1", "2", "--max-tokens", "8", "--prompt", "training"]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())["results"]["plan"]
    assert summary["n"] == 3 and set(summary) == {"greedy", "k=1", "k=2", "n"}
    lines = [json.loads(x) for x in (out / "samples.jsonl").read_text().splitlines()]
    assert len(lines) == 3
    for line in lines:
        assert len(line["samples"]) == 2 and set(line["chosen"]) == {"1", "2"}
        assert line["chosen"]["1"] == 0
        assert all(s["mean_logprob"] <= 0 for s in line["samples"])
    k1 = sum(line["successes"][0] for line in lines) / 3
    assert summary["k=1"]["accuracy"] == k1
    assert main(argv) == 0  # its own folder: rewritten
    greedy = tmp_path / "greedy"
    run = ["metbench", "run", "--model", str(tiny_model), "--domains", "plan", "--limit", "3"]
    run += ["--prompt", "training", "--max-tokens", "8", "--output", str(greedy)]
    assert main(run) in (0, 1)
    assert main([*argv, "--against", str(greedy)]) == 0
    summary = json.loads((out / "summary.json").read_text())["results"]["plan"]
    versus = summary["k=2"]["against"][str(greedy)]
    assert versus["n"] == 3 and summary["k=2"]["against_greedy"]["n"] == 3


def test_bad_options_and_foreign_folders_are_one_line(tiny_model, tmp_path, capsys):
    out = tmp_path / "rr"
    base = ["rerank", "--model", str(tiny_model), "--output", str(out)]
    assert main([*base, "--domains", "shell"]) == 2
    assert main([*base, "--ks", "0"]) == 2
    assert main([*base, "--temperature", "0"]) == 2
    assert main([*base, "--against", str(tmp_path)]) == 2
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert main(["rerank", "--model", str(tiny_model), "--output", str(mine)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 5 and all(line.startswith("error:") for line in err), err
    assert "rank" in err[0] and "plan-text.jsonl" in err[3] and "notes.txt" in err[4]
    assert (mine / "notes.txt").read_text() == "keep" and not out.exists()
