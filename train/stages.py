"""The two training stages: the supervised warm start (TRL SFT on state traces) and GRPO
with LoRA adapters (TRL GRPOTrainer + PEFT), each resumable from its checkpoints."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import torch
from transformers import TrainerCallback

from common.checkpoints import checkpoint_step, checkpoints
from common.files import COMPLETE, atomic_path, read_json_object, write_json
from data_gen.domain import get_domain, reward_table, scorer_for
from data_gen.tasks import ActionCounts
from evals.models import processing_class
from evals.precision import generation_options, torch_dtype
from evals.rundir import CONTROL_DIR
from evals.training_report import read_budget, sampled_completions
from rewards.functions import build_rewards, completion_text, rows_from_columns, trace_score
from train.compute import CLOCK, ledger
from train.config import TrainConfig
from train.curriculum import Curriculum, CurriculumCallback
from train.data import TaskPool, image_columns, sft_rows, stream
from train.hooks import EvalHook
from train.merged_generation import generate_from_merged_copy

# checkpoint files only a resumed trainer reads (not part of a saved adapter)
RESUME_ONLY = ("optimizer.pt", "scheduler.pt", "rng_state*.pth")
# SFTConfig settings of the control that are not GRPO's
SFT_CONTROL = {"completion_only_loss": True, "max_length": None, "save_total_limit": None}


def has_chat_template(model: str) -> bool:
    return bool(getattr(processing_class(model), "chat_template", None))


def max_actions(cfg: TrainConfig) -> int:
    w = cfg.warm_start
    pools = [w.actions, w.first_actions, *(p.actions for p in w.phases), cfg.grpo.actions]
    pools += cfg.curriculum.levels
    return max(max(ActionCounts.parse(p).values) for p in pools)


def task_pool(cfg: TrainConfig, chat: bool = False) -> TaskPool:
    """The run's task pool: records long enough for every stage, held-out inputs excluded."""
    from evals.metbench_run import held_out_fingerprints

    return TaskPool(
        cfg.data, max_actions(cfg), held_out_fingerprints(cfg.eval.metbench_options()), chat
    )


def check_tasks(cfg: TrainConfig, pool: TaskPool) -> list[dict]:
    """The warm start's fixed check tasks (`check_size` at `check_actions`)."""
    import random

    counts = ActionCounts.parse(cfg.warm_start.check_actions)
    rng = random.Random(f"warm-check/{cfg.data.seed}")
    return [pool.task(rng, counts) for _ in range(cfg.warm_start.check_size)]


def trainer_options(options: dict, dtype: str) -> dict:
    """TRL keyword arguments of a section, with the settings every stage shares. On a CPU,
    bfloat16 mixed precision (autocast) follows the model's dtype, not the section's `bf16`."""
    cpu = not torch.cuda.is_available()
    shared = {
        "use_cpu": cpu,
        "report_to": ["tensorboard"],
        "dataloader_num_workers": 0,
        "disable_tqdm": False,
        "save_strategy": "steps",
    }
    merged = {**shared, **options}
    merged["bf16"] = dtype == "bfloat16" if cpu else bool(merged.get("bf16"))
    return merged


def levels_reached(levels: dict[str, float], mean: float, right: dict[str, list[bool]]) -> bool:
    """Every stop level met: the mean's (key "") and each named domain's own accuracy."""
    means = {d: sum(v) / len(v) for d, v in right.items()}
    means[""] = mean
    return all(means.get(d, 0.0) >= level for d, level in levels.items())


