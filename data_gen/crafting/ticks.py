"""20 Hz ticks and macro steps, shared by the MineRL and VPT codecs: a macro step as the
ticks a recorder would log, and logged ticks grouped back into macro steps ("Walk forward 8
blocks")."""

from __future__ import annotations

from data_gen.crafting import mclog
from data_gen.crafting.recipes import DROPS, RECIPES, family
from data_gen.crafting.sim import action, move, norm_yaw, turn

TICKS_PER_BLOCK = 5  # walking speed, about 4.3 blocks/s at 20 Hz
MINE_TICKS = 4
KEYS = ("forward", "back", "left", "right", "jump", "sneak", "sprint", "attack")


def _ticks(step: dict) -> list[dict]:
    """One macro step as 20 Hz ticks (each: keys, camera, enum actions)."""
    act = step["action"]
    name = act["name"]
    if name == "move":
        return [{act["direction"]: 1} for _ in range(int(act["blocks"]) * TICKS_PER_BLOCK)]
    if name == "turn":
        return [{"camera": (0.0, float(act["degrees"]))}]
    if name == "look":
        return [{"camera": (float(act["degrees"]), 0.0)}]
    if name == "mine":
        return [{"attack": 1} for _ in range(MINE_TICKS)]
    if name == "craft":
        recipe = RECIPES.get(act["item"])
        key = "nearbyCraft" if recipe is not None and recipe.station else "craft"
        return [{key: act["item"]}]
    if name == "smelt":
        return [{"nearbySmelt": act["item"]}]
    if name in ("place", "equip"):
        return [{name: act["item"]}]
    return [{}]  # noop, drop (no v0.4 action): one null tick


def tick_states(ep: mclog.Episode) -> tuple[list[dict], list[dict]]:
    """(ticks, state after each tick); a null tick separates macro steps."""
    ticks, states = [], []
    after_each = mclog.states(ep)
    prev = after_each[0]
    for step, after in zip(ep.steps, after_each[1:], strict=True):
        seq = _ticks(step)
        for t, tick in enumerate(seq):
            last = t == len(seq) - 1
            ticks.append(tick)
            states.append(after if last else _partial(prev, after, step, t + 1, len(seq)))
        ticks.append({})
        states.append(after)
        prev = after
    return ticks, states


def _partial(prev: dict, after: dict, step: dict, done: int, total: int) -> dict:
    """The pose part-way through a move (inventory unchanged until the last tick)."""
    out = dict(prev)
    if step["action"]["name"] == "move" and prev.get("pos") and after.get("pos"):
        frac = done / total
        out["pos"] = [p + (a - p) * frac for p, a in zip(prev["pos"], after["pos"], strict=True)]
    return out


def _signature(tick: dict) -> tuple:
    return tuple(sorted(k for k in tick if k in KEYS))


def compress(
    ticks: list[dict], invs: list[dict], equipped: list, poses: list | None = None
) -> list[tuple[dict, dict, list, dict]]:
    """Group ticks into macro steps: a null tick, a change of keys, an enum or camera action,
    or an inventory/equipment change ends a step."""
    out: list[tuple[dict, dict, list, dict]] = []
    yaw = pitch = 0.0
    if poses:
        yaw, pitch = poses[0][1], poses[0][2]
    start = 0
    group: list[dict] = []

    def flush(end: int) -> None:
        nonlocal yaw, pitch
        if not group:
            return
        before, after = invs[start], invs[end]
        delta = {i: after.get(i, 0) - before.get(i, 0) for i in set(before) | set(after)}
        delta = {i: d for i, d in sorted(delta.items()) if d}
        for t in group:
            if "camera" in t:
                pitch = max(-90.0, min(90.0, pitch + t["camera"][0]))
                yaw = norm_yaw(yaw + t["camera"][1])
        pose = poses[end] if poses else None
        if pose:
            yaw, pitch = pose[1], pose[2]
        act, events = _macro_action(group, delta, equipped[start], equipped[end])
        state = mclog.state(
            after, pos=pose[0] if pose else None, yaw=yaw, pitch=pitch, equipped=equipped[end]
        )
        out.append((act, delta, events, state))

    for t, tk in enumerate(ticks):
        changed = invs[t + 1] != invs[t] or equipped[t + 1] != equipped[t]
        if not tk and not changed:
            flush(t)
            group, start = [], t + 1
            continue
        if group and (_signature(tk) != _signature(group[-1]) or set(tk) - set(KEYS)):
            flush(t)
            group, start = [], t
        group.append(tk)
        if changed or set(tk) - set(KEYS):
            flush(t + 1)
            group, start = [], t + 1
    flush(len(ticks))
    return out


def _macro_action(group: list[dict], delta: dict, eq_before, eq_after) -> tuple[dict, list]:
    first = group[0]
    gained = [i for i, d in delta.items() if d > 0]
    for key, verb in (("craft", "craft"), ("nearbyCraft", "craft"), ("nearbySmelt", "smelt")):
        if key in first:
            item = first[key]
            act = action(verb, f"{verb.capitalize()} {item.replace('_', ' ')}", item=item)
            if delta.get(item, 0) > 0:
                return act, [{"kind": verb, "item": item, "count": delta[item]}]
            return act, [{"kind": "fail", "item": item, "reason": "no inventory change"}]
    if "place" in first or "equip" in first:
        verb = "place" if "place" in first else "equip"
        item = first[verb]
        act = action(verb, f"{verb.capitalize()} {item.replace('_', ' ')}", item=item)
        ok = delta.get(item, 0) < 0 if verb == "place" else eq_after in (item, None)
        if ok:
            return act, [
                {"kind": verb, "item": item, "count": 1}
                if verb == "place"
                else {"kind": verb, "item": item}
            ]
        return act, [{"kind": "fail", "item": item, "reason": "no effect"}]
    if "camera" in first:
        dp, dy = first["camera"]
        if dy:
            return turn(round(dy)), [{"kind": "turn", "count": round(dy)}]
        return action(
            "look", f"Look {'down' if dp > 0 else 'up'} {abs(dp):g} degrees", degrees=dp
        ), [{"kind": "turn", "count": round(dp)}]
    if "attack" in first:
        drops = [i for i in gained if family(i) in DROPS or i in DROPS]
        if drops:
            block = DROPS[family(drops[0])].name
            act = action("mine", f"Mine {block.replace('_', ' ')}", item=block)
            return act, [{"kind": "mine", "item": drops[0], "count": delta[drops[0]]}]
        return action("attack", "Attack"), [{"kind": "fail", "reason": "nothing mined"}]
    for direction in ("forward", "back", "left", "right"):
        if direction in first:
            blocks = max(1, round(len(group) / TICKS_PER_BLOCK))
            return move(direction, blocks), [{"kind": "move", "count": blocks}]
    lost = [i for i, d in delta.items() if d < 0]
    if lost:
        return action(
            "drop", f"Drop {-delta[lost[0]]} {lost[0]}", item=lost[0], count=-delta[lost[0]]
        ), [{"kind": "drop", "item": lost[0], "count": -delta[lost[0]]}]
    return action("raw", "Other action", raw=first), []


def visible(step: dict) -> bool:
    """Whether a 20 Hz format can show the step: a failed drop or a noop leaves no trace."""
    name = step["action"]["name"]
    return not (name in ("drop", "noop") and not step["delta"])
