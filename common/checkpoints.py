"""The `checkpoint-N` folders a trainer saves, in step order: the one lookup the stages,
resume and the reports share (light: transformers' own last-checkpoint helper imports
torch, which a report does not need)."""

from __future__ import annotations

from pathlib import Path


def checkpoint_step(checkpoint: Path) -> int:
    """N of a `checkpoint-N` folder."""
    return int(checkpoint.name.split("-")[-1])


def checkpoints(folder: Path) -> list[Path]:
    """Every `checkpoint-N` folder in `folder`, by step."""
    found = [p for p in folder.glob("checkpoint-*") if p.name.split("-")[-1].isdigit()]
    return sorted(found, key=checkpoint_step)