class AccuracyStop(TrainerCallback):
    """Stops the warm start once greedy accuracy on fixed training tasks reaches a threshold.

    Every process scores the same tasks with the same weights, so all stop at the same step."""

    def __init__(self, cfg: TrainConfig, pool: TaskPool, out: Path) -> None:
        self.out, self.dtype = out, cfg.model.dtype
        w = cfg.warm_start
        self.every, self.levels, self.stop_on = w.check_every, w.stop_levels(), w.stop_on
        self.tasks = check_tasks(cfg, pool)
        self.prompts = [pool.prompt(t) for t in self.tasks]
        grpo_rows = [pool.grpo_row(t) for t in self.tasks]
        columns = {k: [r[k] for r in grpo_rows] for k in grpo_rows[0]}
        self.rows = rows_from_columns(len(grpo_rows), columns)  # as the reward functions do
        self.traces = [get_domain(t["domain"]).write_trace(t) for t in self.tasks]
        self.history: list[tuple[int, float]] = []

    def on_step_end(self, args, state, control, model=None, processing_class=None, **kwargs):
        if state.global_step % self.every:
            return
        with CLOCK.paused():
            accuracy, right = self._check(model, processing_class)
        self.history.append((state.global_step, accuracy))
        if state.is_world_process_zero:
            each = {d: round(sum(v) / len(v), 4) for d, v in sorted(right.items())}
            point = ledger(self.out).record(
                "warm-start", step=state.global_step, check_accuracy=each, dtype=self.dtype
            )
            print(
                f"warm start: step {state.global_step}, training-task accuracy"
                f"{' (exact trace)' if self.stop_on == 'trace' else ''} {accuracy:.3f} "
                f"({', '.join(f'{d} {a:.2f}' for d, a in each.items())}); "
                f"{point['cpu_s'] / 60:.1f} CPU-min, {point['wall_s'] / 60:.1f} min training",
                flush=True,
            )
        if levels_reached(self.levels, accuracy, right):
            control.should_training_stop = True

    def _check(self, model, processing_class) -> tuple[float, dict[str, list[bool]]]:
        from evals.backends.hf import HFBackend

        was_training = model.training
        model.eval()
        tokenizer = getattr(processing_class, "tokenizer", processing_class)
        longest = max(len(tokenizer(t)["input_ids"]) for t in self.traces)
        backend = HFBackend.from_model(
            model, processing_class, max_tokens=longest + longest // 4 + 8, batch_size=64
        )
        outputs = backend.generate(self.prompts)
        model.train(was_training)
        right: dict[str, list[bool]] = {}
        for task, row, out in zip(self.tasks, self.rows, outputs, strict=True):
            ok = check_right(out.get("response", ""), row, self.stop_on)
            right.setdefault(task["domain"], []).append(ok)
        return sum(map(sum, right.values())) / len(self.tasks), right


def check_right(text: str, row: dict, stop_on: str) -> bool:
    """A warm-start check task's verdict: the answer right and, with `stop_on: trace`, every
    line of the trace as well (a domain without a trace checker is judged on its answer)."""
    scorer = scorer_for(row)
    answer = scorer.parse(text, row)
    if answer is None or not scorer.correct(answer, row):
        return False
    score = trace_score(text, row, scorer) if stop_on == "trace" else None
    return score is None or score >= 1.0


def warm_start_rows(cfg: TrainConfig, pool: TaskPool) -> list[dict]:
    """The warm start's rows, in training order: `first_steps` steps of `first_actions`
    tasks, each of `phases` in turn, then `actions` tasks to the last step,
    `per_device_train_batch_size` rows per step."""
    w = cfg.warm_start
    batch = w.options["per_device_train_batch_size"]
    segments = [("first", w.first_steps, w.first_actions)]
    segments += [(f"phase-{i}", p.steps, p.actions) for i, p in enumerate(w.phases, start=1)]
    segments.append(("sft", w.steps - w.phased_steps, w.actions))
    rows: list[dict] = []
    step = 0
    for stage, steps, actions in segments:
        rows += sft_rows(
            pool,
            ActionCounts.parse(actions),
            steps * batch,
            cfg.data.seed,
            stage,
            batch,
            first_step=step,
            one_domain=w.one_domain_batches,
        )
        step += steps
    return rows


def warm_start(
    cfg: TrainConfig,
    base: str,
    pool: TaskPool,
    out: Path,
    resume: bool,
    callbacks: list[TrainerCallback] | None = None,
) -> str:
    """Supervised training on traces written step by step, every weight or (`lora`) adapters;
    returns the saved model folder. `callbacks` are added to the trainer's (a benchmark's
    step timer)."""
    from datasets import Dataset
    from peft import LoraConfig
    from trl import SFTConfig, SFTTrainer

    from train.positions import GappedPositionsCollator, line_break_ids

    final = out / "warm-start"
    if (final / COMPLETE).exists():
        return str(final)
    w = cfg.warm_start
    options = trainer_options({"seed": cfg.data.seed, **w.options}, cfg.model.dtype)
    ckpt_dir = out / "warm-start-checkpoints"
    if cfg.warm_start_order():
        options["train_sampling_strategy"] = "sequential"
    rows = warm_start_rows(cfg, pool)
    args = SFTConfig(
        output_dir=str(ckpt_dir),
        max_steps=w.steps,
        model_init_kwargs={"dtype": torch_dtype(cfg.model.dtype) if w.lora else torch.float32},
        **options,
    )
    tokenizer = processing_class(base)
    callbacks = list(callbacks or [])
    if w.stop_accuracy is not None:
        callbacks.append(AccuracyStop(cfg, pool, out))
    collator = None
    if w.line_gap:
        collator = GappedPositionsCollator(
            tokenizer.pad_token_id,
            line_break_ids(tokenizer),
            w.line_gap,
            pad_to_multiple_of=args.pad_to_multiple_of,
        )
    trainer = SFTTrainer(
        model=base,
        args=args,
        data_collator=collator,
        train_dataset=image_columns(Dataset.from_list(rows), cfg.data),
        processing_class=tokenizer,
        peft_config=LoraConfig(task_type="CAUSAL_LM", **cfg.lora.options) if w.lora else None,
        callbacks=callbacks,
    )
    last = checkpoints(ckpt_dir)
    trainer.train(resume_from_checkpoint=str(last[-1]) if resume and last else None)
    if trainer.accelerator.is_main_process:
        with atomic_path(final, directory=True) as tmp:
            if w.lora:
                save_merged(trainer, base, tmp)
            else:
                trainer.save_model(str(tmp))
            tokenizer.save_pretrained(tmp)
            (tmp / COMPLETE).touch()
    trainer.accelerator.wait_for_everyone()
    return str(final)


