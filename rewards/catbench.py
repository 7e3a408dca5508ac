"""CaT-Bench answer parsing and metrics (Dep/NonDep P/R/F1, macro F1, temporal consistency).

Settings: `A` (answer only: yes/no), `A+E` (JSON with `binary_answer` and `why_answer`, or the
two-line `Answer 1:` / `Answer 2:` variant) and `E+A` (the same JSON, explanation first). The
yes/no is read from the answer field only, never from the explanation; anything else is
unparsed, which is never correct and counts as an error for its gold class.
"""

from __future__ import annotations

import json
import re
from collections import defaultdict
from collections.abc import Iterable

from common.errors import DataError
from common.text import text_key

SETTINGS = ("A", "A+E", "E+A")
# The authors' prompt keys, as they appear in answer dumps.
PROMPT_KEYS = {
    "basic_binary": "A",
    "basic_binary_explain": "A+E",
    "basic_binary_explain_nl": "A+E",
    "explain_binary": "E+A",
}

STANDALONE_YES_NO = re.compile(r"\b(yes|no)\b", re.IGNORECASE)
_FIELD = re.compile(r'"binary_answer"\s*:\s*"([^"\n]*)"')
_ANSWER_1 = re.compile(r"^[ \t*#]*answer\s*1\s*[:.)-]\s*(.*)$", re.IGNORECASE | re.MULTILINE)


def _yes_no(field: object) -> int | None:
    """1 for yes, 0 for no: the whole field, else its first standalone yes/no."""
    if isinstance(field, bool):
        return int(field)
    if not isinstance(field, str):
        return None
    text = field.strip().lower()
    if text in ("yes", "no"):
        return int(text == "yes")
    match = STANDALONE_YES_NO.search(field)
    return None if match is None else int(match.group(1).lower() == "yes")


def _strip_fences(text: str) -> str:
    text = text.strip()
    if text.startswith("```"):
        newline = text.find("\n")
        text = text[newline + 1 :] if newline >= 0 else text[3:]
    if text.rstrip().endswith("```"):
        text = text.rstrip()[:-3]
    return text.strip()


def _json_field(text: str) -> tuple[bool, object]:
    """(found, value) of the `binary_answer` field of the first JSON object in `text`."""
    start = text.find("{")
    if start >= 0:
        try:
            obj, _ = json.JSONDecoder().raw_decode(text, start)
        except (ValueError, RecursionError):
            obj = None
        if isinstance(obj, dict):
            for key, value in obj.items():
                if str(key).strip().lower() == "binary_answer":
                    return True, value
    match = _FIELD.search(text)
    return (True, match.group(1)) if match else (False, None)


def answer_field(response: object, setting: str = "A+E") -> object:
    """The part of a response that holds the yes/no: the whole text (A), the `binary_answer`
    JSON field or the `Answer 1:` line (A+E, E+A); None when there is none."""
    if setting not in SETTINGS:
        raise ValueError(f"unknown CaT-Bench setting {setting!r} (choose from {SETTINGS})")
    if not isinstance(response, str) or not response.strip():
        return None
    if setting == "A":
        return response
    text = _strip_fences(response)
    found, value = _json_field(text)
    if found:
        return value
    line = _ANSWER_1.search(text)
    return line.group(1) if line else None


def parse_answer(response: object, setting: str = "A+E") -> int | None:
    """1 (yes, dependent), 0 (no) or None (unparsed)."""
    return _yes_no(answer_field(response, setting))


def answer_words(response: object, setting: str = "A+E") -> set[str]:
    """The distinct standalone yes/no words of the answer field ({'yes', 'no'} = hedging)."""
    field = answer_field(response, setting)
    if isinstance(field, bool):
        return {"yes" if field else "no"}
    if not isinstance(field, str):
        return set()
    return {m.lower() for m in STANDALONE_YES_NO.findall(field)}


def row_setting(row: dict, default: str | None = None) -> str:
    """A row's setting: its `setting`, else its `prompt_key`, else `default`, else by shape."""
    if row.get("setting") in SETTINGS:
        return row["setting"]
    if row.get("prompt_key") in PROMPT_KEYS:
        return PROMPT_KEYS[row["prompt_key"]]
    if default is not None:
        return default
    text = str(row.get("response") or "").lstrip()
    return "A+E" if text.startswith(("{", "```")) or "answer 1" in text.lower()[:200] else "A"


