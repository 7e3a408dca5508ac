from __future__ import annotations

import json
import random
import subprocess
import sys

import chess
import pytest
from statsmodels.stats.proportion import proportion_confint

from data_gen.domain import get_domain
from rewards.metbench import TargetError, aggregate, score_chess, score_choice, summarize
from rewards.stats import clustered_interval, wilson_half_width, wilson_interval

E4 = "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq e3 0 1"


@pytest.mark.parametrize(
    "successes,total", [(1, 1), (0, 1), (0, 10), (10, 10), (7, 13), (250, 500), (499, 500), (1, 3)]
)
def test_wilson_matches_statsmodels_to_the_last_bit(successes, total):
    expected = proportion_confint(successes, total, alpha=0.05, method="wilson")
    assert wilson_interval(successes, total) == (float(expected[0]), float(expected[1]))


def test_wilson_known_value_and_empty():
    low, high = wilson_interval(1, 1)
    assert round(low, 4) == 0.2065 and high == 1.0
    assert wilson_interval(0, 0) == (0.0, 0.0)
    assert wilson_half_width(0, 0) == 0.0


def test_clustered_interval_equals_mean_pm_sample_sd_for_equal_sizes():
    rng = random.Random(0)
    scores = [rng.randint(30, 64) for _ in range(50)]
    low, high = clustered_interval((s, 64) for s in scores)
    per_board = [s / 64 for s in scores]
    mean = sum(per_board) / 50
    sd = (sum((x - mean) ** 2 for x in per_board) / 49) ** 0.5
    assert low == pytest.approx(mean - 1.959963984540054 * sd / 50**0.5, abs=1e-12)
    assert high == pytest.approx(mean + 1.959963984540054 * sd / 50**0.5, abs=1e-12)
    assert clustered_interval([(3, 64)]) == (None, None)


def test_chess_example_metrics():
    exact = score_chess(E4, f"FINAL ANSWER: {E4}", chess.STARTING_FEN)
    assert exact["successes"] == 64 and exact["exact_match"] == 1 == exact["exact_board_match"]
    assert exact["changed_sq_trials"] == 2 == exact["changed_sq_successes"]
    assert exact["legal_board"] == 1 and exact["invalid_pred"] == 0
    # the start position as the guess: right on 62 squares, wrong on both changed ones
    stale = score_chess(E4, f"FINAL ANSWER: {chess.STARTING_FEN}", chess.STARTING_FEN)
    assert stale["successes"] == 62 and stale["changed_sq_successes"] == 0
    assert stale["exact_match"] == 0 == stale["exact_board_match"]
    # right board, wrong side to move: board match but no exact match
    board_only = score_chess(E4, "FINAL ANSWER: " + E4.replace(" b ", " w "), chess.STARTING_FEN)
    assert board_only["exact_board_match"] == 1 and board_only["exact_match"] == 0
    # an unparseable answer scores nothing and is flagged
    invalid = score_chess(E4, "I give up", chess.STARTING_FEN)
    assert invalid["invalid_pred"] == 1 and invalid["successes"] == 0
    assert invalid["changed_sq_trials"] == 2
    # an illegal board (no kings) is parsed but not legal
    empty = score_chess(E4, "FINAL ANSWER: 8/8/8/8/8/8/8/8 w - - 0 1", chess.STARTING_FEN)
    assert empty["legal_board"] == 0 and empty["successes"] == 32


def test_exact_match_uses_python_chess_normalisation():
    # an en passant square with no legal capture is dropped by board.fen()
    written = "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 0 1"
    assert score_chess(E4, f"FINAL ANSWER: {written}")["exact_match"] == 1


def test_targets_the_official_scorer_refuses_raise():
    with pytest.raises(TargetError):
        score_chess("not a fen", "FINAL ANSWER: 1")
    with pytest.raises(TargetError):
        score_choice(4, "FINAL ANSWER: 1", 3)


SHELL = get_domain("shell").scorer


