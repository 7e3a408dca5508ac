"""One scorer per task, shared by the reward functions and the benchmark metrics.

A scorer parses a response into an answer, says whether it is right (and how right, for partial
credit), whether the response answers more than once with different answers (a reward-hacking
pattern that earns no correctness reward), gives the benchmark's own per-example metrics and
the interval method of its summary, and checks a step-by-step trace where its task has one.
Domains build theirs from these pieces; `SCORERS` holds the generic answer types that rows
name in their `scorer` field.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from rewards import catbench, inventory, metbench


@dataclass(frozen=True)
class Scorer:
    parse: Callable[[str, dict], Any]  # answer, or None when unparseable
    partial: Callable[[Any, dict], float]  # credit in [0, 1] for a parsed answer
    correct: Callable[[Any, dict], bool]
    answers: Callable[[str, dict], list]  # every answer the response commits to
    # official per-example metrics of a row and its response (successes, trials, ...);
    # None: one trial, a success when the parsed answer is correct
    metrics: Callable[[dict, object], dict] | None = None
    ci: Literal["wilson", "clustered"] = "wilson"  # 95% interval of the summary
    trace: Callable[[str, dict], float | None] | None = None  # share of trace steps right
    trace_fields: tuple[str, ...] = ("actions", "states")  # row fields the trace check reads
    answer_line: bool = True  # the strict format is one FINAL ANSWER line, last
    official_partial: bool = False  # the benchmark's per-example score is the partial credit
    # summary fields beyond the accuracy, (field, label): reported beside it and logged
    extras: tuple[tuple[str, str], ...] = ()
    baseline_extras: tuple[str, ...] = ()  # of those, the ones kept for the no-tracking baseline
    lower_is_better: tuple[str, ...] = ()  # of those, the ones where lower is better
    # those fields from the per-example metrics (the interval fields come from `aggregate`)
    summary: Callable[[list[dict]], dict] | None = None
    # rewards of this answer type beyond the generic ones, (name, score(text, row) in [0, 1])
    rewards: tuple[tuple[str, Callable[[str, dict], float]], ...] = ()
    # a score of a response that needs no answer key (a verifier at inference time), for
    # ranking sampled responses; None when the task has none
    rank: Callable[[str, dict], float] | None = None

    def example_metrics(self, row: dict, response: object) -> dict:
        if self.metrics is not None:
            return self.metrics(row, response)
        answer = self.parse(str(response), row) if response else None
        return {
            "invalid_pred": int(answer is None),
            "successes": int(answer is not None and bool(self.correct(answer, row))),
            "trials": 1,
        }


def final_line_answers(text: str, parse_one: Callable[[str], Any]) -> list:
    """The answers after each FINAL ANSWER marker (up to the next marker or line end); empty
    when there are fewer than two distinct answer texts, as then nobody is hedging."""
    tails = metbench.final_answer_tails(text)
    if len(tails) < 2:
        return []
    out = []
    for tail in tails:
        value = parse_one("FINAL ANSWER: " + tail)
        if value is not None:
            out.append(value)
    return out


# chess (MET-Bench FEN answers)
def _chess_parse(text: str, row: dict) -> str | None:
    fen = metbench.parse_chess_fen(text)
    return None if fen is None else metbench.squares(fen)


def _chess_target(row: dict) -> str:
    return metbench.chess_target(str(row["target"]), row.get("initial_state")).squares


def _chess_partial(answer: str, row: dict) -> float:
    target = _chess_target(row)
    return sum(a == b for a, b in zip(answer, target, strict=True)) / 64


def chess_scorer(trace: Callable[[str, dict], float | None] | None = None) -> Scorer:
    return Scorer(
        parse=_chess_parse,
        partial=_chess_partial,
        correct=lambda answer, row: answer == _chess_target(row),
        answers=lambda text, row: [metbench.squares(f) for f in metbench.final_answer_fens(text)],
        metrics=lambda row, response: metbench.score_chess(
            row["target"], response, row.get("initial_state")
        ),
        ci="clustered",
        trace=trace,
        official_partial=True,
        extras=(
            ("exact_match", "exact FEN"),
            ("exact_board_match", "exact board"),
            ("changed_square_accuracy", "changed-square accuracy"),
            ("legal_board_rate", "legal boards"),
        ),
        baseline_extras=("changed_square_accuracy",),
    )


# multiple choice (shell, MET-Bench Minecraft)
def choice_scorer(
    maximum: Callable[[dict], int],
    trace: Callable[[str, dict], float | None] | None = None,
    trace_fields: tuple[str, ...] = ("actions", "states"),
) -> Scorer:
    def parse(text: str, row: dict) -> int | None:
        return metbench.parse_choice(text, maximum(row))

    def correct(answer: int, row: dict) -> bool:
        return answer == metbench.choice_target(row["target"], maximum(row))

    return Scorer(
        parse=parse,
        partial=lambda answer, row: float(correct(answer, row)),
        correct=correct,
        answers=lambda text, row: final_line_answers(text, lambda t: parse(t, row)),
        metrics=lambda row, response: metbench.score_choice(row["target"], response, maximum(row)),
        trace=trace,
        trace_fields=trace_fields,
    )


# CaT-Bench yes/no
def _cat_parse(text: str, row: dict) -> int | None:
    return catbench.parse_answer(text, catbench.row_setting(row, "A"))


def _cat_correct(answer: int, row: dict) -> bool:
    label = row["label"] if "label" in row else row["target"]
    return answer == int(label)


def _cat_answers(text: str, row: dict) -> list:
    return sorted(catbench.answer_words(text, catbench.row_setting(row, "A")))


CATBENCH = Scorer(
    parse=_cat_parse,
    partial=lambda answer, row: float(_cat_correct(answer, row)),
    correct=_cat_correct,
    answers=_cat_answers,
    answer_line=False,
)


# inventories and counts (Minecraft logs)
def _inventory_target(row: dict) -> dict[str, int]:
    return inventory.normalise_inventory(row["target"])


INVENTORY = Scorer(
    parse=lambda text, row: inventory.parse_inventory(text),
    partial=lambda answer, row: inventory.inventory_partial(_inventory_target(row), answer),
    correct=lambda answer, row: answer == _inventory_target(row),
    answers=lambda text, row: [
        json.dumps(a, sort_keys=True) for a in final_line_answers(text, inventory.parse_inventory)
    ],
)
COUNT = Scorer(
    parse=lambda text, row: inventory.parse_count(text),
    partial=lambda answer, row: inventory.count_partial(int(row["target"]), answer),
    correct=lambda answer, row: answer == int(row["target"]),
    answers=lambda text, row: final_line_answers(text, inventory.parse_count),
)

SCORERS: dict[str, Scorer] = {"catbench": CATBENCH, "inventory": INVENTORY, "count": COUNT}
