"""Greedy generation with a KV cache against the floor this machine allows.

Measures the machine first: float32 and bfloat16 matmul throughput (GFLOP/s) and memory read
bandwidth (GB/s, a sum over a tensor far larger than the caches). The floor of one decode
step is the weight bytes read once over the bandwidth, or the step's matmul FLOPs
(2 x parameters x batch) over the throughput, whichever is larger; the floor of the prefill
is 2 x parameters x prompt tokens over the throughput. The float32 floor is the one the
target is read against; each dtype's own floor is printed beside it. Then times prefill and
decode of the same prompts (MET-Bench shell prompts under the model's chat template, a fixed
number of new tokens) for each `--dtypes` entry as the evals and GRPO generate with it
(`evals.precision`: `auto` is bfloat16 with a static KV cache on a CPU that computes
bfloat16 natively), today's float32 path first. `--profile` prints the operators that take
the decode time; `--lora` times each dtype again under GRPO's LoRA adapters and with
the rollouts from a merged copy (`grpo.merged_generation`), the adapters' cost per step.
Target (SmolLM2-135M on 2 CPU cores): a decode step within 2x of the float32 floor.
Run: python benchmarks/bench_decode.py [--model smollm2-135m-instruct] [--batch 16 64] [--lora]
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from typing import Any

import torch
from timing import best_of

from evals.precision import DTYPES, choose, generation_options, hidden_size, torch_dtype


def machine() -> tuple[dict[torch.dtype, float], float]:
    """Matmul GFLOP/s per dtype (float32, bfloat16) and memory read GB/s."""
    flops = {}
    for dtype in (torch.float32, torch.bfloat16):
        a, b = torch.randn(2048, 2048, dtype=dtype), torch.randn(2048, 2048, dtype=dtype)
        flops[dtype] = 2 * 2048**3 / best_of(lambda a=a, b=b: torch.mm(a, b), 5, warmup=True) / 1e9
    big = torch.ones(128 * 2**20)  # 512 MiB
    read = big.numel() * 4 / best_of(big.sum, 5, warmup=True) / 1e9
    return flops, read


def variants(model: Any, lora: bool) -> Iterator[tuple[str, Any]]:
    """The model as loaded; with `lora`, the same under LoRA adapters as GRPO trains them
    (r16 on every linear layer, float32, B moved off zero) and then with its rollouts routed
    through a merged copy (`grpo.merged_generation`)."""
    yield "as loaded", model
    if not lora:
        return
    from peft import LoraConfig, get_peft_model

    from train.merged_generation import generate_from_merged_copy

    config = LoraConfig(r=16, lora_alpha=32, target_modules="all-linear", task_type="CAUSAL_LM")
    policy = get_peft_model(model, config)  # wraps `model` in place: it comes last
    with torch.no_grad():
        for name, p in policy.named_parameters():
            if "lora_" in name:
                p.data = p.data.float()
                if "lora_B" in name:
                    p.normal_(0, 0.02)
    yield "LoRA adapters (PEFT)", policy
    generate_from_merged_copy(policy)
    yield "LoRA adapters, rollouts from the merged copy", policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", default="smollm2-135m-instruct")
    parser.add_argument("--batch", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--new-tokens", type=int, default=64)
    parser.add_argument("--dtypes", nargs="+", choices=DTYPES, default=["float32", "auto"])
    parser.add_argument("--profile", action="store_true")
    parser.add_argument(
        "--lora", action="store_true", help="also under LoRA adapters and from a merged copy"
    )
    args = parser.parse_args()

    from transformers import AutoConfig, AutoModelForCausalLM, AutoTokenizer

    from data_gen.domain import get_domain, task_messages
    from data_gen.domains.shell import DOMAIN as SHELL
    from data_gen.domains.shell import ShellConfig
    from data_gen.tasks import select_examples
    from evals.backends import chat_text
    from evals.models import resolve_model

    path = resolve_model(args.model)
    tok = AutoTokenizer.from_pretrained(path)
    tok.padding_side = "left"
    shell = get_domain("shell")
    examples = select_examples(SHELL.generate(ShellConfig(), "test", 0, 400), "shell", 64, 10)
    texts = [chat_text(tok, task_messages(e, shell, "text", "zero-shot")) for e in examples]
    flops, read = machine()
    print(
        f"machine: {torch.get_num_threads()} threads, matmul float32 "
        f"{flops[torch.float32]:.0f} GFLOP/s, bfloat16 {flops[torch.bfloat16]:.0f} GFLOP/s, "
        f"memory read {read:.1f} GB/s"
    )
    width = hidden_size(AutoConfig.from_pretrained(path))
    first: dict[int, float] = {}  # batch -> the first dtype's decode step
    for requested in args.dtypes:
        precision = choose(requested, "cpu", width)
        dtype = torch_dtype(precision.dtype)
        model = AutoModelForCausalLM.from_pretrained(path, dtype=dtype).eval()
        options = generation_options("cpu", precision.dtype)
        params = sum(p.numel() for p in model.parameters())
        weight_bytes = sum(p.numel() * p.element_size() for p in model.parameters())
        print(
            f"{args.model} in {precision.dtype} ({precision.why}; {params / 1e6:.1f}M "
            f"parameters, {weight_bytes / 1e6:.0f} MB), generate options {options or 'none'}"
        )
        for label, generator in variants(model, args.lora):
            print(f" {label}:")
            for batch in args.batch:
                enc = tok(texts[:batch], return_tensors="pt", padding=True)
                prompt_tokens = int(enc["attention_mask"].sum())

                def run(new: int, enc=enc, generator=generator, options=options) -> None:
                    with torch.inference_mode():
                        generator.generate(
                            **enc,
                            max_new_tokens=new,
                            min_new_tokens=new,
                            do_sample=False,
                            pad_token_id=tok.pad_token_id,
                            **options,
                        )

                prefill = best_of(lambda: run(1), 3, warmup=True)
                total = best_of(lambda: run(args.new_tokens), 2, warmup=True)
                decode = (total - prefill) / (args.new_tokens - 1)
                first.setdefault(batch, decode)

                step_flops = 2 * params * batch / 1e9
                fp32_floor = max(params * 4 / read / 1e9, step_flops / flops[torch.float32])
                own = flops.get(dtype, flops[torch.float32])
                own_floor = max(weight_bytes / read / 1e9, step_flops / own)
                print(
                    f"  batch {batch:3d}: prefill {prompt_tokens} tokens {prefill:.2f} s; decode "
                    f"{batch / decode:.0f} tokens/s, {decode * 1e3:.0f} ms/step = "
                    f"{decode / fp32_floor:.1f}x the float32 floor {fp32_floor * 1e3:.0f} ms "
                    f"(target <= 2x), {decode / own_floor:.1f}x its own {own_floor * 1e3:.0f} ms; "
                    f"{first[batch] / decode:.2f}x faster than {args.dtypes[0]}"
                )
        if args.profile:
            from torch.profiler import ProfilerActivity, profile

            enc = tok(texts[: args.batch[-1]], return_tensors="pt", padding=True)
            with profile(activities=[ProfilerActivity.CPU]) as prof, torch.inference_mode():
                model.generate(**enc, max_new_tokens=16, min_new_tokens=16, do_sample=False)
            print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=12))


if __name__ == "__main__":
    main()
