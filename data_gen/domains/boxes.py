"""Boxes (Kim & Schuster, ACL 2023, "Entity Tracking in Language Models"): objects in numbered
boxes, changed by move, remove and put operations; the question asks what one box contains.

A record is the MET-Bench full schema: `initial_state` is the description ("Box 0 contains the
car, Box 1 is empty, ..."), `actions` the operation sentences, `states[i]` the contents of
every box after i operations (a list of object lists), and `box` the box asked about. The
target of a task is the true statement, "Box 3 contains the bag and the map." or "Box 3
contains nothing.". Correctness is lm-evaluation-harness's rule (the sorted words after "the"
in the answer up to its first full stop, matched exactly, case and punctuation ignored);
partial credit is F1 over the objects. `--layout authors` writes the authors' JSON Lines
layout instead: one `sentence` field, the description, the operations and the statement.
"""

from __future__ import annotations

import random
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Literal

from common.config import check_range
from common.errors import ConfigError, DataError
from data_gen.domain import ActionDomain
from data_gen.prompts import numbered_prompt
from data_gen.records import fingerprint, record_int
from rewards.metbench import after_last_final_answer
from rewards.scorers import Scorer, final_line_answers
from rewards.trace import step_score

NAME = "boxes"
MAX_ACTIONS = 100
OBJECTS = [
    "apple",
    "bag",
    "ball",
    "bell",
    "bill",
    "book",
    "bone",
    "boot",
    "bottle",
    "bread",
    "brick",
    "brush",
    "cake",
    "camera",
    "car",
    "card",
    "cash",
    "chain",
    "clock",
    "coat",
    "coin",
    "comb",
    "cross",
    "cup",
    "dress",
    "drum",
    "egg",
    "fan",
    "flag",
    "glass",
    "glove",
    "hammer",
    "hat",
    "key",
    "kite",
    "knife",
    "lamp",
    "leaf",
    "letter",
    "lock",
    "map",
    "mask",
    "medicine",
    "milk",
    "mirror",
    "nail",
    "needle",
    "note",
    "paper",
    "pen",
    "phone",
    "plane",
    "plate",
    "ring",
    "rope",
    "shirt",
    "shoe",
    "sock",
    "spoon",
    "stamp",
    "stone",
    "string",
    "tape",
    "tea",
    "ticket",
    "tie",
    "toy",
    "wheel",
    "wire",
]


@dataclass
class BoxesConfig:
    actions: int = field(default=12, metadata={"help": "operations per record"})
    boxes: int = field(default=7, metadata={"help": "number of boxes, 2..10"})
    max_objects: int = field(default=3, metadata={"help": "objects per box at the start, 1..4"})
    layout: Literal["full", "authors"] = field(
        default="full", metadata={"help": "'authors': one `sentence` field per record"}
    )

    def validate(self) -> None:
        check_range("actions", self.actions, 1, MAX_ACTIONS)
        check_range("boxes", self.boxes, 2, 10)
        check_range("max_objects", self.max_objects, 1, 4)


def contents(objects: list[str]) -> str:
    return " and ".join(f"the {o}" for o in objects)


def statement(box: int, objects: list[str]) -> str:
    return f"Box {box} contains {contents(objects)}." if objects else f"Box {box} contains nothing."


def describe(state: list[list[str]]) -> str:
    parts = [
        f"Box {b} contains {contents(objects)}" if objects else f"Box {b} is empty"
        for b, objects in enumerate(state)
    ]
    return ", ".join(parts) + "."


def _operation(rng: random.Random, state: list[list[str]]) -> str:
    """One valid operation, applied to `state` in place; returns its sentence."""
    full = [b for b, objects in enumerate(state) if objects]
    used = {o for objects in state for o in objects}
    kinds = ["put"] + (["move", "remove"] if full else [])
    kind = rng.choice(kinds)
    if kind == "put":
        obj, box = rng.choice([o for o in OBJECTS if o not in used]), rng.randrange(len(state))
        state[box].append(obj)
        return f"Put the {obj} into Box {box}."
    source = rng.choice(full)
    if kind == "move":
        obj = rng.choice(state[source])
        target = rng.choice([b for b in range(len(state)) if b != source])
        state[source].remove(obj)
        state[target].append(obj)
        return f"Move the {obj} from Box {source} to Box {target}."
    taken = rng.sample(state[source], k=min(len(state[source]), rng.choice((1, 1, 2))))
    for obj in taken:
        state[source].remove(obj)
    return f"Remove {contents(taken)} from Box {source}."


_PUT = re.compile(r"Put the (.+) into Box (\d+)\.")
_MOVE = re.compile(r"Move the (.+) from Box (\d+) to Box (\d+)\.")
_REMOVE = re.compile(r"Remove the (.+) from Box (\d+)\.")


def parse_operation(action: str) -> tuple[list[str], str | None, str | None]:
    """An operation sentence as (objects, source box, target box), a box as written and None
    where the operation has none; ValueError if it is not a put, move or remove."""
    if m := _PUT.fullmatch(action):
        return [m[1]], None, m[2]
    if m := _MOVE.fullmatch(action):
        return [m[1]], m[2], m[3]
    if m := _REMOVE.fullmatch(action):
        return m[1].split(" and the "), m[2], None
    raise ValueError("not a put, move or remove operation")