def save_merged(trainer, base: str, folder: Path) -> None:
    """The trained adapters merged into a float32 copy of the base, saved as a whole model
    (merged into bfloat16 weights, an update smaller than their rounding step would be lost)."""
    from peft import PeftModel

    adapter = folder / "adapter"
    trainer.save_model(str(adapter))
    model = type(trainer.model.get_base_model()).from_pretrained(base, dtype=torch.float32)
    merged = PeftModel.from_pretrained(model, str(adapter)).merge_and_unload()
    shutil.rmtree(adapter)
    merged.save_pretrained(folder)


def trainer_is_main() -> bool:
    from accelerate import PartialState

    return PartialState().is_main_process


def grpo_sampled_tokens(cfg: TrainConfig, out: Path) -> int | None:
    """Completion tokens GRPO sampled per process; None until the GRPO run has finished."""
    path = out / "final" / "trainer_state.json"
    if not path.exists():
        return None
    g = cfg.grpo.options
    batch = g["per_device_train_batch_size"] * g["gradient_accumulation_steps"]
    sampled = sampled_completions(read_json_object(path).get("log_history", []), batch)
    return sampled[1] if sampled else None


def control_rows(
    cfg: TrainConfig, pool: TaskPool, tokenizer, out: Path, stored: dict | None = None
) -> tuple[list, dict]:
    """The control's unique traces and its budget. GRPO trains `num_iterations` times on each
    batch it samples, so the control sees each trace that often too. Once GRPO has run, the
    traces add up to the completion tokens GRPO sampled (token-matched; the batch per step
    follows); before, to the sequences it samples (`steps x batch / num_iterations`). A
    `stored` budget (a resumed control's) is kept as it was: the same traces, the same batch."""
    g = cfg.grpo.options
    counts = ActionCounts.parse(cfg.grpo.actions)

    def row(i: int) -> dict:
        (one,) = sft_rows(pool, counts, 1, g["seed"], f"control/{i}")
        return one

    if stored is not None:
        return [row(i) for i in range(stored["traces"])], stored
    passes = g["num_iterations"]
    target = grpo_sampled_tokens(cfg, out)
    rows, tokens = [], 0
    per_step = g["per_device_train_batch_size"] * g["gradient_accumulation_steps"]
    sequences = max(1, cfg.grpo.steps * per_step // passes)
    while (tokens < target) if target is not None else (len(rows) < sequences):
        rows.append(row(len(rows)))
        tokens += len(tokenizer(completion_text(rows[-1]["completion"]))["input_ids"])
    batch = -(-len(rows) * passes // cfg.grpo.steps)  # ceil: every trace seen `passes` times
    budget = {
        "matched": "tokens" if target is not None else "sequences",
        "grpo_sampled_tokens": target,
        "traces": len(rows),
        "trace_tokens": tokens,
        "passes": passes,
        "batch": batch,
    }
    return rows, budget


def sft_control(
    cfg: TrainConfig, policy: str, pool: TaskPool, out: Path, resume: bool, device: str
) -> int:
    """The compute-matched control: supervised training from the same warm start, with the
    same LoRA adapters, learning rate, schedule, optimizer steps, save steps and tasks as
    GRPO, on oracle traces instead of sampled completions. Checkpoints and their evals go
    to DIR/sft-control/; returns the last step."""
    from datasets import Dataset
    from peft import LoraConfig
    from trl import SFTConfig, SFTTrainer

    folder = out / CONTROL_DIR
    g = cfg.grpo.options
    tokenizer = processing_class(policy)
    saved = folder / "budget.json"
    stored = read_budget(saved) if resume and saved.exists() else None
    rows, budget = control_rows(cfg, pool, getattr(tokenizer, "tokenizer", tokenizer), out, stored)
    keep = ("learning_rate", "lr_scheduler_type", "warmup_steps", "warmup_ratio", "seed")
    keep += ("weight_decay", "max_grad_norm", "adam_beta1", "adam_beta2", "optim", "bf16")
    options = trainer_options(
        {
            **SFT_CONTROL,
            **{k: g[k] for k in keep if k in g},
            "per_device_train_batch_size": budget["batch"],
            "save_steps": g["save_steps"],
            "logging_steps": g["logging_steps"],
        },
        cfg.model.dtype,
    )
    args = SFTConfig(
        output_dir=str(folder),
        max_steps=cfg.grpo.steps,
        model_init_kwargs={"dtype": torch_dtype(cfg.model.dtype)},
        **options,
    )
    if trainer_is_main():
        folder.mkdir(parents=True, exist_ok=True)
        if stored is None:  # written once, when the control is first trained
            write_json(saved, budget)
        print(f"SFT control: {json.dumps(budget)}", flush=True)
    last = checkpoints(folder) if resume else []
    if last and checkpoint_step(last[-1]) >= cfg.grpo.steps:
        return checkpoint_step(last[-1])  # every step is trained
    hook = EvalHook(cfg, folder, policy, device, report_dir=out)
    trainer = SFTTrainer(
        model=policy,
        args=args,
        train_dataset=image_columns(Dataset.from_list(rows), cfg.data),
        processing_class=tokenizer,
        peft_config=LoraConfig(task_type="CAUSAL_LM", **cfg.lora.options),
        callbacks=[hook],
    )
    hook.trainer = trainer
    trainer.train(resume_from_checkpoint=str(last[-1]) if last else None)
    if trainer.accelerator.is_main_process:
        trainer.state.save_to_json(str(folder / "trainer_state.json"))
        (folder / "README.md").unlink(
            missing_ok=True
        )  # TRL's card; the run's card is DIR/README.md
    trainer.accelerator.wait_for_everyone()
    return trainer.state.global_step


def grpo_stream_options(cfg: TrainConfig, pool: TaskPool, curriculum: Curriculum | None) -> dict:
    """The arguments of `train.data.stream` that GRPO's prompts are drawn with (the trainer's
    dataset and `python -m train.export` alike): the GRPO seed, the prompts of one generation
    batch over every process as a block, one domain per block when configured, and N from the
    curriculum's current level (else `grpo.actions`) at the time each row is drawn."""
    options = {**cfg.grpo.options}
    fixed = ActionCounts.parse(cfg.grpo.actions)

    class Counts:  # read by the data stream at the time each row is drawn
        def __call__(self) -> ActionCounts:
            return curriculum.counts() if curriculum is not None else fixed

    world = int(os.environ.get("WORLD_SIZE", "1"))
    steps = options.get("steps_per_generation") or options["gradient_accumulation_steps"]
    block = options["per_device_train_batch_size"] * steps * world // options["num_generations"]
    return {
        "pool": pool,
        "counts": Counts(),
        "seed": options["seed"],
        "block": block,
        "one_domain": cfg.grpo.one_domain_batches,
    }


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
    from trl import GRPOConfig, GRPOTrainer

    g = cfg.grpo
    options = trainer_options(g.options, cfg.model.dtype)
    dataset = IterableDataset.from_generator(
        stream, gen_kwargs=grpo_stream_options(cfg, pool, curriculum)
    )
    funcs, weights = build_rewards(cfg.rewards, scorer_for, reward_table())
    generation = {
        **generation_options(device, cfg.model.dtype),
        **(options.pop("generation_kwargs", None) or {}),
    }
    args = GRPOConfig(
        output_dir=str(out),
        max_steps=g.steps,
        reward_weights=weights,
        model_init_kwargs={"dtype": torch_dtype(cfg.model.dtype)},
        generation_kwargs=generation or None,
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
        processing_class=processing_class(policy),
        peft_config=peft_config,
        callbacks=callbacks,
    )
    hook.trainer = trainer
    if g.merged_generation:
        generate_from_merged_copy(trainer.model)
    return trainer


def grpo(
    cfg: TrainConfig,
    policy: str,
    pool: TaskPool,
    out: Path,
    resume: bool,
    device: str,
) -> int:
    """Train (or continue from the last checkpoint) and save the final adapter; returns the
    last global step."""
    curriculum = Curriculum(cfg.curriculum) if cfg.curriculum.enabled else None
    last = checkpoints(out) if resume else []
    if last and checkpoint_step(last[-1]) >= cfg.grpo.steps:
        # every step is trained: resuming the trainer here would train one more
        if trainer_is_main() and not (out / "final" / "adapter_config.json").exists():
            shutil.rmtree(out / "final", ignore_errors=True)
            shutil.copytree(last[-1], out / "final", ignore=shutil.ignore_patterns(*RESUME_ONLY))
        return checkpoint_step(last[-1])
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
