"""From records to tasks: the official example selection, N-action cuts and the curriculum."""

from __future__ import annotations

import json
import random
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from data_gen.config import ConfigError
from data_gen.records import DataError, fingerprint

MAX_TASK_ACTIONS = 100


def task_fingerprint(domain: str, record: dict, n: int | None = None) -> str:
    """Official fingerprint: [initial, actions[:N]] (chess/shell) or the parsed Minecraft row."""
    if domain == "minecraft":
        return fingerprint(
            [
                json.loads(record["initial_state"]),
                record["action"],
                [json.loads(c) for c in record["candidate_states"]],
            ]
        )
    return fingerprint([record["initial_state"], list(record["actions"][:n])])


def cut(domain: str, record: dict, n: int | None = None, where: str = "record") -> dict:
    """The task for the first N actions: target = states[N]; final_state is dropped."""
    if domain == "minecraft":
        return dict(record, domain=domain, target=record["correct_choice"])
    if len(record["actions"]) < n or len(record["states"]) <= n:
        raise DataError(f"{where}: trajectory shorter than {n} actions")
    task = dict(
        record,
        domain=domain,
        actions=list(record["actions"][:n]),
        states=list(record["states"][: n + 1]),
        target=record["states"][n],
        n_actions=n,
    )
    task.pop("final_state", None)
    if record.get("image_actions") is not None:
        task["image_actions"] = list(record["image_actions"][:n])
    return task


def select_examples(
    records: Iterable[dict], domain: str, limit: int = 500, actions: int | None = 10
) -> list[dict]:
    """The official selection: in source order, the first row of each unique fingerprint."""
    seen: set[str] = set()
    selected = []
    for index, record in enumerate(records):
        key = task_fingerprint(domain, record, actions)
        if key in seen:
            continue
        task = cut(domain, record, actions, where=f"test row {index}")
        seen.add(key)
        task.update(source_row=index, fingerprint=key)
        selected.append(task)
        if len(selected) == limit:
            return selected
    raise DataError(f"requested {limit} unique {domain} examples; only found {len(selected)}")


@dataclass(frozen=True)
class ActionCounts:
    """The numbers of actions a task may have: an explicit set, drawn uniformly."""

    values: tuple[int, ...]

    @classmethod
    def parse(cls, spec: int | str | Iterable[int]) -> ActionCounts:
        """Accepts 10, "10", "1..10", "1,5,10" or [1, 5, 10]."""
        if isinstance(spec, bool):
            raise ConfigError(f"action counts must be numbers, got {spec!r}")
        if isinstance(spec, int):
            values = [spec]
        elif isinstance(spec, str):
            text = spec.replace(" ", "")
            match = re.fullmatch(r"(\d+)\.\.(\d+)", text)
            if match:
                low, high = int(match[1]), int(match[2])
                if low > high:
                    raise ConfigError(f"empty action range {spec!r}")
                values = list(range(low, high + 1))
            elif re.fullmatch(r"\d+(,\d+)*", text):
                values = [int(v) for v in text.split(",")]
            else:
                raise ConfigError(f"action counts {spec!r}: use N, A..B or A,B,C")
        else:
            values = list(spec)
        if not values or any(
            isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_TASK_ACTIONS
            for v in values
        ):
            raise ConfigError(f"action counts must lie in 1..{MAX_TASK_ACTIONS}, got {spec!r}")
        return cls(tuple(sorted(set(values))))

    def sample(self, rng: random.Random) -> int:
        return self.values[rng.randrange(len(self.values))]


def training_tasks(
    records: Iterable[dict],
    domain: str,
    counts: ActionCounts,
    seed: int = 0,
    exclude: frozenset[str] | set[str] = frozenset(),
) -> Iterator[dict]:
    """One task per record with N drawn from `counts`; tasks whose fingerprint is in
    `exclude` (the held-out test fingerprints) are dropped, so test inputs never leak."""
    for index, record in enumerate(records):
        n = counts.sample(random.Random(f"counts/{seed}/{index}"))
        key = task_fingerprint(domain, record, n)
        if key in exclude:
            continue
        task = cut(domain, record, n, where=f"train row {index}")
        task["fingerprint"] = key
        yield task
