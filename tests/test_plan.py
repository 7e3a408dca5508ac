"""The plan domain: records, the planning score (syntax errors, precondition errors, the steps
the planner repair inserts, goal reached), its rewards and real episodes as start states."""

from __future__ import annotations

import json

import pytest

from common.errors import DataError
from data_gen.cli import main as data_gen_main
from data_gen.crafting import mclog, planner
from data_gen.crafting.logs import load_log, log_paths
from data_gen.domain import get_domain, reward_table, scorer_for
from data_gen.records import read_records
from evals.metbench_run import MetbenchOptions, plan
from rewards.functions import reward_func
from rewards.metbench import summarize

PLAN = get_domain("plan")
EMPTY = planner.Start.of({}, ["log", "stone", "coal_ore", "iron_ore"])


@pytest.fixture(scope="module")
def held_out() -> list[dict]:
    (selection,) = plan(MetbenchOptions(domains=["plan"]))  # the runner's 500
    return selection.examples


def _answer(lines: list[str]) -> str:
    return "\n".join([*lines, "FINAL ANSWER: done"])


def test_the_command_writes_records_that_check(tmp_path):
    out = tmp_path / "plans.jsonl"
    argv = ["plan", "--split", "test", "--n", "30", "--seed", "4", "--out", str(out)]
    assert data_gen_main(argv) == 0
    rows = list(read_records(out))
    assert len(rows) == 30
    for row in rows:
        PLAN.check_record(row)
    again = tmp_path / "again.jsonl"
    assert data_gen_main([*argv[:-1], str(again)]) == 0
    assert out.read_bytes() == again.read_bytes()
    assert {r["tier"] for r in rows} == {"wood", "stone", "iron"}


def test_the_oracle_reaches_every_held_out_goal_with_nothing_inserted(held_out):
    assert len(held_out) == 500
    for task in held_out:
        s = planner.score_plan(
            tuple(task["oracle_plan"]), planner.Start.of(**_start(task)), task["goal"]
        )
        assert s.goal and s.executable and s.inserted == 0, task["example_id"]
    rows = [dict(t, response=PLAN.write_trace(t)) for t in held_out]
    summary = summarize(rows, PLAN.scorer)
    assert summary["accuracy"] == 1.0 and summary["executable_rate"] == 1.0
    assert summary["mean_inserted"] == 0.0 and summary["length_ratio"] == 1.0


def _start(task: dict) -> dict:
    return {"inventory": task["inventory"], "reach": task["reach"], "equipped": task["equipped"]}


def test_one_step_removed_is_one_precondition_error_and_one_inserted_step(held_out):
    checked = 0
    for task in held_out:
        oracle = task["oracle_plan"]
        if len(oracle) < 3:
            continue
        removed = tuple(oracle[:1] + oracle[2:])  # the second step
        s = planner.score_plan(removed, planner.Start.of(**_start(task)), task["goal"])
        assert (s.precondition_errors, s.inserted) == (1, 1), (task["example_id"], oracle[1])
        assert s.executability == pytest.approx((len(oracle) - 2) / len(oracle))
        checked += 1
    assert checked > 100


def test_a_garbage_line_is_a_syntax_error_and_the_plan_still_runs():
    oracle = planner.oracle_plan(EMPTY, "wooden_pickaxe")
    s = planner.score_plan((*oracle[:2], "Fly to the moon", *oracle[2:]), EMPTY, "wooden_pickaxe")
    assert (s.syntax_errors, s.precondition_errors, s.inserted) == (1, 0, 0) and s.goal
    assert not s.executable
    assert planner.parse_action("3. Craft 4 planks.") == planner.parse_action("craft 4 PLANKS")


def test_an_empty_plan_needs_the_whole_oracle_and_a_block_out_of_reach_cannot_be_repaired():
    oracle = planner.oracle_plan(EMPTY, "stone_pickaxe")
    s = planner.score_plan((), EMPTY, "stone_pickaxe")
    assert (s.inserted, s.goal, s.executability) == (len(oracle), False, 0.0)
    out = planner.score_plan(("Mine diamond ore", *oracle), EMPTY, "stone_pickaxe")
    assert (out.precondition_errors, out.inserted, out.goal) == (1, 0, True)
    no_stone = planner.Start.of({}, ["log"])
    assert planner.oracle_plan(no_stone, "stone_pickaxe") is None
    assert not planner.score_plan(tuple(oracle), no_stone, "stone_pickaxe").repairable


