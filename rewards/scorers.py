"""One scorer per task, shared by the reward functions and the benchmark metrics.

A scorer parses a response into an answer, says whether it is right (and how right, for partial
credit), whether the response answers more than once with different answers (a reward-hacking
pattern that earns no correctness reward), and whether it has the strict answer format.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from data_gen.config import ConfigError
from rewards import catbench, inventory, metbench


@dataclass(frozen=True)
class Scorer:
    parse: Callable[[str, dict], Any]  # answer, or None when unparseable
    partial: Callable[[Any, dict], float]  # credit in [0, 1] for a parsed answer
    correct: Callable[[Any, dict], bool]
    answers: Callable[[str, dict], list]  # every answer the response commits to


def _final_line_answers(text: str, parse_one: Callable[[str], Any]) -> list:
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


# chess
def _chess_parse(text: str, row: dict) -> str | None:
    fen = metbench.parse_chess_fen(text)
    return None if fen is None else metbench.squares(fen)


def _chess_target(row: dict) -> str:
    return metbench.chess_target(str(row["target"]), row.get("initial_state")).squares


def _chess_partial(answer: str, row: dict) -> float:
    target = _chess_target(row)
    return sum(a == b for a, b in zip(answer, target, strict=True)) / 64


CHESS = Scorer(
    parse=_chess_parse,
    partial=_chess_partial,
    correct=lambda answer, row: answer == _chess_target(row),
    answers=lambda text, row: [metbench.squares(f) for f in metbench.final_answer_fens(text)],
)


# multiple choice (shell, MET-Bench Minecraft)
def _choice(maximum: Callable[[dict], int]) -> Scorer:
    def parse(text: str, row: dict) -> int | None:
        return metbench.parse_choice(text, maximum(row))

    def correct(answer: int, row: dict) -> bool:
        return answer == metbench.choice_target(row["target"], maximum(row))

    return Scorer(
        parse=parse,
        partial=lambda answer, row: float(correct(answer, row)),
        correct=correct,
        answers=lambda text, row: _final_line_answers(text, lambda t: parse(t, row)),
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
)


# inventories and counts (Minecraft logs)
def _inventory_target(row: dict) -> dict[str, int]:
    return inventory.normalise_inventory(row["target"])


INVENTORY = Scorer(
    parse=lambda text, row: inventory.parse_inventory(text),
    partial=lambda answer, row: inventory.inventory_partial(_inventory_target(row), answer),
    correct=lambda answer, row: answer == _inventory_target(row),
    answers=lambda text, row: [
        json.dumps(a, sort_keys=True) for a in _final_line_answers(text, inventory.parse_inventory)
    ],
)
COUNT = Scorer(
    parse=lambda text, row: inventory.parse_count(text),
    partial=lambda answer, row: inventory.count_partial(int(row["target"]), answer),
    correct=lambda answer, row: answer == int(row["target"]),
    answers=lambda text, row: _final_line_answers(text, inventory.parse_count),
)

SCORERS: dict[str, Scorer] = {
    "chess": CHESS,
    "shell": _choice(lambda row: int(row.get("n_shells") or 3)),
    "minecraft": _choice(lambda row: 4),
    "catbench": CATBENCH,
    "inventory": INVENTORY,
    "count": COUNT,
}


def scorer_for(row: dict) -> Scorer:
    """The row's `scorer` if it names one, else its `domain`."""
    name = row.get("scorer") or row.get("domain")
    try:
        return SCORERS[name]
    except KeyError:
        raise ConfigError(f"no scorer for {name!r} (known: {', '.join(sorted(SCORERS))})") from None
