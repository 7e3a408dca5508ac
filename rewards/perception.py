"""Perception: one action image, the model names the action (MET-Bench's perception questions).

A domain with action images describes its action by fields (chess: the start square, the end
square and the move; the shell game: the swapped pair) and says how to read them from an answer.
Each field is scored by exact match; the summary gives every field's accuracy with its Wilson
95% interval, and `accuracy` is that of the last field (the whole action). Rows whose
prompt was the training format are read from the first line of the model's trace, which names
the action it saw; others from the line after the last `FINAL ANSWER:`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from rewards.metbench import after_last_final_answer
from rewards.stats import wilson_interval

TASK = "perception"  # the rows' `task` field, and the summary key's second part


@dataclass(frozen=True)
class Perception:
    fields: tuple[str, ...]  # the last is the whole action
    truth: Callable[[str], dict[str, str]]  # an action's fields, from its text
    parse: Callable[[str], dict[str, str] | None]  # the fields an answer names, or None
    question: str  # asked with the image (the paper-style prompt)
    # the action a one-action training trace names first, or None; None: the domain's trace
    # names no action, so its perception needs the paper-style prompt
    trace_action: Callable[[str], str | None] | None = None


def answer_fields(perception: Perception, response: object, style: str) -> dict | None:
    """The fields a response names, by the prompt style it answered."""
    if not isinstance(response, str) or not response:
        return None
    if style == "training":
        action = perception.trace_action(response) if perception.trace_action else None
        return None if action is None else perception.parse(action)
    tail = after_last_final_answer(response)
    return None if tail is None else perception.parse(tail.strip().split("\n")[0])


def example_metrics(perception: Perception, row: dict) -> dict:
    """1/0 per field for one row (its `action` and `response`), and whether it was unread."""
    truth = perception.truth(row["action"])
    pred = answer_fields(perception, row.get("response"), row.get("prompt", "paper"))
    scores = {f: int(pred is not None and pred.get(f) == truth[f]) for f in perception.fields}
    return {**scores, "invalid_pred": int(pred is None)}


def action_score(perception: Perception, row: dict) -> int:
    """1 when the row names the whole action (its last field) right."""
    return example_metrics(perception, row)[perception.fields[-1]]


def summarize(perception: Perception, rows: list[dict]) -> dict:
    """Per-field exact-match accuracy with Wilson 95% intervals over the rows without an
    `error`; `accuracy` is the whole action's."""
    good = [r for r in rows if not r.get("error")]
    results = [example_metrics(perception, r) for r in good]
    count = len(results)
    fields = {}
    for name in perception.fields:
        successes = sum(r[name] for r in results)
        low, high = wilson_interval(successes, count) if count else (None, None)
        fields[name] = {
            "accuracy": successes / count if count else None,
            "accuracy_ci_lower": low,
            "accuracy_ci_upper": high,
            "successes": successes,
        }
    whole = fields[perception.fields[-1]]
    return {
        "task": TASK,
        "count": count,
        **{k: whole[k] for k in ("accuracy", "accuracy_ci_lower", "accuracy_ci_upper")},
        "accuracy_ci_method": "wilson",
        "fields": fields,
        "invalid_pred_count": sum(r["invalid_pred"] for r in results),
        "completed": count,
        "errors": len(rows) - count,
    }
