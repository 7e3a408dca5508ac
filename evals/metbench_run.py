"""`python -m evals metbench run`: select examples, query a model, write the official files.

Examples come from our generated test split (default, offline), from local files in the
official HF schema (`--data DOMAIN=PATH`), or from the pinned HF hub datasets (`--hub`, needs a
network). Selection is the official one: in source order, the first row of each unique
fingerprint, target `states[N]`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

from tqdm import tqdm

from data_gen.config import ConfigError
from data_gen.prompts import PAPER_STYLE, task_messages
from data_gen.records import normalise, read_records
from data_gen.registry import get_domain
from data_gen.tasks import select_examples
from evals.rundir import write_json
from rewards.metbench import summarize

HUB = {
    "chess": ("vanyacohen/MET-Bench-Chess", "904aa58057bf84e0521424f8578f1cae6e6a8ac6"),
    "shell": ("vanyacohen/MET-Bench-Shell", "69dc45b9a0bbf57c3104fca0fc647669bdbf744a"),
    "minecraft": ("vanyacohen/MET-Bench-Minecraft", "26a94db00630b8ba25f2b23e0db21feffe1f602a"),
}
RECORD_ACTIONS = 100  # generated test records have the official length, whatever N is asked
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


def _generated(domain: str, seed: int, images: int, cap: int) -> Iterator[dict]:
    spec = get_domain(domain)
    options = {"actions": RECORD_ACTIONS, "images": images}
    config = spec.config(**{k: v for k, v in options.items() if spec.takes(k)})
    chunk = 500
    for start in range(0, cap, chunk):
        yield from spec.generate(config, "test", seed, min(chunk, cap - start), start)


def _hub(domain: str) -> Iterator[dict]:
    try:
        from datasets import Image, List, load_dataset

        repo, revision = HUB[domain]
        dataset = load_dataset(repo, "full", split="test", revision=revision, streaming=True)
        columns = (
            {"image_actions": List(Image(decode=False))}
            if domain != "minecraft"
            else {
                "image_initial_state": Image(decode=False),
                "image_candidate_states": List(Image(decode=False)),
            }
        )
        for name, feature in columns.items():
            dataset = dataset.cast_column(name, feature)
    except Exception as exc:  # no network, no access
        raise ConfigError(f"cannot open the HF dataset for {domain}: {exc}") from None
    for row in dataset:
        yield normalise(dict(row))


def source(
    domain: str, data: dict[str, str], hub: bool, seed: int, images: int, limit: int
) -> tuple[Iterable[dict], dict]:
    """Records of the test split and a description of where they came from."""
    if domain in data:
        return read_records(data[domain]), {"dataset": data[domain], "revision": None}
    if hub:
        repo, revision = HUB[domain]
        return _hub(domain), {"dataset": repo, "revision": revision}
    description = {"dataset": f"generated:{domain}", "revision": f"seed={seed}"}
    return _generated(domain, seed, images, max(10_000, 50 * limit)), description


def run(args: Any, make_backend: Any, rundir: Any) -> int:
    """Select every domain's examples first (bad input fails before the model loads)."""
    counts = list(dict.fromkeys(args.actions))
    plan = []
    for domain in args.domains:
        for n in [None] if domain == "minecraft" else counts:
            suffix = "" if n is None or len(counts) == 1 else f"@{n}"
            images = n if (n and "image" in args.modalities) else 0
            limit = args.limits.get(domain, args.limit)
            records, where = source(domain, args.data, args.hub, args.seed, images, limit)
            examples = select_examples(records, domain, limit, n)
            manifest = {
                **where,
                "split": "test",
                "actions": n,
                "examples": [
                    {k: e[k] for k in ("example_id", "source_row", "fingerprint")} for e in examples
                ],
            }
            write_json(rundir.path / f"{domain}-selection{suffix}.json", manifest)
            plan.append((domain, n, suffix, examples))
    backend = make_backend()
    failed = False
    for domain, n, suffix, examples in plan:
        for modality in args.modalities:
            failed |= _run_one(args, backend, rundir, domain, n, modality, suffix, examples)
    return 1 if failed else 0


def _base_row(example: dict, domain: str, modality: str, style: str, n: int | None) -> dict:
    row = {"domain": domain, "modality": modality, "prompt": style}
    row.update({k: example[k] for k in ROW_FIELDS[3:]})
    if n is not None:
        row["n_actions"] = n
    if example.get("n_shells"):
        row["n_shells"] = example["n_shells"]
    return row


def _run_one(
    args: Any,
    backend: Any,
    rundir: Any,
    domain: str,
    n: int | None,
    modality: str,
    suffix: str,
    examples: list[dict],
) -> bool:
    style = PAPER_STYLE[domain] if args.prompt == "paper" else args.prompt
    name = f"{domain}-{modality}{suffix}.jsonl"
    previous = rundir.compact(name) if args.resume else {}
    pending = [e for e in examples if e["example_id"] not in previous]
    rows = list(previous.values())
    key = f"{domain}/{modality}" + ("" if n is None else f"@{n}")
    step = max(1, args.batch_size * 4)
    with tqdm(total=len(examples), initial=len(rows), desc=key, unit="ex", disable=None) as bar:
        for start in range(0, len(pending), step):
            chunk = pending[start : start + step]
            prompts = [task_messages(e, domain, modality, style) for e in chunk]
            outputs = backend.generate(prompts)
            new = [
                _base_row(e, domain, modality, style, n) | out
                for e, out in zip(chunk, outputs, strict=True)
            ]
            rundir.append(name, new)
            rows.extend(new)
            bar.update(len(new))
    summary = summarize(rows)
    summary.update(
        expected=len(examples),
        status="complete" if summary["completed"] == len(examples) else "incomplete",
    )
    rundir.update_summary(key, summary)
    low, high = summary["accuracy_ci_lower"], summary["accuracy_ci_upper"]
    ci = f"95% CI {low:.2%}-{high:.2%}" if low is not None else "no CI (fewer than 2 examples)"
    print(f"{key}: {summary['accuracy']:.2%} ({ci}); {summary['errors']} errors", flush=True)
    return bool(summary["errors"])
