"""The paired test against statsmodels' reference computations, and the report's paired
verdicts on response rows of two evals."""

from __future__ import annotations

import json
import random

import pytest
from statsmodels.stats.contingency_tables import mcnemar
from statsmodels.stats.descriptivestats import sign_test

from evals.paired import compare_baseline, compare_evals, example_scores, rows_file
from rewards.stats import binomial_two_sided, paired


@pytest.mark.parametrize(
    "table",
    [
        [[40, 9], [1, 50]],
        [[10, 0], [0, 10]],
        [[0, 30], [12, 0]],
        [[300, 31], [29, 140]],
        [[5, 1], [0, 0]],
    ],
)
def test_mcnemar_exact_matches_statsmodels(table):
    (both, a_only), (b_only, neither) = table
    a = [1.0] * (both + a_only) + [0.0] * (b_only + neither)
    b = [1.0] * both + [0.0] * a_only + [1.0] * b_only + [0.0] * neither
    result = paired(a, b)
    # statsmodels' table: rows a right/wrong, columns b right/wrong
    reference = mcnemar([[both, a_only], [b_only, neither]], exact=True).pvalue
    assert result.test == "mcnemar-exact"
    assert result.p_value == pytest.approx(reference, rel=1e-12, abs=1e-300)
    assert (result.wins, result.losses) == (a_only, b_only)
    assert result.difference == pytest.approx((a_only - b_only) / len(a))


def test_sign_test_matches_statsmodels_on_partial_scores():
    rng = random.Random(3)
    a = [rng.randint(40, 64) / 64 for _ in range(60)]
    b = [min(1.0, x + rng.choice([-2, -1, 0, 0, 1]) / 64) for x in a]
    result = paired(a, b)
    diff = [x - y for x, y in zip(a, b, strict=True)]
    assert result.test == "sign-exact"
    assert result.p_value == pytest.approx(sign_test(diff, 0)[1], rel=1e-12)


def test_bootstrap_interval_agrees_with_the_paired_normal_interval():
    # 500 examples, 60 discordant for a, 30 for b: the Wald interval of a paired difference
    a = [1.0] * 260 + [1.0] * 60 + [0.0] * 30 + [0.0] * 150
    b = [1.0] * 260 + [0.0] * 60 + [1.0] * 30 + [0.0] * 150
    result = paired(a, b)
    n, d = 500, 30 / 500
    se = ((60 + 30) / n - d**2) ** 0.5 / n**0.5
    assert result.ci_lower == pytest.approx(d - 1.96 * se, abs=0.006)
    assert result.ci_upper == pytest.approx(d + 1.96 * se, abs=0.006)
    assert result.verdict() == "better" and paired(b, a).verdict() == "worse"
    assert paired(a, b) == result  # seeded: the same interval every time


def test_no_discordant_pair_is_no_difference():
    assert binomial_two_sided(0, 0) == 1.0
    same = paired([1.0, 0.0, 1.0], [1.0, 0.0, 1.0])
    assert (same.p_value, same.difference, same.verdict()) == (1.0, 0.0, "same")
    with pytest.raises(ValueError):
        paired([1.0], [1.0, 0.0])


def _rows(folder, answers, key="shell/text"):
    """Shell rows at 3 swaps whose targets are 1, 2, 3, 1, ...; answers[i] is the response."""
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for i, answer in enumerate(answers):
        target = 1 + i % 3
        rows.append(
            {
                "domain": "shell",
                "modality": "text",
                "example_id": f"shell-test-{i:06d}",
                "target": target,
                "initial_state": 2,
                "actions": ["1 swap 2"],
                "response": f"FINAL ANSWER: {answer}",
            }
        )
    (folder / rows_file(key)).write_text("".join(json.dumps(r) + "\n" for r in rows))
    right = sum(a == 1 + i % 3 for i, a in enumerate(answers))
    path = folder / "summary.json"
    summary = json.loads(path.read_text()) if path.exists() else {}
    summary |= {
        key: {
            "accuracy": right / len(answers),
            "accuracy_ci_lower": 0.0,
            "accuracy_ci_upper": 1.0,
            "baseline": {"accuracy": 0.3},
        }
    }
    path.write_text(json.dumps(summary))


def test_report_verdicts_are_paired_on_the_same_examples(tmp_path):
    from evals.training_report import verdict_lines

    n = 60
    truth = [1 + i % 3 for i in range(n)]
    wrong = [t % 3 + 1 for t in truth]
    run = tmp_path / "run"
    # warm start right on 30; GRPO right on those and 20 more; the control right on 45 (not
    # the same ones): GRPO beats the warm start (20 wins, 0 losses), not the control
    _rows(run / "evals" / "warm-start", truth[:30] + wrong[30:])
    _rows(run / "evals" / "checkpoint-10", truth[:50] + wrong[50:])
    _rows(run / "sft-control" / "evals" / "checkpoint-10", wrong[:15] + truth[15:])
    scores = example_scores(run / "evals" / "checkpoint-10", "shell/text")
    assert len(scores) == n and sum(scores.values()) == 50
    vs_start = compare_evals(
        run / "evals" / "checkpoint-10", run / "evals" / "warm-start", "shell/text"
    )
    assert (vs_start.wins, vs_start.losses, vs_start.verdict()) == (20, 0, "better")
    vs_control = compare_evals(
        run / "evals" / "checkpoint-10",
        run / "sft-control" / "evals" / "checkpoint-10",
        "shell/text",
    )
    assert (vs_control.wins, vs_control.losses, vs_control.verdict()) == (15, 10, "same")
    # the no-tracking answer (the ball's start, 2) is right on a third of the examples
    assert sum(example_scores(run / "evals" / "checkpoint-10", "shell/text", True).values()) == 20
    assert compare_baseline(run / "evals" / "checkpoint-10", "shell/text").verdict() == "better"
    (row,) = [line for line in verdict_lines(run, ["shell/text"]) if line.startswith("| shell")]
    cells = row.split(" | ")
    assert cells[3].startswith("better: +0.333") and "(n=60)" in cells[3]
    assert cells[5].startswith("same: +0.083")
    assert cells[7].startswith("better:")


def test_the_report_flags_a_model_worse_on_fewer_actions_on_the_same_examples(tmp_path):
    from evals.training_report import length_lines, verdict_lines

    n = 60
    truth = [1 + i % 3 for i in range(n)]
    wrong = [t % 3 + 1 for t in truth]
    run = tmp_path / "run"
    keys = ["shell/text@5", "shell/text@10", "shell/text@20"]
    for name in ("warm-start", "checkpoint-10"):
        _rows(run / "evals" / name, truth[:50] + wrong[50:], "shell/text@10")
        _rows(run / "evals" / name, truth[:45] + wrong[45:], "shell/text@20")
    # the warm start does as well on 5 actions; GRPO's step 10 is right on only 20 at 5
    _rows(run / "evals" / "warm-start", truth[:55] + wrong[55:], "shell/text@5")
    _rows(run / "evals" / "checkpoint-10", truth[:20] + wrong[20:], "shell/text@5")
    assert length_lines(run / "evals" / "warm-start", keys, "the warm start") == []
    (flag, _) = length_lines(run / "evals" / "checkpoint-10", keys, "GRPO")
    assert "GRPO is worse on shell/text at 5 actions than at 10" in flag
    assert "-0.500" in flag and "same 60 examples" in flag and "20 actions" not in flag
    text = "\n".join(verdict_lines(run, keys))
    assert "GRPO's step 10 is worse on shell/text at 5 actions" in text
    assert "the warm start is worse" not in text
