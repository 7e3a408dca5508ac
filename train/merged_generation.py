"""GRPO rollouts from a plain copy of the policy whose linear weights hold base + LoRA.

Without vLLM, TRL generates through the PEFT model, whose LoRA wrappers add several small
operators to every linear layer of every decode step: SmolLM2-135M in bfloat16 with a static
cache decodes a batch of 32 in 202 ms a step under adapters and 106 ms from the copy
(`benchmarks/bench_decode.py --lora`). The copy is merged again from the live adapters
before each `generate` (one small matmul per layer), so rollouts sample from the policy being
trained; the loss passes still run through PEFT.
"""

from __future__ import annotations

from typing import Any


def generate_from_merged_copy(policy: Any) -> Any:
    """Route `policy.generate` (a PEFT LoRA model) through a merged plain copy; returns it."""
    import torch
    from peft.tuners.lora import LoraLayer
    from transformers import AutoModelForCausalLM

    base = policy.get_base_model()
    layers = {name: m for name, m in base.named_modules() if isinstance(m, LoraLayer)}
    if not layers:
        raise ValueError("merged generation needs a model with LoRA adapters")
    if any(any(layer.use_dora.values()) for layer in layers.values()):
        raise ValueError("merged generation does not support DoRA adapters")
    state = {
        key.replace(".base_layer.", "."): value
        for key, value in base.state_dict().items()
        if ".lora_" not in key
    }
    weight = next(iter(layers.values())).base_layer.weight
    copy = AutoModelForCausalLM.from_config(base.config, dtype=weight.dtype)
    copy.load_state_dict(state, strict=True)
    copy.to(weight.device).eval().requires_grad_(False)
    # the checkpoint's generation defaults (a KV cache among them), not ones derived from a
    # config in which the trainer may have turned the cache off; shared, so that TRL's
    # temporary overrides of the policy's defaults reach the copy too
    copy.generation_config = base.generation_config
    targets = {name: copy.get_submodule(name) for name in layers}

    def generate(*args: Any, **kwargs: Any) -> Any:
        with torch.no_grad():
            for name, layer in layers.items():
                merged = layer.base_layer.weight.float()
                for adapter in layer.active_adapters:
                    if adapter in layer.lora_A:
                        merged = merged + layer.get_delta_weight(adapter).float()
                targets[name].weight.copy_(merged)
        return copy.generate(*args, **kwargs)

    policy.generate = generate
    return copy
