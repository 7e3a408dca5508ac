"""The boxes domain (Kim & Schuster 2023): generator, scorer, trace, CLI, benchmark, mixes."""

from __future__ import annotations

import json
import random
import re

import pytest

from data_gen.cli import main as data_gen_main
from data_gen.domain import get_domain, scorer_for
from data_gen.domains.boxes import compact_box, compact_operation, effect, f1, statement
from data_gen.records import read_records
from rewards.functions import reward_func

BOXES = get_domain("boxes")


def harness_rule(response: str, target: str) -> bool:
    """lm-evaluation-harness's boxes scoring, restated: the answer up to its first full stop
    and the statement each become the sorted words after "the", compared as exact match with
    case and punctuation ignored."""

    def key(text: str) -> str:
        words = text.split(".")[0].split()
        picked = sorted(words[i + 1] for i in range(len(words) - 1) if words[i].lower() == "the")
        return re.sub(r"[^\w\s]", "", " ".join(picked)).lower().strip()

    return key(response) == key(target)


def _tasks(n=60, ops=8):
    records = BOXES.generate(BOXES.config(actions=ops), "test", 1, n)
    return [BOXES.cut(r, ops) for r in records]


def _variants(task: dict, rng: random.Random) -> list[str]:
    objects = list(task["states"][-1][task["box"]])
    box = task["box"]
    shuffled = rng.sample(objects, len(objects))
    out = [task["target"], statement(box, shuffled), statement(box, shuffled).upper()]
    out += [statement(box, objects[:-1]), statement(box, [*objects, "kite"])]
    out += [f"Box {box} contains nothing.", "I am not sure.", f"The {' '.join(objects)}."]
    return out


def test_exact_set_agrees_with_the_harness_rule_on_the_same_answers():
    rng = random.Random(0)
    seen = {True: 0, False: 0}
    for task in _tasks():
        row = {"domain": "boxes", "target": task["target"]}
        for answer in _variants(task, rng):
            ours = reward_func("correctness", scorer_for)(
                None, [f"FINAL ANSWER: {answer}"], **{k: [v] for k, v in row.items()}
            )[0]
            verdict = harness_rule(answer, task["target"])
            assert ours == float(verdict), (answer, task["target"])
            seen[verdict] += 1
    assert seen[True] > 150 and seen[False] > 150


def test_partial_credit_is_f1_over_objects():
    assert f1(("bag", "map"), ("bag", "map")) == 1.0
    assert f1((), ()) == 1.0 and f1(("bag",), ()) == 0.0
    assert f1(("bag",), ("bag", "map")) == pytest.approx(2 / 3)
    row = {"domain": "boxes", "target": "Box 1 contains the bag and the map."}
    score = reward_func("partial_credit", scorer_for)
    cols = {k: [v] for k, v in row.items()}
    assert score(None, ["FINAL ANSWER: Box 1 contains the map."], **cols) == [pytest.approx(2 / 3)]
    assert score(None, ["no answer line"], **cols) == [0.0]


def test_states_replay_the_operations():
    for record in BOXES.generate(BOXES.config(actions=15), "train", 2, 30):
        state = [list(b) for b in record["states"][0]]
        for action, after in zip(record["actions"], record["states"][1:], strict=True):
            if m := re.fullmatch(r"Put the (\w+) into Box (\d)\.", action):
                state[int(m[2])].append(m[1])
            elif m := re.fullmatch(r"Move the (\w+) from Box (\d) to Box (\d)\.", action):
                state[int(m[2])].remove(m[1])
                state[int(m[3])].append(m[1])
            else:
                m = re.fullmatch(r"Remove (.+) from Box (\d)\.", action)
                for obj in re.findall(r"the (\w+)", m[1]):
                    state[int(m[2])].remove(obj)
            assert state == after
        objects = [o for b in record["states"][-1] for o in b]
        assert len(objects) == len(set(objects))


def test_the_task_counts_operations_on_the_asked_box():
    for task in _tasks(n=30):
        box = task["box"]
        touched = [a for a in task["actions"] if re.search(rf"Box {box}\b", a)]
        assert task["n_ops_on_box"] == len(touched)
        assert task["target"] == statement(box, task["states"][-1][box])


