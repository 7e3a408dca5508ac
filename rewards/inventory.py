"""Inventory answers (a JSON object of item counts) and item-count answers, exact and partial."""

from __future__ import annotations

import json
import re

from rewards.metbench import after_last_final_answer

_COUNT = re.compile(r"[`*\[\]{}]")


def _answer_text(response: object) -> str:
    text = str(response)
    tail = after_last_final_answer(text)
    return text if tail is None else tail


def parse_inventory(response: object) -> dict[str, int] | None:
    """The first JSON object after the last FINAL ANSWER (or in the text): item -> count >= 0.
    Zero counts are dropped, so {"stick": 0} equals {}."""
    if not response:
        return None
    text = _answer_text(response)
    start = text.find("{")
    if start < 0:
        return None
    try:
        obj, _ = json.JSONDecoder().raw_decode(text, start)
    except (ValueError, RecursionError):
        return None
    if not isinstance(obj, dict):
        return None
    out = {}
    for key, value in obj.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            return None
        if value:
            out[str(key)] = value
    return out


def normalise_inventory(value: object) -> dict[str, int]:
    """A target inventory (dict or JSON string) without zero counts."""
    obj = json.loads(value) if isinstance(value, str) else value
    if not isinstance(obj, dict):
        raise ValueError(f"inventory target must be an object, got {value!r}")
    return {str(k): int(v) for k, v in obj.items() if int(v)}


def inventory_partial(target: dict[str, int], pred: dict[str, int]) -> float:
    """Weighted Jaccard: sum of min counts over sum of max counts (1.0 when both are empty)."""
    keys = target.keys() | pred.keys()
    high = sum(max(target.get(k, 0), pred.get(k, 0)) for k in keys)
    if high == 0:
        return 1.0
    return sum(min(target.get(k, 0), pred.get(k, 0)) for k in keys) / high


def parse_count(response: object) -> int | None:
    """A single non-negative integer after the last FINAL ANSWER (or as the whole text)."""
    if not response:
        return None
    text = _answer_text(response).strip()
    first = text.splitlines()[0] if text else ""
    first = _COUNT.sub("", first).strip().rstrip(".")
    if not first.isascii() or not first.isdigit() or len(first) > 9:
        return None
    return int(first)


def count_partial(target: int, pred: int) -> float:
    return max(0.0, 1.0 - abs(pred - target) / max(target, 1))
