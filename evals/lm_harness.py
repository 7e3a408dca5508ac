"""lm-evaluation-harness tasks over the project's benchmarks (`lm_eval --include_path`).

Each MET-Bench task selects the same held-out examples as `python -m evals metbench run`
(`evals.metbench_run.plan`), prompts with the same text and scores with the domain's own
scorer; each aggregate is a key of the run's official summary. A task's selection is set by
lm-eval's `--metadata` (JSON): `limit`, `seed`, `actions`, `prompt` (paper, training, or a
domain's style) and `data` (an official-schema file), with the runner's defaults. CaT-Bench
(setting A) needs `questions`, and takes `limit` or `subset` as `evals catbench run` does.

The task YAMLs (`write_tasks`) name these functions by their dotted path
(`!function evals.lm_harness.NAME`), which lm-eval 0.4.13 imports.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

from common.config import Seed, from_dict
from common.errors import ConfigError
from data_gen.domain import Domain, domains, get_domain, task_messages
from data_gen.images import decode_png, is_image_field, split_images
from evals.backends import message_text
from evals.metbench_run import MetbenchOptions, base_row, plan, prompt_style, summarize_task
from rewards.metbench import through_answer_line

MODALITY = "text"
CATBENCH_SETTING = "A"


def _loaded(docs: list[dict]) -> dict:
    from datasets import Dataset

    return {"test": Dataset.from_list(docs)}


@dataclass
class TaskMetadata:
    """The `--metadata` keys the statetrack tasks read, each checked as the runners check
    their flags. lm-eval merges its own keys and the model's arguments into the same mapping;
    those are left alone here, and `python -m evals lm-eval` refuses unknown keys up front."""

    limit: int | None = None  # MetBench: 500; CaT-Bench: every question
    seed: Seed = 0
    actions: int = 10
    prompt: str = "paper"
    data: str | None = None
    questions: str | None = None
    subset: int = 0


TASK_OWN = ("domain", "modality")  # set by each task's YAML, not by --metadata
METBENCH_LIMIT = 500


def task_metadata(metadata: dict, task: str) -> TaskMetadata:
    """The statetrack keys of lm-eval's merged metadata, checked; a bad one is one line."""
    known = {f.name for f in fields(TaskMetadata)}
    try:
        return from_dict(TaskMetadata, {k: v for k, v in metadata.items() if k in known})
    except ConfigError as exc:
        text = str(exc).removeprefix("config.")
        raise ConfigError(f"{task}, from lm_eval's --metadata: {text}") from None


def metbench_dataset(domain: str, modality: str = MODALITY, **metadata: Any) -> dict:
    """The held-out selection of one domain, one document per example, in selection order;
    with images, the text holds lm-eval's `<image>` placeholder where each image goes."""
    task = f"statetrack_{domain}"
    m = task_metadata(metadata, task)
    try:
        options = MetbenchOptions(
            domains=[domain],
            modalities=[modality],
            actions=[m.actions],
            limit=METBENCH_LIMIT if m.limit is None else m.limit,
            seed=m.seed,
            prompt=m.prompt,
            data={domain: m.data} if m.data else {},
        )
        (selection,) = plan(options)
    except ConfigError as exc:
        raise ConfigError(f"{task}, from lm_eval's --metadata: {exc}") from None
    spec, n = selection.domain, selection.actions
    style = prompt_style(options, spec)
    docs = []
    for example in selection.examples:
        record = {k: v for k, v in example.items() if not is_image_field(k)}
        messages = task_messages(example, spec, modality, style)
        doc = {
            "example_id": example["example_id"],
            "text": message_text(messages),
            "target": str(example["target"]),
            "row": json.dumps(base_row(record, spec, modality, style, n)),
        }
        if modality == "image":
            parts, doc["images"] = split_images(messages)
            doc["text"] = "".join(
                p["text"] if p["type"] == "text" else IMAGE for m in parts for p in m["content"]
            )
        docs.append(doc)
    return _loaded(docs)


IMAGE = "<image>"  # lm-eval's image placeholder, replaced by the model's image token


def doc_images(doc: dict) -> list:
    """The document's images, in order, as PIL images (lm-eval's `doc_to_image`)."""
    return [decode_png(png) for png in doc["images"]]


def _answered(doc: dict, results: list[str], metrics: tuple[str, ...]) -> dict:
    """One document's row, answered: every metric aggregates the rows of the whole task."""
    row = json.loads(doc["row"]) | {"response": through_answer_line(results[0])}
    return dict.fromkeys(metrics, row)


def metbench_results(doc: dict, results: list[str]) -> dict:
    return _answered(doc, results, task_metrics(get_domain(json.loads(doc["row"])["domain"])))


