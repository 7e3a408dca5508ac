"""`python -m evals {metbench,catbench} score FILE.jsonl`: rescore saved responses."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from data_gen.cli import OneLineParser
from data_gen.config import ConfigError
from data_gen.records import DataError, read_records, write_records
from rewards import catbench, metbench


def _last_per_example(rows) -> list[dict]:
    latest: dict[str, dict] = {}
    for row in rows:
        latest[row["example_id"]] = row
    return list(latest.values())


def metbench_score(args: argparse.Namespace) -> int:
    rows = _last_per_example(read_records(args.file))
    print(json.dumps(metbench.summarize(rows), indent=2))
    return 0


def catbench_score(args: argparse.Namespace) -> int:
    rows = list(read_records(args.file))
    print(json.dumps(catbench.score_responses(rows, args.setting), indent=2))
    return 0


def catbench_reference(args: argparse.Namespace) -> int:
    from evals.catbench_reference import reference_rows

    questions = list(read_records(args.questions))
    count = write_records(reference_rows(questions, args.model_dir), args.out)
    print(f"wrote {count} answer rows to {args.out}", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="python -m evals", description=__doc__)
    benches = parser.add_subparsers(dest="bench", required=True, parser_class=OneLineParser)

    met = benches.add_parser("metbench", help="MET-Bench").add_subparsers(
        dest="command", required=True, parser_class=OneLineParser
    )
    p = met.add_parser("score", help="rescore a <domain>-<modality>.jsonl of responses")
    p.add_argument("file")
    p.set_defaults(func=metbench_score)

    cat = benches.add_parser("catbench", help="CaT-Bench").add_subparsers(
        dest="command", required=True, parser_class=OneLineParser
    )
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
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, DataError, metbench.TargetError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyError as exc:
        print(f"error: {args.file}: a row lacks the field {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
