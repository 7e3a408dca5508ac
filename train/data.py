"""Training tasks: records from the train split, cut to N actions, never a held-out input.

Test fingerprints are those of the examples the eval hook selects (the runner's own selection
plan, `evals.metbench_run.plan`), so a training prompt can never be one the checkpoints are
judged on.
"""

from __future__ import annotations

import json
import random
from collections.abc import Callable, Iterator

from data_gen.domain import get_domain, task_messages
from data_gen.tasks import ActionCounts
from train.config import DataSection


class TaskPool:
    """Draws (domain, record, N) tasks; records are generated on demand and cached."""

    def __init__(
        self, cfg: DataSection, max_actions: int, exclude: set[str], chat: bool = False
    ) -> None:
        self.cfg = cfg
        self.exclude = exclude
        self.chat = chat
        self.sources = []
        for task in cfg.tasks:
            spec = get_domain(task.domain)
            options = dict(task.options)
            if spec.takes("actions"):
                options.setdefault("actions", max(max_actions, spec.record_actions // 10))
            self.sources.append((spec, spec.config(**options), task.weight))
        self.weights = [w for _, _, w in self.sources]
        self.cache: dict[tuple[str, int], dict] = {}

    def record(self, source_index: int, idx: int) -> dict:
        spec, config, _ = self.sources[source_index]
        key = (spec.name, idx)
        if key not in self.cache:
            self.cache[key] = next(spec.generate(config, "train", self.cfg.seed, 1, idx))
        return self.cache[key]

    def task(self, rng: random.Random, counts: ActionCounts) -> dict:
        """A training task; inputs held out for test are skipped (another record is drawn)."""
        source_index = rng.choices(range(len(self.sources)), weights=self.weights)[0]
        spec = self.sources[source_index][0]
        for _ in range(1000):
            record = self.record(source_index, rng.randrange(self.cfg.records))
            n = counts.sample(rng)
            if spec.fingerprint(record, n) not in self.exclude:
                return spec.cut(record, n)
        raise RuntimeError("every drawn training task is held out for test")

    def prompt(self, task: dict) -> str | list[dict]:
        style = "training" if self.cfg.prompt == "training" else self.cfg.prompt
        prompt = task_messages(task, task["domain"], "text", style)
        if self.chat and isinstance(prompt, str):
            return [{"role": "user", "content": prompt}]
        return prompt

    def grpo_row(self, task: dict) -> dict:
        meta = {k: task[k] for k in ("actions", "states", "initial_state") if k in task}
        spec = get_domain(task["domain"])
        meta.update({k: task[k] for k in spec.row_fields if task.get(k) is not None})
        return {
            "prompt": self.prompt(task),
            "domain": task["domain"],
            "target": str(task["target"]),
            "meta": json.dumps(meta),
        }

    def sft_row(self, task: dict) -> dict:
        trace = get_domain(task["domain"]).write_trace(task)
        completion: str | list[dict] = trace
        if self.chat:
            completion = [{"role": "assistant", "content": trace}]
        return {"prompt": self.prompt(task), "completion": completion}


def stream(pool: TaskPool, counts: Callable[[], ActionCounts], seed: int) -> Iterator[dict]:
    """Endless GRPO rows; N comes from `counts()` at the time each row is drawn."""
    i = 0
    while True:
        rng = random.Random(f"grpo/{seed}/{i}")
        yield pool.grpo_row(pool.task(rng, counts()))
        i += 1


def sft_rows(
    pool: TaskPool, counts: ActionCounts, n: int, seed: int, stage: str = "sft"
) -> list[dict]:
    """n supervised rows; `stage` names the stream (the warm start and the control differ)."""
    rng = [random.Random(f"{stage}/{seed}/{i}") for i in range(n)]
    return [pool.sft_row(pool.task(r, counts)) for r in rng]