def apply(state: list[list[str]], action: str) -> None:
    """Apply one operation sentence to `state` in place; ValueError if it cannot apply."""

    def box(text: str) -> list[str]:
        if int(text) >= len(state):
            raise ValueError(f"there is no Box {text}")
        return state[int(text)]

    objects, source, target = parse_operation(action)
    if source is not None:
        held = box(source)
        for obj in objects:
            if obj not in held:
                raise ValueError(f"Box {source} holds no {obj}")
            held.remove(obj)
    if target is not None:
        box(target).extend(objects)


# --- scoring ---------------------------------------------------------------------------------

_PUNCT = re.compile(r"[^\w\s]")


def harness_words(text: str) -> tuple[str, ...]:
    """lm-evaluation-harness's boxes rule: the text up to its first full stop, the sorted
    words after each "the", compared with case and punctuation ignored."""
    words = text.split(".")[0].split()
    after = [words[i + 1] for i in range(len(words) - 1) if words[i].lower() == "the"]
    return tuple(sorted(w for w in (_PUNCT.sub("", w).lower() for w in after) if w))


def _parse(text: str, row: dict) -> tuple[str, ...] | None:
    tail = after_last_final_answer(str(text))
    if tail is None or not tail.strip():
        return None
    return harness_words(tail.strip().splitlines()[0])


def _target(row: dict) -> tuple[str, ...]:
    return harness_words(str(row["target"]))


def f1(predicted: tuple[str, ...], target: tuple[str, ...]) -> float:
    if not predicted and not target:
        return 1.0
    common = len(set(predicted) & set(target))
    if common == 0:
        return 0.0
    precision, recall = common / len(set(predicted)), common / len(set(target))
    return 2 * precision * recall / (precision + recall)


def _metrics(row: dict, response: object) -> dict:
    answer = _parse(str(response), row) if response else None
    target = _target(row)
    return {
        "invalid_pred": int(answer is None),
        "successes": int(answer == target),
        "trials": 1,
        "partial": 0.0 if answer is None else f1(answer, target),
    }


# The training prompt asks its question first (`boxes Box b? start ...`) and writes each value
# right after its key, so a lookup fetches the token after a unique match: a box as
# `Box b: nail tie` (`Box b: nothing` when empty), an operation with its objects first,
# `k. nail: Box 0 to Box 4`, `k. cross: into Box 6`, `k. pen: Box 4 out`.
# Trace: `0. Box b: ...` (the asked box at the start), then per operation k the line
# `k. <operation k>; <effect>; Box b: ...`: the operation copied by its number, what it did to
# the asked box, then the box after it.
def compact_box(box: int, objects: list[str]) -> str:
    return f"Box {box}: {' '.join(objects) or 'nothing'}"


def compact_operation(action: str) -> str:
    try:
        objects, source, target = parse_operation(action)
    except ValueError as exc:
        raise DataError(f"{action!r}: {exc}") from None
    if source is None:
        where = f"into Box {target}"
    else:
        where = f"Box {source} out" if target is None else f"Box {source} to Box {target}"
    return f"{' '.join(objects)}: {where}"


def effect(before: list[str], after: list[str]) -> str:
    """What an operation did to the asked box: `+ cross`, `- cake ring`, or `=`."""
    added = [o for o in after if o not in before]
    removed = [o for o in before if o not in after]
    return f"+ {' '.join(added)}" if added else f"- {' '.join(removed)}" if removed else "="


_STEP = re.compile(r"^(\d{1,4})\. (?:[^\n]*; )?Box (\d{1,2}): ([^\n]*)$", re.MULTILINE)


def _written(words: str) -> tuple[str, ...]:
    return () if words.strip() == "nothing" else tuple(sorted(words.split()))


def check_trace(text: str, row: dict) -> float | None:
    """The share of lines 0..n whose box and contents are right (line k is step k + 1)."""
    box, states = int(row["box"]), row["states"]
    written = ((int(m[1]) + 1, (int(m[2]), _written(m[3]))) for m in _STEP.finditer(text))
    expected = [(box, tuple(sorted(states[k][box]))) for k in range(len(row["actions"]) + 1)]
    return step_score(written, expected)


SCORER = Scorer(
    parse=_parse,
    partial=lambda answer, row: f1(answer, _target(row)),
    correct=lambda answer, row: answer == _target(row),
    answers=lambda text, row: final_line_answers(text, lambda t: _parse(t, row)),
    metrics=_metrics,
    trace=check_trace,
)

_ZERO_SHOT = (
    "What does Box {box} contain after the operations? Only output one statement, "
    '"Box {box} contains the X and the Y." with every object in it, or "Box {box} contains '
    'nothing.". Start the next message with FINAL ANSWER:'
)
_COT = (
    "What does Box {box} contain after the operations? Think step by step, then output the "
    'statement as FINAL ANSWER: Box {box} contains the X and the Y. (or "Box {box} contains '
    'nothing.").'
)


