"""The training config: YAML validated into dataclasses, one section per stage.

Unknown keys and bad values are rejected with a one-line message naming the key; cross-field
rules (batch divisibility, curriculum levels, reward names) are checked before anything loads.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import os
import typing
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from common.config import Seed, check_range, closest, coerce, from_dict
from common.errors import ConfigError
from data_gen.domain import default_domains, domains, get_domain, reward_table
from data_gen.prompts import MODALITIES
from data_gen.records import MAX_ROWS
from data_gen.tasks import ActionCounts
from evals.catbench_run import CatbenchOptions
from evals.metbench_run import MetbenchOptions
from evals.precision import DTYPE_HELP, Dtype
from rewards.functions import RewardSpec, check_names
from train.default_model import TinyModelConfig

EMBEDDED = "embedded"
BASE_DIR = "base-model"  # where a run builds the embedded base, under its folder


@dataclass
class ModelSection:
    name: str = field(
        default=EMBEDDED,
        metadata={"help": "'embedded', an HF id or path, smollm2-135m-instruct or gguf:PATH"},
    )
    embedded: TinyModelConfig = field(default_factory=TinyModelConfig)
    revision: str = "main"
    dtype: Dtype = field(default="auto", metadata={"help": DTYPE_HELP})


@dataclass
class TaskSource:
    domain: str
    weight: float = 1.0
    options: dict[str, Any] = field(default_factory=dict)  # the domain's generator config
    # the warm-start step from which this source is drawn (GRPO and the control draw it
    # throughout): a domain whose lookup is learned fastest can train alone first
    from_step: int = 0

    def validate(self) -> None:
        check_range(f"data.tasks[{self.domain}].from_step", self.from_step, 0, MAX_STEPS)
        if self.domain not in domains():
            raise ConfigError(
                f"data.tasks: unknown domain {self.domain!r} (choose from {', '.join(domains())})"
            )
        if not self.weight > 0:
            raise ConfigError(f"data.tasks[{self.domain}].weight must be positive")
        get_domain(self.domain).config(**self.options)


@dataclass
class DataSection:
    tasks: list[TaskSource] = field(
        default_factory=lambda: [TaskSource(name) for name in default_domains()]
    )
    prompt: Literal["training", "zero-shot", "chain-of-thought"] = "training"
    # how training tasks show their actions: text, image, or both (each task draws one)
    modalities: list[str] = field(default_factory=lambda: ["text"])
    records: int = 20000  # training records per domain (each gives tasks of any length)
    seed: Seed = 0

    def validate(self) -> None:
        if not self.tasks:
            raise ConfigError("data.tasks must name at least one domain")
        check_range("data.records", self.records, 1, MAX_ROWS)
        if not self.modalities or len(set(self.modalities)) != len(self.modalities):
            raise ConfigError("data.modalities must name text and/or image, each once")
        for m in self.modalities:
            if m not in MODALITIES:
                raise ConfigError(
                    f"data.modalities: unknown modality {m!r} (choose from text, image)"
                )
        if "image" in self.modalities:
            for task in self.tasks:
                if not get_domain(task.domain).takes("images"):
                    raise ConfigError(
                        f"data.modalities: {task.domain} has no action images; train it on text"
                    )


# --- TRL and PEFT options ---------------------------------------------------------------------
# The project's defaults, in one place. Any other field of trl.SFTConfig (warm_start),
# trl.GRPOConfig (grpo) or peft.LoraConfig (lora) may be set in that section; names are
# checked against those dataclasses, values against their types.
MAX_STEPS = 10_000_000  # training steps of any stage

SFT_DEFAULTS: dict[str, Any] = {
    "per_device_train_batch_size": 32,
    "learning_rate": 1e-3,
    "lr_scheduler_type": "constant_with_warmup",
    "save_total_limit": 1,
    "max_length": None,
    "completion_only_loss": True,
    "gradient_checkpointing": False,
    "bf16": False,
}
GRPO_DEFAULTS: dict[str, Any] = {
    "learning_rate": 1e-4,
    "lr_scheduler_type": "constant",
    "per_device_train_batch_size": 32,  # completions per device per optimiser step
    "gradient_accumulation_steps": 1,
    "num_generations": 8,
    "max_completion_length": 128,
    "temperature": 1.0,
    "top_p": 1.0,
    "beta": 0.0,
    "loss_type": "dapo",
    "scale_rewards": "group",
    "num_iterations": 1,
    "mask_truncated_completions": True,
    "save_steps": 50,
    "logging_steps": 1,
    "log_completions": True,
    "num_completions_to_print": 0,
    "use_vllm": False,
    "vllm_mode": "colocate",
    "bf16": False,
    "gradient_checkpointing": False,
    "seed": 0,
    "shuffle_dataset": False,
    "disable_dropout": True,
}
LORA_DEFAULTS: dict[str, Any] = {
    "r": 16,
    "lora_alpha": 32,
    "lora_dropout": 0.0,
    "target_modules": "all-linear",
}
# Earlier names of options, now spelled as TRL and PEFT spell them.
_RENAMED = {
    "batch_size": "per_device_train_batch_size",
    "per_device_batch_size": "per_device_train_batch_size",
    "lr_scheduler": "lr_scheduler_type",
    "alpha": "lora_alpha",
    "dropout": "lora_dropout",
}
# Set by the project itself: naming them in a section is an error that says where instead.
_SET_BY_PROJECT = {
    "output_dir": "use output_dir or --output-dir",
    "max_steps": "use steps",
    "reward_weights": "use rewards",
    "task_type": "always CAUSAL_LM",
    "model_init_kwargs": "use model.dtype",
}


@functools.cache
def _fields_of(target: str) -> dict[str, Any]:
    import importlib

    module, _, name = target.rpartition(".")
    cls = getattr(importlib.import_module(module), name)
    return typing.get_type_hints(cls)


# TRL options the project checks more strictly than TRL's own type hints
PROJECT_TYPES: dict[str, Any] = {"seed": Seed}


def pass_through(target: str) -> Any:
    """A section field that takes the keys the section does not declare as fields of the
    dataclass `target` (a dotted path, imported when a key is checked)."""

    def check(key: str, value: Any, where: str, declared: list[str]) -> Any:
        if key in _SET_BY_PROJECT:
            raise ConfigError(f"{where} is set by the project ({_SET_BY_PROJECT[key]})")
        hints = _fields_of(target)
        if key not in hints:
            hint = (
                f" (did you mean {_RENAMED[key]!r}?)"
                if _RENAMED.get(key) in hints
                else closest(key, [*declared, *hints]) or f" (not a field of {target})"
            )
            raise ConfigError(f"{where.rpartition('.')[0]}: unknown key {key!r}{hint}")
        checked = coerce(value, PROJECT_TYPES.get(key, hints[key]), where)
        # TRL reads some float fields (save_steps, warmup_steps) as "integer steps or a ratio"
        return value if isinstance(value, int) and checked == value else checked

    return field(default_factory=dict, metadata={"rest": check})


@dataclass
class WarmStartPhase:
    """`steps` warm-start steps on tasks of `actions` actions."""

    steps: int
    actions: Any

    def validate(self) -> None:
        check_range("warm_start.phases[].steps", self.steps, 1, MAX_STEPS)
        ActionCounts.parse(self.actions)


@dataclass
class WarmStartSection:
    enabled: bool = True
    steps: int = 600
    actions: Any = "1..10"  # N of the traces written, as ActionCounts.parse accepts
    warmup_ratio: float = 0.05
    # Stop early once greedy accuracy on training tasks with `check_actions` actions reaches
    # `stop_accuracy` (checked every `check_every` steps): RL starts from a model that can
    # sometimes solve the task, not from one SFT already solved. A number is the level of the
    # mean over every check task; a mapping (domain: level) stops once every named domain is
    # at its own level, so a domain that starts at its majority answer cannot stop the rest.
    stop_accuracy: float | dict[str, float] | None = None
    # what a check task needs to count as right: the answer, or the answer and every line of
    # its trace (a model that answers right without writing its trace does not stop the warm
    # start; domains without a trace checker are judged on the answer)
    stop_on: Literal["answer", "trace"] = "answer"
    check_every: int = 100
    check_actions: int = 10
    check_size: int = 64
    # The first `first_steps` steps train on tasks of `first_actions` only, and the rows come
    # in order: short tasks first. With image actions, the model learns to read one image
    # before it tracks ten (LLaVA's alignment stage, on the domain's own action images); on
    # text, short tasks cost less per step while the lookup of action k is being learned.
    first_steps: int = 0
    first_actions: Any = "1"
    # then each phase in turn (`{steps: 600, actions: "1..10"}`), then `actions` to the end:
    # the lookups learned on short tasks first, then the longest lengths
    phases: list[WarmStartPhase] = field(default_factory=list)
    # each step's batch holds one domain's traces (drawn by weight): a mixed batch pads every
    # trace to the longest domain's
    one_domain_batches: bool = False
    # LoRA adapters (the `lora` section) on the base in `model.dtype` instead of every weight
    # in float32; the adapters are merged in float32 into the saved warm-start model
    lora: bool = False
    # After each line break of a training row its position ids jump by up to g (g uniform in
    # 0..line_gap per row; 0 numbers every token in turn, as at test time): how far back a
    # line lies is then no cue to which line it is, and longer distances are seen.
    line_gap: int = 0
    trl: dict[str, Any] = pass_through("trl.SFTConfig")  # noqa: RUF009

    def validate(self) -> None:
        check_range("warm_start.steps", self.steps, 1, MAX_STEPS)
        check_range("warm_start.line_gap", self.line_gap, 0, 256)
        check_range("warm_start.first_steps", self.first_steps, 0, self.steps)
        if self.phased_steps > self.steps:
            raise ConfigError(
                f"warm_start.phases: first_steps and phases take {self.phased_steps} steps, "
                f"more than steps {self.steps}"
            )
        ActionCounts.parse(self.first_actions)
        check_range("warm_start.check_every", self.check_every, 1, MAX_STEPS)
        check_range("warm_start.check_actions", self.check_actions, 1, 100)
        check_range("warm_start.check_size", self.check_size, 1, 100_000)
        for name, level in self.stop_levels().items():
            if not 0 < level <= 1:
                where = "warm_start.stop_accuracy" + (f".{name}" if name else "")
                raise ConfigError(f"{where} must be in (0, 1], got {level}")
        if self.stop_accuracy == {}:
            raise ConfigError("warm_start.stop_accuracy: name at least one domain")
        if not 0 <= self.warmup_ratio < 1:
            raise ConfigError("warm_start.warmup_ratio must be in [0, 1)")
        check_range(
            "warm_start.per_device_train_batch_size",
            self.options["per_device_train_batch_size"],
            1,
            65536,
        )
        ActionCounts.parse(self.actions)

    @property
    def phased_steps(self) -> int:
        """Steps before the rows of `actions`: `first_steps` and every phase's."""
        return self.first_steps + sum(p.steps for p in self.phases)

    def stop_levels(self) -> dict[str, float]:
        """Domain -> stop level; the key "" is the level of the mean over every check task."""
        if self.stop_accuracy is None:
            return {}
        if isinstance(self.stop_accuracy, dict):
            return dict(self.stop_accuracy)
        return {"": self.stop_accuracy}

    @property
    def options(self) -> dict[str, Any]:
        """SFTConfig keyword arguments: the defaults, then the section's own."""
        return {
            **SFT_DEFAULTS,
            "warmup_steps": int(self.warmup_ratio * self.steps),
            "logging_steps": max(1, self.steps // 20),
            "save_steps": max(1, self.steps // 4),
            **self.trl,
        }


@dataclass
class GRPOSection:
    steps: int = 100
    actions: Any = "1..10"  # N pool when the curriculum is off
    # each generation batch holds one domain's prompts (drawn by weight): without vLLM, TRL
    # decodes a batch until its longest completion ends, so mixed batches wait for chess
    one_domain_batches: bool = False
    # rollouts from a plain copy holding base + LoRA, merged before each generate: no adapter
    # operators in the decode steps (train/merged_generation.py)
    merged_generation: bool = False
    trl: dict[str, Any] = pass_through("trl.GRPOConfig")  # noqa: RUF009

    def validate(self) -> None:
        check_range("grpo.steps", self.steps, 1, MAX_STEPS)
        o = self.options
        check_range("grpo.num_generations", o["num_generations"], 2, 4096)
        check_range("grpo.per_device_train_batch_size", o["per_device_train_batch_size"], 1, 65536)
        check_range("grpo.gradient_accumulation_steps", o["gradient_accumulation_steps"], 1, 4096)
        check_range("grpo.save_steps", o["save_steps"], 1, MAX_STEPS)
        if not o["learning_rate"] > 0:
            raise ConfigError("grpo.learning_rate must be positive")
        if not 0 < o["temperature"] <= 10:
            raise ConfigError("grpo.temperature must be in (0, 10]")
        ActionCounts.parse(self.actions)

    @property
    def options(self) -> dict[str, Any]:
        """GRPOConfig keyword arguments: the defaults, then the section's own."""
        return {**GRPO_DEFAULTS, **self.trl}


@dataclass
class LoraSection:
    peft: dict[str, Any] = pass_through("peft.LoraConfig")  # noqa: RUF009

    def validate(self) -> None:
        targets = self.options["target_modules"]
        check_range("lora.r", self.options["r"], 1, 4096)
        if not (
            targets == "all-linear"
            or (isinstance(targets, list) and targets and all(isinstance(m, str) for m in targets))
        ):
            raise ConfigError("lora.target_modules must be 'all-linear' or a list of module names")

    @property
    def options(self) -> dict[str, Any]:
        """LoraConfig keyword arguments: the defaults, then the section's own."""
        return {**LORA_DEFAULTS, **self.peft}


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
class EvalSection(MetbenchOptions):
    """The evals the training run makes: MET-Bench's options are `MetbenchOptions`' fields
    (the same as `evals metbench run`'s flags; its defaults for the domains, the prompt and
    the batch are the training run's), CaT-Bench's are `CatbenchOptions`' under `catbench`
    (the same as `evals catbench run`'s), plus what only training needs."""

    domains: list[str] = field(default_factory=default_domains)
    prompt: Literal["paper", "zero-shot", "chain-of-thought", "training"] = "training"
    batch_size: int = 64
    max_tokens: int = 160
    on_start: bool = True  # evaluate the base model before training
    # CaT-Bench at every eval, e.g. {setting: A, subset: 200} (questions: auto, a file or a hub
    # id); its batch is `batch_size`
    catbench: CatbenchOptions | None = None
    catbench_max_tokens: int = 8
    perception: bool = False  # image evals also ask each action image's action

    def __post_init__(self) -> None:
        """Checked by `validate`, which names the YAML keys."""

    def metbench_options(self, resume: bool = False) -> MetbenchOptions:
        """The runner options of the MET-Bench part: what the hook scores and training
        excludes."""
        shared = {
            f.name: copy.copy(getattr(self, f.name)) for f in dataclasses.fields(MetbenchOptions)
        }
        shared["resume"] = resume
        shared["trace_budget"] = self.prompt == "training"
        shared["tasks"] = ["tracking", "perception"] if self.perception else ["tracking"]
        return MetbenchOptions(**shared)

    def catbench_options(self, resume: bool = False) -> CatbenchOptions | None:
        if self.catbench is None:
            return None
        return dataclasses.replace(self.catbench, batch_size=self.batch_size, resume=resume)

    def validate(self) -> None:
        if self.perception and "image" not in self.modalities:
            raise ConfigError(
                "eval.perception asks about action images: add image to eval.modalities"
            )
        self.check(lambda name: f"eval.{name}")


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
        trained = {t.domain for t in self.data.tasks}
        check_names(self.rewards, reward_table())
        for spec in self.rewards:
            spec.validate()
            for d in spec.domains or []:
                if d not in trained:
                    raise ConfigError(
                        f"rewards[{spec.name}].domains: {d!r} is not trained (data.tasks: "
                        f"{', '.join(sorted(trained))})"
                    )
        for d in self.warm_start.stop_levels():
            if d and d not in trained:
                raise ConfigError(
                    f"warm_start.stop_accuracy.{d}: not trained (data.tasks: "
                    f"{', '.join(sorted(trained))})"
                )
        starts = [t.from_step for t in self.data.tasks]
        if min(starts) > 0:
            raise ConfigError("data.tasks: at least one source needs from_step 0")
        strategy = self.warm_start.trl.get("train_sampling_strategy")
        ordered = self.warm_start_order()
        if ordered and strategy not in (None, "sequential"):
            raise ConfigError(
                f"{ordered} needs the warm-start rows in order; drop train_sampling_strategy "
                f"{strategy!r}"
            )
        if max(starts) >= self.warm_start.steps:
            raise ConfigError(
                f"data.tasks: from_step {max(starts)} is not before warm_start.steps "
                f"{self.warm_start.steps}"
            )
        if self.warm_start.line_gap and "image" in self.data.modalities:
            raise ConfigError("warm_start.line_gap: text only; image training keeps its positions")
        if all(s.weight == 0 for s in self.rewards):
            raise ConfigError("rewards: every weight is 0, nothing to train on")
        labels = [s.label for s in self.rewards]
        if self.curriculum.enabled and self.curriculum.metric not in labels:
            raise ConfigError(
                f"curriculum.metric {self.curriculum.metric!r} is not one of the rewards "
                f"({', '.join(labels)})"
            )
        if self.model.name == EMBEDDED and not self.model.embedded.vision:
            for where in ("data", "eval"):
                if "image" in getattr(self, where).modalities:
                    raise ConfigError(
                        f"{where}.modalities: image actions need a vision-language model; set "
                        "model.embedded.vision: true"
                    )
        world = int(os.environ.get("WORLD_SIZE", "1"))
        g = self.grpo.options
        per_device, accumulation = (
            g["per_device_train_batch_size"],
            g["gradient_accumulation_steps"],
        )
        batch = per_device * world * accumulation
        if batch % g["num_generations"]:
            raise ConfigError(
                f"grpo: {per_device} completions per device x {world} process(es) x "
                f"{accumulation} accumulation steps = {batch}, not divisible by "
                f"num_generations {g['num_generations']}"
            )

    def warm_start_order(self) -> str | None:
        """The option that needs the warm-start rows trained in the order they are drawn
        (`train_sampling_strategy: sequential`), or None: short tasks first, one domain per
        batch, or a domain joining at a step."""
        w = self.warm_start
        if w.first_steps:
            return "warm_start.first_steps"
        if w.phases:
            return "warm_start.phases"
        if w.one_domain_batches:
            return "warm_start.one_domain_batches"
        if any(t.from_step for t in self.data.tasks):
            return "data.tasks[].from_step"
        return None


def _read_yaml(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except IsADirectoryError:
        raise ConfigError(f"{path} is a folder; --config takes a YAML file") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text") from None
    except OSError as exc:
        raise ConfigError(f"{path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ConfigError(f"{path}: not valid YAML{where}") from None
    if data is None:
        raise ConfigError(f"{path} is empty; a config names at least data.tasks")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of sections")
    return data


def merged(base: dict, over: dict) -> dict:
    """`over` on top of `base`: mappings merge key by key, anything else (a list, a value)
    replaces what the base holds."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            value = merged(out[key], value)
        out[key] = value
    return out


def resolve_file(path: str | Path, seen: tuple[Path, ...] = ()) -> dict:
    """A config file as one mapping: its `base: OTHER.yaml` (relative to the file; a base may
    have a base) with the file's own keys on top."""
    path = Path(path)
    if path.resolve() in seen:
        chain = " -> ".join(p.name for p in (*seen, path.resolve()))
        raise ConfigError(f"{path}: base configs form a cycle ({chain})")
    data = _read_yaml(path)
    base = data.pop("base", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ConfigError(f"{path}: base must be the path of another YAML config")
    return merged(resolve_file(path.parent / base, (*seen, path.resolve())), data)


def apply_sets(data: dict, sets: Sequence[str]) -> dict:
    """`--set KEY=VALUE` assignments (a dotted key, a YAML value) on a config mapping."""
    data = copy.deepcopy(data)
    for item in sets:
        key, sep, text = item.partition("=")
        parts = key.split(".")
        if not sep or not all(parts):
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE with a dotted KEY")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(f"--set {key}: {text!r} is not a YAML value") from None
        node = data
        for depth, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"--set {key}: {'.'.join(parts[: depth + 1])} is not a section")
        node[parts[-1]] = value
    return data


def load_config(path: str | Path, sets: Sequence[str] = ()) -> TrainConfig:
    """The config file (with its `base:` chain) and `--set KEY=VALUE` overrides, validated;
    an error names the key, as in the file (`grpo.loss_type`)."""
    return from_dict(TrainConfig, apply_sets(resolve_file(path), sets), where=Path(path).name)
