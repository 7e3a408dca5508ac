"""Training-step overhead of TRL against plain PyTorch, on the same model and batch.

1. SFT: TRL SFTTrainer steps vs a plain loop (forward, backward, AdamW) over the same
   tokenised prompt+trace batches.
2. GRPO: TRL GRPOTrainer steps (LoRA) vs plain `generate` of the same number of completions
   plus one forward/backward/AdamW over them, on the same LoRA model.
Each pair runs side by side in one process; the ratios are what to read (target: each <= 2x
on the embedded default; GRPO <= 1.3x on SmolLM2). `--model` takes any name the trainer takes
(smollm2-135m-instruct, gguf:PATH, a path); `--min-new-tokens` makes both sides generate the
same number of tokens.
3. `--dtypes float32 auto`: the TRL steps again for each model dtype as the trainer sets it
   up (`evals.precision`: bfloat16 weights for GRPO, autocast for the full-parameter SFT, the
   static KV cache), each step's speed-up over the first printed beside it (target on
   SmolLM2: >= 2x for both). `--skip-plain` leaves out the plain loops.
4. `--merged-generation`: each dtype's GRPO step again with rollouts from a merged copy of
   the policy (`grpo.merged_generation`), its speed-up over the first dtype beside it.
Run: python benchmarks/bench_train.py [--steps 20] [--batch 32]
     python benchmarks/bench_train.py --model smollm2-135m-instruct --skip-sft --steps 5 \
         --batch 8 --actions 3 --completion-length 64 --min-new-tokens 64
     python benchmarks/bench_train.py --model smollm2-135m-instruct --skip-plain --steps 5 \
         --batch 8 --actions 10 --completion-length 160 --min-new-tokens 160 \
         --dtypes float32 auto --merged-generation
"""

from __future__ import annotations

import argparse
import random
import tempfile
import time
from pathlib import Path

import torch

