"""`python -m evals`: run MET-Bench and CaT-Bench, rescore saved responses, write reports.

metbench run | score     catbench run | score | reference     report DIR [DIR ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from common.cli import OneLineParser, exit_on_signals
from common.config import add_arguments, from_namespace
from common.errors import ConfigError, DataError
from data_gen.records import locate, read_records, write_records
from evals.precision import DTYPE_HELP, DTYPES
from rewards import catbench, metbench


def _last_per_example(path: str) -> list[dict]:
    """The last row per example_id, as the official scorer keeps (its resume appends retries
    after the failed rows); a row without an id is an error naming its line."""
    latest: dict[str, dict] = {}
    for index, row in enumerate(read_records(path)):
        example_id = row.get("example_id")
        if not isinstance(example_id, str):
            raise DataError(f"{locate(path, index)}: example_id: missing or not a text")
        latest[example_id] = row
    return list(latest.values())


def metbench_score(args: argparse.Namespace) -> int:
    from data_gen.domain import get_domain
    from evals.metbench_run import summarize_task
    from rewards import perception

    rows = _last_per_example(args.file)
    if not rows:
        raise DataError(f"{args.file}: no rows to score")
    names = sorted({str(r.get("domain")) for r in rows})
    if len(names) != 1:
        raise DataError(f"{args.file}: expected the rows of one domain, found {names}")
    spec = get_domain(names[0])
    try:
        if rows[0].get("task") == perception.TASK and spec.perception is not None:
            summary = perception.summarize(spec.perception, rows)
        else:
            summary = summarize_task(rows, spec)
    except metbench.TargetError as exc:
        raise DataError(f"{args.file}: {exc}") from None
    print(json.dumps(summary, indent=2))
    return 0


def catbench_score(args: argparse.Namespace) -> int:
    rows = list(read_records(args.file))
    if not rows:
        raise DataError(f"{args.file}: no rows to score")
    try:
        summary = catbench.score_responses(rows, args.setting)
    except DataError as exc:
        raise DataError(f"{args.file}: {exc}") from None
    print(json.dumps(summary, indent=2))
    return 0


def catbench_reference(args: argparse.Namespace) -> int:
    from evals.catbench_reference import reference_rows

    questions = list(read_records(args.questions))
    rows = reference_rows(questions, args.model_dir)
    count = write_records(rows, args.out, inputs=[args.questions, args.model_dir])
    print(f"wrote {count} answer rows to {args.out}", file=sys.stderr)
    return 0


def _backend_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--model",
        required=True,
        help="HF model id or local path, smollm2-135m-instruct, gguf:PATH, or an API model",
    )
    p.add_argument("--adapter", default=None, help="a PEFT LoRA adapter folder (hf backend)")
    p.add_argument("--backend", choices=("hf", "api"), default="hf")
    p.add_argument("--output", required=True, help="run folder")
    p.add_argument(
        "--max-tokens",
        type=int,
        default=None,
        help="new tokens per answer (default: 512 for hf, 4096 for api)",
    )
    p.add_argument("--temperature", default="0", help="a number in 0..2, or omit (api)")
    p.add_argument(
        "--no-stop-at-answer",
        dest="stop_at_answer",
        action="store_false",
        help="hf: generate to EOS or max tokens instead of stopping after the FINAL ANSWER line",
    )
    p.add_argument("--model-revision", default="main")
    p.add_argument("--device", default="auto", help="hf: cpu, cuda, ... (default: auto)")
    p.add_argument("--dtype", choices=DTYPES, default="auto", help=DTYPE_HELP)
    p.add_argument("--base-url", default="https://api.openai.com/v1")
    p.add_argument(
        "--api-key-env",
        default="OPENAI_API_KEY",
        help="name of the environment variable holding the API key",
    )
    p.add_argument(
        "--token-parameter",
        choices=("max_tokens", "max_completion_tokens"),
        default="max_completion_tokens",
    )
    p.add_argument("--reasoning-effort", default=None)
    p.add_argument("--timeout", type=float, default=180)
    p.add_argument("--workers", type=int, default=4, help="concurrent API requests")
    p.add_argument("--retries", type=int, default=3, help="API retries with backoff")


def _check_backend_options(args: argparse.Namespace) -> None:
    if args.max_tokens is None:
        args.max_tokens = 4096 if args.backend == "api" else 512
    if args.max_tokens < 1 or args.workers < 1 or args.batch_size < 1 or args.retries < 0:
        raise ConfigError("--max-tokens, --workers and --batch-size must be positive")
    if not (args.timeout > 0 and math.isfinite(args.timeout)):
        raise ConfigError(f"--timeout must be a positive number of seconds, got {args.timeout}")
    if args.temperature != "omit":
        try:
            if not 0 <= float(args.temperature) <= 2:
                raise ValueError
        except ValueError:
            raise ConfigError("--temperature must be a number in 0..2, or omit") from None
    if args.backend == "api":
        from evals.backends.api import check_base_url

        check_base_url(args.base_url)
        if args.adapter:
            raise ConfigError("--adapter needs --backend hf")
    elif args.temperature == "omit":
        raise ConfigError("--temperature omit is for the api backend")


def make_backend(args: argparse.Namespace):
    from transformers.utils import logging as hf_logging

    hf_logging.disable_progress_bar()

    if args.backend == "api":
        from evals.backends.api import APIBackend

        return APIBackend(
            model=args.model,
            base_url=args.base_url,
            api_key_env=args.api_key_env,
            max_tokens=args.max_tokens,
            token_parameter=args.token_parameter,
            temperature=args.temperature,
            reasoning_effort=args.reasoning_effort,
            timeout=args.timeout,
            workers=args.workers,
            retries=args.retries,
        )
    from evals.backends.hf import HFBackend

    return HFBackend(
        model=args.model,
        adapter=args.adapter,
        revision=args.model_revision,
        max_tokens=args.max_tokens,
        batch_size=args.batch_size,
        temperature=float(args.temperature),
        stop_at_answer=args.stop_at_answer,
        device=args.device,
        dtype=args.dtype,
        needs_images=getattr(args, "needs_images", False),
    )


_NOT_CONFIG = ("resume", "output", "bench", "command", "func", "needs_images", "passed")


def _run(args: argparse.Namespace, runner, options, inputs: Sequence[str]) -> int:
    """Run a benchmark into `args.output`; its local input files and folders are hashed
    into the run's config, so `--resume` refuses an input that changed."""
    from data_gen.records import content_sha256
    from evals.rundir import INPUTS, RunDir, code_sha256

    args.batch_size, args.resume = options.batch_size, options.resume  # the backend's, the run's
    _check_backend_options(args)
    config = {k: v for k, v in vars(args).items() if k not in _NOT_CONFIG}
    config.update({k: v for k, v in dataclasses.asdict(options).items() if k not in _NOT_CONFIG})
    config["code_sha256"] = code_sha256()
    config[INPUTS] = {path: content_sha256(path) for path in inputs}
    with RunDir(args.output) as rundir:
        rundir.check_config(config, args.resume)
        try:
            return runner(options, lambda: make_backend(args), rundir)
        except KeyboardInterrupt:
            print("interrupted: finished rows are saved; rerun with --resume", file=sys.stderr)
            return 130


