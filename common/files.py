"""Atomic writes that never destroy what this tool did not write."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from common.errors import DataError

# Written into every folder output; only a folder holding it may be replaced.
OUTPUT_MARKER = ".statetrack-output"
COMPLETE = ".complete"  # in a stage's or an eval's folder once all of its work is written


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def check_output(
    path: str | os.PathLike, inputs: Iterable[str | os.PathLike] = (), directory: bool = False
) -> Path:
    """Refuse an output that would destroy what this tool did not write: an input (or a
    folder holding one, or a path inside an input folder), a folder for a file output, or a
    non-empty folder without the output marker."""
    target = Path(path).resolve()
    for item in inputs:
        source = Path(item).resolve()
        if _inside(target, source) or _inside(source, target):
            raise DataError(f"output {path} would overwrite the input {item}; choose another path")
    if target.is_dir() and not target.is_symlink():
        if not directory:
            raise DataError(f"output {path} is a folder; give a file path")
        if any(target.iterdir()) and not (target / OUTPUT_MARKER).exists():
            raise DataError(
                f"output folder {path} is not empty and was not written by this tool; "
                "choose a new or empty folder"
            )
    elif target.exists() and directory:
        raise DataError(f"output {path} is a file; a folder output needs a new path")
    return target


@contextmanager
def atomic_path(
    path: str | os.PathLike,
    directory: bool = False,
    inputs: Iterable[str | os.PathLike] = (),
) -> Iterator[Path]:
    """Yield a temporary sibling of `path`; it replaces `path` only if the block succeeds.

    A folder output gets the output marker; an existing folder is replaced only when it
    holds one (see `check_output`). The temporary file or folder is removed on every exit
    path, signals turned into exceptions included."""
    target = Path(path)
    check_output(target, inputs, directory)
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DataError(f"cannot create output folder {parent}: {exc.strerror}") from None
    if not os.access(parent, os.W_OK):
        raise DataError(f"output folder {parent} is not writable")
    if directory:
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent))
    else:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent)
        os.close(fd)
        tmp = Path(name)
    try:
        yield tmp
        if directory:
            (tmp / OUTPUT_MARKER).touch()
            check_output(target, inputs, directory)  # the folder may have changed meanwhile
            if target.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=parent))
                os.replace(target, old / "x")
                os.replace(tmp, target)
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.replace(tmp, target)
        else:
            os.replace(tmp, target)
    except BaseException:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
        raise


def read_json_object(path: str | os.PathLike, default: dict | None = None) -> dict:
    """A JSON object from a file; `default` when the file is missing and a default is given.
    Unreadable, truncated or non-object JSON is a one-line DataError naming the file."""
    path = Path(path)
    if default is not None and not path.exists():
        return default
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise DataError(f"{path}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise DataError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def write_json(path: str | os.PathLike, obj: object) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2) + "\n")
