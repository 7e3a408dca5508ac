"""`python -m evals metbench run`: select examples, query a model, write the official files.

Examples come from our generated test split (default, offline), from local files in the
official HF schema (`--data DOMAIN=PATH`), or from the pinned HF hub datasets (`--hub`, needs a
network). Selection is the official one: in source order, the first row of each unique
fingerprint, target `states[N]`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from functools import partial
from typing import Any, Literal

from tqdm import tqdm

from common.config import Seed, check_types, flag
from common.errors import ConfigError, DataError
from common.files import write_json
from data_gen.domain import Domain, domains, get_domain, published_domains, task_messages
from data_gen.images import check_decodes
from data_gen.records import RecordError, locate, normalise, read_records
from data_gen.tasks import select_examples
from rewards import perception
from rewards.metbench import summarize

ROW_FIELDS = (
    "domain",
    "modality",
    "prompt",
    "example_id",
    "source_row",
    "fingerprint",
    "target",
    "initial_state",
)


MAX_LIMIT = 1_000_000  # examples per domain
TASKS = ("tracking", perception.TASK)


@dataclass
class MetbenchOptions:
    """What `evals metbench run` evaluates: its flags are these fields, and the training
    config's `eval` section holds the same fields (`train.config.EvalSection`)."""

    domains: list[str] = field(
        default_factory=published_domains, metadata={"help": "domains to score"}
    )
    modalities: list[Literal["text", "image"]] = field(
        default_factory=lambda: ["text"], metadata={"help": "actions as text and/or as images"}
    )
    actions: list[int] = field(
        default_factory=lambda: [10],
        metadata={"help": "number of actions; several give an accuracy-vs-actions sweep"},
    )
    sweep: list[int] = field(
        default_factory=list,
        metadata={"help": "more numbers of actions, with sweep-limit examples each (keys keep @N)"},
    )
    sweep_limit: int = field(default=100, metadata={"help": "examples per sweep count"})
    limit: int = field(default=500, metadata={"help": "examples per domain"})
    limits: dict[str, int] = field(
        default_factory=dict, metadata={"help": "a domain's own limit, DOMAIN=N"}
    )
    prompt: Literal["paper", "zero-shot", "chain-of-thought", "training"] = field(
        default="paper", metadata={"help": "paper = the official defaults per domain"}
    )
    data: dict[str, str] = field(
        default_factory=dict,
        metadata={
            "help": "official-schema test records, DOMAIN=PATH (Parquet, JSON Lines or a "
            "datasets folder)"
        },
    )
    hub: bool = field(
        default=False,
        metadata={"help": "the pinned HF hub datasets (online)", "config": False},
    )
    seed: Seed = field(default=0, metadata={"help": "seed of the generated test split"})
    batch_size: int = field(default=16, metadata={"help": "prompts per generate call (hf)"})
    resume: bool = field(
        default=False,
        metadata={"help": "continue the run in --output: finished rows are kept", "config": False},
    )
    # a token budget of 1.25x each selection's longest oracle trace (at least the backend's
    # own): for models trained on the traces, whose answers end after them
    trace_budget: bool = field(
        default=False,
        metadata={
            "help": "raise --max-tokens per task to 1.25x its longest oracle trace (trained "
            "models)",
            "config": False,
        },
    )
    tasks: list[Literal["tracking", "perception"]] = field(
        default_factory=lambda: ["tracking"],
        metadata={
            "help": "perception: name the action each image shows (with --modalities image)",
            "config": False,
        },
    )
    perception_limit: int = field(
        default=0,
        metadata={"help": "perception on the actions of the first N examples (0 = all)"},
    )

    def __post_init__(self) -> None:
        self.check(flag)

    def check(self, name: Callable[[str], str]) -> None:
        """One-line errors for bad values, each naming the option by `name(field)`."""
        check_types(self, name)
        for d in self.domains:
            if d not in domains():
                raise ConfigError(
                    f"{name('domains')}: unknown domain {d!r} (choose from {', '.join(domains())})"
                )
        for key in ("limit", "sweep_limit"):
            if not 1 <= getattr(self, key) <= MAX_LIMIT:
                raise ConfigError(
                    f"{name(key)} must lie in 1..{MAX_LIMIT:,}, got {getattr(self, key)}"
                )
        for key in ("actions", "sweep"):
            if not all(1 <= n <= 100 for n in getattr(self, key)):
                raise ConfigError(f"{name(key)} must lie in 1..100, got {getattr(self, key)}")
        for d, n in self.limits.items():
            if d not in self.domains:
                raise ConfigError(f"{name('limits')}: {d!r} is not one of {self.domains}")
            if not 1 <= n <= MAX_LIMIT:
                raise ConfigError(f"{name('limits')}.{d} must lie in 1..{MAX_LIMIT:,}, got {n}")
        if not self.tasks or not set(self.tasks) <= set(TASKS):
            raise ConfigError(
                f"{name('tasks')} must name some of {', '.join(TASKS)}, got {self.tasks}"
            )
        if not 0 <= self.perception_limit <= MAX_LIMIT:
            raise ConfigError(f"{name('perception_limit')} must lie in 0..{MAX_LIMIT:,}")
        if perception.TASK in self.tasks and "image" not in self.modalities:
            raise ConfigError("--tasks perception names action images: add --modalities image")
        unused = sorted(set(self.data) - set(self.domains))
        if unused:
            raise ConfigError(
                f"{name('data')} {unused[0]}=...: {unused[0]} is not among {name('domains')} "
                f"({', '.join(self.domains)}); add it or drop the file"
            )

    def counts(self) -> list[int]:
        """Every number of actions scored: the main ones and the sweep's."""
        return sorted({*self.actions, *self.sweep})

    def limit_for(self, domain: str, n: int | None) -> int:
        limit = self.limits.get(domain, self.limit)
        if n is not None and n not in self.actions:
            limit = min(limit, self.sweep_limit)
        return limit


