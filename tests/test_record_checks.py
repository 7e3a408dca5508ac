"""Test records are checked against their domain before anything is generated or written:
types, ranges, and states that follow from the actions by the domain's own rules."""

from __future__ import annotations

import copy
import json
import random

import pytest

from common.errors import DataError
from data_gen.domain import domains, get_domain
from data_gen.records import RecordError
from data_gen.tasks import select_examples
from evals.cli import main as evals_main


def _records(name: str, n: int = 5, **options) -> list[dict]:
    spec = get_domain(name)
    if spec.takes("actions"):
        options.setdefault("actions", 12)
    return list(spec.generate(spec.config(**options), "test", 0, n))


@pytest.mark.parametrize("name", sorted(domains()))
def test_generated_records_pass_their_domain_check(name):
    spec = get_domain(name)
    for record in _records(name, 20):
        spec.check_record(record)
    if name == "shell":
        for record in _records(name, 20, n_shells=5):
            spec.check_record(record)


# --- fuzz: one field corrupted at a time ---------------------------------------------------


def _wrong_type(value):
    if isinstance(value, str):
        return 7
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return "x"
    return "x" if value % 2 else 2.7


def _other(values: list, k: int):
    """Another element of the list that differs from values[k], or None."""
    others = [v for v in values if v != values[k]]
    return others[0] if others else None


def corruptions(record: dict, required: tuple[str, ...], optional: tuple[str, ...], rng):
    """(description, corrupted record) pairs, each changing one field so that it is no longer
    a valid record: missing, wrong type, out of range, a bad element, or inconsistent."""
    for name in (*required, *optional):
        if name not in record:
            continue
        value = record[name]
        if name in required:
            yield f"{name} missing", {k: v for k, v in record.items() if k != name}
        yield f"{name} wrong type", {**record, name: _wrong_type(value)}
        if isinstance(value, int) and not isinstance(value, bool):
            yield f"{name} out of range", {**record, name: value + 1000}
            yield f"{name} negative", {**record, name: -1}
        if isinstance(value, list) and value:
            k = rng.randrange(len(value))
            bad = copy.deepcopy(value)
            bad[k] = {"not": "this"}
            yield f"{name}[{k}] wrong type", {**record, name: bad}
            yield f"{name} one short", {**record, name: value[:-1]}
            other = _other(value, k)
            if other is not None:
                bad = copy.deepcopy(value)
                bad[k] = copy.deepcopy(other)
                yield f"{name}[{k}] replaced by another element", {**record, name: bad}
            if all(isinstance(v, int) and not isinstance(v, bool) for v in value):
                bad = list(value)
                bad[k] += 1000
                yield f"{name}[{k}] out of range", {**record, name: bad}
        if isinstance(value, str) and name != "example_id":
            yield f"{name} changed text", {**record, name: value + " x"}


# Free text with nothing to check it against: any action text is a Minecraft action (the
# real rows' contents are not published), and a plan's title and step texts are any text
# (whether steps depend comes from a recipe graph the question does not carry). A crafting
# plan's source is an episode's id, and one block fewer within reach is another valid start.
FREE_TEXT = {
    "minecraft": ("action changed text",),
    "procedure": ("title changed text", "steps one short", "steps["),
    "plan": ("source changed text", "reach one short"),
}


@pytest.mark.parametrize("name", sorted(domains()))
def test_single_field_corruptions_are_one_line_data_errors(name):
    spec = get_domain(name)
    rng = random.Random(f"fuzz/{name}")
    tried = 0
    for record in _records(name, 6):
        required = (*spec.record_fields, "example_id")
        for what, bad in corruptions(record, required, ("final_state", "n_shells"), rng):
            if what.startswith(FREE_TEXT.get(name, ())) and "wrong type" not in what:
                continue
            tried += 1
            with pytest.raises(RecordError) as caught:
                select_examples([bad], spec, limit=1, actions=5 if spec.has_actions else None)
            message = str(caught.value)
            assert message.startswith("test row 0: ") and "\n" not in message, (what, message)
    assert tried >= 6 * 10


