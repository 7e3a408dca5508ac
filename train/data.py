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
from data_gen.images import decode_png, split_images
from data_gen.tasks import ActionCounts
from evals.backends import as_messages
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
            if "image" in cfg.modalities:
                options.setdefault("images", options["actions"])
            self.sources.append((spec, spec.config(**options), task.weight))
        self.weights = [w for _, _, w in self.sources]
        self.cache: dict[tuple[int, int], dict] = {}  # (source, record index) -> record

    def record(self, source_index: int, idx: int) -> dict:
        spec, config, _ = self.sources[source_index]
        key = (source_index, idx)  # two sources of one domain may differ in options
        if key not in self.cache:
            self.cache[key] = next(spec.generate(config, "train", self.cfg.seed, 1, idx))
        return self.cache[key]

    def task(
        self,
        rng: random.Random,
        counts: ActionCounts,
        modality: str | None = None,
        source_index: int | None = None,
    ) -> dict:
        """A training task; inputs held out for test are skipped (another record is drawn).
        Its domain is `data.tasks[source_index]`, else one drawn by weight with `rng`; its
        modality is `modality`, else one of `data.modalities` drawn with `rng`."""
        if source_index is None:
            source_index = self.draw_source(rng)
        spec = self.sources[source_index][0]
        for _ in range(1000):
            record = self.record(source_index, rng.randrange(self.cfg.records))
            n = counts.sample(rng)
            if spec.fingerprint(record, n) not in self.exclude:
                if modality is None:
                    modality = self.draw_modality(rng)
                return dict(spec.cut(record, n), modality=modality)
        raise RuntimeError("every drawn training task is held out for test")

    def draw_source(self, rng: random.Random, step: int | None = None) -> int:
        """The index of a `data.tasks` entry, drawn by weight; at a warm-start `step`, only
        among the entries whose `from_step` it has reached."""
        indices = range(len(self.sources))
        if step is not None:
            indices = [i for i in indices if self.cfg.tasks[i].from_step <= step]
        return rng.choices(indices, weights=[self.weights[i] for i in indices])[0]

    def draw_modality(self, rng: random.Random) -> str:
        modalities = self.cfg.modalities
        return rng.choice(modalities) if len(modalities) > 1 else modalities[0]

    def prompt(self, task: dict) -> str | list[dict]:
        """The task's prompt as a backend takes it (images as data-URL parts)."""
        style = "training" if self.cfg.prompt == "training" else self.cfg.prompt
        prompt = task_messages(task, task["domain"], task.get("modality", "text"), style)
        return as_messages(prompt) if self.chat else prompt

    def _prompt_columns(self, task: dict, decoded: bool) -> dict:
        """`prompt` as TRL takes it; with image training, image placeholders in the prompt
        and the images in an `images` column (empty for a text task): PIL images when
        `decoded`, else PNG bytes as the `datasets` Image feature stores them (see
        `image_columns`)."""
        prompt = self.prompt(task)
        if "image" not in self.cfg.modalities:
            return {"prompt": prompt}
        if isinstance(prompt, str):
            raise RuntimeError("image training needs a model with a chat template (a VLM)")
        messages, images = split_images(prompt)
        # one content type in the column (a dataset column holds one type): text parts
        for m in messages:
            if isinstance(m["content"], str):
                m["content"] = [{"type": "text", "text": m["content"]}]
        if decoded:
            return {"prompt": messages, "images": [decode_png(png) for png in images]}
        return {"prompt": messages, "images": [{"bytes": png, "path": None} for png in images]}

    def grpo_row(self, task: dict) -> dict:
        meta = {k: task[k] for k in ("actions", "states", "initial_state") if k in task}
        spec = get_domain(task["domain"])
        meta.update({k: task[k] for k in spec.row_fields if task.get(k) is not None})
        return {
            **self._prompt_columns(task, decoded=True),  # for a stream: no dataset features
            "domain": task["domain"],
            "target": str(task["target"]),
            "meta": json.dumps(meta),
        }

    def sft_row(self, task: dict) -> dict:
        trace = get_domain(task["domain"]).write_trace(task)
        completion: str | list[dict] = trace
        if self.chat:
            completion = [{"role": "assistant", "content": trace}]
        return {**self._prompt_columns(task, decoded=False), "completion": completion}


def image_columns(dataset, cfg: DataSection):
    """With image training, the `images` column of SFT rows cast to images (decoded to PIL
    on access); otherwise the dataset unchanged."""
    from datasets import Image, List

    if "image" not in cfg.modalities:
        return dataset
    return dataset.cast_column("images", List(Image()))


def stream(
    pool: TaskPool,
    counts: Callable[[], ActionCounts],
    seed: int,
    block: int = 1,
    one_domain: bool = False,
    tasks: bool = False,
) -> Iterator[dict]:
    """Endless GRPO rows (`TaskPool.grpo_row`), or with `tasks` the tasks they are made from;
    N comes from `counts()` at the time each task is drawn. With several modalities, each run
    of `block` tasks (the prompts of one generation batch) shares one: TRL's GRPOTrainer
    cannot process a batch that mixes prompts with and without images. With `one_domain`,
    each block also shares one domain (drawn by weight), so a batch of short answers does
    not decode as long as another domain's traces."""
    i = 0
    while True:
        rng = random.Random(f"grpo/{seed}/{i}")
        modality = pool.draw_modality(random.Random(f"grpo-modality/{seed}/{i // block}"))
        source = (
            pool.draw_source(random.Random(f"grpo-domain/{seed}/{i // block}"))
            if one_domain
            else None
        )
        task = pool.task(rng, counts(), modality, source)
        yield task if tasks else pool.grpo_row(task)
        i += 1


def sft_rows(
    pool: TaskPool,
    counts: ActionCounts,
    n: int,
    seed: int,
    stage: str = "sft",
    batch: int | None = None,
    first_step: int = 0,
    one_domain: bool = False,
) -> list[dict]:
    """n supervised rows; `stage` names the stream (the warm start and the control differ).
    With `batch`, row i trains at step `first_step + i // batch`, and its domain is drawn
    among the sources that step has reached (`data.tasks[].from_step`); without, among all.
    With `one_domain` (and `batch`), each step's rows share one domain, drawn by weight."""
    rows = []
    for i in range(n):
        rng = random.Random(f"{stage}/{seed}/{i}")
        step = None if batch is None else first_step + i // batch
        draw = (
            rng
            if step is None or not one_domain
            else random.Random(f"{stage}-domain/{seed}/{i // batch}")
        )
        source = pool.draw_source(draw, step)
        rows.append(pool.sft_row(pool.task(rng, counts, source_index=source)))
    return rows
