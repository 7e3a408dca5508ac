"""The per-step timer the training benchmarks share (a trainer callback)."""

from __future__ import annotations

import time

from transformers import TrainerCallback


class StepTimes(TrainerCallback):
    """Wall seconds and process CPU seconds of every optimiser step of a trainer."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.cpu: list[float] = []
        self.start = self.cpu_start = 0.0

    def on_step_begin(self, *args, **kwargs) -> None:
        self.start, self.cpu_start = time.perf_counter(), time.process_time()

    def on_step_end(self, *args, **kwargs) -> None:
        self.times.append(time.perf_counter() - self.start)
        self.cpu.append(time.process_time() - self.cpu_start)