@dataclass
class Selection:
    """The held-out examples of one domain at one number of actions."""

    domain: Domain
    actions: int | None
    suffix: str  # "" or "@N" in file names
    examples: list[dict]
    manifest: dict


def _generated(spec: Domain, seed: int, images: int, cap: int) -> Iterator[dict]:
    # generated test records have the official length, whatever N is asked
    options = {"actions": spec.record_actions, "images": images}
    config = spec.config(**{k: v for k, v in options.items() if spec.takes(k)})
    chunk = 500
    for start in range(0, cap, chunk):
        yield from spec.generate(config, "test", seed, min(chunk, cap - start), start)


def _hub(spec: Domain) -> Iterator[dict]:
    try:
        from datasets import Image, List, load_dataset

        repo, revision = spec.hub
        dataset = load_dataset(repo, "full", split="test", revision=revision, streaming=True)
        for name, kind in spec.hub_image_columns:
            image = Image(decode=False)
            dataset = dataset.cast_column(name, List(image) if kind == "images" else image)
    except Exception as exc:  # no network, no access
        raise ConfigError(f"cannot open the HF dataset for {spec.name}: {exc}") from None
    for row in dataset:
        yield normalise(dict(row))


def source(
    spec: Domain, data: dict[str, str], hub: bool, seed: int, images: int, limit: int
) -> tuple[Iterable[dict], dict]:
    """Records of the test split and a description of where they came from."""
    if spec.name in data:
        return read_records(data[spec.name]), {"dataset": data[spec.name], "revision": None}
    if hub:
        if spec.hub is None:
            raise ConfigError(f"{spec.name} has no hub dataset; use --data or the generated split")
        repo, revision = spec.hub
        return _hub(spec), {"dataset": repo, "revision": revision}
    if images and not spec.takes("images"):
        raise ConfigError(
            f"{spec.name}'s generator renders no images; an image run needs --data with a file "
            "that holds them, or a domain that renders them"
        )
    description = {"dataset": f"generated:{spec.name}", "revision": f"seed={seed}"}
    return _generated(spec, seed, images, max(10_000, 50 * limit)), description


def plan(options: MetbenchOptions) -> list[Selection]:
    """Every domain's held-out selection: what the runner scores and training excludes."""
    counts = options.counts()
    selections = []
    for name in options.domains:
        spec = get_domain(name)
        for n in counts if spec.has_actions else [None]:
            suffix = "" if n is None or len(counts) == 1 else f"@{n}"
            images = (n or 1) if "image" in options.modalities else 0
            limit = options.limit_for(spec.name, n)
            records, where = source(spec, options.data, options.hub, options.seed, images, limit)
            try:
                examples = select_examples(records, spec, limit, n)
            except RecordError as exc:
                if spec.name not in options.data:
                    raise
                path = options.data[spec.name]
                raise DataError(f"{locate(path, exc.index)}: {exc.detail}") from None
            manifest = {
                **where,
                "split": "test",
                "actions": n,
                "examples": [
                    {k: e[k] for k in ("example_id", "source_row", "fingerprint")} for e in examples
                ],
            }
            selections.append(Selection(spec, n, suffix, examples, manifest))
    return selections


