"""Step-by-step state traces: the format a model writes, and how each step is checked.

Chess: one `BOARD_AFTER_MOVE_k: <placement FEN>` line per move (the MET-Bench fen-trace style).
Shell: one `a swap b > p` line per swap, p being the ball's shell after it.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

_CHESS_STEP = re.compile(r"BOARD_AFTER_MOVE_(\d{1,4})\s*:\s*\[?\s*([^\s\]]+)")
_SHELL_STEP = re.compile(r"(\d) swap (\d) > (\d)")


def format_trace(domain: str, actions: Sequence[str], states: Sequence, final: str) -> str:
    """The oracle trace and answer for a task (SFT targets are written with it)."""
    if domain == "chess":
        lines = [
            f"BOARD_AFTER_MOVE_{k}: {states[k].split()[0]}" for k in range(1, len(actions) + 1)
        ]
    elif domain == "shell":
        lines = [f"{a} > {s}" for a, s in zip(actions, states[1:], strict=False)]
    else:
        raise ValueError(f"no trace format for domain {domain!r}")
    return "\n".join([*lines, f"FINAL ANSWER: {final}"])


def trace_score(domain: str, text: str, actions: Sequence[str], states: Sequence) -> float | None:
    """Share of steps whose written state is right; None for domains without a trace.

    A step written twice counts as wrong, and extra steps enlarge the denominator, so writing
    many guesses never earns more than writing the right one."""
    n = len(actions)
    if n == 0:
        return None
    if domain == "chess":
        written: dict[int, str | None] = {}
        for match in _CHESS_STEP.finditer(text):
            k = int(match.group(1))
            written[k] = None if k in written else match.group(2)
        good = sum(
            1
            for k in range(1, n + 1)
            if written.get(k) is not None and written[k] == states[k].split()[0]
        )
        return good / max(n, len(written))
    if domain == "shell":
        steps = _SHELL_STEP.findall(text)
        good = sum(
            1
            for k, (a, b, p) in enumerate(steps[:n])
            if f"{a} swap {b}" == actions[k] and int(p) == int(states[k + 1])
        )
        return good / max(n, len(steps))
    return None
