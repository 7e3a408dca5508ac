"""Held-out accuracy and eval time of one model in float32 and in bfloat16, side by side.

Runs `python -m evals metbench run` on the same held-out examples once per dtype (bfloat16
generates with the static KV cache, as `auto` does on a CPU that computes it natively), then
prints each task's accuracy in both, bfloat16 against float32 by the paired test, and the
wall time of each eval. The answer to "does bfloat16 cost accuracy?" for a model you train.
Run: python benchmarks/precision_accuracy.py --model runs/smollm2-135m/warm-start \\
         --domains shell minecraft --actions 10 --limit 120 --max-tokens 170 --out OUT
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

COMPARED = ("float32", "bfloat16")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", required=True)
    parser.add_argument("--adapter", default=None)
    parser.add_argument("--domains", nargs="+", default=["shell"])
    parser.add_argument("--actions", nargs="+", default=["10"])
    parser.add_argument("--limit", type=int, default=120)
    parser.add_argument("--max-tokens", type=int, default=170)
    parser.add_argument("--batch-size", type=int, default=50)
    parser.add_argument("--prompt", default="training", help="as `evals metbench run --prompt`")
    parser.add_argument("--out", required=True, help="a new folder: one eval folder per dtype")
    args = parser.parse_args()

    from evals.cli import main as evals_main
    from evals.paired import cell, compare_evals

    seconds = {}
    for dtype in COMPARED:
        command = ["metbench", "run", "--model", args.model, "--domains", *args.domains]
        command += ["--actions", *args.actions, "--limit", str(args.limit), "--dtype", dtype]
        command += ["--max-tokens", str(args.max_tokens), "--batch-size", str(args.batch_size)]
        command += ["--prompt", args.prompt]
        command += ["--output", str(Path(args.out) / dtype)]
        if args.adapter:
            command += ["--adapter", args.adapter]
        start = time.perf_counter()
        if evals_main(command) != 0:
            raise SystemExit(f"the {dtype} eval failed")
        seconds[dtype] = time.perf_counter() - start
    folders = {d: Path(args.out) / d for d in COMPARED}
    summaries = {d: json.loads((folders[d] / "summary.json").read_text()) for d in COMPARED}
    print(f"model {args.model}: eval wall time", end="")
    print("".join(f", {d} {seconds[d]:.0f} s" for d in COMPARED), end="")
    print(f" ({seconds['float32'] / seconds['bfloat16']:.2f}x)")
    for key in summaries["float32"]:
        if "accuracy" not in summaries["float32"][key]:
            continue
        accuracy = "  ".join(f"{d} {summaries[d][key]['accuracy']:.3f}" for d in COMPARED)
        verdict = cell(compare_evals(folders["bfloat16"], folders["float32"], key))
        print(f"{key}: {accuracy}; bfloat16 vs float32 {verdict}")


if __name__ == "__main__":
    main()
