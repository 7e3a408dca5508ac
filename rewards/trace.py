"""Step-by-step state traces: the format a model writes, and how each step is checked.

Chess: one `BOARD_AFTER_MOVE_k: <placement FEN>` line per move (the MET-Bench fen-trace style).
Shell: one `k. p a swap b > q` line per swap: before swap k the ball is under shell p, after it
under q. Restating p puts everything a step needs within a few tokens.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

_CHESS_STEP = re.compile(r"BOARD_AFTER_MOVE_(\d{1,4})\s*:\s*\[?\s*([^\s\]]+)")
_SHELL_STEP = re.compile(r"(\d{1,4})\. (\d) (\d) swap (\d) > (\d)")


def format_trace(domain: str, actions: Sequence[str], states: Sequence, final: str) -> str:
    """The oracle trace and answer for a task (SFT targets are written with it)."""
    if domain == "chess":
        lines = [
            f"BOARD_AFTER_MOVE_{k}: {states[k].split()[0]}" for k in range(1, len(actions) + 1)
        ]
    elif domain == "shell":
        lines = [
            f"{k}. {states[k - 1]} {actions[k - 1]} > {states[k]}"
            for k in range(1, len(actions) + 1)
        ]
    elif domain == "minecraft":
        lines = []  # a single action: the answer alone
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
        written: dict[int, object] = {}
        for match in _CHESS_STEP.finditer(text):
            k = int(match.group(1))
            written[k] = None if k in written else match.group(2)
        good = sum(1 for k in range(1, n + 1) if written.get(k) == states[k].split()[0])
        return good / max(n, len(written))
    if domain == "shell":
        written = {}
        for match in _SHELL_STEP.finditer(text):
            k = int(match.group(1))
            before, swap, after = (
                match.group(2),
                f"{match.group(3)} swap {match.group(4)}",
                match.group(5),
            )
            written[k] = None if k in written else (int(before), swap, int(after))
        good = sum(
            1
            for k in range(1, n + 1)
            if written.get(k) == (int(states[k - 1]), actions[k - 1], int(states[k]))
        )
        return good / max(n, len(written))
    return None
