"""Training compute: the CPU and wall seconds a run spent training, evals and the warm
start's accuracy checks left out, recorded at every eval and check in `DIR/compute.json`, so
recipes are compared by held-out accuracy per CPU-minute (`benchmarks/learning_per_cpu.py`).

CPU seconds are the process's own (`time.process_time`, every thread: on 2 busy cores about
twice the wall seconds). A resumed run adds its seconds to the last point the killed run
recorded; the control (`DIR/sft-control/`) starts from the run's warm-start point. A run
whose base was pretrained on generic skills starts from the seconds that took
(`DIR/base-model/skills.json`): it is training, done before this process's clock began.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from common.files import read_json_object, write_json
from evals.rundir import COMPUTE_FILE, CONTROL_DIR, compute_points
from train.config import BASE_DIR
from train.skills_base import REPORT


class Clock:
    """This process's CPU and wall seconds, less those spent inside `paused()` blocks; read
    inside one, it gives the time at which the outermost pause began."""

    def __init__(self) -> None:
        self.cpu0, self.wall0 = time.process_time(), time.perf_counter()
        self.paused_cpu = self.paused_wall = 0.0
        self.depth = 0
        self.pause_start = (0.0, 0.0)

    @contextmanager
    def paused(self) -> Iterator[None]:
        if self.depth == 0:
            self.pause_start = (time.process_time(), time.perf_counter())
        self.depth += 1
        try:
            yield
        finally:
            self.depth -= 1
            if self.depth == 0:
                self.paused_cpu += time.process_time() - self.pause_start[0]
                self.paused_wall += time.perf_counter() - self.pause_start[1]

    def read(self) -> tuple[float, float]:
        cpu, wall = self.pause_start if self.depth else (time.process_time(), time.perf_counter())
        return cpu - self.cpu0 - self.paused_cpu, wall - self.wall0 - self.paused_wall


CLOCK = Clock()  # one per process: the job runs one run per process


class Ledger:
    """The compute points of one folder (a run, or its control)."""

    def __init__(self, folder: Path, start_from: Path | None = None, label: str = "") -> None:
        self.path = Path(folder) / COMPUTE_FILE
        self.points = compute_points(folder)
        if self.points:  # a resumed run continues from what the killed one recorded
            last = self.points[-1]
            self.offset = (last["cpu_s"], last["wall_s"])
        elif start_from:  # the control continues from the run's warm-start point
            start = [p for p in compute_points(start_from) if p["eval"] == label]
            self.offset = (start[-1]["cpu_s"], start[-1]["wall_s"]) if start else (0.0, 0.0)
        else:
            self.offset = base_seconds(Path(folder))
        self.clock0 = CLOCK.read()

    def record(self, stage: str, eval_name: str | None = None, **extra) -> dict:
        """A point: cumulative training seconds of the folder's run so far."""
        cpu, wall = CLOCK.read()
        point = {
            "stage": stage,
            "eval": eval_name,
            "cpu_s": round(self.offset[0] + cpu - self.clock0[0], 2),
            "wall_s": round(self.offset[1] + wall - self.clock0[1], 2),
            **extra,
        }
        self.points.append(point)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        write_json(self.path, {"points": self.points})
        return point


def base_seconds(folder: Path) -> tuple[float, float]:
    """The CPU and wall seconds the run's skills base took to train, else zeros."""
    report = folder / BASE_DIR / REPORT
    if not report.exists():
        return 0.0, 0.0
    spent = read_json_object(report)
    return float(spent.get("cpu_s", 0.0)), float(spent.get("wall_s", 0.0))


_LEDGERS: dict[Path, Ledger] = {}


def ledger(folder: Path) -> Ledger:
    """The ledger of a run folder, or of its control (which starts from the run's warm
    start), one per process."""
    folder = Path(folder)
    if folder not in _LEDGERS:
        control = folder.name == CONTROL_DIR
        _LEDGERS[folder] = Ledger(folder, folder.parent if control else None, "warm-start")
    return _LEDGERS[folder]