def test_a_changed_action_breaks_the_states_after_it():
    spec = get_domain("shell")
    record = _records("shell", 1)[0]
    k = next(i for i, a in enumerate(record["actions"]) if a != record["actions"][0])
    record["actions"][0], record["actions"][k] = record["actions"][k], record["actions"][0]
    with pytest.raises(DataError, match=r"states\[1\]: .* does not follow from actions\[0\]"):
        spec.check_record(record)


# --- the probes, end to end: one line naming the file, the line and the field --------------

_SHELL = {"example_id": "s", "initial_state": 1, "actions": ["1 swap 2"], "states": [1, 2]}
_BOXES = {
    "example_id": "b",
    "initial_state": "Box 0 contains the hat, Box 1 is empty.",
    "actions": ["Move the hat from Box 0 to Box 1."],
    "states": [[["hat"], []], [[], ["hat"]]],
    "box": 1,
}
_MINECRAFT = {
    "example_id": "m",
    "initial_state": '{"inventory": {}}',
    "action": "Mine log",
    "candidate_states": [json.dumps({"inventory": {"log": k}}) for k in range(1, 5)],
    "correct_choice": 1,
}
_PROCEDURE = {
    "example_id": "p",
    "title": "t",
    "steps": ["Mine log.", "Craft 4 planks."],
    "step_pair_idx_asked_about": [0, 1],
    "binary_question": "Must Step 2 happen after Step 1?",
    "label": 1,
    "direction": "after",
}
PROBES = [
    ("shell", {**_SHELL, "initial_state": "x"}, "initial_state"),
    ("shell", {**_SHELL, "actions": ["banana"]}, "actions[0]"),
    ("shell", {**_SHELL, "states": [1, 1]}, "states[1]"),
    ("shell", {**_SHELL, "n_shells": 0}, "n_shells"),
    ("shell", {**_SHELL, "n_shells": "x"}, "n_shells"),
    ("boxes", {**_BOXES, "box": -1}, "box"),
    ("boxes", {**_BOXES, "box": 2.7}, "box"),
    ("boxes", {**_BOXES, "box": 99}, "box"),
    ("boxes", {**_BOXES, "box": "x"}, "box"),
    (
        "minecraft",
        {**_MINECRAFT, "candidate_states": _MINECRAFT["candidate_states"][:2], "correct_choice": 4},
        "candidate_states",
    ),
    ("minecraft", {**_MINECRAFT, "correct_choice": 5}, "correct_choice"),
    ("procedure", {**_PROCEDURE, "label": 7}, "label"),
    ("procedure", {**_PROCEDURE, "label": "x"}, "label"),
]


@pytest.mark.parametrize(("name", "record", "field"), PROBES)
def test_a_bad_record_stops_the_run_in_one_line_before_anything_is_written(
    tmp_path, tiny_model, capsys, name, record, field
):
    data = tmp_path / "data.jsonl"
    good = {"shell": _SHELL, "boxes": _BOXES, "minecraft": _MINECRAFT, "procedure": _PROCEDURE}
    data.write_text(json.dumps({**good[name], "example_id": "ok"}) + "\n\n" + json.dumps(record))
    out = tmp_path / "run"
    argv = ["metbench", "run", "--model", str(tiny_model), "--domains", name, "--limit", "2"]
    argv += ["--actions", "1", "--data", f"{name}={data}", "--output", str(out)]
    assert evals_main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {data}:3: {field}"), err
    assert not out.exists()


def test_the_probe_templates_are_valid():
    for name, record in (
        ("shell", _SHELL),
        ("boxes", _BOXES),
        ("minecraft", _MINECRAFT),
        ("procedure", _PROCEDURE),
    ):
        get_domain(name).check_record(record)