from evals.precision import DTYPES, choose, generation_options, hidden_size, torch_dtype
from train.merged_generation import generate_from_merged_copy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--batch", type=int, default=32, help="SFT sequences / GRPO completions")
    parser.add_argument("--generations", type=int, default=8)
    parser.add_argument("--actions", type=int, default=10)
    parser.add_argument("--model", default="embedded")
    parser.add_argument("--skip-sft", action="store_true")
    parser.add_argument("--completion-length", type=int, default=150)
    parser.add_argument("--min-new-tokens", type=int, default=0)
    parser.add_argument("--dtypes", nargs="+", choices=DTYPES, default=["float32"])
    parser.add_argument("--skip-plain", action="store_true")
    parser.add_argument(
        "--merged-generation",
        action="store_true",
        help="each dtype's GRPO step again, rollouts from a merged copy (grpo.merged_generation)",
    )
    args = parser.parse_args()

    from datasets import Dataset
    from peft import LoraConfig, get_peft_model
    from transformers import AutoConfig, AutoModelForCausalLM, AutoTokenizer, TrainerCallback
    from trl import GRPOConfig, GRPOTrainer, SFTConfig, SFTTrainer

    from data_gen.domain import get_domain, scorer_for
    from data_gen.domains.shell import DOMAIN as SHELL
    from data_gen.domains.shell import ShellConfig
    from evals.models import resolve_model
    from rewards.functions import REWARDS, reward_func
    from train.default_model import build_default_model

    shell = get_domain("shell")
    REWARD_FUNCS = {name: reward_func(name, scorer_for) for name in REWARDS}

    tmp = Path(tempfile.mkdtemp())
    if args.model == "embedded":
        model_dir = str(build_default_model(tmp / "model", None, ["shell", "chess"]))
    else:
        model_dir = resolve_model(args.model)
    tok = AutoTokenizer.from_pretrained(model_dir)
    if tok.pad_token is None:
        tok.pad_token = tok.eos_token
    length = {"min_new_tokens": args.min_new_tokens} if args.min_new_tokens else {}
    tasks = [
        get_domain("shell").cut(r, args.actions)
        for r in SHELL.generate(ShellConfig(actions=args.actions), "train", 0, 4096)
    ]
    rows = [
        {
            "prompt": shell.training_prompt(t),
            "completion": get_domain("shell").write_trace(t),
        }
        for t in tasks
    ]

    class Timer(TrainerCallback):
        def __init__(self):
            self.times = []

        def on_step_begin(self, *a, **k):
            self.start = time.perf_counter()

        def on_step_end(self, *a, **k):
            self.times.append(time.perf_counter() - self.start)

    def median(xs):
        xs = sorted(xs[2:]) or sorted(xs)  # drop warm-up steps
        return xs[len(xs) // 2]

    device = "cuda" if torch.cuda.is_available() else "cpu"
    width = hidden_size(AutoConfig.from_pretrained(model_dir))
    common = dict(
        use_cpu=device == "cpu",
        report_to=[],
        logging_steps=1000,
        save_strategy="no",
        disable_tqdm=True,
        gradient_checkpointing=False,
        dataloader_num_workers=0,
    )

    def trl_sft(dtype: str) -> float:
        """Full-parameter SFT: float32 weights, bfloat16 autocast where the dtype says so."""
        timer = Timer()
        sft = SFTTrainer(
            model=model_dir,
            processing_class=tok,
            train_dataset=Dataset.from_list(rows),
            args=SFTConfig(
                output_dir=str(tmp / f"sft-{dtype}"),
                max_steps=args.steps,
                per_device_train_batch_size=args.batch,
                learning_rate=1e-3,
                max_length=None,
                model_init_kwargs={"dtype": torch.float32},
                bf16=dtype == "bfloat16",
                **common,
            ),
            callbacks=[timer],
        )
        sft.train()
        return median(timer.times)

    lora = LoraConfig(r=16, lora_alpha=32, target_modules="all-linear", task_type="CAUSAL_LM")

    def trl_grpo(dtype: str, merged: bool = False) -> float:
        """LoRA GRPO: the base model in `dtype`, the adapters in float32; rollouts from a
        merged copy where `merged`."""
        timer = Timer()
        generation = {**generation_options(device, dtype), **length}
        grpo = GRPOTrainer(
            model=model_dir,
            processing_class=tok,
            peft_config=lora,
            reward_funcs=[REWARD_FUNCS["correctness"], REWARD_FUNCS["trace"]],
            train_dataset=Dataset.from_list(prompts),
            args=GRPOConfig(
                output_dir=str(tmp / f"grpo-{dtype}"),
                max_steps=args.steps,
                per_device_train_batch_size=args.batch,
                num_generations=args.generations,
                max_completion_length=args.completion_length,
                generation_kwargs=generation or None,
                learning_rate=3e-4,
                model_init_kwargs={"dtype": torch_dtype(dtype)},
                bf16=dtype == "bfloat16",
                **common,
            ),
            callbacks=[timer],
        )
        if merged:
            generate_from_merged_copy(grpo.model)
        grpo.train()
        return median(timer.times)

    prompts = [
        {
            "prompt": shell.training_prompt(t),
            "domain": "shell",
            "target": str(t["target"]),
            "actions": t["actions"],
            "states": t["states"],
        }
        for t in tasks
    ]

    def plain_sft_step(rng: random.Random) -> float:
        model = AutoModelForCausalLM.from_pretrained(model_dir)
        opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
        plain = []
        for _ in range(args.steps):
            batch = rng.sample(rows, args.batch)
            prompt_ids = [tok(r["prompt"])["input_ids"] for r in batch]
            full = [
                p + tok(r["completion"])["input_ids"] + [tok.eos_token_id]
                for p, r in zip(prompt_ids, batch, strict=True)
            ]
            width = max(map(len, full))
            ids = torch.tensor([f + [tok.pad_token_id] * (width - len(f)) for f in full])
            labels = torch.tensor(
                [
                    [-100] * len(p) + f[len(p) :] + [-100] * (width - len(f))
                    for p, f in zip(prompt_ids, full, strict=True)
                ]
            )
            start = time.perf_counter()
            model(input_ids=ids, labels=labels).loss.backward()
            opt.step()
            opt.zero_grad()
            plain.append(time.perf_counter() - start)
        return median(plain)

    def plain_grpo_step(rng: random.Random) -> float:
        policy = get_peft_model(AutoModelForCausalLM.from_pretrained(model_dir), lora)
        opt = torch.optim.AdamW([p for p in policy.parameters() if p.requires_grad], lr=3e-4)
        tok.padding_side = "left"
        plain = []
        for _ in range(args.steps):
            group = rng.sample(prompts, args.batch // args.generations)
            texts = [p["prompt"] for p in group for _ in range(args.generations)]
            enc = tok(texts, return_tensors="pt", padding=True)
            start = time.perf_counter()
            with torch.no_grad():
                out = policy.generate(
                    **enc,
                    do_sample=True,
                    max_new_tokens=args.completion_length,
                    pad_token_id=tok.pad_token_id,
                    **length,
                )
            mask = (out != tok.pad_token_id).long()
            logits = policy(input_ids=out, attention_mask=mask).logits[:, :-1]
            logp = torch.log_softmax(logits, -1).gather(-1, out[:, 1:, None]).squeeze(-1)
            advantage = torch.randn(out.shape[0], 1)  # any per-completion weights: same cost
            loss = -(advantage * logp * mask[:, 1:]).sum() / mask.sum()
            loss.backward()
            opt.step()
            opt.zero_grad()
            plain.append(time.perf_counter() - start)
        return median(plain)

    precisions = [choose(d, device, width) for d in args.dtypes]
    steps = {}
    merged_steps = {}
    for p in precisions:
        sft_s = None if args.skip_sft else trl_sft(p.dtype)
        steps[p.dtype] = (sft_s, trl_grpo(p.dtype))
        if args.merged_generation:
            merged_steps[p.dtype] = trl_grpo(p.dtype, merged=True)
    rng = random.Random(0)
    plain_sft = None if args.skip_sft or args.skip_plain else plain_sft_step(rng)
    plain_grpo = None if args.skip_plain else plain_grpo_step(rng)

    print(
        f"model: {args.model} (hidden size {width}), {torch.get_num_threads()} threads, "
        f"median of {args.steps} steps"
    )
    first = precisions[0].dtype
    for p in precisions:
        sft_s, grpo_s = steps[p.dtype]
        line = f"{p.dtype:>8} ({p.why}):"
        if sft_s is not None:
            line += f" SFT step {sft_s:.3f} s ({steps[first][0] / sft_s:.2f}x {first});"
        line += f" GRPO step {grpo_s:.3f} s ({steps[first][1] / grpo_s:.2f}x {first})"
        if p.dtype in merged_steps:
            merged_s = merged_steps[p.dtype]
            line += (
                f"; GRPO step, merged generation {merged_s:.3f} s "
                f"({steps[first][1] / merged_s:.2f}x {first})"
            )
        print(line)
    trl_sft_s, trl_grpo_s = steps[first]
    if plain_sft is not None:
        print(
            f"SFT  step ({first}): TRL {trl_sft_s:.3f} s   plain loop {plain_sft:.3f} s   "
            f"ratio {trl_sft_s / plain_sft:.2f}x  (target <= 2x)"
        )
    if plain_grpo is not None:
        print(
            f"GRPO step ({first}): TRL {trl_grpo_s:.3f} s   generate+fwd/bwd {plain_grpo:.3f} s"
            f"   ratio {trl_grpo_s / plain_grpo:.2f}x  (target <= 2x)"
        )


if __name__ == "__main__":
    main()
