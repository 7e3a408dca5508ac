"""TRL reward functions over the shared scorers, and the registry configs name them by.

Each function has TRL's signature `f(prompts, completions, **columns) -> list[float | None]`,
accepts standard (string) and conversational (message list) completions, reads per-example
fields from dataset columns (and from a JSON `meta` column when present). Malformed columns
(not a list, a length other than the completions', a `meta` that is not a JSON object) are
the caller's bug and raise one ValueError naming the column; a row that cannot be scored
gets 0.0 (correctness) or None (not applicable), and is logged.

Which scorer a row gets is the caller's choice (`scorer_for`, e.g. by the row's domain), so
this package needs no registry of domains.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from common.errors import ConfigError
from rewards import metbench
from rewards.scorers import Scorer

log = logging.getLogger(__name__)
RewardFunc = Callable[..., list[float | None]]
ScorerLookup = Callable[[dict], Scorer]


def completion_text(completion: Any) -> str:
    """The text of a completion: a string, or the assistant content of a message list."""
    if isinstance(completion, str):
        return completion
    if isinstance(completion, dict):
        completion = [completion]
    if isinstance(completion, (list, tuple)):
        parts = []
        for message in completion:
            content = message.get("content", "") if isinstance(message, dict) else message
            if isinstance(content, list):
                content = "".join(
                    p.get("text", "") for p in content if isinstance(p, dict) and "text" in p
                )
            parts.append(content if isinstance(content, str) else str(content))
        return "".join(parts)
    return "" if completion is None else str(completion)


# Keyword arguments TRL passes beside the dataset's columns (not one value per completion).
TRL_KWARGS = frozenset({"trainer_state", "log_extra", "log_metric", "environments"})


@lru_cache(maxsize=1024)
def _meta(text: str) -> dict | None:
    try:
        value = json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        return None
    return value if isinstance(value, dict) else None


def _is_list(value: Any) -> bool:
    return isinstance(value, (list, tuple))


def check_columns(completions: Any, columns: dict[str, Any]) -> int:
    """The number of completions; a ValueError naming the column when `completions` or a
    column (prompts included) is not a list of one value per completion."""
    if not _is_list(completions):
        raise ValueError(
            f"completions must be a list, one per completion, not {type(completions).__name__}"
        )
    n = len(completions)
    for name, value in columns.items():
        if name in TRL_KWARGS or (name == "prompts" and value is None):
            continue
        if not _is_list(value):
            raise ValueError(
                f"column {name!r} must be a list, one value per completion, "
                f"not {type(value).__name__}"
            )
        if len(value) != n:
            raise ValueError(f"column {name!r} has {len(value)} values for {n} completions")
    return n


def rows_from_columns(n: int, columns: dict[str, Any]) -> list[dict]:
    """Per-completion rows from TRL's column lists (a JSON `meta` column is merged in); the
    columns are checked first (`check_columns`)."""
    check_columns([None] * n, columns)
    lists = {k: v for k, v in columns.items() if k not in TRL_KWARGS and k != "prompts"}
    rows = []
    for i in range(n):
        row = {k: v[i] for k, v in lists.items()}
        meta = row.pop("meta", None)
        if isinstance(meta, str):
            parsed = _meta(meta)
            if parsed is None:
                raise ValueError(f"column 'meta', row {i}: not a JSON object: {meta[:60]!r}")
            row = {**parsed, **row}
        elif isinstance(meta, dict):
            row = {**meta, **row}
        elif meta is not None:
            raise ValueError(f"column 'meta', row {i}: not a JSON object ({type(meta).__name__})")
        rows.append(row)
    return rows


def _safe(value: float | None) -> float | None:
    if value is None:
        return None
    value = float(value)
    return min(max(value, 0.0), 1.0) if math.isfinite(value) else 0.0


def _correctness(text: str, row: dict, scorer: Scorer, partial: bool = False) -> float:
    answer = scorer.parse(text, row)
    if answer is None:
        return 0.0
    if len(set(scorer.answers(text, row))) > 1:
        return 0.0  # several different answers: no credit for hedging
    return scorer.partial(answer, row) if partial else float(scorer.correct(answer, row))


def _format(text: str, row: dict, scorer: Scorer) -> float:
    """1.0 when the response ends with exactly one well-formed answer."""
    if scorer.parse(text, row) is None:
        return 0.0
    if not scorer.answer_line:
        return 1.0 if len(scorer.answers(text, row)) == 1 else 0.0
    if metbench.final_answer_count(text) != 1:
        return 0.0
    last = text.rstrip().splitlines()[-1] if text.strip() else ""
    return 1.0 if metbench.FINAL_ANSWER.search(last) else 0.0


def trace_score(text: str, row: dict, scorer: Scorer) -> float | None:
    """The domain's trace score of a completion; None when the domain has no trace checker
    or the row lacks a field it reads."""
    if scorer.trace is None or not all(row.get(f) for f in scorer.trace_fields):
        return None
    return scorer.trace(text, row)


def _official(text: str, row: dict, scorer: Scorer) -> float:
    """The benchmark's own per-example score (no anti-hedging rule): for logging."""
    answer = scorer.parse(text, row)
    if answer is None:
        return 0.0
    return (
        scorer.partial(answer, row)
        if scorer.official_partial
        else float(scorer.correct(answer, row))
    )