def held_out_fingerprints(options: MetbenchOptions) -> set[str]:
    """Fingerprints of every example a run with these options scores."""
    return {e["fingerprint"] for s in plan(options) for e in s.examples}


def run(options: MetbenchOptions, make_backend: Any, rundir: Any) -> int:
    """Select every domain's examples first (bad input fails before the model loads)."""
    selections = plan(options)
    track, perceive = (task in options.tasks for task in TASKS)
    for selection in selections:
        for modality in options.modalities:
            check_prompts(selection, modality, prompt_style(options, selection.domain))
            if options.resume and track:
                expected = {e["example_id"]: e["fingerprint"] for e in selection.examples}
                check_resumed(rundir, _rows_name(selection, modality), expected)
        if perceive:
            style = prompt_style(options, selection.domain)
            check_perception(selection, style)
            if options.resume:
                items = perception_items(selection, style, options.perception_limit)
                expected = {row["example_id"]: row["fingerprint"] for row, _ in items}
                check_resumed(rundir, _perception_name(selection), expected)
    backend = make_backend()
    floor = getattr(backend, "max_tokens", None)
    rundir.start()  # only now: a run that failed to start leaves nothing behind
    for selection in selections:
        name = f"{selection.domain.name}-selection{selection.suffix}.json"
        write_json(rundir.path / name, selection.manifest)
    failed = False
    for selection in selections:
        if options.trace_budget and floor is not None:
            backend.max_tokens = trace_budget(selection, backend.tokenizer, floor)
        for modality in options.modalities if track else ():
            failed |= _run_one(options, backend, rundir, selection, modality)
        if perceive:
            failed |= _run_perception(options, backend, rundir, selection)
    return 1 if failed else 0


def check_perception(selection: Selection, style: str) -> None:
    """The domain can be asked to name its actions in this prompt style."""
    spec = selection.domain
    if spec.perception is None:
        raise ConfigError(f"{spec.name} has no perception task (it has no action images)")
    if style == "training" and spec.perception.trace_action is None:
        raise ConfigError(
            f"{spec.name}'s training trace names no action, so its perception task needs "
            "another --prompt (paper)"
        )


def prompt_style(options: MetbenchOptions, spec: Domain) -> str:
    """The prompt style a domain is asked in: `paper` resolves to the domain's official one."""
    return spec.paper_style if options.prompt == "paper" else options.prompt


def check_prompts(selection: Selection, modality: str, style: str) -> None:
    """Every prompt of a selection can be built, and every image in it decodes, before any
    request or generation (and before the run folder is written)."""
    for example in selection.examples:
        task_messages(example, selection.domain, modality, style)
        if modality == "image":
            check_decodes(example)


def _rows_name(selection: Selection, modality: str) -> str:
    return f"{selection.domain.name}-{modality}{selection.suffix}.jsonl"


def _perception_name(selection: Selection) -> str:
    return f"{selection.domain.name}-{perception.TASK}{selection.suffix}.jsonl"


def check_resumed(rundir: Any, name: str, expected: dict[str, str]) -> None:
    """Every row kept from before must be one of `expected` (example id -> fingerprint), on
    the same input (the same fingerprint); rows scored on another file's examples are
    refused."""
    for row in rundir.read_rows(name, repair=True):  # read only: a refused start writes nothing
        example_id = row.get("example_id")
        if expected.get(example_id) != row.get("fingerprint"):
            raise DataError(
                f"{rundir.path / name}: row {example_id!r} was scored on an input that is not "
                "in this selection (the data changed since); start a new --output"
            )