def test_authors_layout_writes_the_sentence_field(tmp_path):
    out = tmp_path / "boxes.jsonl"
    argv = ["boxes", "--split", "test", "--n", "5", "--actions", "4", "--layout", "authors"]
    assert data_gen_main([*argv, "--out", str(out)]) == 0
    rows = list(read_records(out))
    full = list(BOXES.generate(BOXES.config(actions=4), "test", 0, 5))
    for row, record in zip(rows, full, strict=True):
        assert list(row) == ["sentence"]
        statement_text = row["sentence"].rsplit(". ", 1)[-1]
        box = record["box"]
        assert statement_text == statement(box, record["final_state"][box])
        assert row["sentence"].startswith(record["initial_state"])


def test_metbench_run_on_boxes_offline(tmp_path, tiny_model):
    from evals.cli import main as evals_main

    out = tmp_path / "run"
    argv = ["metbench", "run", "--model", str(tiny_model), "--domains", "boxes", "--actions", "3"]
    argv += ["--limit", "4", "--max-tokens", "8", "--prompt", "training", "--output", str(out)]
    assert evals_main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())["boxes/text"]
    assert summary["count"] == 4 and summary["status"] == "complete"
    rows = [json.loads(line) for line in (out / "boxes-text.jsonl").read_text().splitlines()]
    assert all("box" in r and "n_ops_on_box" in r for r in rows)


def test_a_training_config_mixes_boxes_with_shell():
    import random as stdlib_random

    from common.config import from_dict
    from train.config import TrainConfig
    from train.data import TaskPool

    cfg = from_dict(
        TrainConfig,
        {"data": {"tasks": [{"domain": "shell"}, {"domain": "boxes"}], "records": 200}},
    )
    pool = TaskPool(cfg.data, 10, set())
    rng = stdlib_random.Random(0)
    from data_gen.tasks import ActionCounts

    tasks = [pool.task(rng, ActionCounts.parse("2..5")) for _ in range(40)]
    assert {t["domain"] for t in tasks} == {"shell", "boxes"}
    for task in tasks:
        row, sft = pool.grpo_row(task), pool.sft_row(task)
        columns = {k: [v] for k, v in row.items() if k != "prompt"}
        for name in ("correctness", "trace"):
            assert reward_func(name, scorer_for)(None, [sft["completion"]], **columns) == [1.0]


def test_the_trace_copies_the_start_then_each_operation_and_corruption_costs():
    """Line 0 is the asked box at the start; line k copies operation k as the training prompt
    writes it, then the box after it. The oracle scores 1; a wrong start line, a wrong box, an
    extra object, or a dropped line each score less."""
    for task in _tasks(n=20):
        trace, prompt = BOXES.write_trace(task), BOXES.training_prompt(task)
        lines = trace.splitlines()
        box, states = task["box"], task["states"]
        assert lines[0] == f"0. {compact_box(box, states[0][box])}"
        start = prompt.splitlines()[0].split(" start ", 1)[1].split(", ")
        assert start[box] == compact_box(box, states[0][box])
        for k in range(1, len(task["actions"]) + 1):
            operation, did, after = lines[k].split("; ")
            assert f"\n{operation}\n" in prompt
            assert did == effect(states[k - 1][box], states[k][box])
            assert after == compact_box(box, states[k][box])
        assert BOXES.scorer.trace(trace, task) == 1.0
        wrong_start = "\n".join([f"0. {compact_box(box, ['kite'])}", *lines[1:]])
        other_box = trace.replace(f"Box {box}:", f"Box {(box + 1) % len(states[0])}:", 1)
        extra = lines[3].replace(": nothing", ": kite") + " kite"
        wrong_object = "\n".join([*lines[:3], extra, *lines[4:]])
        dropped = "\n".join(lines[1:])
        for corrupted in (wrong_start, other_box, wrong_object, dropped):
            assert BOXES.scorer.trace(corrupted, task) < 1.0, corrupted


def test_compact_operations_name_their_objects_first():
    assert compact_operation("Put the cross into Box 6.") == "cross: into Box 6"
    assert compact_operation("Move the tie from Box 0 to Box 1.") == "tie: Box 0 to Box 1"
    assert compact_operation("Remove the cake and the ring from Box 5.") == "cake ring: Box 5 out"
    assert compact_box(2, []) == "Box 2: nothing"
    assert effect(["tie"], ["tie", "nail"]) == "+ nail"
    assert effect(["cake", "ring", "tie"], ["tie"]) == "- cake ring"
    assert effect(["tie"], ["tie"]) == "="
