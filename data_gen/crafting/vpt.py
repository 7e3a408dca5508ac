"""OpenAI VPT contractor jsonl <-> mclog: one JSON object per 20 Hz frame."""

from __future__ import annotations

import json
import os
from pathlib import Path

from common.errors import DataError
from common.files import atomic_path
from data_gen.crafting import mclog
from data_gen.crafting.recipes import SMELTS
from data_gen.crafting.ticks import compress, tick_states
from data_gen.records import json_lines

VPT_NAMES = {"log": "oak_log", "planks": "oak_planks"}
VPT_BACK = {v: k for k, v in VPT_NAMES.items()}
KEYMAP = {"forward": "key.keyboard.w", "back": "key.keyboard.s", "left": "key.keyboard.a"}
KEYMAP |= {"right": "key.keyboard.d", "jump": "key.keyboard.space"}
KEYMAP |= {"sneak": "key.keyboard.left.shift", "sprint": "key.keyboard.left.control"}
CAMERA_SCALE = 360 / 2400  # degrees per raw mouse unit


def export_vpt(ep: mclog.Episode, path: str | os.PathLike) -> Path:
    """One JSON object per 20 Hz frame: keyboard, mouse, pose, GUI flag, inventory slots
    (stacks of 64, so a type can repeat) and cumulative stats."""
    ticks, states = tick_states(ep)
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
    macro = compress(ticks, invs, equipped, poses)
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