def test_the_rewards_are_registered_and_score_the_same_counts(held_out):
    table = reward_table()
    assert {"plan_goal", "plan_executability"} <= set(table)
    import train.trl_rewards as trl_rewards

    rows = [dict(t, target=str(t["target"])) for t in held_out[:20]]
    columns = {k: [r.get(k) for r in rows] for k in {k for r in rows for k in r}}
    columns["domain"] = ["plan"] * len(rows)
    oracle = [PLAN.write_trace(t) for t in held_out[:20]]
    halves = [_answer(t["oracle_plan"][: len(t["oracle_plan"]) // 2]) for t in held_out[:20]]
    goal = reward_func("plan_goal", scorer_for, table=table)
    assert goal(None, oracle, **columns) == [1.0] * 20
    assert trl_rewards.plan_goal(None, halves, **columns) == [0.0] * 20  # the last step makes it
    execute = trl_rewards.plan_executability
    assert execute(None, oracle, **columns) == [1.0] * 20
    for task, value in zip(held_out[:20], execute(None, halves, **columns), strict=True):
        n = len(task["oracle_plan"])
        assert value == pytest.approx((n // 2) / n)
    hedged = [o + "\nFINAL ANSWER: not done" for o in oracle]
    assert goal(None, hedged, **columns) == [0.0] * 20
    shell = dict(columns, domain=["shell"] * 20)
    assert goal(None, oracle, **shell) == [None] * 20  # another domain's rows: not scored


def test_the_planning_score_ranks_without_the_oracle(held_out):
    task = held_out[0]
    rank = PLAN.scorer.rank
    row = {k: v for k, v in task.items() if k != "oracle_plan"}
    assert rank(PLAN.write_trace(task), row) == 0.0
    assert rank(_answer(task["oracle_plan"][:-1]), row) == -1.0
    assert rank(_answer(["nonsense", *task["oracle_plan"]]), row) == -1.0


@pytest.mark.parametrize("fmt", ["mclog", "vpt", "minerl"])
def test_real_episode_logs_give_the_start_states(tmp_path, fmt):
    logs = tmp_path / "logs"
    argv = ["minecraft-logs", "--n", "3", "--seed", "1", "--format", fmt, "--out", str(logs)]
    assert data_gen_main(argv) == 0
    out = tmp_path / "plans.jsonl"
    argv = [
        "plan",
        "--split",
        "train",
        "--n",
        "12",
        "--episodes",
        str(logs),
        "--episode-format",
        fmt,
    ]
    assert data_gen_main([*argv, "--out", str(out)]) == 0
    rows = list(read_records(out))
    assert len(rows) == 12
    assert {r["source"].removeprefix("v4_") for r in rows} <= {
        f"sim-train-{j:06d}" for j in range(3)
    }
    episodes = {ep.header["episode_id"]: ep for ep in map(_load(fmt), log_paths(logs, fmt))}
    for row in rows:
        PLAN.check_record(row)
        held = [i for inv in mclog.inventories(episodes[row["source"]]) for i in inv]
        assert row["goal"] in held and not row["inventory"].get(row["goal"])  # reached later


def _load(fmt: str):
    return lambda path: load_log(path, fmt)


def test_bad_records_and_options_are_named(tmp_path, capsys):
    row = next(PLAN.generate(PLAN.config(), "test", 0, 1))
    for key, value, needle in [
        ("goal", "diamond_sword", "goal"),
        ("reach", ["bedrock"], "reach"),
        ("inventory", {"log": -1}, "inventory"),
        ("oracle_plan", row["oracle_plan"][1:], "oracle_plan"),
    ]:
        with pytest.raises(DataError, match=needle):
            PLAN.check_record(dict(row, **{key: value}))
    out = str(tmp_path / "x.jsonl")
    assert (
        data_gen_main(["plan", "--split", "test", "--n", "2", "--tiers", "gold", "--out", out]) == 2
    )
    missing = str(tmp_path / "nowhere")
    assert (
        data_gen_main(["plan", "--split", "test", "--n", "2", "--episodes", missing, "--out", out])
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "tiers" in err[0] and "nowhere" in err[1]
    assert json.loads(json.dumps(row)) == row  # records are plain JSON
