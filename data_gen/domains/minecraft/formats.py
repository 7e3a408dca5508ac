"""Real log formats <-> mclog: MineRL v0.4 (`rendered.npz` + `metadata.json`), OpenAI VPT
contractor jsonl, and MET-Bench Minecraft rows. Exporters write simulator episodes at 20 Hz;
loaders compress 20 Hz ticks into macro steps ("Walk forward 8 blocks")."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from common.errors import DataError
from common.files import atomic_path
from data_gen.domains.minecraft import mclog
from data_gen.domains.minecraft.recipes import DROPS, MINERL_ITEMS, RECIPES, SMELTS, family
from data_gen.domains.minecraft.sim import action, move, norm_yaw, turn
from data_gen.records import json_lines

TICKS_PER_BLOCK = 5  # walking speed, about 4.3 blocks/s at 20 Hz
MINE_TICKS = 4
KEYS = ("forward", "back", "left", "right", "jump", "sneak", "sprint", "attack")
ENUMS = ("craft", "nearbyCraft", "nearbySmelt", "place", "equip")
EQUIP_TYPES = {"air", "wooden_axe", "wooden_pickaxe", "stone_axe", "stone_pickaxe"}
EQUIP_TYPES |= {"iron_axe", "iron_pickaxe", "none", "other"}
REWARDS = {"log": 1, "planks": 2, "stick": 4, "crafting_table": 4, "wooden_pickaxe": 8}
REWARDS |= {"cobblestone": 16, "furnace": 32, "stone_pickaxe": 32, "iron_ore": 64}
REWARDS |= {"iron_ingot": 128, "iron_pickaxe": 256, "diamond": 1024}
EQUIPPED_KEYS = (
    "observation$equipped_items.mainhand.type",
    "observation$equipped_items$mainhand$type",
)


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


def _tick_states(ep: mclog.Episode) -> tuple[list[dict], list[dict]]:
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


# --- MineRL v0.4 ---------------------------------------------------------------------------
def export_minerl(ep: mclog.Episode, stream_dir: str | os.PathLike) -> Path:
    """Write `metadata.json` + `rendered.npz` (no mp4: the loader never needs video)."""
    stream_dir = Path(stream_dir)
    stream_dir.mkdir(parents=True, exist_ok=True)
    ticks, states = _tick_states(ep)
    all_states = [dict(ep.initial), *states]
    extra = {i for s in all_states for i in s["inventory"]} - set(MINERL_ITEMS) - {"diamond"}
    if extra:
        raise DataError(f"{ep.header['episode_id']}: no MineRL v0.4 key for {sorted(extra)[0]}")
    arrays: dict[str, np.ndarray] = {}
    for item in MINERL_ITEMS:
        col = [s["inventory"].get(item, 0) for s in all_states]
        arrays[f"observation$inventory${item}"] = np.array(col, dtype=np.int32)
    equipped = [s.get("equipped") or "air" for s in all_states]
    arrays[EQUIPPED_KEYS[0]] = np.array(
        [e if e in EQUIP_TYPES else "other" for e in equipped], dtype=str
    )
    arrays["observation$equipped_items.mainhand.damage"] = np.zeros(len(all_states), np.int32)
    arrays["observation$equipped_items.mainhand.maxDamage"] = np.zeros(len(all_states), np.int32)
    for key in KEYS:
        arrays[f"action${key}"] = np.array([t.get(key, 0) for t in ticks], dtype=np.int64)
    arrays["action$camera"] = np.array([t.get("camera", (0.0, 0.0)) for t in ticks], np.float32)
    for key in ENUMS:
        arrays[f"action${key}"] = np.array([t.get(key, "none") for t in ticks], dtype=str)
    got = set(ep.initial["inventory"])  # the sparse reward pays on first acquisition
    reward = []
    for s in states:
        r = 0.0
        held = set(s["inventory"])
        for item in sorted(held - got):
            r += REWARDS.get(item, 0)
        got |= held
        reward.append(r)
    arrays["reward"] = np.array(reward, dtype=np.float32)
    with atomic_path(stream_dir / "rendered.npz") as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    meta = {
        "success": bool(ep.footer.get("success")),
        "duration_ms": len(ticks) * 50,
        "duration_steps": len(ticks),
        "total_reward": float(sum(reward)),
        "stream_name": stream_dir.name,
        "true_video_frame_count": len(ticks) + 1,
    }
    (stream_dir / "metadata.json").write_text(json.dumps(meta, indent=1))
    return stream_dir


def load_minerl(
    stream_dir: str | os.PathLike, task: str = "MineRLObtainDiamond-v0"
) -> mclog.Episode:
    """A MineRL v0.4 stream folder as mclog (inventory, equipped item; yaw relative to the
    start)."""
    stream_dir = Path(stream_dir)
    npz_path = stream_dir / "rendered.npz"
    try:
        meta = json.loads((stream_dir / "metadata.json").read_text())
        # never unpickle: a user's file could run code on load
        with np.load(npz_path, allow_pickle=False) as archive:
            data = {key: archive[key] for key in archive.files}
    except FileNotFoundError as exc:
        raise DataError(f"{exc.filename}: no such file") from None
    except (OSError, ValueError) as exc:
        raise DataError(f"{npz_path}: cannot read ({exc})") from None
    inv_keys = sorted(k for k in data if k.startswith("observation$inventory$"))
    if not inv_keys:
        raise DataError(f"{npz_path}: missing key observation$inventory$*")
    for key in inv_keys:
        item = key.split("$")[-1]
        if item not in MINERL_ITEMS:
            raise DataError(f"{npz_path}: key {key}: unknown item {item!r}")
    for key in ("reward", *(f"action${k}" for k in ("forward", "attack", "camera"))):
        if key not in data:
            raise DataError(f"{npz_path}: missing key {key}")
    steps = len(data["reward"])
    for key in inv_keys:
        if len(data[key]) != steps + 1:
            raise DataError(
                f"{npz_path}: key {key} has {len(data[key])} rows, expected {steps + 1}"
            )
    eq_key = next((k for k in EQUIPPED_KEYS if k in data), None)
    invs = [
        {k.split("$")[-1]: int(data[k][t]) for k in inv_keys if int(data[k][t]) > 0}
        for t in range(steps + 1)
    ]
    for t, r in enumerate(data["reward"]):
        if r >= 1024:  # no diamond key in v0.4: the reward is the only evidence
            for later in invs[t + 1 :]:
                later["diamond"] = later.get("diamond", 0) + 1
            break
    equipped = [str(data[eq_key][t]) if eq_key else None for t in range(steps + 1)]

    def tick(t: int) -> dict:
        out = {k: int(data[f"action${k}"][t]) for k in KEYS if f"action${k}" in data}
        out = {k: v for k, v in out.items() if v}
        cam = data["action$camera"][t]
        if cam[0] or cam[1]:
            out["camera"] = (float(cam[0]), float(cam[1]))
        for key in ENUMS:
            value = data.get(f"action${key}")
            if value is not None and str(value[t]) != "none":
                out[key] = str(value[t])
        return out

    ticks = [tick(t) for t in range(steps)]
    initial = mclog.state(invs[0], yaw=0.0, pitch=0.0, equipped=equipped[0])
    macro = _compress(ticks, invs, equipped)
    return mclog.build(
        meta.get("stream_name", stream_dir.name),
        "minerl_v04",
        task,
        None,
        initial,
        macro,
        success=meta.get("success"),
    )


def _signature(tick: dict) -> tuple:
    return tuple(sorted(k for k in tick if k in KEYS))


def _compress(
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


# --- VPT contractor jsonl ------------------------------------------------------------------
VPT_NAMES = {"log": "oak_log", "planks": "oak_planks"}
VPT_BACK = {v: k for k, v in VPT_NAMES.items()}
KEYMAP = {"forward": "key.keyboard.w", "back": "key.keyboard.s", "left": "key.keyboard.a"}
KEYMAP |= {"right": "key.keyboard.d", "jump": "key.keyboard.space"}
KEYMAP |= {"sneak": "key.keyboard.left.shift", "sprint": "key.keyboard.left.control"}
CAMERA_SCALE = 360 / 2400  # degrees per raw mouse unit


def export_vpt(ep: mclog.Episode, path: str | os.PathLike) -> Path:
    """One JSON object per 20 Hz frame: keyboard, mouse, pose, GUI flag, inventory slots
    (stacks of 64, so a type can repeat) and cumulative stats."""
    ticks, states = _tick_states(ep)
    stats: dict[str, int] = {}
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        prev = ep.initial
        # frame 0 is the state before any input; frame t+1 holds tick t's input and its result
        for t, (tick, st) in enumerate(zip([{}, *ticks], [prev, *states], strict=True)):
            keys = [KEYMAP[k] for k in KEYMAP if tick.get(k)]
            hotbar = 0
            if "equip" in tick:  # a hotbar key selects the slot that holds the item
                names = list(st["inventory"])
                item = tick["equip"]
                hotbar = names.index(item) % 9 if item in names else 0
                keys.append(f"key.keyboard.{hotbar + 1}")
            buttons = [0] if tick.get("attack") else []
            if "place" in tick:
                buttons = [1]
            dy, dx = tick.get("camera", (0.0, 0.0))
            gui = any(k in tick for k in ("craft", "nearbyCraft", "nearbySmelt"))
            for item in st["inventory"]:
                gain = st["inventory"][item] - prev["inventory"].get(item, 0)
                if gain > 0:
                    kind = (
                        "craft_item" if gui else ("mine_block" if tick.get("attack") else "pickup")
                    )
                    stat = f"minecraft.{kind}:minecraft.{VPT_NAMES.get(item, item)}"
                    stats[stat] = stats.get(stat, 0) + gain
            slots = []
            for item, count in st["inventory"].items():
                while count > 0:
                    slots.append({"type": VPT_NAMES.get(item, item), "quantity": min(64, count)})
                    count -= 64
            pos = st.get("pos") or [0, 0, 0]
            frame = {
                "mouse": {"dx": dx / CAMERA_SCALE, "dy": dy / CAMERA_SCALE, "buttons": buttons},
                "keyboard": {"keys": keys},
                "isGuiOpen": gui,
                "hotbar": hotbar,
                "yaw": st.get("yaw"),
                "pitch": st.get("pitch"),
                "xpos": pos[0],
                "ypos": pos[1],
                "zpos": pos[2],
                "tick": t,
                "inventory": slots,
                "stats": dict(stats),
            }
            f.write(json.dumps(frame) + "\n")
            prev = st
    return path


def load_vpt(path: str | os.PathLike) -> mclog.Episode:
    """A VPT contractor jsonl as mclog: inventory summed per type (1.16 ids kept; `family()`
    compares), pose from the logged fields, crafting from GUI frames with craft_item stats.
    Frame 0 is the initial state; each later frame's input goes with the change it shows."""
    path = Path(path)
    frames = list(json_lines(path))
    if not frames:
        raise DataError(f"{path}: no frames")
    invs = [_inv(fr, f"{path}:{n}") for n, fr in frames]
    poses = []
    for _, fr in frames:
        pos = [fr.get("xpos"), fr.get("ypos"), fr.get("zpos")]
        poses.append((None if None in pos else pos, fr.get("yaw") or 0.0, fr.get("pitch") or 0.0))
    equipped = [None] * len(invs)
    ticks = [
        _vpt_tick(frames[k][1], frames[k - 1][1], invs[k], invs[k - 1])
        for k in range(1, len(frames))
    ]
    macro = _compress(ticks, invs, equipped, poses)
    init = mclog.state(invs[0], pos=poses[0][0], yaw=poses[0][1], pitch=poses[0][2])
    return mclog.build(path.stem, "vpt", "vpt", None, init, macro, item_ns="mc1.16")


