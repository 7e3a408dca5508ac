"""`python -m data_gen COMMAND ...`: records for one split of a domain, Minecraft logs, and
questions over logs and procedure graphs."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from tqdm import tqdm

from common.cli import OneLineParser, exit_on_signals
from common.config import add_arguments, check_range, from_namespace, seed_option
from common.errors import ConfigError, DataError
from data_gen.domain import domains, get_domain
from data_gen.records import FORMATS, MAX_ROWS, infer_format, write_records


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="python -m data_gen", description=__doc__)
    sub = parser.add_subparsers(
        dest="domain", required=True, metavar="DOMAIN", parser_class=OneLineParser
    )
    for name, domain in domains().items():
        p = sub.add_parser(name, help=f"{name} records")
        p.add_argument("--split", choices=("train", "test"), required=True)
        p.add_argument("--n", type=int, required=True, help="number of records")
        p.add_argument("--seed", type=seed_option, default=0)
        p.add_argument("--out", required=True, help="output .jsonl, .parquet or folder")
        p.add_argument(
            "--format",
            choices=FORMATS,
            default=None,
            help="output format (default: from the --out suffix)",
        )
        add_arguments(p, domain.config_cls)
        p.set_defaults(handler=_records)
    for domain in domains().values():
        domain.add_commands(sub)
    return parser


def _records(args: argparse.Namespace) -> str:
    """Records of one split of a MET-Bench domain (chess, shell, minecraft)."""
    domain = get_domain(args.domain)
    check_range("--n", args.n, 1, MAX_ROWS)
    config = from_namespace(domain.config_cls, args)
    infer_format(args.out, args.format)
    records = domain.generate(config, args.split, args.seed, args.n)
    progress = tqdm(
        records, total=args.n, desc=f"{args.domain}/{args.split}", unit="rec", disable=None
    )
    count = write_records(progress, args.out, args.format, inputs=domain.input_paths(config))
    return f"wrote {count} {args.domain} records to {args.out}"


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; bad input is a one-line error with exit code 2."""
    args = build_parser().parse_args(argv)
    exit_on_signals()
    try:
        message = args.handler(args)
    except (ConfigError, DataError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {exc.filename or args.out}: {exc.strerror}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: no output written", file=sys.stderr)
        return 130
    print(message, file=sys.stderr)
    return 0
