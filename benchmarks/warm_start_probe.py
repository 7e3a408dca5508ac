"""Screen warm-start recipes fast: the warm start's own rows and model, trained by a plain
torch loop, printing each domain's exact-trace accuracy on the warm start's check tasks.

A recipe's plateau (how many steps before a lookup is learned, whether a domain that joins
later knocks an earlier one off it) shows at a fraction of the run's cost: no evals, no
generation, no GRPO. The rows, the initialisation, AdamW (TrainingArguments' defaults:
no weight decay, gradient norm clipped at 1), the learning rate and its schedule are the
warm start's; the check is teacher-forced, and a trace whose every token is the argmax
given the oracle prefix is exactly the trace greedy decoding writes, so the figure is the
share of check tasks written exactly (stricter than the stop rule's answer accuracy).
Run (a config, with the same dotted overrides as learning_per_cpu.py):
  python benchmarks/warm_start_probe.py --config configs/quickstart.yaml --every 100 \
      --set 'data.tasks=[{domain: shell}, {domain: procedure, from_step: 1000}]' \
      --set warm_start.steps=1800
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def recipe_model(config: str, sets: list[str], seed: int | None):
    """The recipe's config with its base model (float32) and tokenizer, built as the run
    builds them, in a folder removed afterwards."""
    import torch
    from learning_per_cpu import load_recipe
    from transformers import AutoModelForCausalLM, AutoTokenizer

    from train.main import prepare_base_model

    with tempfile.TemporaryDirectory() as tmp:
        cfg = load_recipe(config, sets, tmp, seed)
        base = prepare_base_model(cfg, Path(tmp), is_main=True)
        tokenizer = AutoTokenizer.from_pretrained(base)
        model = AutoModelForCausalLM.from_pretrained(base, dtype=torch.float32)
    return cfg, tokenizer, model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True)
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    parser.add_argument("--every", type=int, default=None, help="default: check_every")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument(
        "--lengths",
        type=int,
        nargs="+",
        default=None,
        help="check at these action counts too (default: the warm start's check_actions)",
    )
    args = parser.parse_args()

    from train.stages import check_tasks, task_pool, warm_start_rows
    from train.torch_loop import exact_share, trainer

    cpu0, wall0 = time.process_time(), time.time()
    cfg, tokenizer, model = recipe_model(args.config, args.set, args.seed)
    built = {"cpu_min": round((time.process_time() - cpu0) / 60, 2)}
    print(json.dumps({"base_model": built | {"wall_min": round((time.time() - wall0) / 60, 2)}}))
    w = cfg.warm_start
    options = w.options
    batch = options["per_device_train_batch_size"]
    pool = task_pool(cfg)  # the run's pool (held-out inputs excluded), so the rows are the run's
    rows = warm_start_rows(cfg, pool)
    checks = {}
    for n in args.lengths or [cfg.warm_start.check_actions]:
        tasks = check_tasks(replace(cfg, warm_start=replace(cfg.warm_start, check_actions=n)), pool)
        checks[n] = ([pool.sft_row(t) for t in tasks], [t["domain"] for t in tasks])

    train_step, scheduler = trainer(model, tokenizer, options, w.steps)
    every = args.every or w.check_every
    cpu0, wall0 = time.process_time(), time.time()
    for step in range(w.steps):
        loss = train_step(rows[step * batch : (step + 1) * batch])
        if (step + 1) % every == 0:
            point = {
                "step": step + 1,
                "lr": round(scheduler.get_last_lr()[0], 6),
                "loss": round(loss, 4),
                "exact": {
                    n: exact_share(model, tokenizer, check_rows, names)
                    for n, (check_rows, names) in checks.items()
                },
                "cpu_min": round((time.process_time() - cpu0) / 60, 2),
                "wall_min": round((time.time() - wall0) / 60, 2),
            }
            print(json.dumps(point), flush=True)


if __name__ == "__main__":
    main()
