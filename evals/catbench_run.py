"""`python -m evals catbench run`: ask a model the CaT-Bench questions in the paper's layout.

The A+E prompt (and its two-line `--nl` variant) is the exact text in the `model_input` column
of the authors' answer dumps (a test checks every dumped prompt). The A and E+A wordings are
not in the dumps; they follow the layout with the instruction and answer request adapted.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from tqdm import tqdm

from common.config import check_types, flag
from common.errors import ConfigError, DataError
from data_gen.procedures import catbench_prompt, check_question, question_key
from data_gen.records import fingerprint, locate, read_records
from evals.metbench_run import MAX_LIMIT, status
from rewards.catbench import score_responses

PROMPT_KEYS = {"A": "basic_binary", "A+E": "basic_binary_explain", "E+A": "explain_binary"}
# Where the questions come from: `auto` takes the file this variable names, else the official
# release on the hub (MIT) at a pinned commit, when the hub answers.
ENV = "STATETRACK_CATBENCH"
AUTO = "auto"
HUB_ID = "vanyacohen/CaT-Bench"
HUB = f"{HUB_ID}@d0583ba"  # pinned: the commit "Upload 3 files" of 2024-10-07
NOT_FOUND = f"{ENV} is not set and the hub did not answer"


def how_to_enable(where: str) -> str:
    """What a user does to have questions, `where` being the option that names them."""
    return f"set {ENV}=FILE, or give {where} a question file (or the hub id {HUB_ID})"


FILE_SUFFIXES = (".jsonl", ".json", ".parquet")


@dataclass
class CatbenchOptions:
    """What `evals catbench run` evaluates; the training eval hook builds the same object."""

    questions: str = field(
        default=AUTO,
        metadata={
            "help": f"question records: a file, an HF dataset id (ID or ID@REVISION), or "
            f"'{AUTO}': ${ENV}, else the hub's release ({HUB})"
        },
    )
    setting: Literal["A", "A+E", "E+A"] = field(
        default="A+E", metadata={"help": "CaT-Bench's prompt setting"}
    )
    nl: bool = field(default=False, metadata={"help": "A+E with 'Answer 1:/Answer 2:' lines"})
    limit: int = field(default=0, metadata={"help": "first N questions (0 = all)"})
    subset: int = field(
        default=0,
        metadata={
            "help": "a fixed balanced subset of N questions: both directions of N/2 asked "
            "pairs, half of them dependent (0 = all)"
        },
    )
    batch_size: int = field(
        default=16, metadata={"help": "prompts per generate call (hf)", "config": False}
    )
    resume: bool = field(
        default=False,
        metadata={"help": "continue the run in --output: finished rows are kept", "config": False},
    )

    def __post_init__(self) -> None:
        check_types(self, flag)
        for key in ("limit", "subset"):
            value = getattr(self, key)
            if not 0 <= value <= MAX_LIMIT:
                raise ConfigError(
                    f"--{key} must be 0 (all) or lie in 1..{MAX_LIMIT:,}, got {value}"
                )
        if self.limit and self.subset:
            raise ConfigError("--limit and --subset exclude each other; give one")
        if self.subset % 4:
            raise ConfigError(
                f"--subset must be a multiple of 4 (pairs x directions), got {self.subset}"
            )


def _pair(question: dict) -> tuple:
    """A question's plan (its title and steps: the hub release numbers `plan_idx` by row, so
    it names no plan) and the step pair it asks about."""
    return (
        question["title"],
        tuple(question["steps"]),
        tuple(question["step_pair_idx_asked_about"]),
    )


def balanced_subset(questions: list[dict], size: int) -> list[int]:
    """The file positions of `size` questions, in file order: both directions of size/2 asked
    step pairs, half of the pairs dependent (label 1) and half not, chosen by a hash of their
    key, so the subset is fixed for a file and grows by adding pairs. Fails when the file
    cannot supply it."""
    import hashlib

    groups: dict[tuple, list[int]] = {}
    for index, question in enumerate(questions):
        groups.setdefault(_pair(question), []).append(index)
    by_label: dict[int, list[tuple]] = {0: [], 1: []}
    for key, members in groups.items():
        labels = {int(questions[i]["label"]) for i in members}
        if len(members) == 2 and len(labels) == 1:
            by_label[labels.pop()].append(key)
    want = size // 4
    if min(len(v) for v in by_label.values()) < want:
        raise ConfigError(
            f"--subset {size}: the file has {len(by_label[1])} dependent and "
            f"{len(by_label[0])} independent two-direction pairs; at most "
            f"{4 * min(len(v) for v in by_label.values())}"
        )
    chosen = set()
    for keys in by_label.values():
        keys.sort(key=lambda k: hashlib.sha256(repr(k).encode()).hexdigest())
        chosen.update(keys[:want])
    return [i for i, q in enumerate(questions) if _pair(q) in chosen]


def question_id(index: int, question: dict) -> tuple[str, str]:
    key = [
        question.get("title"),
        question.get("step_pair_idx_asked_about"),
        question.get("question_type"),
    ]
    return f"catbench-{index:05d}", fingerprint(key)


def is_file_spec(spec: str) -> bool:
    """A question source named as a local file (it exists, or reads as a file path), not a
    hub dataset id."""
    path = Path(spec)
    return path.exists() or path.suffix in FILE_SUFFIXES or spec.startswith((".", "/", "~"))


def resolve_questions(spec: str, where: str = "--questions") -> str | None:
    """The source a run reads its questions from. A file must exist and a hub id answer (else
    a one-line error naming `where`); the official id means its pinned revision; `auto` is the
    file named by $STATETRACK_CATBENCH, else the hub's release when the hub answers, else
    None."""
    if spec == AUTO:
        named = os.environ.get(ENV)
        if named:
            return _existing(named, f"${ENV}")
        return HUB if _hub_answers(HUB) else None
    if is_file_spec(spec):
        return _existing(spec, where)
    source = HUB if spec == HUB_ID else spec
    if not _hub_answers(source):
        raise ConfigError(f"{where}: the hub dataset {source} did not answer")
    return source


def required_questions(spec: str, where: str = "--questions") -> str:
    """`resolve_questions`, where having no questions is an error."""
    source = resolve_questions(spec, where)
    if source is None:
        raise ConfigError(f"no CaT-Bench questions: {NOT_FOUND}; {how_to_enable(where)}")
    return source


def _existing(path: str, where: str) -> str:
    if not Path(path).is_file():
        raise ConfigError(f"{where}: {path} is not a file")
    return path


def _hub_ref(spec: str) -> tuple[str, str | None]:
    """(dataset id, revision or None) of `ID` or `ID@REVISION`."""
    repo, _, revision = spec.partition("@")
    return repo, revision or None


def _hub_answers(spec: str) -> bool:
    from huggingface_hub import HfApi

    repo, revision = _hub_ref(spec)
    try:
        HfApi().dataset_info(repo, revision=revision, timeout=10)
    except Exception:  # offline, unreachable, or no such dataset: there is nothing to read
        return False
    return True


def load_questions(spec: str) -> list[dict]:
    """Questions from a local file, or from a Hugging Face dataset (`ID` or `ID@REVISION`,
    split `test`); every row is checked like a file's."""
    local = is_file_spec(spec)
    if local:
        rows = list(read_records(spec))
    else:
        repo, revision = _hub_ref(spec)
        try:
            from datasets import load_dataset

            rows = [dict(r) for r in load_dataset(repo, split="test", revision=revision)]
        except Exception as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ConfigError(f"cannot read questions {spec!r} from the hub: {first}") from None
    if not rows:
        raise ConfigError(f"{spec}: no questions")
    seen: dict[tuple, int] = {}

    def where(index: int) -> str:
        return locate(spec, index) if local else f"{spec} question {index + 1}"

    for index, row in enumerate(rows):
        try:
            check_question(row)
        except DataError as exc:
            raise DataError(f"{where(index)}: {exc}") from None
        key = question_key(row)
        first = seen.setdefault(key, index)
        if first != index:
            title, _, (i, j), way = key
            raise DataError(
                f"{where(index)}: the same question as {where(first)} (plan {title!r}, steps "
                f"{i + 1} and {j + 1}, {way}); a question may appear once"
            )
    return rows


