"""Episode logs in any of the formats read here (mclog/1, VPT contractor JSON Lines, MineRL
v0.4 stream folders), as checked mclog episodes."""

from __future__ import annotations

from pathlib import Path

from common.errors import DataError
from data_gen.crafting import mclog, minerl, vpt

FORMATS = ("mclog", "minerl", "vpt")


def load_log(path: Path, source: str) -> mclog.Episode:
    """One episode of a format (`FORMATS`), checked; errors name the file."""
    if source == "minerl":
        ep = minerl.load_minerl(path)
    elif source == "vpt":
        ep = vpt.load_vpt(path)
    else:
        ep = mclog.read_log(path)
    mclog.check(ep, str(path))
    return ep


def log_paths(root: str | Path, source: str) -> list[Path]:
    """The episodes of a folder: MineRL stream folders, else its `*.jsonl` files, sorted."""
    root = Path(root)
    if not root.is_dir():
        raise DataError(f"{root}: no such folder")
    if source == "minerl":
        return sorted(p for p in root.iterdir() if p.is_dir())
    return sorted(root.glob("*.jsonl"))
