"""Scoring a step-by-step state trace: the share of steps whose written state is right.

Domains parse their own trace lines into (step number, state) pairs; this rule is shared."""

from __future__ import annotations

from collections.abc import Iterable, Sequence


def step_score(written: Iterable[tuple[int, object]], expected: Sequence[object]) -> float | None:
    """`expected[k - 1]` is the right state of step k; None when there are no steps.

    A step written twice counts as wrong, and extra steps enlarge the denominator, so writing
    many guesses never earns more than writing the right one."""
    n = len(expected)
    if n == 0:
        return None
    steps: dict[int, object] = {}
    for k, value in written:
        steps[k] = None if k in steps else value
    good = sum(1 for k in range(1, n + 1) if k in steps and steps[k] == expected[k - 1])
    return good / max(n, len(steps))