def metbench_run(args: argparse.Namespace) -> int:
    from evals import metbench_run as runner

    options = from_namespace(runner.MetbenchOptions, args)
    args.needs_images = "image" in options.modalities
    return _run(args, runner.run, options, list(options.data.values()))


def catbench_run(args: argparse.Namespace) -> int:
    from evals import catbench_run as runner

    options = from_namespace(runner.CatbenchOptions, args)
    if options.nl and options.setting != "A+E":
        raise ConfigError("--nl is a variant of the A+E setting")
    source = runner.required_questions(options.questions)
    options = dataclasses.replace(options, questions=source)
    local = [source] if runner.is_file_spec(source) else []  # else a hub id
    return _run(args, runner.run, options, local)


def report(args: argparse.Namespace) -> int:
    from evals.report import write_report

    path = write_report(args.dirs, args.out)
    print(f"wrote {path}", file=sys.stderr)
    if args.markdown:  # the tables, to paste where the plots are not beside them
        print(without_plots(path.read_text()))
    return 0


def without_plots(markdown: str) -> str:
    """`markdown` without its image lines, nor the headings they leave with nothing under them."""
    lines = [line for line in markdown.splitlines() if not line.startswith("![")]

    def level(line: str) -> int:  # 0 for text
        return len(line) - len(line.lstrip("#"))

    kept: list[str] = []
    fenced = False  # inside a code block, where `#` starts no heading
    for i, line in enumerate(lines):
        fenced ^= line.startswith("```")
        below = next((later for later in lines[i + 1 :] if later.strip()), "#")
        if not fenced and level(line) and 0 < level(below) <= level(line):
            continue  # a heading whose section is now empty
        if not line.strip() and kept and not kept[-1].strip():
            continue  # the blank line a dropped heading or plot leaves beside another
        kept.append(line)
    return "\n".join(kept)


def _write_lm_eval_tasks(args: argparse.Namespace) -> Path:
    from evals.lm_harness import write_tasks
    from evals.models import user_cache

    if args.questions and not Path(args.questions).is_file():
        raise ConfigError(f"--questions {args.questions}: no such file")
    out = Path(args.out or user_cache() / "lm_eval_tasks").resolve()
    tasks = write_tasks(str(out), args.questions)
    print(
        f"tasks: {', '.join(tasks)} (tags: statetrack, and statetrack_image for a VLM)",
        file=sys.stderr,
    )
    return out


def lm_eval_tasks(args: argparse.Namespace) -> int:
    print(_write_lm_eval_tasks(args))
    return 0


