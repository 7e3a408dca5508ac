"""Real log formats: exporters write the simulator's episodes in each source layout, loaders
map them back to mclog, and corrupt input gives an error that names the file and line or key."""

import json

import numpy as np
import pytest

from common.errors import DataError
from data_gen.cli import main
from data_gen.crafting import mclog, minerl, vpt
from data_gen.crafting.episodes import sim_episode
from data_gen.crafting.minerl import EQUIP_TYPES
from data_gen.crafting.ticks import visible
from data_gen.domains.minecraft.metbench_rows import load_metbench_rows

EPISODES = [sim_episode("minecraft", "train", 0, j, None, 0.2) for j in range(25)]


def visible_states(ep):
    """States after each step a 20 Hz format can show (failed drops leave no trace)."""
    invs = mclog.inventories(ep)
    return [
        (invs[k + 1], s["yaw"], s["equipped"], s["pos"])
        for k, s in enumerate(ep.steps)
        if visible(s)
    ]


def test_minerl_round_trip_gives_back_the_same_states(tmp_path):
    for ep in EPISODES:
        minerl.export_minerl(ep, tmp_path / ep.header["episode_id"])
        back = minerl.load_minerl(tmp_path / ep.header["episode_id"])
        mclog.check(back)
        want = [
            (inv, yaw, eq if eq in EQUIP_TYPES else "other")
            for inv, yaw, eq, _ in visible_states(ep)
        ]
        got = [(inv, yaw, eq) for inv, yaw, eq, _ in visible_states(back)]
        assert got == want
        assert back.header["source"] == "minerl_v04"


def test_vpt_round_trip_gives_back_the_same_states(tmp_path):
    for ep in EPISODES:
        path = vpt.export_vpt(ep, tmp_path / f"{ep.header['episode_id']}.jsonl")
        back = vpt.load_vpt(path)
        mclog.check(back)
        want = [(inv, yaw, pos) for inv, yaw, _, pos in visible_states(ep)]
        got = [(inv, yaw, pos) for inv, yaw, _, pos in visible_states(back)]
        assert got == want


def test_minerl_loader_accepts_both_equipped_key_spellings(tmp_path):
    ep = sim_episode("minecraft", "train", 0, 1, "stone_pickaxe", 0.0)
    stream = minerl.export_minerl(ep, tmp_path / "v4_a")
    data = dict(np.load(stream / "rendered.npz", allow_pickle=False))
    dotted = minerl.load_minerl(stream)
    data["observation$equipped_items$mainhand$type"] = data.pop(
        "observation$equipped_items.mainhand.type"
    )
    np.savez(stream / "rendered.npz", **data)
    flat = minerl.load_minerl(stream)
    assert [s["equipped"] for s in flat.steps] == [s["equipped"] for s in dotted.steps]
    assert "wooden_pickaxe" in {s["equipped"] for s in flat.steps}


def test_minerl_arrays_have_the_v04_shapes(tmp_path):
    stream = minerl.export_minerl(EPISODES[0], tmp_path / "v4_b")
    data = np.load(stream / "rendered.npz", allow_pickle=False)
    meta = json.loads((stream / "metadata.json").read_text())
    steps = meta["duration_steps"]
    assert len(data["observation$inventory$log"]) == steps + 1  # observations: T + 1
    assert len(data["action$forward"]) == steps and len(data["reward"]) == steps
    assert data["action$camera"].shape == (steps, 2)
    assert meta["duration_ms"] == 50 * steps


def test_twenty_hertz_ticks_compress_into_macro_steps(tmp_path):
    ep = sim_episode("minecraft", "train", 0, 2, "wooden_pickaxe", 0.0)
    texts = [s["action"]["text"] for s in ep.steps]
    stream = minerl.export_minerl(ep, tmp_path / "v4_c")
    meta = json.loads((stream / "metadata.json").read_text())
    assert meta["duration_steps"] > 3 * len(ep.steps)  # walking takes 5 ticks per block
    back = [s["action"]["text"] for s in minerl.load_minerl(stream).steps]
    moves = [t for t in texts if t.startswith(("Walk", "Strafe"))]
    assert moves and [t for t in back if t.startswith(("Walk", "Strafe"))] == moves


def test_vpt_inventory_is_summed_per_type(tmp_path):
    frames = [
        {"inventory": [], "yaw": 0, "pitch": 0, "xpos": 0, "ypos": 64, "zpos": 0},
        {"inventory": [{"type": "oak_log", "quantity": 1}], "mouse": {"buttons": [0]}},
        {
            "inventory": [
                {"type": "oak_planks", "quantity": 64},
                {"type": "oak_planks", "quantity": 8},
            ]
        },
        {"keyboard": {"keys": ["key.keyboard.w"]}, "xpos": 0, "ypos": 64, "zpos": 0.2},
        {"keyboard": {"keys": []}, "inventory": [{"type": "oak_planks", "quantity": 72}]},
    ]
    path = tmp_path / "seg.jsonl"
    path.write_text("\n".join(json.dumps(f) for f in frames) + "\n")
    ep = vpt.load_vpt(path)
    invs = mclog.inventories(ep)
    assert {"planks": 72} in invs  # 64 + 8, and oak_planks maps to the planks family
    assert ep.steps[0]["events"][0]["kind"] == "mine"


