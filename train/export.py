"""Training rows for TRL's own scripts: `python -m train.export --config C --n N --out DIR`
writes `DIR/train.jsonl`, one row per task, the first N rows of the GRPO prompt stream
`python -m train` draws (the same function gives both: domains and weights, `grpo.actions`
or the curriculum's first level, the GRPO seed, one-domain generation batches; held-out test
inputs never appear). The columns are what the project's reward functions read (`prompt`, `domain`,
`target`, `meta`) and the oracle trace (`completion`), so `load_dataset(DIR)` feeds both

  trl sft  --model_name_or_path M --dataset_name DIR ...                   (a warm start)
  trl grpo --config configs/trl/grpo-shell.yaml --model_name_or_path M   (rewards by path)

with the rewards named by dotted path (`train.trl_rewards.correctness`, ...).
"""

from __future__ import annotations

import itertools
import sys
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from common.cli import OneLineParser
from common.config import check_range, seed_option
from common.errors import ConfigError, DataError
from common.files import check_owned, own_folder
from train.config import TrainConfig, load_config

FILE = "train.jsonl"  # `load_dataset(DIR)` reads it as the split "train"


def export(cfg: TrainConfig, n: int, out: str | Path, chat: bool = False) -> Path:
    """Write n GRPO rows of a config (with their oracle traces) to OUT/train.jsonl."""
    from data_gen.domain import get_domain
    from data_gen.records import MAX_ROWS, write_records
    from train.curriculum import Curriculum
    from train.data import stream
    from train.stages import grpo_stream_options, task_pool

    check_range("--n", n, 1, MAX_ROWS)
    check_owned(out)  # before the pool is built; claimed when the rows are written
    if "image" in cfg.data.modalities:
        raise ConfigError("export writes text prompts; train on images with python -m train")
    pool = task_pool(cfg, chat)
    curriculum = Curriculum(cfg.curriculum) if cfg.curriculum.enabled else None
    options = grpo_stream_options(cfg, pool, curriculum)
    tasks = itertools.islice(stream(**options, tasks=True), n)
    path = own_folder(out) / FILE  # never a folder (or a train.jsonl) of the user's

    def rows():
        for task in tqdm(tasks, total=n, desc="export", unit="row", disable=None):
            row = pool.grpo_row(task)
            trace = get_domain(task["domain"]).write_trace(task)
            row["completion"] = [{"role": "assistant", "content": trace}] if chat else trace
            yield row

    write_records(rows(), path)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m train.export", description=__doc__)
    parser.add_argument("--config", required=True, help="a YAML file under configs/")
    parser.add_argument("--n", type=int, required=True, help="number of rows")
    parser.add_argument("--out", required=True, help="output folder (holds train.jsonl)")
    parser.add_argument(
        "--seed",
        type=seed_option,
        default=None,
        help="overrides the training seeds, as python -m train's",
    )
    parser.add_argument(
        "--chat", action="store_true", help="prompts and completions as chat messages"
    )
    args = parser.parse_args(argv)
    try:
        cfg = load_config(args.config)
        if args.seed is not None:
            from train.main import override

            cfg = override(cfg, None, None, args.seed)
        path = export(cfg, args.n, args.out, args.chat)
    except (ConfigError, DataError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.n} rows to {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