def _prf(tp: int, predicted: int, gold: int) -> dict:
    precision = tp / predicted if predicted else 0.0
    recall = tp / gold if gold else 0.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return {"precision": precision, "recall": recall, "f1": f1}


def pair_key(row: dict) -> tuple:
    """Identifies a step pair of a plan; its before and after questions share it."""
    plan = text_key(row.get("title", ""))
    return (plan, tuple(row["step_pair_idx_asked_about"]), int(row["label"]), row.get("type"))


def direction(row: dict) -> str:
    if row.get("direction"):
        return str(row["direction"])
    return "before" if str(row.get("question_type", "")).endswith("before") else "after"


def _class_metrics(items: list[tuple[int, int | None]]) -> dict:
    gold_yes = sum(1 for label, _ in items if label == 1)
    gold_no = len(items) - gold_yes
    pred_yes = sum(1 for _, pred in items if pred == 1)
    pred_no = sum(1 for _, pred in items if pred == 0)
    dep = _prf(sum(1 for g, p in items if g == 1 and p == 1), pred_yes, gold_yes)
    nondep = _prf(sum(1 for g, p in items if g == 0 and p == 0), pred_no, gold_no)
    return {
        "dep": dep,
        "nondep": nondep,
        "macro_precision": (dep["precision"] + nondep["precision"]) / 2,
        "macro_recall": (dep["recall"] + nondep["recall"]) / 2,
        "macro_f1": (dep["f1"] + nondep["f1"]) / 2,
        "accuracy": sum(1 for g, p in items if p == g) / len(items) if items else 0.0,
        "yes_rate": pred_yes / len(items) if items else 0.0,
        "unparsed": sum(1 for _, p in items if p is None) / len(items) if items else 0.0,
        "n": len(items),
    }


def gold_label(row: dict, index: int = 0) -> int:
    """The row's label, 0 or 1; anything else is an error naming the row."""
    label = row.get("label")
    if isinstance(label, bool) or label not in (0, 1, "0", "1"):
        where = row.get("example_id") or f"row {index + 1}"
        raise DataError(f"{where}: CaT-Bench label must be 0 or 1, got {label!r}")
    return int(label)


def metrics(rows: Iterable[dict]) -> dict:
    """Paper metrics over rows carrying `label` and `prediction` (1, 0 or None).

    Pooled over both directions; TC (percent) over pairs whose before and after questions are
    both present: a pair is consistent when both sides parsed and agree."""
    rows = list(rows)
    items = [(gold_label(r, i), r["prediction"]) for i, r in enumerate(rows)]
    out = _class_metrics(items)
    sides: dict[tuple, dict[str, int | None]] = defaultdict(dict)
    for r in rows:
        sides[pair_key(r)][direction(r)] = r["prediction"]
    pairs = {k: v for k, v in sides.items() if "before" in v and "after" in v}

    def tc(keys: list[tuple]) -> float:
        if not keys:
            return 0.0
        same = sum(
            1
            for k in keys
            if pairs[k]["before"] is not None and pairs[k]["before"] == pairs[k]["after"]
        )
        return 100.0 * same / len(keys)

    keys = list(pairs)
    out["tc"] = tc(keys)
    out["tc_dep"] = tc([k for k in keys if k[2] == 1])
    out["tc_nondep"] = tc([k for k in keys if k[2] == 0])
    out["tc_pairs"] = len(keys)
    out["tc_unparsed_pairs"] = sum(1 for k in keys if None in pairs[k].values())
    out["by_direction"] = {
        d: _class_metrics([(int(r["label"]), r["prediction"]) for r in rows if direction(r) == d])
        for d in ("before", "after")
    }
    return out


def score_responses(rows: Iterable[dict], setting: str | None = None) -> dict:
    """Parse each row's `response` (by its setting) and compute the metrics."""
    scored = [
        dict(r, prediction=parse_answer(r.get("response"), row_setting(r, setting))) for r in rows
    ]
    return metrics(scored)
