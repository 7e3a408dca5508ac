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


def encode(tokenizer, rows: list[dict]):
    """Left-aligned prompt + completion + EOS ids, labels on the completion only."""
    import torch

    ids, labels = [], []
    for row in rows:
        prompt = tokenizer(row["prompt"])["input_ids"]
        completion = tokenizer(row["completion"])["input_ids"] + [tokenizer.eos_token_id]
        ids.append(prompt + completion)
        labels.append([-100] * len(prompt) + completion)
    width = max(map(len, ids))
    x = torch.full((len(ids), width), tokenizer.pad_token_id)
    y = torch.full((len(ids), width), -100)
    mask = torch.zeros((len(ids), width), dtype=torch.long)
    for i, (a, b) in enumerate(zip(ids, labels, strict=True)):
        x[i, : len(a)], y[i, : len(b)], mask[i, : len(a)] = torch.tensor(a), torch.tensor(b), 1
    return x, y, mask


def teacher_forced(model, tokenizer, rows: list[dict]):
    """Per row, whether each token is the argmax given the oracle prefix (True where nothing
    is scored), and the tokens it predicts, in the same positions."""
    import torch

    model.eval()
    try:
        with torch.no_grad():
            for i in range(0, len(rows), 64):
                x, y, mask = encode(tokenizer, rows[i : i + 64])
                pred = model(input_ids=x, attention_mask=mask).logits[:, :-1].argmax(-1)
                target = y[:, 1:]
                yield from zip((pred == target) | (target == -100), x[:, 1:], strict=True)
    finally:
        model.train()


def exact_share(model, tokenizer, rows: list[dict], domains: list[str]) -> dict[str, float]:
    """Per domain, the share of rows whose whole completion is the teacher-forced argmax."""
    right: dict[str, list[bool]] = {}
    for domain, (ok, _) in zip(domains, teacher_forced(model, tokenizer, rows), strict=True):
        right.setdefault(domain, []).append(bool(ok.all()))
    return {d: round(sum(v) / len(v), 3) for d, v in sorted(right.items())}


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


def trainer(model, tokenizer, options: dict, steps: int):
    """The warm start's optimizer and schedule over `steps`: a function that trains one step
    on a batch of rows and returns its loss, and the scheduler."""
    import torch
    from transformers import get_scheduler

    optimizer = torch.optim.AdamW(model.parameters(), lr=options["learning_rate"], weight_decay=0)
    scheduler = get_scheduler(
        options["lr_scheduler_type"],
        optimizer,
        num_warmup_steps=options["warmup_steps"],
        num_training_steps=steps,
        scheduler_specific_kwargs=options.get("lr_scheduler_kwargs") or {},
    )

    def step(rows: list[dict]) -> float:
        x, y, mask = encode(tokenizer, rows)
        loss = model(input_ids=x, attention_mask=mask, labels=y).loss
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        optimizer.step()
        scheduler.step()
        optimizer.zero_grad()
        return loss.item()

    return step, scheduler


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

    cfg, tokenizer, model = recipe_model(args.config, args.set, args.seed)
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
