"""Eval summaries as the reports read them: task keys, the runs of a folder in order, the
accuracy with its interval, and Markdown tables. The report sections import this module;
it imports none of them."""

from __future__ import annotations

import re
from pathlib import Path

from common.errors import DataError
from common.files import read_json_object
from data_gen.domain import Domain, domains
from evals.rundir import CONTROL_DIR

KEY = re.compile(r"^(?P<task>[^/]+/[^@]+)(?:@(?P<n>\d+))?$")


def key_domain(key: str) -> Domain | None:
    """The registered domain a task key names (`chess/text@10` -> chess), or None."""
    m = KEY.match(key)
    return domains().get(m["task"].partition("/")[0]) if m else None


def run_order(name: str) -> tuple:
    """Sort key of an eval folder: base, warm start, checkpoints by step, final, the rest."""
    if name == "base":
        return (0, 0)
    if name == "warm-start":
        return (1, 0)
    match = re.fullmatch(r"checkpoint-(\d+)", name)
    if match:
        return (2, int(match.group(1)))
    return (3, 0) if name == "final" else (4, name)


def collect(dirs: list[str | Path]) -> list[tuple[str, dict]]:
    """(label, summaries) per run, in order: each DIR, or each of its evals/* subfolders."""
    runs = []
    for d in map(Path, dirs):
        if (d / "summary.json").exists():
            runs.append((d.name, load_summary(d / "summary.json")))
        elif (d / "evals").is_dir():
            subs = [s for s in (d / "evals").iterdir() if (s / "summary.json").exists()]
            prefix = f"{d.name}:" if len(dirs) > 1 else ""
            for sub in sorted(subs, key=lambda s: run_order(s.name)):
                runs.append((prefix + sub.name, load_summary(sub / "summary.json")))
            control = d / CONTROL_DIR / "evals" / "final" / "summary.json"
            if control.exists():
                runs.append((f"{prefix}{CONTROL_DIR}:final", load_summary(control)))
        else:
            raise DataError(f"{d}: no summary.json and no evals/*/summary.json")
    if not runs:
        raise DataError("nothing to report")
    return runs


ROUNDING = 1e-9


def load_summary(path: Path) -> dict:
    """A summary.json: task key -> task summary, each checked before any report uses it."""
    data = read_json_object(path)
    for key, task in data.items():
        if not KEY.match(key):
            raise DataError(f"{path}: {key!r} is not a task key (domain/modality[@N])")
        if not isinstance(task, dict):
            raise DataError(f"{path}: {key} is not a task summary (a JSON object)")
        for field in ("accuracy", "accuracy_ci_lower", "accuracy_ci_upper"):
            value = task.get(field)
            if value is not None and (
                isinstance(value, bool) or not isinstance(value, int | float)
            ):
                raise DataError(f"{path}: {key}.{field} is not a number ({value!r})")
            if value is not None and not 0 <= value <= 1:
                raise DataError(f"{path}: {key}.{field} {value!r} is not in [0, 1]")
        acc, low, high = (
            task.get(f) for f in ("accuracy", "accuracy_ci_lower", "accuracy_ci_upper")
        )
        # the official interval's arithmetic leaves float error at its ends (a Wilson lower
        # bound of 4e-19 over 0 successes): an interval misses its estimate beyond that
        if None not in (acc, low, high) and not low - ROUNDING <= acc <= high + ROUNDING:
            raise DataError(
                f"{path}: {key}: the interval [{low}, {high}] does not contain the accuracy {acc}"
            )
    return data


def metbench_keys(runs: list[tuple[str, dict]]) -> list[str]:
    """Every MET-Bench task key of the runs, by task and then number of actions."""
    keys = {k for _, s in runs for k in s if not k.startswith("catbench/")}
    return sorted(keys, key=lambda k: (KEY.match(k)["task"], int(KEY.match(k)["n"] or 0)))


def main_keys(runs: list[tuple[str, dict]], actions: list[int] | None = None) -> list[str]:
    """MET-Bench keys at the main numbers of actions (all keys when `actions` is None)."""
    keys = metbench_keys(runs)
    if actions is None:
        return keys
    return [k for k in keys if KEY.match(k)["n"] is None or int(KEY.match(k)["n"]) in actions]


def bounds(s: dict) -> tuple[float, float, float]:
    """Accuracy and its 95% interval; the accuracy itself where the interval is missing."""
    acc = s["accuracy"]
    low, high = s.get("accuracy_ci_lower"), s.get("accuracy_ci_upper")
    return acc, acc if low is None else low, acc if high is None else high


def fmt_ci(s: dict) -> str:
    if s.get("accuracy") is None:
        return "no scored rows"
    low, high = s.get("accuracy_ci_lower"), s.get("accuracy_ci_upper")
    ci = f" [{low:.3f}, {high:.3f}]" if low is not None else ""
    return f"{s['accuracy']:.3f}{ci}"


def markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    """The lines of a Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]