def test_aggregate_chess_summary_keys_and_values():
    rows = [
        score_chess(E4, f"FINAL ANSWER: {E4}", chess.STARTING_FEN),
        score_chess(E4, f"FINAL ANSWER: {chess.STARTING_FEN}", chess.STARTING_FEN),
        score_chess(E4, "nothing", chess.STARTING_FEN),
    ]
    summary = aggregate(rows, "clustered")
    assert summary["count"] == 3 and summary["invalid_pred_count"] == 1
    assert summary["accuracy"] == (64 + 62 + 0) / 192
    assert summary["accuracy_ci_method"] == "normal_across_examples"
    assert summary["exact_match"] == 1 / 3 and summary["exact_match_count"] == 1
    assert summary["changed_square_accuracy"] == 2 / 6
    assert summary["legal_board_rate"] == 2 / 3
    for key in [
        "accuracy_pm",
        "accuracy_ci_lower",
        "accuracy_ci_upper",
        "accuracy_ci_unit",
        "exact_match_pm",
        "exact_board_match",
        "exact_board_match_pm",
        "exact_board_match_count",
        "changed_square_accuracy_pm",
        "changed_square_accuracy_ci_lower",
        "changed_square_accuracy_ci_upper",
        "changed_square_successes",
        "changed_square_trials",
        "exact_match_accuracy",
        "changed_sq_accuracy",
        "changed_sq_pm",
        "legal_board_pm",
    ]:
        assert key in summary, key


def test_aggregate_choice_uses_wilson():
    rows = [score_choice(2, "FINAL ANSWER: 2", 3), score_choice(1, "FINAL ANSWER: 2", 3)]
    summary = aggregate(rows)
    assert summary["accuracy"] == 0.5 and summary["accuracy_ci_method"] == "wilson"
    assert (summary["accuracy_ci_lower"], summary["accuracy_ci_upper"]) == wilson_interval(1, 2)
    assert "exact_match" not in summary
    assert aggregate([])["accuracy"] == 0.0


def test_error_rows_are_excluded_not_counted_wrong():
    rows = [
        {"domain": "shell", "target": 2, "response": "FINAL ANSWER: 2"},
        {"domain": "shell", "target": 2, "error": "Timeout"},
        {"domain": "shell", "target": 3, "response": "FINAL ANSWER: 3", "finish_reason": "length"},
    ]
    summary = summarize(rows, SHELL)
    assert summary["accuracy"] == 1.0 and summary["count"] == 2
    assert (summary["completed"], summary["errors"], summary["truncated"]) == (2, 1, 1)


def test_score_cli_keeps_the_last_row_per_example(tmp_path):
    path = tmp_path / "shell-text.jsonl"
    rows = [
        {
            "domain": "shell",
            "modality": "text",
            "example_id": "a",
            "target": 1,
            "initial_state": 1,
            "error": "RateLimitError",
        },
        {
            "domain": "shell",
            "modality": "text",
            "example_id": "b",
            "target": 2,
            "initial_state": 1,
            "response": "FINAL ANSWER: 3",
        },
        {
            "domain": "shell",
            "modality": "text",
            "example_id": "a",
            "target": 1,
            "initial_state": 1,
            "response": "FINAL ANSWER: 1",
        },
    ]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    proc = subprocess.run(
        [sys.executable, "-m", "evals", "metbench", "score", str(path)],
        capture_output=True,
        text=True,
        check=True,
    )
    summary = json.loads(proc.stdout)
    assert summary["count"] == 2 and summary["accuracy"] == 0.5 and summary["errors"] == 0
    baseline = summary.pop("baseline")  # answering the start position, on the same rows
    assert summary == summarize([rows[1], rows[2]], SHELL)
    assert baseline["accuracy"] == 0.5  # both start at 1; the targets are 2 and 1


@pytest.mark.parametrize(
    "content,message",
    [('{"domain": "shell"\n', "not valid JSON"), ('{"example_id": "a", "domain": "x"}\n', "")],
)
def test_score_cli_bad_input_is_one_line(tmp_path, content, message):
    path = tmp_path / "bad.jsonl"
    path.write_text(content)
    proc = subprocess.run(
        [sys.executable, "-m", "evals", "metbench", "score", str(path)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and message in proc.stderr
