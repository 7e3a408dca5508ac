"""The warm start with LoRA adapters: trained on a base in `model.dtype`, merged in float32
into a whole model that the later stages load like a full-parameter warm start."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("dtype", ["float32", "bfloat16"])
def test_a_lora_warm_start_saves_its_adapters_merged_into_the_base(tiny_model, tmp_path, dtype):
    from transformers import AutoModelForCausalLM

    from evals.metbench_run import held_out_fingerprints
    from train import stages
    from train.config import load_config
    from train.data import TaskPool

    cfg = load_config(ROOT / "configs" / "smoke.yaml")
    cfg.output_dir, cfg.model.dtype = str(tmp_path), dtype
    w = cfg.warm_start
    w.lora, w.steps, w.stop_accuracy = True, 3, None
    w.trl.update(learning_rate=1e-2, save_steps=3)
    cfg.data.tasks = cfg.data.tasks[:1]
    held_out = held_out_fingerprints(cfg.eval.metbench_options())
    pool = TaskPool(cfg.data, stages.max_actions(cfg), held_out, False)
    folder = Path(stages.warm_start(cfg, str(tiny_model), pool, tmp_path, resume=False))
    assert (folder / "model.safetensors").exists()
    assert not list(folder.glob("adapter*"))  # a whole model, not an adapter
    base = AutoModelForCausalLM.from_pretrained(tiny_model).state_dict()
    merged = AutoModelForCausalLM.from_pretrained(folder).state_dict()
    assert set(merged) == set(base) and all(v.dtype == torch.float32 for v in merged.values())
    changed = {k for k in base if not torch.equal(base[k], merged[k])}
    assert changed and all(k.endswith("proj.weight") for k in changed)  # LoRA's targets only
    assert stages.warm_start(cfg, str(tiny_model), pool, tmp_path, resume=True) == str(folder)
