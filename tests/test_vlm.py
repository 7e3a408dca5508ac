"""The embedded tiny VLM and image actions end to end: the checkpoint and its processor, image
tokens per prompt, the hf backend on image prompts (batched = one at a time, official files,
the text-model refusal), training rows and one GRPO step on image prompts."""

from __future__ import annotations

import json
import random
import re
from pathlib import Path

import pytest
import torch
from conftest import build_tiny_vlm

from common.errors import ConfigError
from data_gen.domain import get_domain, task_messages
from train.default_model import TinyModelConfig

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def noisy_vlm(tiny_vlm, tmp_path_factory) -> Path:
    """The tiny VLM with large random weights, so that its greedy answers differ by prompt."""
    from transformers import AutoModelForImageTextToText, AutoProcessor

    model = AutoModelForImageTextToText.from_pretrained(tiny_vlm)
    torch.manual_seed(1)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(torch.randn_like(p) * 0.5)
    path = tmp_path_factory.mktemp("noisy-vlm")
    model.save_pretrained(path)
    AutoProcessor.from_pretrained(tiny_vlm).save_pretrained(path)
    return path


def _tasks(n: int, actions: int) -> list[dict]:
    spec = get_domain("shell")
    records = spec.generate(spec.config(actions=actions, images=actions), "test", 3, n)
    return [spec.cut(r, 1 + i % actions) for i, r in enumerate(records)]


def test_the_tiny_vlm_is_an_ordinary_llava_checkpoint(tiny_vlm, tiny_model):
    from transformers import AutoConfig, AutoModelForImageTextToText, AutoProcessor

    from evals.models import is_vision_model, processing_class

    config = AutoConfig.from_pretrained(tiny_vlm)
    assert config.model_type == "llava" and config.vision_config.model_type == "siglip_vision_model"
    model = AutoModelForImageTextToText.from_pretrained(tiny_vlm)
    processor = AutoProcessor.from_pretrained(tiny_vlm)
    assert type(model).__name__ == "LlavaForConditionalGeneration"
    assert type(processor).__name__ == "LlavaProcessor"
    assert processor.tokenizer.convert_tokens_to_ids("<image>") == config.image_token_id
    assert model.get_input_embeddings().num_embeddings == len(processor.tokenizer)
    assert is_vision_model(str(tiny_vlm)) and not is_vision_model(str(tiny_model))
    assert processing_class(str(tiny_vlm)).image_processor is not None
    assert not hasattr(processing_class(str(tiny_model)), "image_processor")


@pytest.mark.parametrize("image_size,patch_size,tokens", [(36, 18, 4), (36, 12, 9), (32, 8, 16)])
def test_the_processor_writes_image_tokens_per_image(tmp_path, image_size, patch_size, tokens):
    from transformers import AutoConfig, AutoProcessor

    from data_gen.images import decode_png, split_images

    path = build_tiny_vlm(tmp_path, image_size=image_size, patch_size=patch_size)
    processor = AutoProcessor.from_pretrained(path)
    image_id = AutoConfig.from_pretrained(path).image_token_id
    for task in _tasks(4, 6):
        for style in ("training", "paper"):
            messages, pngs = split_images(task_messages(task, "shell", "image", style))
            text = processor.apply_chat_template(messages, add_generation_prompt=True)
            ids = processor(text=[text], images=[[decode_png(p) for p in pngs]])["input_ids"][0]
            assert len(pngs) == task["n_actions"]
            assert list(ids).count(image_id) == tokens * task["n_actions"], (style, task)


def test_batched_image_answers_equal_one_at_a_time(noisy_vlm):
    from evals.backends.hf import HFBackend

    tasks = _tasks(7, 5)
    prompts = [task_messages(t, "shell", "image", "training") for t in tasks]
    prompts += [task_messages(t, "shell", "text", "training") for t in tasks[:3]]
    prompts.append(task_messages(tasks[0], "shell", "image", "paper"))
    backend = HFBackend(str(noisy_vlm), max_tokens=10, batch_size=4, stop_at_answer=False)
    batched = backend.generate(prompts)
    single = [backend.generate([p])[0] for p in prompts]
    assert [b["response"] for b in batched] == [s["response"] for s in single]
    assert len({b["response"] for b in batched}) > 3  # the answers depend on the prompt
    image_tokens = TinyModelConfig().image_tokens * tasks[0]["n_actions"]
    assert batched[0]["usage"]["prompt_tokens"] > image_tokens


