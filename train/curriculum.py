"""A curriculum over the number of actions: promote above `raise_above` recent accuracy,
demote below `lower_below`; its state is saved with every checkpoint."""

from __future__ import annotations

from pathlib import Path

from transformers import TrainerCallback

from common.errors import DataError
from common.files import read_json_object, write_json
from data_gen.tasks import ActionCounts
from train.config import CurriculumSection

STATE_FILE = "curriculum.json"


class Curriculum:
    def __init__(self, cfg: CurriculumSection) -> None:
        self.cfg = cfg
        self.levels = [ActionCounts.parse(level) for level in cfg.levels]
        self.level = cfg.start_level
        self.recent: list[float] = []
        self.events: list[dict] = []

    def counts(self) -> ActionCounts:
        return self.levels[self.level]

    def record(self, accuracy: float, step: int) -> None:
        self.recent.append(float(accuracy))
        if len(self.recent) < self.cfg.window:
            return
        mean = sum(self.recent[-self.cfg.window :]) / self.cfg.window
        move = 0
        if mean > self.cfg.raise_above and self.level < len(self.levels) - 1:
            move = 1
        elif mean < self.cfg.lower_below and self.level > 0:
            move = -1
        if move:
            self.level += move
            self.recent = []
            self.events.append({"step": step, "level": self.level, "accuracy": mean})

    def state_dict(self) -> dict:
        return {"level": self.level, "recent": self.recent, "events": self.events}

    def load_state_dict(self, state: dict) -> None:
        self.level = min(int(state["level"]), len(self.levels) - 1)
        self.recent = [float(x) for x in state.get("recent", [])]
        self.events = list(state.get("events", []))

    def save(self, folder: str | Path) -> None:
        write_json(Path(folder, STATE_FILE), self.state_dict())

    def load(self, folder: str | Path) -> bool:
        path = Path(folder, STATE_FILE)
        if not path.exists():
            return False
        try:
            self.load_state_dict(read_json_object(path))
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(
                f"{path}: not a curriculum state ({type(exc).__name__}: {exc})"
            ) from None
        return True


class CurriculumCallback(TrainerCallback):
    """Feeds each logged step's mean correctness to the curriculum; saves it per checkpoint.

    Logged metrics are already averaged over all processes, so every process takes the same
    decisions."""

    def __init__(self, curriculum: Curriculum) -> None:
        self.curriculum = curriculum
        self.key = f"rewards/{curriculum.cfg.metric}/mean"

    def on_log(self, args, state, control, logs=None, **kwargs):
        if logs and self.key in logs and logs[self.key] is not None:
            before = self.curriculum.level
            self.curriculum.record(logs[self.key], state.global_step)
            level = self.curriculum.level
            if level != before and state.is_world_process_zero:
                actions = self.curriculum.cfg.levels[level]
                print(
                    f"curriculum: step {state.global_step}, level {before} -> {level} "
                    f"(actions {actions})",
                    flush=True,
                )

    def on_save(self, args, state, control, **kwargs):
        if state.is_world_process_zero:
            self.curriculum.save(Path(args.output_dir) / f"checkpoint-{state.global_step}")
