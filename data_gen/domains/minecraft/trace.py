"""The Minecraft next-state trace, laid out for a lookup by content. The training prompt
writes each candidate as its change against the start state, followed by its number
(`crafting_table +1, planks -4 => 1`); the trace writes the change the action makes and
copies the number that follows the same change in the prompt:

    change: crafting_table +1, planks -4 => 1
    FINAL ANSWER: 1

The number comes right after the text it is found by, so the model fetches the token after
a match instead of looking back to a label before it. The change is the simulator's: the
difference between the start state and the true next state, written the same way for
simulated rows and for rows read from a file. A move is written as its offset on each axis
(`position +0,+0,+7` after walking 7 blocks south), which the action's own number gives,
instead of the new coordinates, which would need the start's added to it."""

from __future__ import annotations

import json

MOVED = ("position", "yaw", "equipped")  # state fields besides the inventory, in this order
ARROW = " => "


def change(before: dict, after: dict) -> str:
    """Inventory counts that differ (`item +n` / `item -n`, by name), then each other field
    that differs with its new value (position as its offset, yaw, equipped, then any other
    by name); `nothing` when the action changed nothing."""
    held, now = before.get("inventory") or {}, after.get("inventory") or {}
    parts = [
        f"{item} {now.get(item, 0) - held.get(item, 0):+d}"
        for item in sorted(set(held) | set(now))
        if now.get(item, 0) != held.get(item, 0)
    ]
    others = sorted((set(before) | set(after)) - {"inventory", *MOVED})
    parts += [
        _field(key, before.get(key), after.get(key))
        for key in (*MOVED, *others)
        if before.get(key) != after.get(key)
    ]
    return ", ".join(parts) or "nothing"


def _field(key: str, before: object, after: object) -> str:
    """A changed field and its new value; a position's as its offset on each axis
    (`position +0,+0,+7`) where both are lists of numbers of one length."""
    if key == "position" and _numbers(before) and _numbers(after) and len(before) == len(after):
        offsets = (b - a + 0.0 for a, b in zip(before, after, strict=True))
        return "position " + ",".join(f"{d:+g}" for d in offsets)
    return f"{key} {json.dumps(after, separators=(',', ':'))}"


def _numbers(value: object) -> bool:
    return isinstance(value, list) and all(
        isinstance(x, int | float) and not isinstance(x, bool) for x in value
    )


def keys(row: dict) -> list[str]:
    """Each candidate as the prompt writes it: its change against the start state, or, where
    two candidates would read the same that way, its whole state."""
    before = json.loads(row["initial_state"])
    changes = [change(before, json.loads(state)) for state in row["candidate_states"]]
    if len(set(changes)) == len(changes):
        return changes
    return list(row["candidate_states"])


def candidate_lines(row: dict) -> list[str]:
    """The prompt's candidate lines: the key, then the number it answers to."""
    return [f"{key}{ARROW}{k}" for k, key in enumerate(keys(row), start=1)]


def write_trace(task: dict) -> str:
    k = int(task["target"])
    return f"change: {keys(task)[k - 1]}{ARROW}{k}\nFINAL ANSWER: {k}"


def check_trace(text: str, row: dict) -> float:
    """The share of the trace line's two parts written right, on its best `change:` line:
    the change, and the number after it."""
    k = int(row["target"])
    want = f"change: {keys(row)[k - 1]}"
    best = 0.0
    for line in text.splitlines():
        line = line.strip()
        if not line.startswith("change: "):
            continue
        key, _, label = line.partition(ARROW.strip())
        score = (key.strip() == want) + (label.strip() == str(k))
        best = max(best, score / 2)
    return best
