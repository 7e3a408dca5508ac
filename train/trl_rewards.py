"""The project's reward functions by dotted path, for TRL's own GRPO script:

  trl grpo ... --reward_funcs train.trl_rewards.correctness train.trl_rewards.trace

Each reward (`data_gen.domain.reward_table()`: the generic ones and those a domain's scorer
defines) is a module attribute here, scoring a row with its domain's scorer (the `domain`
column of a `python -m train.export` dataset). A dataset without the columns every reward
reads, or with a malformed column (not one value per completion, a `meta` that is not JSON),
stops the run in one line naming the column.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import NoReturn

from data_gen.domain import reward_table, scorer_for
from rewards.functions import RewardFunc, reward_func

NEEDED = ("domain", "target")  # the scorer is the row's domain's; it compares with the target


def _stop(message: str) -> NoReturn:
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)  # inside TRL's loop: one line, not a traceback


TABLE = reward_table()


def _checked(name: str) -> RewardFunc:
    func = reward_func(name, scorer_for, table=TABLE)

    def reward(prompts: Sequence | None = None, completions: Sequence | None = None, **columns):
        missing = [c for c in NEEDED if c not in columns]
        if missing:
            _stop(
                f"reward {name}: the dataset has no {', '.join(missing)} column; "
                "write it with python -m train.export"
            )
        try:
            return func(prompts, completions, **columns)
        except ValueError as exc:  # a malformed column, named
            _stop(str(exc))

    reward.__name__ = reward.__qualname__ = name
    return reward


globals().update({name: _checked(name) for name in TABLE})
__all__ = list(TABLE)