def _summary_key(key: str, summarize: Callable[[list[dict]], dict]) -> Callable[[list], Any]:
    def aggregate(rows: list[dict]) -> Any:
        return summarize(rows).get(key)

    aggregate.__name__ = key
    return aggregate


def _metbench_summary(rows: list[dict]) -> dict:
    return summarize_task(rows, get_domain(rows[0]["domain"]))


METBENCH_METRICS = ("accuracy", "accuracy_ci_lower", "accuracy_ci_upper", "invalid_pred_count")
accuracy, accuracy_ci_lower, accuracy_ci_upper, invalid_pred_count = (
    _summary_key(key, _metbench_summary) for key in METBENCH_METRICS
)


def task_metrics(spec: Domain) -> tuple[str, ...]:
    """A domain task's metrics: the official summary's, its scorer's extra fields and the
    mean of each reward its scorer defines."""
    scorer = spec.scorer
    return (*METBENCH_METRICS, *(f for f, _ in scorer.extras), *(n for n, _ in scorer.rewards))


def _reward_mean(name: str) -> Callable[[list], float]:
    def aggregate(rows: list[dict]) -> float:
        score = dict(get_domain(rows[0]["domain"]).scorer.rewards)[name]
        return sum(score(r["response"], r) for r in rows) / len(rows)

    aggregate.__name__ = name
    return aggregate


def _domain_aggregations() -> dict[str, Callable[[list], Any]]:
    """Module attributes for every domain's extra metrics (lm-eval imports them by name)."""
    out: dict[str, Callable[[list], Any]] = {}
    for spec in domains().values():
        for field, _ in spec.scorer.extras:
            out[field] = _summary_key(field, _metbench_summary)
        for name, _ in spec.scorer.rewards:
            out[name] = _reward_mean(name)
    taken = sorted(set(out) & set(globals()))
    if taken:
        raise ConfigError(f"lm-eval metric names taken by this module: {', '.join(taken)}")
    return out


globals().update(_domain_aggregations())


def catbench_dataset(**metadata: Any) -> dict:
    """CaT-Bench setting A questions, as `evals catbench run --setting A` asks them."""
    from data_gen.procedures import catbench_prompt
    from evals.catbench_run import CatbenchOptions, question_id, select

    task = f"{TAG}_catbench"
    m = task_metadata(metadata, task)
    if not m.questions:
        raise ConfigError(f'{task} needs the question file: --metadata \'{{"questions": "PATH"}}\'')
    try:
        options = CatbenchOptions(
            questions=m.questions, setting=CATBENCH_SETTING, limit=m.limit or 0, subset=m.subset
        )
    except ConfigError as exc:
        raise ConfigError(f"{task}, from lm_eval's --metadata: {exc}") from None
    docs = []
    for index, question in select(options):
        example_id, key = question_id(index, question)
        row = dict(question, example_id=example_id, fingerprint=key, setting=CATBENCH_SETTING)
        docs.append(
            {
                "example_id": example_id,
                "text": catbench_prompt(question, CATBENCH_SETTING),
                "target": str(question["label"]),
                "row": json.dumps(row),
            }
        )
    return _loaded(docs)


def catbench_results(doc: dict, results: list[str]) -> dict:
    return _answered(doc, results, CATBENCH_METRICS)


def _catbench_summary(rows: list[dict]) -> dict:
    from rewards.catbench import score_responses

    return score_responses(rows, CATBENCH_SETTING)


CATBENCH_METRICS = ("macro_f1", "tc", "unparsed")
macro_f1, tc, unparsed = (_summary_key(key, _catbench_summary) for key in CATBENCH_METRICS)


# --- the include folder ----------------------------------------------------------------------

TAG = "statetrack"
_HERE = __name__  # the dotted path lm-eval imports the functions by

_TASK = """\
# written by `python -m evals lm-eval-tasks`; rewrite it rather than edit it
task: {task}
tag: [{tags}]
custom_dataset: !function {here}.{dataset}
dataset_kwargs: {kwargs}
test_split: test
output_type: generate_until
doc_to_text: text
doc_to_target: target
{image}process_results: !function {here}.{results}
generation_kwargs:
  until: []
  max_gen_toks: {max_tokens}
  do_sample: false
metric_list:
{metrics}metadata:
  version: 1
"""

_METRIC = """\
  - metric: {name}
    aggregation: !function {here}.{name}
    higher_is_better: {higher}
"""
LOWER_IS_BETTER = ("invalid_pred_count", "unparsed")


def _lower_is_better() -> set[str]:
    return {*LOWER_IS_BETTER, *(f for d in domains().values() for f in d.scorer.lower_is_better)}