def _vpt_item(name: str) -> str:
    return VPT_BACK.get(name, name)


def _vpt_tick(frame: dict, prev: dict, inv: dict[str, int], prev_inv: dict[str, int]) -> dict:
    """The input a frame records, with the change from the previous frame it explains."""
    keys = set((frame.get("keyboard") or {}).get("keys") or [])
    out: dict = {k: 1 for k, name in KEYMAP.items() if name in keys}
    mouse = frame.get("mouse") or {}
    if 0 in (mouse.get("buttons") or []):
        out["attack"] = 1
    dx, dy = mouse.get("dx") or 0.0, mouse.get("dy") or 0.0
    if dx or dy:
        out["camera"] = (dy * CAMERA_SCALE, dx * CAMERA_SCALE)
    if frame.get("isGuiOpen"):
        old, new = prev.get("stats") or {}, frame.get("stats") or {}
        for stat, value in new.items():
            if stat.startswith("minecraft.craft_item:") and value > old.get(stat, 0):
                item = _vpt_item(stat.split(":minecraft.")[-1])
                out["nearbySmelt" if item in SMELTS else "craft"] = item
                break
        else:
            out["craft"] = "unknown"
    hot = [k for k in keys if k[-1:].isdigit() and k.startswith("key.keyboard.")]
    if hot:
        names = list(inv)
        slot = frame.get("hotbar") or 0
        out["equip"] = names[slot] if slot < len(names) else "air"
    if 1 in (mouse.get("buttons") or []):
        placed = [i for i, v in prev_inv.items() if inv.get(i, 0) < v]
        out["place"] = placed[0] if placed else "unknown"
    return out


