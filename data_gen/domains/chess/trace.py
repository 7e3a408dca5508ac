"""The chess trace: one `BOARD_AFTER_MOVE_k: <placement FEN>` line per move, then the
answer."""

from __future__ import annotations

import re

from rewards.trace import step_score

# the MET-Bench fen-trace style
_STEP = re.compile(r"BOARD_AFTER_MOVE_(\d{1,4})\s*:\s*\[?\s*([^\s\]]+)")


def write_trace(task: dict) -> str:
    states = task["states"]
    lines = [
        f"BOARD_AFTER_MOVE_{k}: {states[k].split()[0]}" for k in range(1, len(task["actions"]) + 1)
    ]
    return "\n".join([*lines, f"FINAL ANSWER: {task['target']}"])


def check_trace(text: str, row: dict) -> float | None:
    states = row["states"]
    expected = [states[k].split()[0] for k in range(1, len(row["actions"]) + 1)]
    return step_score(((int(m[1]), m[2]) for m in _STEP.finditer(text)), expected)
