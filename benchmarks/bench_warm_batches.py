"""Seconds per warm-start step with mixed batches against one domain per batch
(`warm_start.one_domain_batches`), side by side in one process, on the same model and mix.

A mixed batch pads every trace to the longest one in it, so shell traces (about 150 tokens
with their prompts under 300) train at the length of `procedure`'s or boxes' prompts. Each
arm trains a fresh embedded model from the same initialisation on the same task mix.
Run: python benchmarks/bench_warm_batches.py [--steps 60] [--domains shell procedure]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--domains", nargs="+", default=["shell", "procedure"])
    args = parser.parse_args()

    from step_times import StepTimes

    from common.config import from_dict
    from train import stages
    from train.config import TrainConfig
    from train.data import TaskPool
    from train.default_model import build_default_model

    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        base = build_default_model(Path(tmp) / "base", domains=args.domains)
        for one_domain in (False, True):
            cfg = from_dict(
                TrainConfig,
                {
                    "data": {"tasks": [{"domain": d} for d in args.domains], "records": 2000},
                    "warm_start": {
                        "steps": args.steps,
                        "actions": "1..10",
                        "one_domain_batches": one_domain,
                        "save_steps": 10_000,
                    },
                    "eval": {"domains": args.domains},
                },
            )
            out = Path(tmp) / f"one-domain-{one_domain}"
            cfg.output_dir = str(out)
            pool = TaskPool(cfg.data, stages.max_actions(cfg), set())
            timer = StepTimes()
            stages.warm_start(cfg, str(base), pool, out, False, callbacks=[timer])
            results[one_domain] = timer
    mixed, grouped = results[False], results[True]
    print(f"{'batches':<18}{'steps':>6}{'s/step':>9}{'CPU s/step':>12}{'total s':>10}")
    for name, t in (("mixed", mixed), ("one domain each", grouped)):
        n = len(t.times)
        print(
            f"{name:<18}{n:>6}{sum(t.times) / n:>9.2f}{sum(t.cpu) / n:>12.2f}{sum(t.times):>10.1f}"
        )
    print(
        f"speed-up: {sum(mixed.times) / sum(grouped.times):.2f}x wall, "
        f"{sum(mixed.cpu) / sum(grouped.cpu):.2f}x CPU"
    )


if __name__ == "__main__":
    main()