@pytest.mark.parametrize("fmt", ["mclog", "vpt"])
def test_a_truncated_jsonl_line_names_the_file_and_line(tmp_path, fmt):
    ep = EPISODES[3]
    path = tmp_path / "ep.jsonl"
    if fmt == "mclog":
        mclog.write_log(ep, path)
    else:
        vpt.export_vpt(ep, path)
    lines = path.read_text().splitlines()
    lines[4] = lines[4][: len(lines[4]) // 2]
    path.write_text("\n".join(lines) + "\n")
    load = mclog.read_log if fmt == "mclog" else vpt.load_vpt
    with pytest.raises(DataError, match=r"ep.jsonl:5: not valid JSON"):
        load(path)


def test_an_npz_missing_keys_or_with_an_unknown_item_names_the_key(tmp_path):
    stream = minerl.export_minerl(EPISODES[0], tmp_path / "v4_d")
    data = dict(np.load(stream / "rendered.npz", allow_pickle=False))
    np.savez(stream / "rendered.npz", **{k: v for k, v in data.items() if k != "reward"})
    with pytest.raises(DataError, match=r"rendered.npz: missing key reward"):
        minerl.load_minerl(stream)
    data["observation$inventory$banana"] = data["observation$inventory$log"]
    np.savez(stream / "rendered.npz", **data)
    with pytest.raises(DataError, match=r"observation\$inventory\$banana: unknown item 'banana'"):
        minerl.load_minerl(stream)


def test_an_unknown_item_in_a_log_names_the_line(tmp_path):
    path = tmp_path / "ep.jsonl"
    mclog.write_log(EPISODES[0], path)
    lines = path.read_text().splitlines()
    step = json.loads(lines[1])
    step["delta"] = {"unobtainium": 1}
    lines[1] = json.dumps(step)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"ep.jsonl:2: unknown item 'unobtainium'"):
        mclog.read_log(path)


def test_cli_skip_bad_skips_and_counts_corrupt_episodes(tmp_path, capsys):
    logs = tmp_path / "logs"
    assert main(["minecraft-logs", "--n", "4", "--seed", "1", "--out", str(logs)]) == 0
    bad = sorted(logs.glob("*.jsonl"))[1]
    bad.write_text(bad.read_text()[:-40])
    capsys.readouterr()
    out = tmp_path / "q.jsonl"
    assert main(["minecraft-questions", "--logs", str(logs), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and bad.name in err[0] and not out.exists()
    code = main(["minecraft-questions", "--logs", str(logs), "--out", str(out), "--skip-bad"])
    assert code == 0 and "1 bad episodes skipped" in capsys.readouterr().err
    assert {json.loads(x)["episode_id"] for x in out.read_text().splitlines()} == {
        f"sim-train-{j:06d}" for j in (0, 2, 3)
    }


def test_cli_writes_every_export_format(tmp_path):
    for fmt in ("mclog", "minerl", "vpt"):
        out = tmp_path / fmt
        assert main(["minecraft-logs", "--n", "2", "--out", str(out), "--format", fmt]) == 0
        q = tmp_path / f"{fmt}.jsonl"
        assert (
            main(["minecraft-questions", "--logs", str(out), "--source", fmt, "--out", str(q)]) == 0
        )
        assert q.read_text().count("\n") >= 8


def test_metbench_rows_load_as_one_step_episodes():
    row = {
        "example_id": "mc-test-7",
        "initial_state": json.dumps({"inventory": {"log": 2}}),
        "action": "Craft 4 planks",
        "candidate_states": [
            json.dumps({"inventory": {"log": 1, "planks": 4}}),
            json.dumps({"inventory": {"log": 2}}),
            json.dumps({"inventory": {"log": 1, "planks": 1}}),
            json.dumps({"inventory": {"planks": 4}}),
        ],
        "correct_choice": 1,
    }
    (ep,) = load_metbench_rows([row])
    assert ep.steps[0]["delta"] == {"log": -1, "planks": 4}
    assert ep.steps[0]["action"]["text"] == "Craft 4 planks"
    with pytest.raises(DataError, match=r"rows:1: not a MET-Bench Minecraft row"):
        load_metbench_rows([{"example_id": "x"}])


class _Payload:
    """Unpickling this object would create the file named by `path`."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_a_pickle_in_an_npz_is_refused_and_never_run(tmp_path):
    stream = minerl.export_minerl(EPISODES[0], tmp_path / "v4_p")
    data = dict(np.load(stream / "rendered.npz", allow_pickle=False))
    marker = tmp_path / "pwned"
    data["action$forward"] = np.array([_Payload(str(marker))], dtype=object)
    np.savez(stream / "rendered.npz", **data)
    with pytest.raises(DataError, match=r"rendered.npz: cannot read .*pickle"):
        minerl.load_minerl(stream)
    assert not marker.exists()
    import pickle

    pickle.loads(pickle.dumps(_Payload(str(marker))))  # the payload is live when unpickled
    assert marker.exists()
