"""Questions over logs: answers come from the log, the shared scorers accept the oracle answer,
and MET-Bench-style rows load through the benchmark path."""

import json
import random

import pytest

from data_gen.crafting import mclog
from data_gen.crafting.episodes import sim_episode
from data_gen.crafting.plans import crafting_dag
from data_gen.crafting.sim import OFFSETS, facing, norm_yaw
from data_gen.domain import get_domain, scorer_for, task_messages
from data_gen.domains.minecraft import questions
from data_gen.domains.minecraft.domain import DOMAIN as MINECRAFT
from data_gen.domains.minecraft.domain import MinecraftConfig
from data_gen.domains.minecraft.questions import state_json
from data_gen.domains.minecraft.trace import change
from data_gen.tasks import select_examples

generate = MINECRAFT.generate


def metbench_generate(split: str, seed: int, n: int) -> list[dict]:
    return list(generate(MinecraftConfig(), split, seed, n))


@pytest.fixture(scope="module")
def rows() -> list[dict]:
    """500 test rows, built when a test here asks for them (not at collection)."""
    return metbench_generate("test", 0, 500)


def test_every_four_way_row_has_one_true_next_state_and_four_distinct_candidates(rows):
    for row in rows:
        cands = row["candidate_states"]
        assert len(cands) == 4 and len(set(cands)) == 4
        assert 1 <= row["correct_choice"] <= 4
    # recompute the true next state from the episode the row came from
    for row in rows[:150]:
        j = int(row["episode_id"].rsplit("-", 1)[1])
        ep = sim_episode("minecraft", "test", 0, j, None, 0.15)
        invs = mclog.inventories(ep)
        step = ep.steps[row["step"]]
        after = {"inventory": invs[row["step"] + 1], **{f: step[f] for f in mclog.STATE_FIELDS}}
        matches = [c for c in row["candidate_states"] if c == state_json(after)]
        assert len(matches) == 1
        assert row["candidate_states"].index(matches[0]) + 1 == row["correct_choice"]


def test_rows_are_deterministic_and_the_answer_position_is_shuffled(rows):
    again = list(metbench_generate("test", 0, 50))
    assert again == rows[:50]
    assert list(metbench_generate("test", 1, 50)) != again
    positions = {r["correct_choice"] for r in rows}
    assert positions == {1, 2, 3, 4}


def test_train_and_test_rows_share_no_fingerprint(rows):
    train = {get_domain("minecraft").fingerprint(r) for r in metbench_generate("train", 0, 500)}
    test = {get_domain("minecraft").fingerprint(r) for r in rows}
    assert not train & test  # episodes spawn at seeded positions, so even first steps differ


def test_rows_load_through_the_benchmark_selection_and_prompt(rows):
    selected = select_examples(rows, "minecraft", limit=20, actions=None)
    assert len(selected) == 20
    text = task_messages(selected[0], "minecraft", "text", "paper")[0]["content"]
    assert selected[0]["action"] in text and "Choice 4:" in text
    assert selected[0]["target"] == selected[0]["correct_choice"]


def oracle(row: dict) -> str:
    target = row["target"]
    if row["scorer"] == "catbench":
        return "yes" if target else "no"
    return f"FINAL ANSWER: {target}"


def test_oracle_answers_score_one_and_wrong_ones_do_not():
    rng = random.Random(0)
    kinds = set()
    for j in range(40):
        ep = sim_episode("minecraft", "train", 2, j, None, 0.15)
        for q in questions.log_questions(ep, rng):
            kinds.add(q["question_type"])
            scorer = scorer_for(q)
            answer = scorer.parse(oracle(q), q)
            assert answer is not None and scorer.correct(answer, q), q
            if q["scorer"] == "count":
                assert not scorer.correct(scorer.parse(f"FINAL ANSWER: {q['target'] + 1}", q), q)
    assert kinds == {
        "final_count",
        "final_inventory",
        "feasibility",
        "which_action",
        "heading",
        "distance",
        "remaining",
    }


def test_which_action_has_exactly_one_option_with_the_change():
    rng = random.Random(4)
    seen = 0
    for j in range(40):
        ep = sim_episode("minecraft", "train", 4, j, None, 0.2)
        effects: dict[str, set] = {}
        for s in ep.steps:
            effects.setdefault(s["action"]["text"], set()).add(json.dumps(s["delta"]))
        for q in questions.log_questions(ep, rng):
            if q["question_type"] != "which_action":
                continue
            seen += 1
            before, after = (json.loads(x.split(": ", 1)[1]) for x in q["prompt"].split("\n")[:2])
            change = {k: after.get(k, 0) - before.get(k, 0) for k in set(before) | set(after)}
            change = json.dumps({k: v for k, v in sorted(change.items()) if v})
            options = [line.split(". ", 1)[1] for line in q["prompt"].split("\n")[3:7]]
            matching = [i for i, o in enumerate(options, 1) if change in effects[o]]
            assert matching == [q["target"]]
    assert seen > 20


def test_final_counts_agree_with_the_next_snapshot():
    rng = random.Random(1)
    for j in range(30):
        ep = sim_episode("minecraft", "train", 3, j, None, 0.1)
        invs = mclog.inventories(ep)
        for q in questions.log_questions(ep, rng):
            if q["question_type"] == "final_inventory":
                assert json.loads(q["target"]) == invs[q["n_actions"]]
            if q["question_type"] == "final_count":
                item = q["prompt"].split("How many ")[1].split(" does")[0]
                assert q["target"] == invs[q["n_actions"]].get(item, 0)
            if q["question_type"] == "distance":  # replay the moves from the start
                x, z, yaw = 0, 0, ep.initial["yaw"]
                for s in ep.steps[: q["n_actions"]]:
                    act = s["action"]
                    if act["name"] == "turn":
                        yaw = norm_yaw(yaw + act["degrees"])
                    elif act["name"] == "move":
                        dx, dz = facing(yaw + OFFSETS[act["direction"]])
                        x, z = x + dx * act["blocks"], z + dz * act["blocks"]
                assert q["target"] == abs(x) + abs(z)


