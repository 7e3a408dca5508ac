"""The Domain interface and the registry of domains by name.

A domain is one object: its generator config and generator, task selection (fingerprint and
the cut to N actions), prompts, scorer (with its trace checker), trace writer, hub dataset and
tokenizer samples. Every module outside a domain's own files reads these attributes.

Registration needs no edit anywhere else: every module under `data_gen/domains/` (or a
package's `domain` module) that defines `DOMAIN` is registered, and so is every object that
an installed distribution names in the entry-point group `statetrack.domains`
(`name = "package.module:DOMAIN"`).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import pkgutil
from collections.abc import Iterator
from typing import Any, ClassVar

from common.config import from_dict
from common.errors import ConfigError, DataError
from data_gen import prompts
from data_gen.records import fingerprint
from rewards import functions
from rewards.perception import Perception
from rewards.scorers import SCORERS, Scorer

ENTRY_POINT_GROUP = "statetrack.domains"


class Domain:
    """One entity-tracking domain. Subclasses set the class attributes and implement
    `generate`, `messages`, `training_prompt` and `write_trace`."""

    name: ClassVar[str]
    config_cls: ClassVar[type]  # a dataclass; its fields are the generator's options
    scorer: ClassVar[Scorer]  # parse, correct, partial, official metrics, CI, trace checker
    has_actions: ClassVar[bool] = True  # tasks are cut to N actions
    styles: ClassVar[tuple[str, ...]] = ("zero-shot", "chain-of-thought")
    paper_style: ClassVar[str] = "zero-shot"  # the official benchmark's prompt style
    hub: ClassVar[tuple[str, str] | None] = None  # (dataset id, revision) of the test split
    hub_image_columns: ClassVar[tuple[tuple[str, str], ...]] = ()  # (column, "image"|"images")
    record_actions: ClassVar[int] = 100  # length of generated test records
    row_fields: ClassVar[tuple[str, ...]] = ()  # record fields the scorer reads besides target
    tokenizer_records: ClassVar[int] = 0  # records of this domain in the tokenizer corpus
    # a regex each of whose matches the embedded tokenizer keeps as one token, never merged
    tokenizer_split: ClassVar[str | None] = None
    # strings the embedded tokenizer writes as one token each, digits included
    tokenizer_words: ClassVar[tuple[str, ...]] = ()
    record_fields: ClassVar[tuple[str, ...]] = ()  # fields every test record must hold
    perception: ClassVar[Perception | None] = None  # naming one action image, if it has them
    # MET-Bench's published text accuracies at 10 actions, chain-of-thought prompting, as
    # (model, accuracy) (MET-Bench project page)
    reference_accuracy: ClassVar[tuple[tuple[str, float], ...]] = ()
    default: ClassVar[bool] = False  # trained and evaluated when a config names no domain

    def generate(
        self, config: Any, split: str, seed: int, n: int, start: int = 0
    ) -> Iterator[dict]:
        """Records start..start+n-1 of a split; record i depends only on (split, seed, i)."""
        raise NotImplementedError

    def messages(self, example: dict, modality: str, style: str) -> list[dict]:
        """The benchmark prompt (chat messages) for a task in one of `styles`."""
        raise NotImplementedError

    def training_prompt(self, example: dict) -> str:
        """The compact prompt the embedded model is trained on."""
        raise NotImplementedError

    def image_training_prompt(self, example: dict) -> list[dict]:
        """The compact prompt with action images in place of the action lines."""
        raise ConfigError(f"{self.name} has no action images; its training prompt is text only")

    def write_trace(self, task: dict) -> str:
        """The oracle completion: a step-by-step trace (if any) and the FINAL ANSWER line."""
        raise NotImplementedError

    # --- defaults shared by most domains ---------------------------------------------------

    def config(self, **values: Any) -> Any:
        """The generator config from option values (validated; one-line errors)."""
        return from_dict(self.config_cls, values, where=self.name)

    def takes(self, option: str) -> bool:
        return any(f.name == option for f in dataclasses.fields(self.config_cls))

    def input_paths(self, config: Any) -> list[str]:
        """Files the generator reads (config fields marked `input`): never an output."""
        return [
            value
            for f in dataclasses.fields(config)
            if f.metadata.get("input") and (value := getattr(config, f.name))
        ]

    def check_record(self, record: dict) -> None:
        """Raise DataError("FIELD: why") unless `record` is a test record of this domain: its
        fields present, of the right types and ranges, and consistent by the domain's rules."""
        for name in self.record_fields:
            if name not in record:
                raise DataError(f"{name}: missing")

    def fingerprint(self, record: dict, n: int | None) -> str:
        """Official task fingerprint: [initial state, actions[:N]]."""
        return fingerprint([record["initial_state"], list(record["actions"][:n])])

    def cut(self, record: dict, n: int | None, where: str = "record") -> dict:
        """The task for the first N actions: target = states[N]; final_state is dropped."""
        actions, states = record.get("actions"), record.get("states")
        if not isinstance(actions, list) or not isinstance(states, list):
            raise DataError(f"{where}: actions and states must be lists")
        if len(actions) < n or len(states) <= n:
            raise DataError(f"{where}: trajectory shorter than {n} actions")
        task = dict(
            record,
            domain=self.name,
            actions=list(actions[:n]),
            states=list(states[: n + 1]),
            target=states[n],
            n_actions=n,
        )
        task.pop("final_state", None)
        if record.get("image_actions") is not None:
            task["image_actions"] = list(record["image_actions"][:n])
        return task

    def tokenizer_texts(self) -> list[str]:
        """Text samples of every format for the embedded tokenizer (fixed seeds)."""
        return []

    def baseline_response(self, example: dict) -> str | None:
        """The response of a model that tracks nothing (for chess, the start board), scored
        beside every model on the same examples; None when the domain has no such baseline."""
        return None

    def add_commands(self, sub: Any) -> None:
        """Extra `python -m data_gen` commands (argparse subparsers) of this domain."""


