"""The Minecraft next-state trace: what the action changes (the items it consumes and
produces, and the position, heading or held item it moves), the state it leads to, then the
candidate that matches:

    change: crafting_table +1, planks -4
    next: {"equipped":"wooden_pickaxe","inventory":{"crafting_table":1,...},...}
    FINAL ANSWER: 1

The change is the simulator's: the difference between the start state and the true next
state, so it is written the same way for simulated rows and for rows read from a file."""

from __future__ import annotations

import json

MOVED = ("position", "yaw", "equipped")  # state fields besides the inventory


def change(before: dict, after: dict) -> str:
    """Inventory counts that differ (`item +n` / `item -n`, by name), then each other field
    that differs with its new value; `nothing` when the action changed nothing."""
    held, now = before.get("inventory") or {}, after.get("inventory") or {}
    parts = [
        f"{item} {now.get(item, 0) - held.get(item, 0):+d}"
        for item in sorted(set(held) | set(now))
        if now.get(item, 0) != held.get(item, 0)
    ]
    parts += [
        f"{key} {json.dumps(after.get(key), separators=(',', ':'))}"
        for key in MOVED
        if before.get(key) != after.get(key)
    ]
    return ", ".join(parts) or "nothing"


def _lines(row: dict) -> list[str]:
    after = row["candidate_states"][int(row["target"]) - 1]
    moved = change(json.loads(row["initial_state"]), json.loads(after))
    return [f"change: {moved}", f"next: {after}"]


def write_trace(task: dict) -> str:
    return "\n".join([*_lines(task), f"FINAL ANSWER: {task['target']}"])


def check_trace(text: str, row: dict) -> float:
    """The share of the two trace lines written exactly (each on a line of its own)."""
    written = {line.strip() for line in text.splitlines()}
    expected = _lines(row)
    return sum(line in written for line in expected) / len(expected)
