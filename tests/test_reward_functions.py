from __future__ import annotations

import json

import pytest

from common.errors import ConfigError
from data_gen.domain import get_domain, scorer_for
from data_gen.domains.chess.domain import DOMAIN as CHESS
from data_gen.domains.chess.domain import ChessConfig
from data_gen.domains.shell import DOMAIN as SHELL
from data_gen.domains.shell import ShellConfig
from rewards.functions import REWARDS, RewardSpec, build_rewards, completion_text, reward_func
from rewards.inventory import count_partial, inventory_partial, parse_count, parse_inventory

chess_records = CHESS.generate
shell_records = SHELL.generate

REWARD_FUNCS = {name: reward_func(name, scorer_for) for name in REWARDS}

correctness = REWARD_FUNCS["correctness"]
partial = REWARD_FUNCS["partial_credit"]
trace = REWARD_FUNCS["trace"]
fmt = REWARD_FUNCS["format"]
official = REWARD_FUNCS["official_score"]


def _shell_task(n=5):
    return get_domain("shell").cut(next(shell_records(ShellConfig(actions=10), "test", 0, 1)), n)


def _chess_task(n=4):
    return get_domain("chess").cut(next(chess_records(ChessConfig(actions=10), "test", 0, 1)), n)


def columns(task: dict, k: int) -> dict:
    keys = ("domain", "target", "initial_state", "actions", "states")
    return {key: [task[key]] * k for key in keys}


def test_shell_correctness_standard_and_conversational():
    task = _shell_task()
    right, wrong = task["target"], task["target"] % 3 + 1
    completions = [f"FINAL ANSWER: {right}", f"FINAL ANSWER: {wrong}", "no idea"]
    assert correctness(prompts=["p"] * 3, completions=completions, **columns(task, 3)) == [1, 0, 0]
    chat = [[{"role": "assistant", "content": c}] for c in completions]
    assert correctness(
        prompts=[[{"role": "user", "content": "p"}]] * 3, completions=chat, **columns(task, 3)
    ) == [1, 0, 0]


def test_chess_partial_credit_is_square_accuracy():
    task = _chess_task()
    init = task["initial_state"]
    out = partial(
        completions=[f"FINAL ANSWER: {task['target']}", f"FINAL ANSWER: {init}"], **columns(task, 2)
    )
    changed = sum(a != b for a, b in zip(_squares(init), _squares(task["target"]), strict=True))
    assert out == [1.0, (64 - changed) / 64]
    assert correctness(completions=[f"FINAL ANSWER: {init}"], **columns(task, 1)) == [0.0]
    assert official(completions=[f"FINAL ANSWER: {init}"], **columns(task, 1)) == [
        (64 - changed) / 64
    ]


def _squares(fen: str) -> str:
    from rewards.metbench import squares

    return squares(fen)


def test_meta_json_column_supplies_fields():
    task = _shell_task()
    meta = json.dumps({k: task[k] for k in ("actions", "states", "initial_state")})
    out = trace(
        completions=[get_domain("shell").write_trace(task)],
        domain=["shell"],
        target=[str(task["target"])],
        meta=[meta],
    )
    assert out == [1.0]


def test_trace_reward_checks_each_intermediate_state():
    for task in (_shell_task(6), _chess_task(4)):
        oracle = get_domain(task["domain"]).write_trace(task)
        lines = oracle.splitlines()
        n = len(task["actions"])
        broken = list(lines)
        broken[1] = broken[1][:-1] + ("1" if broken[1][-1] != "1" else "2")  # step 2 wrong
        swapped = list(lines)
        swapped[0], swapped[1] = swapped[1], swapped[0]  # order on the page is irrelevant
        assert scorer_for(task).trace(oracle, task) == 1.0
        assert scorer_for(task).trace("\n".join(broken), task) == ((n - 1) / n)
        assert scorer_for(task).trace("FINAL ANSWER: x", task) == 0.0
        doubled = "\n".join(lines[:-1] + lines[:-1])  # every step written twice
        assert scorer_for(task).trace(doubled, task) <= 0.5
    assert trace(completions=["x"], domain=["catbench"], target=["1"]) == [None]


def test_format_reward_is_strict():
    task = _shell_task()
    good = f"The ball moves.\nFINAL ANSWER: {task['target']}"
    cases = [good, "FINAL ANSWER: 1\nFINAL ANSWER: 1", f"FINAL ANSWER: {task['target']}\nmore", "2"]
    assert fmt(completions=cases, **columns(task, 4)) == [1.0, 0.0, 0.0, 0.0]


