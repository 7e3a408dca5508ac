"""What `dtype: auto` means on this device: bfloat16 only on a CPU that computes it natively
and for a model wide enough to gain from it, float32 otherwise and on request."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from evals import precision
from evals.precision import BF16_MIN_HIDDEN, choose, cpu_bf16, cpu_flags, generation_options

X86 = "processor\t: 0\nflags\t\t: fpu sse2 avx2 avx512f avx512_bf16 avx512_vnni\n"
X86_OLD = "processor\t: 0\nflags\t\t: fpu sse2 avx2 avx512f avx512bw\n"
ROOT = Path(__file__).resolve().parent.parent
ARM = "processor\t: 0\nFeatures\t: fp asimd sve bf16 i8mm\n"


@pytest.mark.parametrize(
    ("cpuinfo", "flag"),
    [(X86, "avx512_bf16"), (X86_OLD, None), (ARM, "bf16"), ("", None)],
    ids=["x86-avx512-bf16", "x86-without", "arm-bf16", "empty"],
)
def test_the_bf16_flag_is_read_from_the_processor(tmp_path, cpuinfo, flag):
    path = tmp_path / "cpuinfo"
    path.write_text(cpuinfo)
    assert cpu_bf16(cpu_flags(path)) == flag


def test_an_unreadable_cpuinfo_means_no_native_bf16(tmp_path):
    assert cpu_flags(tmp_path / "absent") == set()
    assert choose("auto", "cpu", 576, cpu_flags(tmp_path / "absent")).dtype == "float32"


@pytest.mark.parametrize(
    ("flags", "width", "device", "expected"),
    [
        ({"avx512_bf16"}, 576, "cpu", "bfloat16"),
        ({"amx_bf16"}, 576, "cpu", "bfloat16"),
        ({"bf16"}, BF16_MIN_HIDDEN, "cpu", "bfloat16"),
        ({"avx512f", "avx512bw"}, 576, "cpu", "float32"),  # no native bf16
        (set(), 576, "cpu", "float32"),
        ({"avx512_bf16"}, 128, "cpu", "float32"),  # the embedded default's width
        ({"avx512_bf16"}, BF16_MIN_HIDDEN - 1, "cpu", "float32"),
        (set(), 576, "cuda", "auto"),  # a GPU: the checkpoint's own type
    ],
)
def test_auto_follows_the_detected_processor(flags, width, device, expected):
    chosen = choose("auto", device, width, flags)
    assert chosen.dtype == expected
    assert chosen.why.startswith("auto")


@pytest.mark.parametrize("requested", ["float32", "bfloat16", "float16"])
def test_a_requested_dtype_is_kept_whatever_the_cpu(requested):
    for flags in (set(), {"avx512_bf16"}):
        assert choose(requested, "cpu", 576, flags).dtype == requested


def test_an_unknown_dtype_is_refused():
    with pytest.raises(ValueError, match="choose from auto, float32"):
        choose("int8", "cpu", 576, set())


def test_only_bfloat16_on_a_cpu_generates_with_the_static_cache():
    assert generation_options("cpu", "bfloat16") == {"cache_implementation": "static"}
    assert generation_options("cpu", "float32") == {}
    assert generation_options("cuda", "bfloat16") == {}


def test_the_backend_loads_the_dtype_auto_chose(tiny_model, monkeypatch):
    from evals.backends.hf import HFBackend

    monkeypatch.setattr(precision, "BF16_MIN_HIDDEN", 1)  # the tiny model counts as wide
    for flags, expected in (({"avx512_bf16"}, torch.bfloat16), (set(), torch.float32)):
        monkeypatch.setattr(precision, "cpu_flags", lambda flags=flags: flags)
        backend = HFBackend(str(tiny_model), max_tokens=4, device="cpu")
        assert backend.dtype == str(expected).removeprefix("torch.")
        assert all(p.dtype == expected for p in backend.model.parameters())
        assert backend.generate(["The ball is under shell 1. Where?"])[0]["usage"]


def test_a_bf16_batch_with_the_static_cache_generates_what_each_prompt_does_alone(tiny_model):
    from evals.backends.hf import HFBackend

    swaps = ["1 swap 2", "2 swap 3", "1 swap 3"] * 3
    prompts = [f"The ball is under shell 1. {', '.join(swaps[:n])}. Where?" for n in (1, 4, 9)]
    backend = HFBackend(
        str(tiny_model), max_tokens=12, batch_size=3, stop_at_answer=False, dtype="bfloat16"
    )
    assert backend.dtype == "bfloat16"
    batched = backend.generate(prompts)
    alone = [backend.generate([p])[0] for p in prompts]
    assert [r["response"] for r in batched] == [r["response"] for r in alone]


def test_one_bf16_grpo_step_trains_float32_adapters_on_a_bfloat16_base(
    tiny_model, tmp_path, monkeypatch
):
    from evals.metbench_run import held_out_fingerprints
    from rewards import functions
    from rewards.functions import RewardSpec
    from train import stages
    from train.config import load_config
    from train.data import TaskPool

    cfg = load_config(ROOT / "configs" / "smoke.yaml")
    cfg.output_dir, cfg.model.dtype = str(tmp_path), "bfloat16"
    # a random model is never right: a length reward gives the group its spread
    monkeypatch.setitem(
        functions.REWARDS, "length", (lambda text, row, scorer: len(text) / 1000, 0.0)
    )
    cfg.rewards = [RewardSpec("length", 1.0)]
    cfg.grpo.steps, cfg.grpo.actions = 1, "2"
    cfg.grpo.trl.update(
        save_strategy="no",
        learning_rate=1e-2,
        max_completion_length=8,
        mask_truncated_completions=False,
    )
    cfg.curriculum.enabled = False
    cfg.data.tasks = cfg.data.tasks[:1]
    cfg.eval.domains, cfg.eval.limit, cfg.eval.limits, cfg.eval.catbench = ["shell"], 1, {}, None
    held_out = held_out_fingerprints(cfg.eval.metbench_options())
    chat = stages.has_chat_template(str(tiny_model))
    pool = TaskPool(cfg.data, stages.max_actions(cfg), held_out, chat)
    trainer = stages.build_grpo_trainer(cfg, str(tiny_model), pool, tmp_path, "cpu", None)
    assert trainer.args.bf16 and trainer.args.generation_kwargs == generation_options(
        "cpu", "bfloat16"
    )
    before = {n: p.detach().clone() for n, p in trainer.model.named_parameters()}
    trainer.train()
    after = dict(trainer.model.named_parameters())
    lora = [n for n in before if "lora_" in n]
    assert lora and all(after[n].dtype == torch.float32 for n in lora)
    assert all(after[n].dtype == torch.bfloat16 for n in before if "lora_" not in n)
    assert any(not torch.equal(before[n], after[n]) for n in lora)
