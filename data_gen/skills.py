"""Generic synthetic skills, no domain's data: the lookups every domain's trace makes, on
numbered lines of random values. Each row is a prompt and its completion, like a warm-start
row, so a base model can be pretrained on them before any domain is seen.

Kinds (each key written right before its value, and unique):
- `recall`: lines `k. VALUE`; asked for some numbers in any order, write each one's line;
- `copy`: the same lines, written back in order (the shell trace's walk down the prompt);
- `find`: lines `VALUE => k`; given one VALUE, write its line (the label after a match);
- `count`: how many lines there are.
"""

from __future__ import annotations

import random
from collections.abc import Iterator, Sequence

from common.errors import ConfigError

KINDS = ("recall", "copy", "find", "count")


def _value(rng: random.Random, words: Sequence[str]) -> str:
    """One to three pieces: a digit or a word."""
    return " ".join(
        str(rng.randint(1, 9)) if rng.random() < 0.5 else rng.choice(words)
        for _ in range(rng.randint(1, 3))
    )


def skill_row(rng: random.Random, kind: str, lines: int, words: Sequence[str]) -> dict:
    """One row of `kind` with `lines` numbered lines under a random one-to-four word heading."""
    head = " ".join(rng.choice(words) for _ in range(rng.randint(1, 4)))
    values = [_value(rng, words) for _ in range(lines)]
    if kind == "find":
        body = [f"{v} => {k}" for k, v in enumerate(values, 1)]
        k = rng.randint(1, lines)
        return {
            "prompt": "\n".join([head, *body, f"find {values[k - 1]}", ""]),
            "completion": body[k - 1],
        }
    body = [f"{k}. {v}" for k, v in enumerate(values, 1)]
    if kind == "copy":
        return {"prompt": "\n".join([head, *body, "copy", ""]), "completion": "\n".join(body)}
    if kind == "recall":
        asked = rng.sample(range(1, lines + 1), min(lines, rng.randint(1, 6)))
        return {
            "prompt": "\n".join([head, *body, "recall " + " ".join(map(str, asked)), ""]),
            "completion": "\n".join(body[k - 1] for k in asked),
        }
    if kind == "count":
        return {"prompt": "\n".join([head, *body, "count", ""]), "completion": str(lines)}
    raise ConfigError(f"unknown skill {kind!r} (choose from {', '.join(KINDS)})")


def skill_rows(
    seed: int,
    words: Sequence[str],
    kinds: Sequence[str],
    lines: tuple[int, int],
    start: int = 0,
) -> Iterator[dict]:
    """Rows `start, start+1, ...` (endless); row i depends only on (seed, i), its kind cycles
    through `kinds` and its line count is drawn from `lines` (inclusive)."""
    if not words:
        raise ConfigError("skills need at least one word to draw values from")
    low, high = lines
    if not 1 <= low <= high:
        raise ConfigError(f"skills: line counts must satisfy 1 <= low <= high, got {lines}")
    i = start
    while True:
        rng = random.Random(f"skills/{seed}/{i}")
        yield skill_row(rng, kinds[i % len(kinds)], rng.randint(low, high), words)
        i += 1
