"""CLI commands for Minecraft logs and procedure graphs (registered by `data_gen.cli`)."""

from __future__ import annotations

import argparse
import json
import random
import sys
from collections.abc import Iterator
from pathlib import Path

from tqdm import tqdm

from data_gen import procedures
from data_gen.config import ConfigError
from data_gen.minecraft import formats, mclog, questions
from data_gen.minecraft.sim import GOALS
from data_gen.records import DataError, atomic_path, read_records, write_records

GOAL_CHOICES = (*GOALS, "diamond")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--n", type=int, required=True, help="number of episodes / rows")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--goal", choices=GOAL_CHOICES, default=None, help="default: one per episode")
    p.add_argument("--noise", type=float, default=0.15, help="share of exploratory actions")


def add_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("minecraft-logs", help="simulated episodes as logs")
    _common(p)
    p.add_argument("--split", choices=("train", "test"), default="train")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--format", choices=("mclog", "minerl", "vpt"), default="mclog")
    p.set_defaults(handler=_logs)

    p = sub.add_parser("minecraft-questions", help="questions over logs in any format")
    p.add_argument("--logs", required=True, help="a folder of mclog/VPT jsonl or MineRL streams")
    p.add_argument("--source", choices=("mclog", "minerl", "vpt"), default="mclog")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--skip-bad", action="store_true", help="skip and count corrupt episodes")
    p.add_argument("--out", required=True)
    p.set_defaults(handler=_questions)

    p = sub.add_parser("procedures", help="CaT-Bench questions from recipe flow graphs")
    p.add_argument("--erfgc", required=True, help="folder of .list/.flow files")
    p.add_argument("--out", required=True)
    p.add_argument("--balance", action="store_true", help="sample dependent pairs to match")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--check", help="CaT-Bench questions to compare labels with (erfgc_recipe)")
    p.set_defaults(handler=_procedures)

    p = sub.add_parser("crafting-deps", help="CaT-Bench questions from crafting plans")
    p.add_argument("--n", type=int, required=True, help="number of plans")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--goal", choices=GOAL_CHOICES, default=None, help="default: one per plan")
    p.add_argument("--out", required=True)
    p.set_defaults(handler=_crafting)


def _check_n(args: argparse.Namespace) -> None:
    if args.n < 1:
        raise ConfigError(f"--n must be at least 1, got {args.n}")
    if not 0.0 <= getattr(args, "noise", 0.0) <= 1.0:
        raise ConfigError(f"--noise must be in 0..1, got {args.noise}")


def _logs(args: argparse.Namespace) -> str:
    _check_n(args)
    # Written under a temporary name and renamed when complete: a killed run leaves nothing
    # that reads as a finished folder.
    with atomic_path(args.out, directory=True) as out:
        for j in tqdm(range(args.n), desc="episodes", unit="ep", disable=None):
            ep = questions.sim_episode(args.split, args.seed, j, args.goal, args.noise)
            name = ep.header["episode_id"]
            if args.format == "mclog":
                mclog.write_log(ep, out / f"{name}.jsonl")
            elif args.format == "vpt":
                formats.export_vpt(ep, out / f"{name}.jsonl")
            else:
                formats.export_minerl(ep, out / f"v4_{name}")
    return f"wrote {args.n} {args.format} episodes to {args.out}"


def load_any(path: Path, source: str) -> mclog.Episode:
    if source == "minerl":
        ep = formats.load_minerl(path)
    elif source == "vpt":
        ep = formats.load_vpt(path)
    else:
        ep = mclog.read_log(path)
    mclog.check(ep, str(path))
    return ep


def _episodes(args: argparse.Namespace) -> Iterator[mclog.Episode]:
    root = Path(args.logs)
    if not root.is_dir():
        raise DataError(f"{root}: no such folder")
    paths = (
        sorted(p for p in root.iterdir() if p.is_dir())
        if args.source == "minerl"
        else sorted(root.glob("*.jsonl"))
    )
    args.skipped = 0
    for path in tqdm(paths, desc="logs", unit="ep", disable=None):
        try:
            yield load_any(path, args.source)
        except DataError as exc:
            if not args.skip_bad:
                raise
            args.skipped += 1
            print(f"skipped: {exc}", file=sys.stderr)


def _questions(args: argparse.Namespace) -> str:
    rng = random.Random(args.seed)
    rows = (q for ep in _episodes(args) for q in questions.log_questions(ep, rng))
    count = write_records(rows, args.out, inputs=[args.logs])
    return f"wrote {count} questions to {args.out} ({args.skipped} bad episodes skipped)"


def _procedures(args: argparse.Namespace) -> str:
    dags = procedures.load_erfgc_dir(args.erfgc)
    rows = procedures.questions(dags, balance=args.balance, seed=args.seed)
    count = write_records(rows, args.out, inputs=[args.erfgc, args.check])
    flagged = sum(1 for d in dags if d.backward_edges)
    message = f"wrote {count} questions from {len(dags)} plans to {args.out}"
    message += f" ({flagged} plans have backward edges)"
    if args.check:
        report = procedures.compare_labels(dags, read_records(args.check))
        for item in report["disagreements"]:
            print(json.dumps(item), file=sys.stderr)
        message += f"; labels agree on {report['agree']}/{report['n']} ({report['rate']:.2%})"
    return message


def _crafting(args: argparse.Namespace) -> str:
    _check_n(args)
    dags = [
        questions.crafting_dag(questions.sim_episode("train", args.seed, j, args.goal, 0.0))
        for j in range(args.n)
    ]
    count = write_records(procedures.questions(dags), args.out)
    return f"wrote {count} questions from {args.n} crafting plans to {args.out}"
