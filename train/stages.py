"""The two training stages: the supervised warm start (TRL SFT on state traces) and GRPO
with LoRA adapters (TRL GRPOTrainer + PEFT), each resumable from its checkpoints."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import torch
from transformers import TrainerCallback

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


def _common(cfg: TrainConfig) -> dict:
    cpu = not torch.cuda.is_available()
    return {
        "use_cpu": cpu,
        "bf16": cfg.grpo.bf16 and not cpu,
        "report_to": ["tensorboard"],
        "dataloader_num_workers": 0,
        "disable_tqdm": False,
        "save_strategy": "steps",
    }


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
        from rewards.scorers import scorer_for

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
    ckpt_dir = out / "warm-start-checkpoints"
    rows = sft_rows(pool, ActionCounts.parse(w.actions), w.steps * w.batch_size, cfg.data.seed)
    args = SFTConfig(
        output_dir=str(ckpt_dir),
        max_steps=w.steps,
        per_device_train_batch_size=w.batch_size,
        learning_rate=w.learning_rate,
        lr_scheduler_type=w.lr_scheduler,
        warmup_steps=int(w.warmup_ratio * w.steps),
        logging_steps=max(1, w.steps // 20),
        save_steps=max(1, w.steps // 4),
        save_total_limit=1,
        seed=cfg.data.seed,
        max_length=None,
        completion_only_loss=True,
        gradient_checkpointing=False,
        model_init_kwargs={"dtype": torch.float32},
        **_common(cfg),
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

    g, lora = cfg.grpo, cfg.lora
    fixed = ActionCounts.parse(g.actions)

    class Counts:  # read by the data stream at the time each row is drawn
        def __call__(self) -> ActionCounts:
            return curriculum.counts() if curriculum is not None else fixed

    dataset = IterableDataset.from_generator(
        stream, gen_kwargs={"pool": pool, "counts": Counts(), "seed": g.seed}
    )
    funcs, weights = build_rewards(cfg.rewards)
    args = GRPOConfig(
        output_dir=str(out),
        max_steps=g.steps,
        learning_rate=g.learning_rate,
        lr_scheduler_type=g.lr_scheduler,
        per_device_train_batch_size=g.per_device_batch_size,
        gradient_accumulation_steps=g.gradient_accumulation_steps,
        num_generations=g.num_generations,
        max_completion_length=g.max_completion_length,
        temperature=g.temperature,
        top_p=g.top_p,
        beta=g.beta,
        loss_type=g.loss_type,
        scale_rewards=g.scale_rewards,
        num_iterations=g.num_iterations,
        mask_truncated_completions=g.mask_truncated_completions,
        save_steps=g.save_steps,
        logging_steps=g.logging_steps,
        log_completions=g.log_completions,
        num_completions_to_print=0,
        use_vllm=g.use_vllm,
        vllm_mode=g.vllm_mode,
        gradient_checkpointing=g.gradient_checkpointing,
        seed=g.seed,
        reward_weights=weights,
        shuffle_dataset=False,
        disable_dropout=True,
        model_init_kwargs={"dtype": torch.float32 if device == "cpu" else "auto"},
        **_common(cfg),
    )
    peft_config = LoraConfig(
        r=lora.r,
        lora_alpha=lora.alpha,
        lora_dropout=lora.dropout,
        target_modules=lora.target_modules,
        task_type="CAUSAL_LM",
    )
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