class ActionDomain(Domain):
    """A MET-Bench-style domain: an initial state, a list of actions, the state after each.
    Subclasses give `instructions`, `question` and `caption` for the official prompt layout."""

    caption: ClassVar[str] = ""
    actions_heading: ClassVar[str] = "Here are the moves played:"
    record_fields = ("initial_state", "actions", "states")

    def replay(self, record: dict) -> Iterator[Any] | None:
        """The state `initial_state` gives, then the state after each action, by the domain's
        rules, each in `state_key`'s form; a bad start or action raises DataError naming it.
        None (the default) when the domain gives no rules: only the shape is checked."""
        return None

    def state_key(self, value: Any, name: str) -> Any:
        """A stored state (`states[k]`) in the form `replay` yields; a malformed one raises
        DataError naming it."""
        return value

    def check_record(self, record: dict) -> None:
        super().check_record(record)
        actions, states = record["actions"], record["states"]
        if not isinstance(actions, list) or not all(isinstance(a, str) for a in actions):
            raise DataError("actions: must be a list of strings")
        if not isinstance(states, list) or len(states) != len(actions) + 1:
            raise DataError(
                f"states: must be a list of {len(actions) + 1} (one per action, and the start)"
            )
        replayed = self.replay(record)
        for k, expected in enumerate(replayed or ()):
            if self.state_key(states[k], f"states[{k}]") != expected:
                after = f"actions[{k - 1}] {actions[k - 1]!r}" if k else "initial_state"
                raise DataError(f"states[{k}]: {states[k]!r} does not follow from {after}")
        if "final_state" in record and record["final_state"] != states[-1]:
            raise DataError("final_state: is not the last of states")

    def instructions(self, example: dict) -> str:
        raise NotImplementedError

    def question(self, example: dict, style: str) -> str:
        raise NotImplementedError

    def messages(self, example: dict, modality: str, style: str) -> list[dict]:
        return prompts.action_messages(
            example,
            self.instructions(example),
            self.question(example, style),
            self.caption,
            modality,
            self.actions_heading,
        )

    def training_prompt(self, example: dict) -> str:
        return prompts.numbered_prompt(self.name, example["initial_state"], example["actions"])

    def image_training_prompt(self, example: dict) -> list[dict]:
        prompts.check_images(example)
        images = example["image_actions"][: len(example["actions"])]
        return prompts.numbered_image_prompt(self.name, example["initial_state"], images)

    def perception_prompt(self, example: dict, k: int, style: str) -> list[dict]:
        """The perception question on action k's image (0-based): in the training format, the
        one-action task from the state before it (the trace's first line names the action)."""
        png = prompts.check_images(example)[k]
        if style == "training":
            return prompts.numbered_image_prompt(self.name, example["states"][k], [png])
        return prompts.perception_messages(self.perception.question, self.caption, png)

    def tokenizer_texts(self) -> list[str]:
        texts = []
        options = {"actions": 30} if self.takes("actions") else {}
        records = self.generate(self.config(**options), "train", 0, self.tokenizer_records)
        for i, record in enumerate(records):
            task = self.cut(record, 1 + i % 30)
            texts.append(self.training_prompt(task))
            texts.append(self.write_trace(task))
            if i < 20:
                for style in ("zero-shot", "chain-of-thought"):
                    texts.append(self.messages(task, "text", style)[0]["content"])
        return texts


