"""The eval hook: after every saved checkpoint, MET-Bench (and CaT-Bench when configured) on
held-out test examples, written to `DIR/evals/<name>/` and logged into the trainer logs."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from transformers import TrainerCallback

from common.files import COMPLETE
from evals import catbench_run, metbench_run
from evals.backends.hf import HFBackend
from evals.report import write_report
from evals.rundir import CONTROL_DIR, RunDir
from evals.summaries import key_domain, load_summary
from train.compute import CLOCK, ledger
from train.config import TrainConfig


def evaluate(
    cfg: TrainConfig,
    out_dir: Path,
    name: str,
    model: str,
    adapter: str | None = None,
    device: str = "auto",
) -> dict:
    """Evaluate one model (base, warm start, checkpoint or final adapter) into evals/<name>;
    the training seconds spent so far are recorded beside it (`train.compute`), and the
    eval's own are not counted."""
    with CLOCK.paused():
        summary = _evaluate(cfg, out_dir, name, model, adapter, device)
    if name in ("base", "warm-start", "final"):
        stage = name
    else:
        stage = "control" if out_dir.name == CONTROL_DIR else "grpo"
    ledger(out_dir).record(stage, name, dtype=cfg.model.dtype)
    return summary


def _evaluate(
    cfg: TrainConfig, out_dir: Path, name: str, model: str, adapter: str | None, device: str
) -> dict:
    e = cfg.eval
    folder = out_dir / "evals" / name
    resume = (folder / "config.json").exists()
    backend: list[Any] = []

    def make_backend(max_tokens: int = e.max_tokens) -> HFBackend:
        if not backend:
            backend.append(
                HFBackend(
                    model,
                    adapter=adapter,
                    max_tokens=max_tokens,
                    batch_size=e.batch_size,
                    device=device,
                    dtype=cfg.model.dtype,
                )
            )
        backend[0].max_tokens = max_tokens
        return backend[0]

    config = {
        "model": model,
        "adapter": adapter,
        "dtype": cfg.model.dtype,
        "eval": dataclasses.asdict(e),
    }
    with RunDir(folder) as rundir:
        rundir.check_config(config, resume)
        metbench_run.run(e.metbench_options(resume), make_backend, rundir)
        catbench = e.catbench_options(resume)
        if catbench is not None:
            catbench_run.run(catbench, lambda: make_backend(e.catbench_max_tokens), rundir)
    (folder / COMPLETE).touch()  # every task scored: a killed eval lacks it and is resumed
    return load_summary(folder / "summary.json")


def flat_metrics(summary: dict) -> dict[str, float]:
    out = {}
    for key, s in summary.items():
        if s.get("status") == metbench_run.NO_SCORED_ROWS:
            continue
        if key.startswith("catbench/"):
            out[f"eval/{key}/macro_f1"] = s["macro_f1"]
            out[f"eval/{key}/tc"] = s["tc"]
        else:
            out[f"eval/{key}/accuracy"] = s["accuracy"]
            spec = key_domain(key)
            for name, _ in spec.scorer.extras if spec else ():
                if name in s:
                    out[f"eval/{key}/{name}"] = s[name]
    return out


@contextmanager
def preserved_rng() -> Iterator[None]:
    """Run a block without moving any global RNG (Python, NumPy, torch CPU and CUDA).

    Evaluating a checkpoint loads models, and loading a LoRA adapter draws random initial
    weights. The trainer saves its RNG state before the hook runs and a resumed run restores
    exactly that state, so the hook must leave the RNGs as it found them for a resumed run
    to sample the same completions as an uninterrupted one."""
    import random

    import numpy as np
    import torch

    state = (random.getstate(), np.random.get_state(), torch.random.get_rng_state())
    cuda = torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None
    try:
        yield
    finally:
        random.setstate(state[0])
        np.random.set_state(state[1])
        torch.random.set_rng_state(state[2])
        if cuda is not None:
            torch.cuda.set_rng_state_all(cuda)


class EvalHook(TrainerCallback):
    """On every save (main process only), evaluate base + that checkpoint's adapter."""

    def __init__(
        self,
        cfg: TrainConfig,
        out_dir: Path,
        base_model: str,
        device: str,
        report_dir: Path | None = None,
    ) -> None:
        self.cfg = cfg
        self.out_dir = out_dir
        self.report_dir = report_dir or out_dir  # the run folder whose report is rewritten
        self.base_model = base_model
        self.device = device
        self.trainer: Any = None

    def on_save(self, args, state, control, **kwargs):
        if not state.is_world_process_zero:
            return
        name = f"checkpoint-{state.global_step}"
        with preserved_rng(), CLOCK.paused():
            summary = evaluate(
                self.cfg,
                self.out_dir,
                name,
                self.base_model,
                str(Path(args.output_dir) / name),
                self.device,
            )
            write_report([str(self.report_dir)])
        if self.trainer is not None:
            self.trainer.log(flat_metrics(summary))
