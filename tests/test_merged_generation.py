"""GRPO rollouts from a merged plain copy of a LoRA policy (`grpo.merged_generation`)."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parent.parent


def _lora_policy(tiny_model: Path):
    from peft import LoraConfig, get_peft_model
    from transformers import AutoModelForCausalLM

    base = AutoModelForCausalLM.from_pretrained(tiny_model).eval()
    config = LoraConfig(r=4, lora_alpha=8, target_modules="all-linear", task_type="CAUSAL_LM")
    policy = get_peft_model(base, config)
    _perturb(policy, 0)
    return policy


def _perturb(policy, seed: int) -> None:
    """What an optimizer step does to the adapters: every LoRA matrix moves."""
    generator = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, p in policy.named_parameters():
            if "lora_" in name:
                p.add_(torch.randn(p.shape, generator=generator) * 0.3)


def test_the_merged_copy_computes_what_the_adapters_compute_after_every_update(tiny_model):
    from train.merged_generation import generate_from_merged_copy

    policy = _lora_policy(tiny_model)
    policy.config.use_cache = False  # as a trainer may leave it: generation still caches
    merged = generate_from_merged_copy(policy)
    lengths = []
    merged.register_forward_pre_hook(
        lambda module, args, kwargs: lengths.append(kwargs["input_ids"].shape[1]),
        with_kwargs=True,
    )
    ids = torch.randint(3, 60, (2, 12), generator=torch.Generator().manual_seed(1))
    for seed in (1, 2):
        out = policy.generate(input_ids=ids, max_new_tokens=6, do_sample=False, pad_token_id=0)
        with torch.no_grad():
            want = policy(input_ids=out).logits
            got = merged(input_ids=out).logits
            reference = copy.deepcopy(policy).merge_and_unload()
            greedy = reference.generate(
                input_ids=ids, max_new_tokens=6, do_sample=False, pad_token_id=0
            )
        torch.testing.assert_close(got, want, atol=1e-4, rtol=1e-4)
        assert lengths[:6] == [12, 1, 1, 1, 1, 1]  # the prompt once, then one token a step
        lengths.clear()
        assert torch.equal(out, greedy)
        before = {n: p.clone() for n, p in merged.named_parameters()}
        _perturb(policy, seed)  # the next generate merges the moved adapters again
    policy.generate(input_ids=ids, max_new_tokens=1, do_sample=False, pad_token_id=0)
    moved = [n for n, p in merged.named_parameters() if not torch.equal(before[n], p)]
    assert moved and all(n.endswith("proj.weight") for n in moved)


def test_merged_generation_needs_lora_adapters(tiny_model):
    from transformers import AutoModelForCausalLM

    from train.merged_generation import generate_from_merged_copy

    class NoAdapters:
        def get_base_model(self):
            return AutoModelForCausalLM.from_pretrained(tiny_model)

    with pytest.raises(ValueError, match="LoRA"):
        generate_from_merged_copy(NoAdapters())


def test_a_grpo_step_with_merged_generation_samples_from_the_copy(
    tiny_model, tmp_path, monkeypatch
):
    from evals.metbench_run import held_out_fingerprints
    from rewards import functions
    from rewards.functions import RewardSpec
    from train import stages
    from train.config import load_config
    from train.data import TaskPool
    from train.merged_generation import generate_from_merged_copy

    calls = []

    def spy(policy):
        merged = generate_from_merged_copy(policy)
        plain = merged.generate
        merged.generate = lambda *a, **k: calls.append(k["input_ids"].shape) or plain(*a, **k)
        return merged

    monkeypatch.setattr(stages, "generate_from_merged_copy", spy)
    monkeypatch.setitem(
        functions.REWARDS, "length", (lambda text, row, scorer: len(text) / 1000, 0.0)
    )
    cfg = load_config(ROOT / "configs" / "smoke.yaml")
    cfg.output_dir, cfg.rewards = str(tmp_path), [RewardSpec("length", 1.0)]
    cfg.grpo.steps, cfg.grpo.actions, cfg.grpo.merged_generation = 2, "1..2", True
    cfg.grpo.trl.update(save_strategy="no", learning_rate=1e-2, max_completion_length=8)
    cfg.curriculum.enabled = False
    pool = TaskPool(
        cfg.data, stages.max_actions(cfg), held_out_fingerprints(cfg.eval.metbench_options())
    )
    trainer = stages.build_grpo_trainer(cfg, str(tiny_model), pool, tmp_path, "cpu", None)
    before = {n: p.detach().clone() for n, p in trainer.model.named_parameters() if "lora_" in n}
    trainer.train()
    assert len(calls) == 2  # one generation batch a step, each from the copy
    after = dict(trainer.model.named_parameters())
    assert any(not torch.equal(before[n], after[n]) for n in before)
