"""MineRL v0.4 stream folders (`rendered.npz` + `metadata.json`; no video needed) <-> mclog."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from common.errors import DataError
from common.files import atomic_path
from data_gen.crafting import mclog
from data_gen.crafting.recipes import MINERL_ITEMS
from data_gen.crafting.ticks import KEYS, compress, tick_states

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


def export_minerl(ep: mclog.Episode, stream_dir: str | os.PathLike) -> Path:
    """Write `metadata.json` + `rendered.npz` (no mp4: the loader never needs video)."""
    stream_dir = Path(stream_dir)
    stream_dir.mkdir(parents=True, exist_ok=True)
    ticks, states = tick_states(ep)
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
    macro = compress(ticks, invs, equipped)
    return mclog.build(
        meta.get("stream_name", stream_dir.name),
        "minerl_v04",
        task,
        None,
        initial,
        macro,
        success=meta.get("success"),
    )
