"""The timing helper the benchmark scripts share."""

from __future__ import annotations

import time
from collections.abc import Callable

from transformers import TrainerCallback


def best_of(fn: Callable[[], object], repeats: int, warmup: bool = False) -> float:
    """The fastest of `repeats` timed calls, after one untimed call when `warmup`."""
    if warmup:
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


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