def _task_yaml(task: str, tags: list[str], kind: str, kwargs: dict, metrics: tuple) -> str:
    image = kwargs.get("modality") == "image"
    lower = _lower_is_better()
    listed = "".join(
        _METRIC.format(name=m, here=_HERE, higher=str(m not in lower).lower()) for m in metrics
    )
    return _TASK.format(
        task=task,
        tags=", ".join(tags),
        here=_HERE,
        dataset=f"{kind}_dataset",
        results=f"{kind}_results",
        kwargs=json.dumps(kwargs),
        max_tokens=MAX_TOKENS,
        metrics=listed,
        image=f"doc_to_image: !function {_HERE}.doc_images\n" if image else "",
    )


MAX_TOKENS = 512  # `evals metbench run`'s default --max-tokens for the hf backend


def _tasks() -> dict[str, dict]:
    """Task name -> the metbench dataset's arguments: one per registered domain, and one with
    the actions as images per domain that renders them (tagged `statetrack_image`)."""
    tasks = {f"{TAG}_{name}": {"domain": name} for name in domains()}
    for name, spec in domains().items():
        if spec.takes("images"):
            tasks[f"{TAG}_{name}_image"] = {"domain": name, "modality": "image"}
    return tasks


def task_names() -> list[str]:
    """Every task the include folder defines: the domains' and CaT-Bench."""
    return [*_tasks(), f"{TAG}_catbench"]


def write_tasks(out: str, questions: str | None = None) -> list[str]:
    """Write the task YAMLs into the folder `out` (replacing an earlier one); CaT-Bench joins
    the `statetrack` tag when its question file is given."""
    from pathlib import Path

    from common.files import atomic_path

    files = {
        f"{task}.yaml": _task_yaml(
            task,
            [f"{TAG}_image" if "modality" in kwargs else TAG],
            "metbench",
            kwargs,
            task_metrics(get_domain(kwargs["domain"])),
        )
        for task, kwargs in _tasks().items()
    }
    kwargs = {"questions": str(Path(questions).resolve())} if questions else {}
    tags = [TAG] if questions else []
    files[f"{TAG}_catbench.yaml"] = _task_yaml(
        f"{TAG}_catbench", tags, "catbench", kwargs, CATBENCH_METRICS
    )
    with atomic_path(out, directory=True) as tmp:
        for name, text in files.items():
            (tmp / name).write_text(text)
    return task_names()


def run_lm_eval(argv: list[str], folder: object) -> int:
    """`lm_eval ARGV --include_path FOLDER` in this process; a task name that does not exist,
    a selection the metadata cannot give or any other error of lm-eval's is a ConfigError
    (one line) instead of a traceback."""
    import sys

    from lm_eval.__main__ import cli_evaluate

    saved, sys.argv = sys.argv, ["lm_eval", *argv, "--include_path", str(folder)]
    try:
        cli_evaluate()
    except ConfigError:
        raise
    except ValueError as exc:
        if not str(exc).startswith("Tasks not found"):
            raise ConfigError(f"lm_eval: {_first_line(exc)}") from None
        raise ConfigError(
            f"lm_eval: {exc}; the statetrack tasks are {', '.join(task_names())} and the tag {TAG}"
        ) from None
    except Exception as exc:  # lm-eval's own errors, in one line
        raise ConfigError(f"lm_eval: {type(exc).__name__}: {_first_line(exc)}") from None
    finally:
        sys.argv = saved
    return 0


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _option(argv: list[str], name: str) -> str | None:
    """The value of `--name VALUE` or `--name=VALUE` in an lm_eval argument list."""
    for i, arg in enumerate(argv):
        if arg == name:
            return argv[i + 1] if i + 1 < len(argv) else ""
        if arg.startswith(name + "="):
            return arg.partition("=")[2]
    return None


def check_lm_eval_args(argv: list[str]) -> None:
    """What `python -m evals lm-eval` checks before lm-eval starts: tasks are named, and
    `--metadata` is a JSON object of the keys the tasks read, each of the right type."""
    tasks = _option(argv, "--tasks")
    if not tasks:
        raise ConfigError(
            f"lm_eval needs --tasks (the statetrack tasks are {', '.join(task_names())} and "
            f"the tag {TAG})"
        )
    text = _option(argv, "--metadata")
    if text is None:
        return
    try:
        metadata = json.loads(text)
    except ValueError as exc:
        raise ConfigError(f"--metadata: not JSON ({exc})") from None
    if not isinstance(metadata, dict):
        raise ConfigError(f"--metadata must be a JSON object, got {type(metadata).__name__}")
    for key in metadata:
        if key in TASK_OWN:
            raise ConfigError(f"--metadata: {key!r} is each task's own; choose tasks with --tasks")
    from_dict(TaskMetadata, metadata, "--metadata")  # unknown keys name the closest; types
