"""Atomic writes that never destroy what this tool did not write."""

from __future__ import annotations

import contextlib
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
# In a folder this tool does not own: the names of the files it wrote there, the only ones
# it may replace.
FILES_WRITTEN = ".statetrack-files"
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
        check_owned(path)
    elif target.exists() and directory:
        raise DataError(f"output {path} is a file; a folder output needs a new path")
    elif target.exists() and not _wrote(target):
        raise DataError(
            f"output {path} exists and was not written by this tool; remove it or choose a new path"
        )
    return target


def _written_here(folder: Path) -> list[str]:
    try:
        return (folder / FILES_WRITTEN).read_text(encoding="utf-8", errors="replace").split("\n")
    except OSError:
        return []


def _wrote(target: Path) -> bool:
    """The file is this tool's: its folder carries the output marker, or lists the file."""
    folder = target.parent
    return (folder / OUTPUT_MARKER).exists() or target.name in _written_here(folder)


def _record_written(target: Path) -> None:
    """Note a file output in a folder this tool does not own, so a later run may replace it."""
    folder = target.parent
    names = [n for n in _written_here(folder) if n]
    if (folder / OUTPUT_MARKER).exists() or target.name in names:
        return
    with contextlib.suppress(OSError):
        (folder / FILES_WRITTEN).write_text("\n".join([*names, target.name]) + "\n")


def check_owned(path: str | os.PathLike, own: Iterable[str] = ()) -> None:
    """Refuse a folder output this tool may not write into: an existing file, or a folder
    that holds anything and no output marker (the user's files, or another tool's); the names
    in `own` (the caller's lock files) do not count."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise DataError(f"output {path} is a file; a folder output needs a new path")
    if not folder.is_dir():
        return
    try:
        names = {p.name for p in folder.iterdir()}  # one listing: the marker is in it or not
    except OSError as exc:
        raise DataError(f"cannot read output folder {path}: {exc.strerror}") from None
    foreign = sorted(names - {FILES_WRITTEN, *own})
    if foreign and OUTPUT_MARKER not in names:
        raise DataError(
            f"output folder {path} holds {foreign[0]}, not written by this tool; "
            "choose a new or empty folder"
        )


def own_folder(path: str | os.PathLike) -> Path:
    """An output folder this tool writes files into (a run folder, an export): created with
    the output marker when new or empty, used as it is when it carries the marker, refused
    otherwise (`check_owned`), so no file of the user's is replaced or merged."""
    folder = Path(path)
    check_owned(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / OUTPUT_MARKER).touch()
    except OSError as exc:
        raise DataError(f"cannot create output folder {path}: {exc.strerror}") from None
    return folder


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
        (tmp / OUTPUT_MARKER).touch()  # this tool's folder from the start
    else:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent)
        os.close(fd)
        tmp = Path(name)
    try:
        yield tmp
        if directory:
            check_output(target, inputs, directory)  # the folder may have changed meanwhile
            if target.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=parent))
                os.replace(target, old / "x")
                os.replace(tmp, target)
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.replace(tmp, target)
        else:
            check_output(target, inputs, directory)
            os.replace(tmp, target)
            _record_written(target)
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
