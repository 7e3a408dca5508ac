"""The training config: YAML validated into dataclasses, one section per stage.

Unknown keys and bad values are rejected with a one-line message naming the key; cross-field
rules (batch divisibility, curriculum levels, reward names) are checked before anything loads.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from data_gen.config import ConfigError, check_range, from_dict
from data_gen.registry import DOMAINS
from data_gen.tasks import ActionCounts
from rewards.functions import RewardSpec
from train.default_model import TinyModelConfig

EMBEDDED = "embedded"


@dataclass
class ModelSection:
    name: str = field(default=EMBEDDED, metadata={"help": "'embedded', or an HF id or path"})
    embedded: TinyModelConfig = field(default_factory=TinyModelConfig)
    revision: str = "main"
    dtype: Literal["auto", "float32", "bfloat16", "float16"] = "auto"


@dataclass
class TaskSource:
    domain: str = "shell"
    weight: float = 1.0
    options: dict[str, Any] = field(default_factory=dict)  # the domain's generator config

    def validate(self) -> None:
        if self.domain not in DOMAINS:
            raise ConfigError(
                f"data.tasks: unknown domain {self.domain!r} (choose from {', '.join(DOMAINS)})"
            )
        if not self.weight > 0:
            raise ConfigError(f"data.tasks[{self.domain}].weight must be positive")
        DOMAINS[self.domain].config(**self.options)


@dataclass
class DataSection:
    tasks: list[TaskSource] = field(default_factory=lambda: [TaskSource()])
    prompt: Literal["training", "zero-shot", "chain-of-thought"] = "training"
    records: int = 20000  # training records per domain (each gives tasks of any length)
    seed: int = 0

    def validate(self) -> None:
        if not self.tasks:
            raise ConfigError("data.tasks must name at least one domain")
        check_range("data.records", self.records, 1, 10_000_000)


@dataclass
class WarmStartSection:
    enabled: bool = True
    steps: int = 600
    batch_size: int = 32
    learning_rate: float = 1e-3
    actions: Any = "1..10"  # N of the traces written, as ActionCounts.parse accepts
    warmup_ratio: float = 0.05
    lr_scheduler: Literal["constant_with_warmup", "cosine", "linear"] = "constant_with_warmup"
    # Stop early once greedy accuracy on training tasks with `check_actions` actions reaches
    # `stop_accuracy` (checked every `check_every` steps): RL starts from a model that can
    # sometimes solve the task, not from one SFT already solved.
    stop_accuracy: float | None = None
    check_every: int = 100
    check_actions: int = 10
    check_size: int = 64

    def validate(self) -> None:
        check_range("warm_start.steps", self.steps, 1, 10_000_000)
        check_range("warm_start.check_every", self.check_every, 1, 10_000_000)
        check_range("warm_start.check_actions", self.check_actions, 1, 100)
        check_range("warm_start.check_size", self.check_size, 1, 100_000)
        if self.stop_accuracy is not None and not 0 < self.stop_accuracy <= 1:
            raise ConfigError("warm_start.stop_accuracy must be in (0, 1]")
        check_range("warm_start.batch_size", self.batch_size, 1, 65536)
        ActionCounts.parse(self.actions)


@dataclass
class GRPOSection:
    steps: int = 100
    learning_rate: float = 1e-4
    lr_scheduler: Literal["constant", "cosine", "linear"] = "constant"
    per_device_batch_size: int = 32  # completions per device per optimiser step
    gradient_accumulation_steps: int = 1
    num_generations: int = 8
    max_completion_length: int = 128
    temperature: float = 1.0
    top_p: float = 1.0
    beta: float = 0.0
    loss_type: Literal["grpo", "dapo", "dr_grpo", "bnpo"] = "dapo"
    scale_rewards: Literal["group", "batch", "none"] = "group"
    num_iterations: int = 1
    mask_truncated_completions: bool = True
    save_steps: int = 50
    logging_steps: int = 1
    log_completions: bool = True
    use_vllm: bool = False
    vllm_mode: Literal["colocate", "server"] = "colocate"
    bf16: bool = False
    gradient_checkpointing: bool = False
    seed: int = 0
    actions: Any = "1..10"  # N pool when the curriculum is off

    def validate(self) -> None:
        check_range("grpo.steps", self.steps, 1, 10_000_000)
        check_range("grpo.num_generations", self.num_generations, 2, 4096)
        check_range("grpo.per_device_batch_size", self.per_device_batch_size, 1, 65536)
        check_range("grpo.gradient_accumulation_steps", self.gradient_accumulation_steps, 1, 4096)
        check_range("grpo.max_completion_length", self.max_completion_length, 1, 1_000_000)
        check_range("grpo.save_steps", self.save_steps, 1, 10_000_000)
        check_range("grpo.num_iterations", self.num_iterations, 1, 1000)
        if not self.learning_rate > 0:
            raise ConfigError("grpo.learning_rate must be positive")
        if not 0 < self.temperature <= 10:
            raise ConfigError("grpo.temperature must be in (0, 10]")
        ActionCounts.parse(self.actions)


@dataclass
class LoraSection:
    r: int = 16
    alpha: int = 32
    dropout: float = 0.0
    target_modules: Any = "all-linear"  # "all-linear" or a list of module names

    def validate(self) -> None:
        check_range("lora.r", self.r, 1, 4096)
        if not (
            self.target_modules == "all-linear"
            or (
                isinstance(self.target_modules, list)
                and self.target_modules
                and all(isinstance(m, str) for m in self.target_modules)
            )
        ):
            raise ConfigError("lora.target_modules must be 'all-linear' or a list of module names")


@dataclass
class CurriculumSection:
    enabled: bool = True
    levels: list[Any] = field(default_factory=lambda: ["1..4", "3..6", "5..8", "7..10"])
    start_level: int = 0
    raise_above: float = 0.7
    lower_below: float = 0.3
    window: int = 4  # logged steps averaged before a decision
    metric: str = "correctness"  # the reward whose mean is the accuracy

    def validate(self) -> None:
        if self.enabled:
            if not self.levels:
                raise ConfigError("curriculum.levels must not be empty")
            for level in self.levels:
                ActionCounts.parse(level)
            check_range("curriculum.start_level", self.start_level, 0, len(self.levels) - 1)
            check_range("curriculum.window", self.window, 1, 100000)
            if not 0 <= self.lower_below < self.raise_above <= 1:
                raise ConfigError("curriculum: need 0 <= lower_below < raise_above <= 1")


@dataclass
class EvalSection:
    domains: list[str] = field(default_factory=lambda: ["shell"])
    modalities: list[str] = field(default_factory=lambda: ["text"])
    actions: list[int] = field(default_factory=lambda: [10])
    limit: int = 500
    limits: dict[str, int] = field(default_factory=dict)  # per-domain limit, e.g. {chess: 50}
    prompt: Literal["paper", "zero-shot", "chain-of-thought", "training"] = "training"
    seed: int = 0
    max_tokens: int = 160
    batch_size: int = 64
    on_start: bool = True  # evaluate the base model before training
    catbench: str | None = None  # a CaT-Bench question file, e.g. ../shared/catbench/...
    catbench_setting: Literal["A", "A+E", "E+A"] = "A"
    catbench_limit: int = 0  # first N questions (0 = all)
    catbench_max_tokens: int = 8

    def validate(self) -> None:
        for d in self.domains:
            if d not in ("chess", "shell", "minecraft"):
                raise ConfigError(f"eval.domains: unknown MET-Bench domain {d!r}")
        for n in self.actions:
            check_range("eval.actions[]", n, 1, 100)
        check_range("eval.limit", self.limit, 1, 1_000_000)
        for d, n in self.limits.items():
            if d not in self.domains:
                raise ConfigError(f"eval.limits: {d!r} is not one of eval.domains {self.domains}")
            check_range(f"eval.limits.{d}", n, 1, 1_000_000)
        for m in self.modalities:
            if m not in ("text", "image"):
                raise ConfigError(f"eval.modalities: unknown modality {m!r}")


@dataclass
class TrainConfig:
    output_dir: str = "runs/quickstart"
    model: ModelSection = field(default_factory=ModelSection)
    data: DataSection = field(default_factory=DataSection)
    warm_start: WarmStartSection = field(default_factory=WarmStartSection)
    grpo: GRPOSection = field(default_factory=GRPOSection)
    lora: LoraSection = field(default_factory=LoraSection)
    rewards: list[RewardSpec] = field(
        default_factory=lambda: [RewardSpec("correctness", 1.0), RewardSpec("format", 0.1)]
    )
    curriculum: CurriculumSection = field(default_factory=CurriculumSection)
    eval: EvalSection = field(default_factory=EvalSection)

    def validate(self) -> None:
        for spec in self.rewards:
            spec.validate()
        if all(s.weight == 0 for s in self.rewards):
            raise ConfigError("rewards: every weight is 0, nothing to train on")
        if self.curriculum.enabled and self.curriculum.metric not in {s.name for s in self.rewards}:
            raise ConfigError(
                f"curriculum.metric {self.curriculum.metric!r} is not one of the rewards"
            )
        world = int(os.environ.get("WORLD_SIZE", "1"))
        g = self.grpo
        batch = g.per_device_batch_size * world * g.gradient_accumulation_steps
        if batch % g.num_generations:
            raise ConfigError(
                f"grpo: {g.per_device_batch_size} completions per device x {world} process(es) x "
                f"{g.gradient_accumulation_steps} accumulation steps = {batch}, not divisible by "
                f"num_generations {g.num_generations}"
            )


def load_config(path: str | Path, overrides: dict[str, Any] | None = None) -> TrainConfig:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ConfigError(f"{path}: not valid YAML{where}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of sections")
    for key, value in (overrides or {}).items():
        data[key] = value
    return from_dict(TrainConfig, data, where=path.name)