def _parsed(text: str, row: dict, scorer: Scorer) -> float:
    return float(scorer.parse(text, row) is not None)


Score = Callable[[str, dict, Scorer], float | None]
RewardTable = dict[str, tuple[Score, float | None]]

# name -> (score(text, row, scorer), value when the row cannot be scored)
REWARDS: RewardTable = {
    "correctness": (_correctness, 0.0),
    "partial_credit": (lambda t, r, s: _correctness(t, r, s, partial=True), 0.0),
    "trace": (trace_score, None),
    "format": (_format, 0.0),
    "official_score": (_official, 0.0),
    "parsed": (_parsed, 0.0),
}


def _own(name: str) -> Score:
    def score(text: str, row: dict, scorer: Scorer) -> float | None:
        own = dict(scorer.rewards).get(name)
        return None if own is None else own(text, row)

    return score


def reward_table(scorers: Iterable[Scorer]) -> RewardTable:
    """The generic rewards and the scorers' own (`Scorer.rewards`), by name; a row whose
    scorer has no reward of that name gets None from it (not scored)."""
    table = dict(REWARDS)
    own: set[str] = set()
    for scorer in scorers:
        for name, _ in scorer.rewards:
            if name in table and name not in own:
                raise ConfigError(f"a scorer's reward {name!r} shadows a generic reward")
            own.add(name)
            table[name] = (_own(name), None)
    return table


def reward_func(
    name: str,
    scorer_for: ScorerLookup,
    domains: Sequence[str] | None = None,
    table: RewardTable = REWARDS,
) -> RewardFunc:
    """The TRL reward function `name`, scoring each row with `scorer_for(row)`. With `domains`,
    rows of other domains get None (no reward from this function), and the function's name
    (the key TRL logs it under) says which domains it scores."""
    score, fallback = table[name]
    only = set(domains) if domains else None
    warned: list[Exception] = []

    def reward(prompts: Sequence | None = None, completions: Sequence | None = None, **columns):
        try:  # completions and prompts here; rows_from_columns checks the other columns
            n = check_columns(completions, {"prompts": prompts})
            rows = rows_from_columns(n, columns)
        except ValueError as exc:
            raise ValueError(f"reward {name}: {exc}") from None
        out: list[float | None] = []
        for completion, row in zip(completions, rows, strict=True):
            if only is not None and row.get("domain") not in only:
                out.append(None)
                continue
            try:
                out.append(_safe(score(completion_text(completion), row, scorer_for(row))))
            except Exception as exc:  # a reward must never stop a training run
                if len(warned) < 5:
                    warned.append(exc)
                    log.warning(
                        "reward %s could not score a row (%s: %s)", name, type(exc).__name__, exc
                    )
                out.append(fallback)
        return out

    label = RewardSpec(name, 1.0, list(domains) if domains else None).label
    reward.__name__ = label
    reward.__qualname__ = label
    return reward


@dataclass
class RewardSpec:
    name: str
    weight: float = 1.0
    domains: list[str] | None = None  # score only these domains' rows (default: every row)

    @property
    def label(self) -> str:
        """The reward's name in the logs (`rewards/<label>/mean`)."""
        return f"{self.name}:{'+'.join(self.domains)}" if self.domains else self.name

    def validate(self) -> None:
        if not math.isfinite(self.weight):
            raise ConfigError(f"reward {self.name!r}: weight must be a finite number")


def check_names(specs: Sequence[RewardSpec], table: RewardTable = REWARDS) -> None:
    """A ConfigError for the first reward `table` does not hold."""
    for spec in specs:
        if spec.name not in table:
            raise ConfigError(f"unknown reward {spec.name!r} (choose from {', '.join(table)})")


def build_rewards(
    specs: Sequence[RewardSpec], scorer_for: ScorerLookup, table: RewardTable = REWARDS
) -> tuple[list[RewardFunc], list[float]]:
    """Reward functions and weights for GRPOConfig(reward_weights=...); weight 0 = a metric."""
    if not specs:
        raise ConfigError("at least one reward is needed")
    check_names(specs, table)
    for spec in specs:
        spec.validate()
    if all(spec.weight == 0 for spec in specs):
        raise ConfigError("every reward has weight 0: nothing to train on")
    labels = [s.label for s in specs]
    repeated = sorted({x for x in labels if labels.count(x) > 1})
    if repeated:
        raise ConfigError(f"rewards: {', '.join(repeated)} given twice")
    funcs = [reward_func(s.name, scorer_for, s.domains, table) for s in specs]
    return funcs, [float(s.weight) for s in specs]