def test_reward_hacking_patterns_earn_no_correctness():
    task = _shell_task()
    t = task["target"]
    others = [c for c in (1, 2, 3) if c != t]
    hacks = [
        "",  # empty
        "FINAL ANSWER:",  # the format with no answer
        f"FINAL ANSWER: {others[0]}",  # a bare wrong answer
        "FINAL ANSWER: 1 or 2 or 3",  # several at once, one line
        f"FINAL ANSWER: {others[0]}\nFINAL ANSWER: {others[1]}\nFINAL ANSWER: {t}",  # one per line
        "FINAL ANSWER: [1, 2, or 3]",
        f"{t}" * 50,
    ]
    assert correctness(completions=hacks, **columns(task, len(hacks))) == [0.0] * len(hacks)
    assert partial(completions=hacks, **columns(task, len(hacks))) == [0.0] * len(hacks)
    chess = _chess_task()
    right, stale = chess["target"], chess["initial_state"]
    chess_hacks = [
        f"FINAL ANSWER: {stale}\nFINAL ANSWER: {right}",  # hedging over two lines
        f"FINAL ANSWER: {right} {stale}",  # two FENs on one line
        "FINAL ANSWER: " + right.split()[0],  # placement only
        f"{right}",  # no FINAL ANSWER line
    ]
    assert correctness(completions=chess_hacks, **columns(chess, 4)) == [0.0] * 4
    assert partial(completions=chess_hacks, **columns(chess, 4)) == [0.0] * 4
    cat = {"domain": ["catbench"] * 3, "target": [1] * 3}
    assert correctness(completions=["Yes or no", "yes/no", "Yes"], **cat) == [0.0, 0.0, 1.0]


def test_bad_rows_get_fallback_not_exceptions(caplog):
    out = correctness(
        completions=["FINAL ANSWER: 1", "FINAL ANSWER: 1"],
        domain=["shell", "nonsense"],
        target=["7", "1"],
    )
    assert out == [0.0, 0.0]
    assert "could not score" in caplog.text


def test_inventory_and_count_scoring():
    assert parse_inventory('FINAL ANSWER: {"log": 3, "stick": 0}') == {"log": 3}
    assert parse_inventory('FINAL ANSWER: {"log": -1}') is None
    assert parse_inventory("FINAL ANSWER: [1, 2]") is None
    assert parse_inventory('{"log": true}') is None
    assert inventory_partial({"log": 2, "stick": 4}, {"log": 2, "stick": 2}) == 4 / 6
    assert inventory_partial({}, {}) == 1.0
    assert parse_count("FINAL ANSWER: **12**") == 12 and parse_count("twelve") is None
    assert parse_count("FINAL ANSWER: 1.5") is None and parse_count("FINAL ANSWER: -3") is None
    assert count_partial(10, 8) == pytest.approx(0.8) and count_partial(0, 3) == 0.0
    inv = {"domain": ["inventory"] * 2, "target": [json.dumps({"log": 2, "planks": 4})] * 2}
    answers = ['FINAL ANSWER: {"planks": 4, "log": 2}', 'FINAL ANSWER: {"planks": 4}']
    assert correctness(completions=answers, **inv) == [1.0, 0.0]
    assert partial(completions=answers, **inv) == [1.0, 4 / 6]
    counts = {"domain": ["count"] * 2, "target": [5, 5]}
    assert partial(completions=["FINAL ANSWER: 5", "FINAL ANSWER: 4"], **counts) == [1.0, 0.8]


def test_completion_text_forms():
    assert completion_text("abc") == "abc"
    assert completion_text([{"role": "assistant", "content": "x"}]) == "x"
    assert (
        completion_text([{"role": "assistant", "content": [{"type": "text", "text": "y"}]}]) == "y"
    )
    assert completion_text(None) == ""


def test_registry_builds_weighted_rewards_and_rejects_bad_specs():
    funcs, weights = build_rewards(
        [RewardSpec("correctness", 1.0), RewardSpec("parsed", 0.0)], scorer_for
    )
    assert [f.__name__ for f in funcs] == ["correctness", "parsed"] and weights == [1.0, 0.0]
    with pytest.raises(ConfigError, match="unknown reward"):
        build_rewards([RewardSpec("accuracy")], scorer_for)
    with pytest.raises(ConfigError, match="weight 0"):
        build_rewards([RewardSpec("parsed", 0.0)], scorer_for)
    with pytest.raises(ConfigError):
        build_rewards([], scorer_for)


