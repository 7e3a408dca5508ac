"""Minecraft as a MET-Bench domain: 4-way next-state rows (official schema) from simulated
episodes. Row i depends only on (split, seed, i): one step drawn from episode i."""

from __future__ import annotations

import random
from collections.abc import Iterator
from dataclasses import dataclass, field

from data_gen.config import ConfigError
from data_gen.minecraft.questions import metbench_rows, sim_episode
from data_gen.minecraft.sim import GOALS

NAME = "minecraft"


@dataclass
class MinecraftConfig:
    goal: str | None = field(default=None, metadata={"help": "target item (default: varied)"})
    noise: float = field(default=0.15, metadata={"help": "share of exploratory actions, 0..1"})

    def validate(self) -> None:
        if self.goal is not None and self.goal not in (*GOALS, "diamond"):
            raise ConfigError(f"goal must be one of {', '.join((*GOALS, 'diamond'))}")
        if not 0.0 <= self.noise <= 1.0:
            raise ConfigError(f"noise must be in 0..1, got {self.noise}")


def generate(
    config: MinecraftConfig, split: str, seed: int, n: int, start: int = 0
) -> Iterator[dict]:
    config.validate()
    for idx in range(start, start + n):
        rng = random.Random(f"{NAME}/{split}/{seed}/{idx}")
        rows = list(metbench_rows(sim_episode(split, seed, idx, config.goal, config.noise), rng))
        row = rng.choice(rows)
        yield {"example_id": f"{NAME}-{split}-{idx:06d}", **row}