def test_metbench_run_reads_image_actions_and_writes_the_official_files(tiny_vlm, tmp_path):
    from evals.cli import main

    out = tmp_path / "run"
    argv = ["metbench", "run", "--model", str(tiny_vlm), "--domains", "shell"]
    argv += ["--modalities", "text", "image", "--actions", "3", "--limit", "5"]
    assert main([*argv, "--max-tokens", "6", "--output", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"shell/text", "shell/image"}
    for modality in ("text", "image"):
        rows = [json.loads(x) for x in (out / f"shell-{modality}.jsonl").read_text().splitlines()]
        assert len(rows) == 5 and not any(r.get("error") for r in rows)
        assert summary[f"shell/{modality}"]["completed"] == 5
    image_rows = [json.loads(x) for x in (out / "shell-image.jsonl").read_text().splitlines()]
    text_rows = [json.loads(x) for x in (out / "shell-text.jsonl").read_text().splitlines()]
    # the same examples; the image prompt carries each image's tokens, 3 images
    assert [r["example_id"] for r in image_rows] == [r["example_id"] for r in text_rows]
    assert all(
        r["usage"]["prompt_tokens"] >= 3 * TinyModelConfig().image_tokens for r in image_rows
    )
    assert (out / "shell-selection.json").exists()


def test_a_text_model_refuses_image_prompts(tiny_model, tmp_path, capsys):
    from evals.backends.hf import HFBackend
    from evals.cli import main

    argv = ["metbench", "run", "--model", str(tiny_model), "--domains", "shell"]
    code = main([*argv, "--modalities", "image", "--output", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "is a text model" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o" / "summary.json").exists()
    backend = HFBackend(str(tiny_model), max_tokens=4)
    (row,) = backend.generate([task_messages(_tasks(1, 2)[0], "shell", "image", "training")])
    assert row["error"] == "ValueError" and "text model" in row["error_detail"]


def test_image_training_rows_hold_one_image_per_action():
    from data_gen.tasks import ActionCounts
    from train.config import DataSection, TaskSource
    from train.data import TaskPool, stream

    cfg = DataSection(tasks=[TaskSource("shell")], modalities=["image"], records=50)
    pool = TaskPool(cfg, 6, set(), chat=True)
    counts = ActionCounts.parse("2..6")
    task = pool.task(random.Random(0), counts)
    row, sft = pool.grpo_row(task), pool.sft_row(task)
    (message,) = row["prompt"]
    placeholders = [p for p in message["content"] if p["type"] == "image"]
    assert len(placeholders) == len(row["images"]) == task["n_actions"]
    assert all(img.size == (360, 200) for img in row["images"])  # decoded PIL images
    assert [i["bytes"][:4] for i in sft["images"]] == [b"\x89PNG"] * task["n_actions"]
    assert sft["completion"][0]["content"].startswith("1. ")
    # with both modalities, each block of rows (one generation batch) shares one modality
    both = TaskPool(
        DataSection([TaskSource("shell")], modalities=["text", "image"]), 6, set(), True
    )
    rows = [r for r, _ in zip(stream(both, lambda: counts, 0, block=4), range(40), strict=False)]
    kinds = [bool(r["images"]) for r in rows]
    assert all(len(set(kinds[i : i + 4])) == 1 for i in range(0, 40, 4))
    assert len(set(kinds)) == 2


def test_image_training_needs_images_and_a_vlm(tmp_path):
    from train.config import load_config

    def load(**sections) -> None:
        path = tmp_path / "c.yaml"
        path.write_text(json.dumps(sections))
        load_config(path).validate()

    base = {"model": {"embedded": {"vision": True}}}
    with pytest.raises(ConfigError, match="minecraft has no action images"):
        load(**base, data={"tasks": [{"domain": "minecraft"}], "modalities": ["image"]})
    with pytest.raises(ConfigError, match="unknown modality 'audio'"):
        load(**base, data={"modalities": ["audio"]})
    with pytest.raises(ConfigError, match=r"set model\.embedded\.vision: true"):
        load(eval={"modalities": ["text", "image"]})
    with pytest.raises(ConfigError, match="multiple of patch_size"):
        load(model={"embedded": {"vision": True, "image_size": 30, "patch_size": 12}})


def _one_image_grpo_step(model: Path, tmp_path: Path, monkeypatch, generations: int, tokens: int):
    """One GRPO step on 4 image prompts from smoke-image.yaml: (trainer, parameters before)."""
    from rewards import functions
    from rewards.functions import RewardSpec
    from train import stages
    from train.config import load_config
    from train.data import TaskPool

    # A random model is never right; a length reward gives each group its spread.
    monkeypatch.setitem(
        functions.REWARDS, "length", (lambda text, row, scorer: len(text) / 100, 0.0)
    )
    cfg = load_config(ROOT / "configs" / "smoke-image.yaml")
    cfg.model.name, cfg.output_dir = str(model), str(tmp_path)
    cfg.data.modalities = ["image"]  # every generation batch shows images
    cfg.rewards = [RewardSpec("length", 1.0)]
    cfg.grpo.steps, cfg.grpo.actions = 1, "3"
    cfg.grpo.trl.update(
        per_device_train_batch_size=4,
        num_generations=generations,
        max_completion_length=tokens,
        mask_truncated_completions=False,
        save_strategy="no",  # no checkpoint, no eval hook
        learning_rate=1e-2,
    )
    pool = TaskPool(cfg.data, 3, set(), chat=True)
    trainer = stages.build_grpo_trainer(cfg, str(model), pool, tmp_path, "cpu", None)
    before = {n: p.detach().clone() for n, p in trainer.model.named_parameters()}
    trainer.train()
    return trainer, before


def test_one_grpo_step_on_image_prompts_changes_the_lora_weights(tiny_vlm, tmp_path, monkeypatch):
    trainer, before = _one_image_grpo_step(tiny_vlm, tmp_path, monkeypatch, 4, 12)
    after = dict(trainer.model.named_parameters())
    lora = [n for n in before if "lora_" in n]
    changed = {n for n in lora if not torch.equal(before[n], after[n])}
    assert any("vision_tower" in n for n in lora) and any("language_model" in n for n in lora)
    # the vision encoder's adapters moved: the loss flowed through the images
    assert any("vision_tower" in n for n in changed)
    assert any("language_model" in n for n in changed)
    assert all(torch.equal(before[n], after[n]) for n in before if "lora_" not in n)


def test_the_image_pipeline_reports_the_transfer_row(tmp_path):
    from train.main import main

    out = tmp_path / "run"
    config = ROOT / "configs" / "smoke-image.yaml"
    assert main(["--config", str(config), "--output-dir", str(out)]) == 0
    for stage in ("base", "warm-start", "checkpoint-2", "final"):
        summary = json.loads((out / "evals" / stage / "summary.json").read_text())
        assert {"shell/text", "shell/image", "shell/perception"} <= set(summary), stage
        # eval.perception_limit 2: the 3 actions of the first 2 held-out examples
        assert summary["shell/perception"]["expected"] == 6, stage
    assert (out / "final" / "adapter_config.json").exists()
    report = (out / "report.md").read_text()
    assert "## Text/image transfer" in report and (out / "transfer.png").exists()
    assert "| text+image | final |" in report
    assert "judged on shell/perception" in report and "| final | swap " in report


@pytest.mark.parametrize("name", ["shell", "chess"])
def test_the_image_training_prompt_shows_an_image_in_place_of_each_action(name):
    from data_gen.domain import domains

    assert {n for n, d in domains().items() if d.takes("images")} == {"shell", "chess"}
    spec = get_domain(name)
    record = next(spec.generate(spec.config(actions=6, images=6), "train", 0, 1))
    task = spec.cut(record, 4)
    (message,) = task_messages(task, name, "image", "training")
    # each image stands where the text prompt writes its action line (chess: `P e2 e4`)
    lines = spec.training_prompt(task).splitlines()
    actions = iter(line.split(". ", 1)[1] for line in lines if re.match(r"\d+\. ", line))
    text = "".join(p["text"] if p["type"] == "text" else next(actions) for p in message["content"])
    assert text == spec.training_prompt(task)
    images = [p for p in message["content"] if p["type"] == "image_url"]
    assert len(images) == 4
    with pytest.raises(ConfigError, match="image modality needs an image per action"):
        task_messages(spec.cut(dict(record, image_actions=None), 4), name, "image", "training")
    with pytest.raises(ConfigError, match="minecraft has no action images"):
        get_domain("minecraft").image_training_prompt({})


@pytest.fixture(scope="module")
def tiny_idefics3(tmp_path_factory) -> Path:
    """A tiny random model of SmolVLM's architecture (Idefics3: SigLIP encoder, pixel shuffle,
    Llama decoder) with its processor, built here: any VLM, not only the embedded LLaVA."""
    from transformers import (
        Idefics3Config,
        Idefics3ForConditionalGeneration,
        Idefics3Processor,
        LlamaConfig,
    )
    from transformers.models.idefics3.configuration_idefics3 import Idefics3VisionConfig
    from transformers.models.idefics3.image_processing_pil_idefics3 import (
        Idefics3ImageProcessorPil,
    )

    from train.default_model import VLM_CHAT_TEMPLATE, build_tokenizer

    tokenizer = build_tokenizer(512, ["shell"])
    special = ["<fake_token_around_image>", "<image>", "<global-img>", "<end_of_utterance>"]
    tokenizer.add_special_tokens({"additional_special_tokens": special})
    size = {"longest_edge": 32}
    processor = Idefics3Processor(
        image_processor=Idefics3ImageProcessorPil(
            do_image_splitting=False, size=size, max_image_size=size
        ),
        tokenizer=tokenizer,
        image_seq_len=4,  # (32 / 8)^2 patches, pixel-shuffled by 2
        chat_template=VLM_CHAT_TEMPLATE,
    )
    text = LlamaConfig(
        vocab_size=len(tokenizer),
        hidden_size=32,
        intermediate_size=64,
        num_hidden_layers=1,
        num_attention_heads=2,
        num_key_value_heads=2,
        tie_word_embeddings=True,
        pad_token_id=tokenizer.pad_token_id,
        eos_token_id=tokenizer.eos_token_id,
        bos_token_id=None,
    )
    vision = Idefics3VisionConfig(
        hidden_size=16,
        intermediate_size=32,
        num_hidden_layers=1,
        num_attention_heads=2,
        image_size=32,
        patch_size=8,
    )
    config = Idefics3Config(
        vision_config=vision.to_dict(),
        text_config=text.to_dict(),
        scale_factor=2,
        image_token_id=tokenizer.convert_tokens_to_ids("<image>"),
        pad_token_id=tokenizer.pad_token_id,
        tie_word_embeddings=True,
    )
    torch.manual_seed(0)
    model = Idefics3ForConditionalGeneration(config)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(torch.randn_like(p) * 0.5)  # answers that differ by prompt
    model.generation_config.pad_token_id = tokenizer.pad_token_id
    model.generation_config.eos_token_id = tokenizer.eos_token_id
    path = tmp_path_factory.mktemp("tiny-idefics3")
    model.save_pretrained(path)
    processor.save_pretrained(path)
    return path


def test_an_idefics3_model_reads_image_prompts_batched_as_one_at_a_time(tiny_idefics3):
    from evals.backends.hf import HFBackend

    tasks = _tasks(6, 4)
    prompts = [task_messages(t, "shell", "image", "training") for t in tasks]
    prompts.append(task_messages(tasks[1], "shell", "image", "paper"))
    backend = HFBackend(str(tiny_idefics3), max_tokens=8, batch_size=3, stop_at_answer=False)
    assert type(backend.model).__name__ == "Idefics3ForConditionalGeneration"
    batched = backend.generate(prompts)
    single = [backend.generate([p])[0] for p in prompts]
    assert [b["response"] for b in batched] == [s["response"] for s in single]
    assert len({b["response"] for b in batched}) > 2


def test_one_grpo_step_on_an_idefics3_model(tiny_idefics3, tmp_path, monkeypatch):
    trainer, before = _one_image_grpo_step(tiny_idefics3, tmp_path, monkeypatch, 2, 8)
    before = {n: p for n, p in before.items() if "lora_" in n}
    after = dict(trainer.model.named_parameters())
    changed = [n for n in before if not torch.equal(before[n], after[n])]
    # the encoder's and the connector's adapters moved: the loss flowed through the images
    assert any("vision_model" in n for n in changed) and any("connector" in n for n in changed)
    assert any("text_model" in n for n in changed)
