"""From records to tasks: the official example selection, N-action cuts and the curriculum."""

from __future__ import annotations

import random
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from common.errors import ConfigError, DataError
from data_gen.domain import Domain, get_domain
from data_gen.records import RecordError

MAX_TASK_ACTIONS = 100


def select_examples(
    records: Iterable[dict], domain: str | Domain, limit: int = 500, actions: int | None = 10
) -> list[dict]:
    """The official selection: in source order, the first row of each unique fingerprint.
    Every row read is checked against the domain first (`Domain.check_record`); a bad row
    is a RecordError giving its position."""
    spec = get_domain(domain)
    seen: set[str] = set()
    ids: dict[str, int] = {}  # example_id -> the test row that holds it
    selected = []
    for index, record in enumerate(records):
        if not isinstance(record, dict):
            raise RecordError(index, "expected a record (an object)")
        try:
            spec.check_record(record)
        except DataError as exc:
            raise RecordError(index, str(exc)) from None
        example_id = record.get("example_id")
        if not isinstance(example_id, str) or not example_id:
            raise RecordError(index, f"example_id: must be a non-empty text, got {example_id!r}")
        if example_id in ids:
            raise RecordError(
                index, f"example_id {example_id!r} repeats test row {ids[example_id]}"
            )
        ids[example_id] = index
        key = spec.fingerprint(record, actions)
        if key in seen:
            continue
        try:
            task = spec.cut(record, actions, where="actions")
        except DataError as exc:
            raise RecordError(index, str(exc)) from None
        seen.add(key)
        task.update(source_row=index, fingerprint=key)
        selected.append(task)
        if len(selected) == limit:
            return selected
    raise DataError(f"requested {limit} unique {spec.name} examples; only found {len(selected)}")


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
        elif isinstance(spec, (list, tuple, set, frozenset, range)):
            values = list(spec)
        else:
            raise ConfigError(f"action counts {spec!r}: use N, A..B, A,B,C or a list of integers")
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
    domain: str | Domain,
    counts: ActionCounts,
    seed: int = 0,
    exclude: frozenset[str] | set[str] = frozenset(),
) -> Iterator[dict]:
    """One task per record with N drawn from `counts`; tasks whose fingerprint is in
    `exclude` (the held-out test fingerprints) are dropped, so test inputs never leak."""
    spec = get_domain(domain)
    for index, record in enumerate(records):
        n = counts.sample(random.Random(f"counts/{seed}/{index}"))
        key = spec.fingerprint(record, n)
        if key in exclude:
            continue
        task = spec.cut(record, n, where=f"train row {index}")
        task["fingerprint"] = key
        yield task