class BoxesDomain(ActionDomain):
    name = NAME
    config_cls = BoxesConfig
    scorer = SCORER
    record_actions = 20
    row_fields = ("box", "n_ops_on_box")
    record_fields = (*ActionDomain.record_fields, "box")
    tokenizer_records = 200
    actions_heading = "Here are the operations:"

    def generate(
        self, config: BoxesConfig, split: str, seed: int, n: int, start: int = 0
    ) -> Iterator[dict]:
        """Records `start..start+n-1`; record i depends only on (split, seed, i)."""
        config.validate()
        for idx in range(start, start + n):
            rng = random.Random(f"{NAME}/{split}/{seed}/{idx}")
            pool = rng.sample(OBJECTS, k=len(OBJECTS))
            state: list[list[str]] = []
            for _ in range(config.boxes):
                k = rng.randint(0, config.max_objects)
                state.append([pool.pop() for _ in range(k)])
            states, actions = [[list(b) for b in state]], []
            for _ in range(config.actions):
                actions.append(_operation(rng, state))
                states.append([list(b) for b in state])
            box = rng.randrange(config.boxes)
            record = {
                "example_id": f"{NAME}-{split}-{idx:06d}",
                "initial_state": describe(states[0]),
                "actions": actions,
                "states": states,
                "final_state": states[-1],
                "box": box,
            }
            if config.layout == "authors":
                words = [record["initial_state"], *actions, statement(box, states[-1][box])]
                record = {"sentence": " ".join(words)}
            yield record

    def write_trace(self, task: dict) -> str:
        box, states, actions = int(task["box"]), task["states"], task["actions"]
        lines = [f"0. {compact_box(box, states[0][box])}"] + [
            f"{k}. {compact_operation(actions[k - 1])}; "
            f"{effect(states[k - 1][box], states[k][box])}; {compact_box(box, states[k][box])}"
            for k in range(1, len(actions) + 1)
        ]
        return "\n".join([*lines, f"FINAL ANSWER: {task['target']}"])

    def instructions(self, example: dict) -> str:
        n = len(example["states"][0]) if example.get("states") else 7
        return (
            f"You are a helpful assistant that tracks the contents of {n} boxes, numbered 0 to "
            f"{n - 1}. The initial state says what each box contains; each operation moves an "
            "object from one box to another, removes objects from a box, or puts a new object "
            "into a box.\n"
        )

    def question(self, example: dict, style: str) -> str:
        if style not in self.styles:
            raise ConfigError(f"unknown boxes prompt style {style!r}")
        text = _ZERO_SHOT if style == "zero-shot" else _COT
        return text.format(box=example["box"])

    def training_prompt(self, example: dict) -> str:
        start = ", ".join(compact_box(b, objects) for b, objects in enumerate(example["states"][0]))
        actions = [compact_operation(a) for a in example["actions"]]
        asked = f"Box {example['box']}?"
        return numbered_prompt(f"{NAME} {asked}", start, actions, asked)

    def fingerprint(self, record: dict, n: int | None) -> str:
        return fingerprint([record["initial_state"], list(record["actions"][:n]), record["box"]])

    def baseline_response(self, example: dict) -> str | None:
        """Copy the start: the asked box's contents before any operation."""
        box = example.get("box")
        found = re.search(
            rf"Box {box} (?:contains (.*?)|is empty)(?=, Box \d|\.?$)",
            str(example.get("initial_state", "")),
        )
        if box is None or found is None:
            return None
        return f"FINAL ANSWER: Box {box} contains {found.group(1) or 'nothing'}."

    def state_key(self, value: object, name: str) -> list[list[str]]:
        if not (
            isinstance(value, list)
            and value
            and all(isinstance(b, list) and all(isinstance(o, str) for o in b) for b in value)
        ):
            raise DataError(f"{name}: must be a list of boxes, each a list of object names")
        return value

    def replay(self, record: dict) -> Iterator[list[list[str]]]:
        state = [list(b) for b in self.state_key(record["states"][0], "states[0]")]
        if record["initial_state"] != describe(state):
            raise DataError("initial_state: does not describe states[0]")
        record_int(record["box"], "box", 0, len(state) - 1)
        yield [list(b) for b in state]
        for k, action in enumerate(record["actions"]):
            try:
                apply(state, action)
            except ValueError as exc:
                raise DataError(f"actions[{k}]: {action!r}: {exc}") from None
            yield [list(b) for b in state]

    def cut(self, record: dict, n: int | None, where: str = "record") -> dict:
        if "box" not in record:
            raise DataError(
                f"{where}: a boxes record needs `box` (the authors' layout is write-only)"
            )
        task = super().cut(record, n, where)
        box = int(record["box"])
        task["target"] = statement(box, task["states"][n][box])
        task["n_ops_on_box"] = sum(f"Box {box}" in a for a in task["actions"])
        return task


DOMAIN = BoxesDomain()
