"""An output folder of a benchmark run: lock, config, response files and summary.

Responses are appended and flushed one batch at a time, so a killed run loses at most the batch
in flight. On `--resume` a truncated last line is dropped, failed rows are retried, and the file
is compacted to one row per example before new rows are added.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
from pathlib import Path

from common.config import config_changes
from common.errors import ConfigError, DataError
from common.files import OUTPUT_MARKER, atomic_path, check_owned, read_json_object, write_json

PACKAGES = ("common", "data_gen", "rewards", "evals")
# A training run folder holds evals/<name>/ (base, warm-start, checkpoint-N, final) and, once
# the compute-matched control has run, CONTROL_DIR/evals/<name>/ in the same layout.
CONTROL_DIR = "sft-control"
# The training seconds a run folder (or its control) had spent at each eval and check
# (written by `train.compute`).
COMPUTE_FILE = "compute.json"
INPUTS = "input_sha256"  # config key: path -> content hash of each local input


def compute_points(folder: str | Path) -> list[dict]:
    """The compute points of a run folder (empty when it has none); a file that is not JSON
    or does not hold a list of points is one line naming it."""
    path = Path(folder) / COMPUTE_FILE
    points = read_json_object(path, default={}).get("points", [])
    good = isinstance(points, list) and all(
        isinstance(p, dict)
        and all(isinstance(p.get(k), int | float) and p[k] >= 0 for k in ("cpu_s", "wall_s"))
        for p in points
    )
    if not good:
        raise DataError(f"{path}: points must be a list of {{stage, eval, cpu_s, wall_s}}")
    return points


def code_sha256() -> str:
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for path in sorted(p for pkg in PACKAGES for p in (root / pkg).glob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()


class RunDir:
    """A run folder, locked for one process at a time with `flock` on the folder itself:
    the lock is atomic and the kernel drops it when its process dies, so a killed run never
    blocks the folder. `.running` holds the owner's pid, for the message only."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.lock = self.path / ".running"
        self._fd: int | None = None
        self._config: dict | None = None  # set by check_config, written by start

    def __enter__(self) -> RunDir:
        check_owned(self.path, [self.lock.name])  # never the user's (or another tool's)
        self._created = not self.path.exists()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDONLY)
        except OSError as exc:
            raise ConfigError(f"cannot use {self.path} as a run folder: {exc.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            try:
                owner = self.lock.read_text().strip() or "another process"
            except OSError:
                owner = "another process"
            raise ConfigError(f"{self.path} is in use by process {owner}") from None
        self._fd = fd
        try:
            (self.path / OUTPUT_MARKER).touch()  # new or empty: from here on, this tool's
            self.lock.write_text(str(os.getpid()))
        except OSError as exc:
            self.__exit__()
            raise ConfigError(f"{self.path} is not writable: {exc.strerror}") from None
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fd is None:
            return
        self.lock.unlink(missing_ok=True)
        if self._created and all(p.name == OUTPUT_MARKER for p in self.path.iterdir()):
            shutil.rmtree(self.path, ignore_errors=True)  # a run that never started: no folder
        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = None

    def check_config(self, config: dict, resume: bool) -> None:
        """Check the run's config against a stored one (on resume, they must match); it is
        written by `start`, once the model and data have loaded."""
        path = self.path / "config.json"
        config = json.loads(json.dumps(config))
        if path.exists():
            stored = read_json_object(path)
            if not resume:
                raise ConfigError(f"{self.path} already holds a run; use a new folder or --resume")
            changed = config_changes(stored, config, ["code_sha256"])
            if changed == [INPUTS]:
                inputs = stored.get(INPUTS) or {}
                names = [k for k in config[INPUTS] if inputs.get(k) != config[INPUTS][k]]
                raise ConfigError(
                    f"--resume: {', '.join(names)} changed since the run started; "
                    "restore it or start a new --output"
                )
            if changed:
                raise ConfigError(
                    f"--resume with a changed configuration ({', '.join(changed)}); "
                    "use the original options or a new folder"
                )
        elif resume:
            raise ConfigError(f"no run to resume in {self.path}")
        self._config = config

    def start(self) -> None:
        """Write config.json (if new): from here on the folder holds this run."""
        path = self.path / "config.json"
        if not path.exists() and self._config is not None:
            write_json(path, self._config)

    def read_rows(self, name: str, repair: bool = False) -> list[dict]:
        """Rows of a response file; with `repair`, an unterminated last line is dropped."""
        path = self.path / name
        if not path.exists():
            return []
        data = path.read_bytes()
        lines = data.splitlines(keepends=True)
        rows = []
        for number, line in enumerate(lines, start=1):
            try:
                row = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError):
                if repair and number == len(lines) and not line.endswith(b"\n"):
                    break  # a write cut short by a kill
                raise DataError(f"{path}:{number}: not valid JSON") from None
            if not isinstance(row, dict):
                raise DataError(f"{path}:{number}: not a JSON object")
            rows.append(row)
        return rows

    def compact(self, name: str) -> dict[str, dict]:
        """Keep the last successful row per example, dropping failed ones (to be retried);
        the file is rewritten atomically. Returns the kept rows by example id."""
        good: dict[str, dict] = {}
        for row in self.read_rows(name, repair=True):
            if not row.get("error"):
                good[row["example_id"]] = row
        path = self.path / name
        if path.exists():
            with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as out:
                for row in good.values():
                    out.write(json.dumps(row) + "\n")
        return good

    def append(self, name: str, rows: list[dict]) -> None:
        with open(self.path / name, "a", encoding="utf-8") as out:
            out.write("".join(json.dumps(row) + "\n" for row in rows))
            out.flush()
            os.fsync(out.fileno())

    def update_summary(self, key: str, summary: dict) -> None:
        path = self.path / "summary.json"
        summaries = read_json_object(path, default={})
        summaries[key] = summary
        write_json(path, summaries)