def _inv(frame: dict, where: str = "frame") -> dict[str, int]:
    """Inventory slots summed per type (the same type can fill several slots)."""
    out: dict[str, int] = {}
    for slot in frame.get("inventory") or []:
        try:
            item = _vpt_item(slot["type"])
            out[item] = out.get(item, 0) + int(slot["quantity"])
        except (KeyError, TypeError, ValueError):
            raise DataError(f"{where}: bad inventory slot {slot!r}") from None
    return {k: v for k, v in sorted(out.items()) if v > 0}


# --- MET-Bench Minecraft rows ---------------------------------------------------------------
def load_metbench_rows(rows: Iterable[dict], where: str = "rows") -> list[mclog.Episode]:
    """Each MET-Bench row is a one-step episode: the initial state, the action text and the
    correct candidate as the state after (states are opaque JSON objects)."""
    out = []
    for n, row in enumerate(rows, 1):
        try:
            initial = json.loads(row["initial_state"])
            candidates = [json.loads(c) for c in row["candidate_states"]]
            after = candidates[int(row["correct_choice"]) - 1]
            text = row["action"]
        except (KeyError, ValueError, IndexError, TypeError) as exc:
            raise DataError(f"{where}:{n}: not a MET-Bench Minecraft row ({exc})") from None
        init_inv = initial.get("inventory", {}) if isinstance(initial, dict) else {}
        after_inv = after.get("inventory", {}) if isinstance(after, dict) else {}
        delta = {
            i: after_inv.get(i, 0) - init_inv.get(i, 0) for i in set(init_inv) | set(after_inv)
        }
        init = {"inventory": init_inv, **{f: initial.get(f) for f in mclog.STATE_FIELDS}}
        st = {"inventory": after_inv, **{f: after.get(f) for f in mclog.STATE_FIELDS}}
        act = action("raw", text)
        ep = mclog.build(
            str(row.get("example_id", n)),
            "metbench",
            "metbench",
            None,
            init,
            [(act, delta, [], st)],
            item_ns="mc1.16",
        )
        ep.header["raw_initial"], ep.footer["raw_final"] = initial, after
        out.append(ep)
    return out


def visible(step: dict) -> bool:
    """Whether a 20 Hz format can show the step: a failed drop or a noop leaves no trace."""
    name = step["action"]["name"]
    return not (name in ("drop", "noop") and not step["delta"])