@pytest.mark.parametrize("goal", ["stone_pickaxe", "iron_pickaxe"])
def test_crafting_plans_become_step_dags(goal):
    ep = sim_episode("minecraft", "train", 0, 0, goal, 0.0)
    dag = crafting_dag(ep)
    steps = dag.steps
    dep = dag.dependent_pairs()
    table = steps.index("Place crafting table.")
    pick = steps.index("Craft 1 wooden pickaxe.")
    first_log = steps.index("Mine log.")
    assert (table, pick) in dep and (first_log, table) in dep
    assert not dag.backward_edges
    final = len(steps) - 1
    assert steps[final].startswith("Craft 1 " + goal.replace("_", " "))
    assert all((i, final) in dep for i in (first_log, table))


@pytest.mark.parametrize("suffix", [".parquet", ""])
def test_log_questions_write_parquet_and_dataset_output(tmp_path, suffix):
    from data_gen.cli import main as data_gen_main
    from data_gen.records import read_records

    logs = tmp_path / "logs"
    assert data_gen_main(["minecraft-logs", "--n", "3", "--out", str(logs)]) == 0
    plain, other = tmp_path / "q.jsonl", tmp_path / f"q{suffix}"
    for out in (plain, other):
        assert data_gen_main(["minecraft-questions", "--logs", str(logs), "--out", str(out)]) == 0
    rows, copies = list(read_records(plain)), list(read_records(other))
    assert len(rows) == len(copies) > 10
    kinds = {type(r["target"]) for r in rows}
    assert len(kinds) > 1  # a column of several JSON types: stored as JSON text
    for row, copy in zip(rows, copies, strict=True):
        value = row["target"]
        assert copy["target"] == (
            value if isinstance(value, str) else json.dumps(value, sort_keys=True)
        )


def test_the_trace_copies_the_number_that_follows_the_true_change_in_the_prompt():
    spec = get_domain("minecraft")
    rows = [spec.cut(r) for r in spec.generate(spec.config(), "test", 0, 40)]
    assert {"Craft", "Walk", "Mine"} <= {r["action"].split()[0] for r in rows}
    for row in rows:
        k = row["target"]
        before = json.loads(row["initial_state"])
        moved = change(before, json.loads(row["candidate_states"][k - 1]))
        prompt = task_messages(row, spec, "text", "training")
        assert f"\n{moved} => {k}\n" in prompt  # the key, then its number
        moved_states = [c for c in row["candidate_states"] if c != row["initial_state"]]
        assert not any(c in prompt for c in moved_states)  # candidates as changes
        trace = spec.write_trace(row)
        assert trace == f"change: {moved} => {k}\nFINAL ANSWER: {k}"
        assert spec.scorer.trace(trace, row) == 1.0
        other = k % 4 + 1
        assert spec.scorer.trace(trace.replace(f"=> {k}", f"=> {other}", 1), row) == 0.5
        assert spec.scorer.trace(trace.replace(moved, "nothing at all"), row) == 0.5
        assert spec.scorer.trace(f"FINAL ANSWER: {k}", row) == 0.0
    before = {"inventory": {"log": 1, "planks": 2}, "position": [0, 64, 0], "yaw": 0.0}
    after = {"inventory": {"planks": 6}, "position": [0, 64, 1], "yaw": 0.0}
    assert change(before, after) == "log -1, planks +4, position +0,+0,+1"
    assert change(before, before) == "nothing"
    assert change({"health": 20}, {"health": 19}) == "health 19"  # a field of a foreign row
    # a recorded position moves by fractions; one that is not a list of numbers is written whole
    assert change({"position": [1.5, 64, 2.25]}, {"position": [1.25, 64, 2.25]}) == (
        "position -0.25,+0,+0"
    )
    assert change({"position": None}, {"position": [1, 2, 3]}) == "position [1,2,3]"


def test_a_walk_is_written_as_the_offset_its_own_number_gives(rows):
    walks = [r for r in rows if r["action"].startswith("Walk")]
    assert len(walks) > 20
    for row in walks:
        before = json.loads(row["initial_state"])
        after = json.loads(row["candidate_states"][row["correct_choice"] - 1])
        blocks = int(row["action"].split()[2])
        dx, dz = facing(before["yaw"] + OFFSETS[row["action"].split()[1]])
        assert change(before, after) == f"position {dx * blocks:+d},+0,{dz * blocks:+d}"


def test_candidates_that_read_the_same_as_changes_are_written_whole():
    start = {"inventory": {"log": 1}}
    states = [{"inventory": {"log": 1, "stick": 0}}, {"inventory": {"log": 1}}]  # no change
    states += [{"inventory": {"log": 2}}, {"inventory": {"log": 3}}]
    row = {
        "initial_state": json.dumps(start),
        "action": "Wait",
        "candidate_states": [json.dumps(s) for s in states],
        "target": 2,
    }
    prompt = MINECRAFT.training_prompt(row)
    assert f"{row['candidate_states'][1]} => 2" in prompt
    assert (
        MINECRAFT.write_trace(row) == f"change: {row['candidate_states'][1]} => 2\nFINAL ANSWER: 2"
    )
    assert MINECRAFT.scorer.trace(MINECRAFT.write_trace(row), row) == 1.0