def select(options: CatbenchOptions) -> list[tuple[int, dict]]:
    """The questions a run asks, with their positions in the file (example ids keep the file
    positions, as in a full run)."""
    spec = options.questions
    # `auto` is resolved here for a caller that has not; a resolved source is read as it is
    questions = load_questions(required_questions(spec) if spec == AUTO else spec)
    if options.subset:
        return [(i, questions[i]) for i in balanced_subset(questions, options.subset)]
    return list(enumerate(questions[: options.limit or None]))


def run(options: CatbenchOptions, make_backend: Any, rundir: Any) -> int:
    numbered = select(options)
    questions = [q for _, q in numbered]
    backend = make_backend()
    rundir.start()  # only now: a run that failed to start leaves nothing behind
    setting = options.setting
    name = f"catbench-{setting}.jsonl"
    previous = rundir.compact(name) if options.resume else {}
    rows = list(previous.values())
    pending = []
    for index, question in numbered:
        example_id, key = question_id(index, question)
        if example_id not in previous:
            pending.append(dict(question, example_id=example_id, fingerprint=key))
    step = max(1, options.batch_size * 4)
    prompt_key = PROMPT_KEYS[setting] + ("_nl" if options.nl else "")
    with tqdm(
        total=len(questions), initial=len(rows), desc=f"catbench/{setting}", unit="q", disable=None
    ) as bar:
        for start in range(0, len(pending), step):
            chunk = pending[start : start + step]
            prompts = [catbench_prompt(q, setting, options.nl) for q in chunk]
            outputs = backend.generate(prompts)
            new = [
                dict(q, setting=setting, prompt_key=prompt_key, model_input=p) | out
                for q, p, out in zip(chunk, prompts, outputs, strict=True)
            ]
            rundir.append(name, new)
            rows.extend(new)
            bar.update(len(new))
    good = [r for r in rows if not r.get("error")]
    counts = {
        "completed": len(good),
        "errors": len(rows) - len(good),
        "expected": len(questions),
        "status": status(len(good), len(questions)),
    }
    if not good:
        rundir.update_summary(f"catbench/{setting}", {"n": 0, **counts})
        print(f"catbench/{setting}: no scored rows; {counts['errors']} errors", flush=True)
        return 1
    summary = score_responses(good, setting) | counts
    rundir.update_summary(f"catbench/{setting}", summary)
    print(
        f"catbench/{setting}: macro F1 {summary['macro_f1']:.3f}, TC {summary['tc']:.2f}%, "
        f"unparsed {summary['unparsed']:.1%}; {summary['errors']} errors",
        flush=True,
    )
    return 1 if summary["errors"] else 0