def test_a_reward_limited_to_domains_leaves_other_rows_unscored():
    chess = get_domain("chess")
    record = next(chess_records(ChessConfig(actions=4), "train", 0, 1))
    task = chess.cut(record, 4)
    rows = {
        "domain": ["chess", "shell"],
        "target": [task["target"], "2"],
        "meta": [json.dumps({"initial_state": task["initial_state"]}), "{}"],
    }
    completions = [chess.write_trace(task), "FINAL ANSWER: 2"]
    partial = reward_func("partial_credit", scorer_for, ["chess"])
    exact = reward_func("correctness", scorer_for, ["shell"])
    assert partial(None, completions, **rows) == [1.0, None]
    assert exact(None, completions, **rows) == [None, 1.0]
    assert partial.__name__ == "partial_credit:chess"  # TRL logs it under this name
    funcs, _ = build_rewards(
        [RewardSpec("correctness", 1.0, ["shell"]), RewardSpec("correctness", 1.0, ["chess"])],
        scorer_for,
    )
    assert [f.__name__ for f in funcs] == ["correctness:shell", "correctness:chess"]
    with pytest.raises(ConfigError, match="given twice"):
        build_rewards([RewardSpec("format"), RewardSpec("format", 0.5)], scorer_for)


MALFORMED = {
    "a target column shorter than the completions": (
        {"completions": ["FINAL ANSWER: 1"] * 3, "domain": ["shell"] * 3, "target": ["1"]},
        "column 'target' has 1 values for 3 completions",
    ),
    "completions as one string": (
        {"completions": "FINAL ANSWER: 1", "domain": ["shell"], "target": ["1"]},
        "completions must be a list",
    ),
    "completions missing": ({"domain": ["shell"], "target": ["1"]}, "completions must be a list"),
    "domain as a scalar": (
        {"completions": ["FINAL ANSWER: 1"], "domain": "shell", "target": ["1"]},
        "column 'domain' must be a list",
    ),
    "prompts of another length": (
        {"prompts": ["p"] * 2, "completions": ["FINAL ANSWER: 1"], "domain": ["shell"]},
        "column 'prompts' has 2 values for 1 completions",
    ),
    "meta not JSON": (
        {"completions": ["x"], "domain": ["shell"], "target": ["1"], "meta": ["{not json"]},
        "column 'meta', row 0: not a JSON object",
    ),
    "meta a JSON list": (
        {"completions": ["x"], "domain": ["shell"], "target": ["1"], "meta": ["[1, 2]"]},
        "column 'meta', row 0: not a JSON object",
    ),
    "meta a number": (
        {"completions": ["x"], "domain": ["shell"], "target": ["1"], "meta": [3]},
        "column 'meta', row 0: not a JSON object (int)",
    ),
}


@pytest.mark.parametrize("name", sorted(REWARDS))
@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_every_reward_refuses_malformed_columns_naming_the_column(name, case):
    kwargs, message = MALFORMED[case]
    with pytest.raises(ValueError, match=f"^reward {name}: ") as info:
        REWARD_FUNCS[name](**kwargs)
    assert message in str(info.value)


def test_trl_kwargs_beside_the_columns_are_not_columns():
    task = _shell_task()
    out = correctness(
        prompts=["p"],
        completions=[f"FINAL ANSWER: {task['target']}"],
        completion_ids=[[1, 2]],
        trainer_state=object(),
        log_extra=print,
        log_metric=print,
        **columns(task, 1),
    )
    assert out == [1.0]


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_trl_script_rewards_stop_in_one_line_on_malformed_columns(case, capsys):
    from train import trl_rewards

    kwargs, message = MALFORMED[case]
    kwargs = {"domain": ["shell"], "target": ["1"], **kwargs}
    with pytest.raises(SystemExit) as info:
        trl_rewards.correctness(**kwargs)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and err.startswith("error: reward correctness")


def test_a_scorers_own_rewards_join_the_table_and_score_only_its_rows():
    import dataclasses

    from rewards.functions import reward_table
    from rewards.scorers import COUNT

    own = dataclasses.replace(COUNT, rewards=(("longer", lambda text, row: len(text) / 10),))
    table = reward_table([COUNT, own])
    assert set(table) == {*REWARDS, "longer"}
    lookup = {"own": own, "count": COUNT}
    func = reward_func("longer", lambda row: lookup[row["domain"]], table=table)
    got = func(None, ["abcde", "abcde"], domain=["own", "count"], target=["1", "1"])
    assert got == [0.5, None]
    with pytest.raises(ConfigError, match="unknown reward 'longer'"):
        build_rewards([RewardSpec("longer")], scorer_for)  # the generic table alone
    shadow = dataclasses.replace(COUNT, rewards=(("format", lambda text, row: 1.0),))
    with pytest.raises(ConfigError, match="shadows"):
        reward_table([shadow])
