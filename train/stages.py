"""The two training stages: the supervised warm start (TRL SFT on state traces) and GRPO
with LoRA adapters (TRL GRPOTrainer + PEFT), each resumable from its checkpoints."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import torch
from transformers import TrainerCallback

from data_gen.domain import scorer_for
from data_gen.tasks import ActionCounts
from rewards.functions import build_rewards
from train.config import TrainConfig
from train.curriculum import Curriculum, CurriculumCallback
from train.data import TaskPool, sft_rows, stream
from train.hooks import EvalHook

COMPLETE = ".complete"


def has_chat_template(model: str) -> bool:
    from transformers import AutoTokenizer

    return bool(getattr(AutoTokenizer.from_pretrained(model), "chat_template", None))


def max_actions(cfg: TrainConfig) -> int:
    pools = [cfg.warm_start.actions, cfg.grpo.actions, *cfg.curriculum.levels]
    return max(max(ActionCounts.parse(p).values) for p in pools)


def trainer_options(options: dict) -> dict:
    """TRL keyword arguments of a section, with the settings every stage shares."""
    cpu = not torch.cuda.is_available()
    shared = {
        "use_cpu": cpu,
        "report_to": ["tensorboard"],
        "dataloader_num_workers": 0,
        "disable_tqdm": False,
        "save_strategy": "steps",
    }
    merged = {**shared, **options}
    merged["bf16"] = bool(merged.get("bf16")) and not cpu
    return merged


class AccuracyStop(TrainerCallback):
    """Stops the warm start once greedy accuracy on fixed training tasks reaches a threshold.

    Every process scores the same tasks with the same weights, so all stop at the same step."""

    def __init__(self, cfg: TrainConfig, pool: TaskPool) -> None:
        import random

        w = cfg.warm_start
        self.every, self.threshold = w.check_every, w.stop_accuracy
        counts = ActionCounts.parse(w.check_actions)
        rng = random.Random(f"warm-check/{cfg.data.seed}")
        self.tasks = [pool.task(rng, counts) for _ in range(w.check_size)]
        self.prompts = [pool.prompt(t) for t in self.tasks]
        self.history: list[tuple[int, float]] = []

    def on_step_end(self, args, state, control, model=None, processing_class=None, **kwargs):
        if state.global_step % self.every:
            return
        from evals.backends import HFBackend

        was_training = model.training
        model.eval()
        longest = max(len(t.get("actions", ())) for t in self.tasks)
        backend = HFBackend.from_model(
            model, processing_class, max_tokens=16 * longest + 24, batch_size=64
        )
        outputs = backend.generate(self.prompts)
        model.train(was_training)
        right = 0
        for task, out in zip(self.tasks, outputs, strict=True):
            row = {"domain": task["domain"], "target": task["target"]}
            answer = scorer_for(row).parse(out.get("response", ""), row)
            right += answer is not None and scorer_for(row).correct(answer, row)
        accuracy = right / len(self.tasks)
        self.history.append((state.global_step, accuracy))
        if state.is_world_process_zero:
            print(
                f"warm start: step {state.global_step}, training-task accuracy {accuracy:.3f}",
                flush=True,
            )
        if accuracy >= self.threshold:
            control.should_training_stop = True


def warm_start(cfg: TrainConfig, base: str, pool: TaskPool, out: Path, resume: bool) -> str:
    """Full fine-tune on traces written step by step; returns the saved model folder."""
    from datasets import Dataset
    from transformers import AutoTokenizer
    from trl import SFTConfig, SFTTrainer

    final = out / "warm-start"
    if (final / COMPLETE).exists():
        return str(final)
    w = cfg.warm_start
    options = trainer_options({"seed": cfg.data.seed, **w.options})
    ckpt_dir = out / "warm-start-checkpoints"
    batch = options["per_device_train_batch_size"]
    rows = sft_rows(pool, ActionCounts.parse(w.actions), w.steps * batch, cfg.data.seed)
    args = SFTConfig(
        output_dir=str(ckpt_dir),
        max_steps=w.steps,
        model_init_kwargs={"dtype": torch.float32},
        **options,
    )
    tokenizer = AutoTokenizer.from_pretrained(base)
    callbacks = [AccuracyStop(cfg, pool)] if w.stop_accuracy is not None else []
    trainer = SFTTrainer(
        model=base,
        args=args,
        train_dataset=Dataset.from_list(rows),
        processing_class=tokenizer,
        callbacks=callbacks,
    )
    last = sorted(ckpt_dir.glob("checkpoint-*"), key=lambda p: int(p.name.split("-")[-1]))
    trainer.train(resume_from_checkpoint=str(last[-1]) if resume and last else None)
    if trainer.accelerator.is_main_process:
        tmp = out / "warm-start.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        trainer.save_model(str(tmp))
        tokenizer.save_pretrained(tmp)
        (tmp / COMPLETE).touch()
        shutil.rmtree(final, ignore_errors=True)
        tmp.rename(final)
    trainer.accelerator.wait_for_everyone()
    return str(final)


def build_grpo_trainer(
    cfg: TrainConfig,
    policy: str,
    pool: TaskPool,
    out: Path,
    device: str,
    curriculum: Curriculum | None,
):
    """The GRPOTrainer: LoRA adapters on `policy`, rewards from the registry, the curriculum
    and the eval hook as callbacks."""
    from datasets import IterableDataset
    from peft import LoraConfig
    from transformers import AutoTokenizer
    from trl import GRPOConfig, GRPOTrainer

    g = cfg.grpo
    options = trainer_options(g.options)
    fixed = ActionCounts.parse(g.actions)

    class Counts:  # read by the data stream at the time each row is drawn
        def __call__(self) -> ActionCounts:
            return curriculum.counts() if curriculum is not None else fixed

    dataset = IterableDataset.from_generator(
        stream, gen_kwargs={"pool": pool, "counts": Counts(), "seed": options["seed"]}
    )
    funcs, weights = build_rewards(cfg.rewards, scorer_for)
    args = GRPOConfig(
        output_dir=str(out),
        max_steps=g.steps,
        reward_weights=weights,
        model_init_kwargs={"dtype": torch.float32 if device == "cpu" else "auto"},
        **options,
    )
    peft_config = LoraConfig(task_type="CAUSAL_LM", **cfg.lora.options)
    hook = EvalHook(cfg, out, policy, device)
    callbacks = [hook] if curriculum is None else [CurriculumCallback(curriculum), hook]
    trainer = GRPOTrainer(
        model=policy,
        reward_funcs=funcs,
        args=args,
        train_dataset=dataset,
        processing_class=AutoTokenizer.from_pretrained(policy),
        peft_config=peft_config,
        callbacks=callbacks,
    )
    hook.trainer = trainer
    return trainer


def grpo(
    cfg: TrainConfig,
    policy: str,
    pool: TaskPool,
    out: Path,
    resume: bool,
    device: str,
    checkpoints: Callable[[Path], list[Path]],
) -> int:
    """Train (or continue from the last checkpoint) and save the final adapter; returns the
    last global step."""
    curriculum = Curriculum(cfg.curriculum) if cfg.curriculum.enabled else None
    last = checkpoints(out) if resume else []
    if curriculum is not None and last:
        curriculum.load(last[-1])
    trainer = build_grpo_trainer(cfg, policy, pool, out, device, curriculum)
    trainer.train(resume_from_checkpoint=str(last[-1]) if last else None)
    step = trainer.state.global_step
    if trainer.accelerator.is_main_process:
        trainer.save_model(str(out / "final"))
        trainer.state.save_to_json(str(out / "final" / "trainer_state.json"))  # logs incl. evals
        if curriculum is not None:
            curriculum.save(out / "final")
    trainer.accelerator.wait_for_everyone()
    return step