# --- the registry ----------------------------------------------------------------------------

_REGISTRY: dict[str, Domain] = {}


def register(domain: Domain) -> Domain:
    """Add a domain (a `Domain` instance) under its name; a second one with the name fails."""
    if not isinstance(domain, Domain):
        raise ConfigError(f"{domain!r} is not a data_gen.domain.Domain")
    old = _REGISTRY.get(domain.name)
    if old is not None and old is not domain:
        raise ConfigError(f"two domains are named {domain.name!r}")
    _REGISTRY[domain.name] = domain
    return domain


def _load() -> None:
    from data_gen import domains as package

    for info in pkgutil.iter_modules(package.__path__, package.__name__ + "."):
        # a module, or a package's `domain` module
        module = importlib.import_module(info.name + (".domain" if info.ispkg else ""))
        if isinstance(getattr(module, "DOMAIN", None), Domain):
            register(module.DOMAIN)
    for entry in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = entry.load()
        except Exception as exc:
            raise ConfigError(f"domain entry point {entry.value!r}: {exc}") from None
        register(obj() if isinstance(obj, type) else obj)


def domains() -> dict[str, Domain]:
    """Every registered domain by name (built-ins first, then entry points)."""
    if not _REGISTRY:
        _load()
    return _REGISTRY


def default_domains() -> list[str]:
    """The domains a config trains and evaluates when it names none."""
    return [name for name, spec in domains().items() if spec.default]


def published_domains() -> list[str]:
    """The domains MET-Bench publishes accuracies for: what its runner scores by default."""
    return [name for name, spec in domains().items() if spec.reference_accuracy]


def get_domain(name: str | Domain) -> Domain:
    if isinstance(name, Domain):
        return name
    try:
        return domains()[name]
    except (KeyError, TypeError):
        raise ConfigError(f"unknown domain {name!r} (choose from {', '.join(domains())})") from None


def scorer_for(row: dict) -> Scorer:
    """The row's `scorer` if it names one (a generic answer type or a domain), else its
    domain's scorer."""
    name = row.get("scorer") or row.get("domain")
    if name in SCORERS:
        return SCORERS[name]
    if name in domains():
        return domains()[name].scorer
    known = sorted({*SCORERS, *domains()})
    raise ConfigError(f"no scorer for {name!r} (known: {', '.join(known)})")


def reward_table() -> functions.RewardTable:
    """Every reward by name: the generic ones and those the domains' scorers define."""
    scorers = {id(s): s for s in (*SCORERS.values(), *(d.scorer for d in domains().values()))}
    return functions.reward_table(scorers.values())


def task_messages(
    example: dict, domain: str | Domain, modality: str = "text", style: str = "paper"
) -> str | list[dict]:
    """The prompt for a task: `training` gives the compact format, `paper` the official
    style of the domain, or one of the domain's styles."""
    spec = get_domain(domain)
    if style == "training":
        if modality == "image":
            return spec.image_training_prompt(dict(example, domain=spec.name))
        if modality != "text":
            raise ConfigError(f"unknown modality {modality!r} (choose from text, image)")
        return spec.training_prompt(dict(example, domain=spec.name))
    if modality not in prompts.MODALITIES:
        raise ConfigError(f"unknown modality {modality!r} (choose from text, image)")
    if style == "paper":
        style = spec.paper_style
    if style not in spec.styles:
        raise ConfigError(
            f"unknown {spec.name} prompt style {style!r} "
            f"(choose from paper, training, {', '.join(spec.styles)})"
        )
    return spec.messages(example, modality, style)