def trace_budget(selection: Selection, tokenizer: Any, floor: int) -> int:
    """Tokens for the longest oracle trace of a selection plus a quarter, at least `floor`."""
    longest = max(
        len(tokenizer(selection.domain.write_trace(e))["input_ids"]) for e in selection.examples
    )
    return max(floor, longest + longest // 4 + 8)


def base_row(example: dict, spec: Domain, modality: str, style: str, n: int | None) -> dict:
    row = {"domain": spec.name, "modality": modality, "prompt": style}
    row.update({k: example[k] for k in ROW_FIELDS[3:] if k in example})
    if n is not None:
        row["n_actions"] = n
    row.update({k: example[k] for k in spec.row_fields if example.get(k) is not None})
    return row


def _run_one(
    options: MetbenchOptions, backend: Any, rundir: Any, selection: Selection, modality: str
) -> bool:
    spec, n = selection.domain, selection.actions
    style = prompt_style(options, spec)
    items = [
        (base_row(e, spec, modality, style, n), partial(task_messages, e, spec, modality, style))
        for e in selection.examples
    ]
    key = f"{spec.name}/{modality}{selection.suffix}"  # official keys unless several counts
    name = _rows_name(selection, modality)
    return _run_rows(options, backend, rundir, name, key, items, partial(summarize_task, spec=spec))


def perception_items(selection: Selection, style: str, limit: int) -> list[tuple[dict, Any]]:
    """(row, prompt) per action image of the selection's first `limit` examples (0: all):
    each action's row names the example, the action's position and the action."""
    spec = selection.domain
    items = []
    for example in selection.examples[: limit or None]:
        for k, action in enumerate(example["actions"]):
            row = {
                "domain": spec.name,
                "modality": "image",
                "task": perception.TASK,
                "prompt": style,
                "example_id": f"{example['example_id']}/{k + 1}",
                "fingerprint": example["fingerprint"],
                "action_index": k + 1,
                "action": action,
                "target": action,  # what a right answer names
            }
            items.append((row, partial(spec.perception_prompt, example, k, style)))
    return items


def _run_perception(
    options: MetbenchOptions, backend: Any, rundir: Any, selection: Selection
) -> bool:
    spec = selection.domain
    items = perception_items(selection, prompt_style(options, spec), options.perception_limit)
    name = _perception_name(selection)
    key = f"{spec.name}/{perception.TASK}{selection.suffix}"
    summarize = partial(perception.summarize, spec.perception)
    return _run_rows(options, backend, rundir, name, key, items, summarize)


def _run_rows(
    options: MetbenchOptions,
    backend: Any,
    rundir: Any,
    name: str,
    key: str,
    items: list[tuple[dict, Any]],
    summarize: Any,
) -> bool:
    """Answer every (row, prompt) not already in the rows file `name`, append the rows in
    batches, and write the summary under `key`; True when a row failed."""
    previous = rundir.compact(name) if options.resume else {}
    pending = [(row, prompt) for row, prompt in items if row["example_id"] not in previous]
    rows = list(previous.values())
    step = max(1, options.batch_size * 4)
    with tqdm(total=len(items), initial=len(rows), desc=key, unit="ex", disable=None) as bar:
        for start in range(0, len(pending), step):
            chunk = pending[start : start + step]
            outputs = backend.generate([prompt() for _, prompt in chunk])
            new = [row | out for (row, _), out in zip(chunk, outputs, strict=True)]
            rundir.append(name, new)
            rows.extend(new)
            bar.update(len(new))
    summary = summarize(rows)
    summary.update(expected=len(items), status=status(summary["completed"], len(items)))
    rundir.update_summary(key, summary)
    if summary["accuracy"] is None:
        print(f"{key}: no scored rows; {summary['errors']} errors", flush=True)
        return True
    low, high = summary["accuracy_ci_lower"], summary["accuracy_ci_upper"]
    ci = f"95% CI {low:.2%}-{high:.2%}" if low is not None else "no CI (fewer than 2 examples)"
    print(f"{key}: {summary['accuracy']:.2%} ({ci}); {summary['errors']} errors", flush=True)
    return bool(summary["errors"])


def summarize_task(rows: list[dict], spec: Domain) -> dict:
    """The official summary of one task's rows, plus the domain's no-tracking baseline on the
    same examples (`baseline`) where it has one."""
    summary = summarize(rows, spec.scorer)
    copied = [dict(r, response=spec.baseline_response(r)) for r in rows if not r.get("error")]
    if copied and copied[0]["response"] is not None:
        base = summarize(copied, spec.scorer)
        keys = (*BASELINE_KEYS, *spec.scorer.baseline_extras)
        summary["baseline"] = {k: base[k] for k in keys if k in base}
    return summary


NO_SCORED_ROWS = "no scored rows"
BASELINE_KEYS = ("accuracy", "accuracy_ci_lower", "accuracy_ci_upper")


def status(completed: int, expected: int) -> str:
    """A summary's status: complete, incomplete, or no scored rows."""
    if completed == 0:
        return NO_SCORED_ROWS
    return "complete" if completed == expected else "incomplete"