def lm_eval(args: argparse.Namespace) -> int:
    """lm-eval's own CLI on the tasks just written, its errors in one line; its arguments are
    checked before anything is written."""
    from evals.lm_harness import check_lm_eval_args, run_lm_eval

    check_lm_eval_args(args.passed)
    return run_lm_eval(args.passed, _write_lm_eval_tasks(args))


def rerank(args: argparse.Namespace) -> int:
    from common.files import check_owned
    from evals import rerank as runner
    from evals.backends.hf import HFBackend

    options = from_namespace(runner.RerankOptions, args)
    check_owned(args.output)
    backend = HFBackend(
        model=args.model,
        adapter=args.adapter,
        max_tokens=options.max_tokens,
        batch_size=args.batch_size,
        device=args.device,
        dtype=args.dtype,
    )
    print(runner.table(runner.run(options, backend, args.output), options.against))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from evals.catbench_run import CatbenchOptions
    from evals.metbench_run import MetbenchOptions
    from evals.rerank import RerankOptions

    parser = OneLineParser(prog="python -m evals", description=__doc__)
    benches = parser.add_subparsers(dest="bench", required=True, parser_class=OneLineParser)

    met = benches.add_parser("metbench", help="MET-Bench").add_subparsers(
        dest="command", required=True, parser_class=OneLineParser
    )
    p = met.add_parser("run", help="evaluate a model on MET-Bench")
    _backend_options(p)
    add_arguments(p, MetbenchOptions)
    p.set_defaults(func=metbench_run)
    p = met.add_parser("score", help="rescore a <domain>-<modality>.jsonl of responses")
    p.add_argument("file")
    p.set_defaults(func=metbench_score)

    cat = benches.add_parser("catbench", help="CaT-Bench").add_subparsers(
        dest="command", required=True, parser_class=OneLineParser
    )
    p = cat.add_parser("run", help="evaluate a model on CaT-Bench")
    _backend_options(p)
    add_arguments(p, CatbenchOptions)
    p.set_defaults(func=catbench_run)
    p = cat.add_parser("score", help="score CaT-Bench question records with a `response`")
    p.add_argument("file")
    p.add_argument(
        "--setting",
        choices=catbench.SETTINGS,
        default=None,
        help="answer format (default: each row's setting or prompt_key, else by its shape)",
    )
    p.set_defaults(func=catbench_score)
    p = cat.add_parser("reference", help="rebuild a model's full answers from the authors' dumps")
    p.add_argument("--questions", required=True, help="catbench_test_real_2840.jsonl")
    p.add_argument("--model-dir", required=True, help="reference_answers/<model>")
    p.add_argument("--out", required=True)
    p.set_defaults(func=catbench_reference)
    p = benches.add_parser(
        "lm-eval-tasks",
        help="write lm-evaluation-harness tasks and print the folder for lm_eval --include_path",
    )
    p.add_argument(
        "--out", default=None, help="folder (default: ~/.cache/statetrack/lm_eval_tasks)"
    )
    p.add_argument(
        "--questions", default=None, help="CaT-Bench question file (adds statetrack_catbench)"
    )
    p.set_defaults(func=lm_eval_tasks)
    p = benches.add_parser(
        "lm-eval",
        help="write the tasks, then run lm_eval with the other arguments and --include_path",
    )
    p.add_argument("--out", default=None, help="task folder (default as for lm-eval-tasks)")
    p.add_argument("--questions", default=None, help="CaT-Bench question file")
    p.set_defaults(func=lm_eval, passes_through=True)
    p = benches.add_parser(
        "rerank", help="greedy against the best of k samples by the domain's answer-free score"
    )
    p.add_argument("--model", required=True, help="HF model id or local path")
    p.add_argument("--adapter", default=None, help="a PEFT LoRA adapter folder")
    p.add_argument("--output", required=True, help="folder for summary.json and samples.jsonl")
    p.add_argument("--batch-size", type=int, default=16, help="greedy prompts per generate call")
    p.add_argument("--device", default="auto")
    p.add_argument("--dtype", choices=DTYPES, default="auto", help=DTYPE_HELP)
    add_arguments(p, RerankOptions)
    p.set_defaults(func=rerank)
    p = benches.add_parser("report", help="Markdown report and plots of run folders")
    p.add_argument("dirs", nargs="+", help="run folders, or a training run's output folder")
    p.add_argument("--out", default=None, help="report folder (default: the first DIR)")
    p.add_argument(
        "--markdown",
        action="store_true",
        help="also print the report's Markdown (its tables and text, not the plots) to stdout",
    )
    p.set_defaults(func=report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args, passed = parser.parse_known_args(argv)
    if passed and not getattr(args, "passes_through", False):
        parser.error(f"unrecognized arguments: {' '.join(passed)}")
    args.passed = passed
    exit_on_signals()
    try:
        return args.func(args)
    except (ConfigError, DataError, metbench.TargetError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyError as exc:
        where = getattr(args, "file", None) or getattr(args, "output", "input")
        print(f"error: {where}: a row lacks the field {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
