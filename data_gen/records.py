"""Reading and writing records: JSON Lines, Parquet and `datasets` folders, one reader for all.

Fields named `image_*` hold PNG images: bytes in memory, `data:image/png;base64,...` strings in
JSON Lines, and the Hugging Face `Image` struct (`{"bytes", "path"}`) in Parquet and datasets,
as in the official MET-Bench files.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import os
import re
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from common.errors import DataError
from common.files import atomic_path
from data_gen.images import DATA_URL, as_png, is_image_field

FORMATS = ("jsonl", "parquet", "dataset")

MAX_ROWS = 10_000_000  # records, rows or episodes one command writes


def fingerprint(value: Any) -> str:
    """SHA-256 of compact, key-sorted JSON: the official MET-Bench task fingerprint."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


class RecordError(DataError):
    """A record that is not a task of its domain, at position `index` (0-based) of its
    source; whoever knows the source names the file and line (`locate`)."""

    def __init__(self, index: int, detail: str) -> None:
        super().__init__(f"test row {index}: {detail}")
        self.index, self.detail = index, detail


def locate(path: str | os.PathLike, index: int) -> str:
    """`FILE:LINE` of the index-th record of a JSON Lines file (blank lines skipped, as the
    reader does), `FILE row N` of a table."""
    if not Path(path).is_dir() and infer_format(path) == "jsonl":
        for k, (number, _) in enumerate(json_lines(path, errors="replace")):
            if k == index:
                return f"{path}:{number}"
    return f"{path} row {index}"


def content_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes, or of a folder's files (relative names and bytes, in name
    order): what a run stores to know its input has not changed."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"no such file or folder: {path}")
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    digest = hashlib.sha256()
    try:
        for file in files:
            if path.is_dir():
                digest.update(str(file.relative_to(path)).encode() + b"\0")
            with file.open("rb") as handle:
                for block in iter(lambda: handle.read(1 << 20), b""):
                    digest.update(block)
    except OSError as exc:
        raise DataError(f"{path}: {exc.strerror}") from None
    return digest.hexdigest()


def record_int(value: Any, name: str, low: int, high: int) -> int:
    """`value` as a record field that must be an integer in low..high (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise DataError(f"{name}: must be an integer in {low}..{high}, got {value!r}")
    return value


def _to_json_image(value: Any) -> Any:
    if isinstance(value, (bytes, bytearray)):
        return DATA_URL + base64.b64encode(value).decode("ascii")
    if isinstance(value, list):
        return [_to_json_image(v) for v in value]
    return value


_ANY_DATA_URL = re.compile(r"data:image/[\w.+-]+;base64,")


def _to_bytes(value: Any, where: str) -> Any:
    """PNG bytes of an image field's value (an image in another format is converted)."""
    if isinstance(value, list):
        return [_to_bytes(v, f"{where}[{k}]") for k, v in enumerate(value)]
    if isinstance(value, (bytes, bytearray)):
        return as_png(bytes(value), where)
    if isinstance(value, str):
        found = _ANY_DATA_URL.match(value)
        if found is None:
            raise DataError(f"{where}: text that is not an image data URL (data:image/...;base64,)")
        try:
            return as_png(base64.b64decode(value[found.end() :], validate=True), where)
        except binascii.Error:
            raise DataError(f"{where}: the image data URL is not valid base64") from None
    if isinstance(value, dict):
        if value.get("bytes") is not None:
            return as_png(bytes(value["bytes"]), where)
        if value.get("path"):
            try:
                return as_png(Path(value["path"]).read_bytes(), where)
            except OSError as exc:
                raise DataError(f"{where}: cannot read image {value['path']}: {exc}") from None
    raise DataError(f"{where}: not an image (bytes, a data URL or a {{bytes, path}} struct)")


def normalise(record: dict, where: str = "record") -> dict:
    """Images as PNG bytes, whatever file format the record came from (an image in another
    format Pillow reads is converted; a value that is not an image is a DataError)."""
    for key, value in record.items():
        if is_image_field(key) and value is not None:
            record[key] = _to_bytes(value, f"{where}: {key}")
    return record


def to_json_line(record: dict) -> str:
    row = {k: (_to_json_image(v) if is_image_field(k) else v) for k, v in record.items()}
    return json.dumps(row, ensure_ascii=False, separators=(",", ":"))


_SUFFIX_FORMATS = {".jsonl": "jsonl", ".json": "jsonl", ".parquet": "parquet", "": "dataset"}


def infer_format(path: str | os.PathLike, fmt: str | None = None) -> str:
    """The format named by `path`'s suffix (no suffix: a `datasets` folder); an explicit
    `fmt` must agree with a known suffix, and an unknown suffix needs one."""
    if fmt is not None and fmt not in FORMATS:
        raise DataError(f"unknown format {fmt!r} (choose from {', '.join(FORMATS)})")
    implied = _SUFFIX_FORMATS.get(Path(path).suffix.lower())
    if implied is None:
        if fmt is None:
            raise DataError(f"cannot tell the format of {path} from its suffix; pass --format")
        return fmt
    if fmt is not None and fmt != implied:
        raise DataError(
            f"--format {fmt} does not match {path} (its suffix means {implied}); "
            "change the suffix or the format"
        )
    return implied


def _json_mixed_columns(rows: list[dict]) -> None:
    """A column holding values of several JSON types (question rows: a count, an inventory
    object, a step list) cannot be a Parquet column; its values become JSON text, which
    every scorer reads back."""
    kinds: dict[str, set[type]] = {}
    for row in rows:
        for key, value in row.items():
            if value is not None and not is_image_field(key):
                kind = float if type(value) is int else type(value)  # ints and floats mix
                kinds.setdefault(key, set()).add(kind)
    mixed = [k for k, types in kinds.items() if len(types) > 1]
    for row in rows:
        for key in mixed:
            value = row.get(key)
            if value is not None and not isinstance(value, str):
                row[key] = json.dumps(value, sort_keys=True)


def _hf_dataset(records: list[dict]):
    from datasets import Dataset, Image, List

    rows = []
    for record in records:
        row = dict(record)
        for key, value in row.items():
            if is_image_field(key) and value is not None:
                row[key] = (
                    [{"bytes": v, "path": None} for v in value]
                    if isinstance(value, list)
                    else {"bytes": value, "path": None}
                )
        rows.append(row)
    _json_mixed_columns(rows)
    dataset = Dataset.from_list(rows)
    for key in dataset.column_names:
        if is_image_field(key) and records:
            feature = List(Image()) if isinstance(records[0][key], list) else Image()
            dataset = dataset.cast_column(key, feature)
    return dataset


def write_records(
    records: Iterable[dict],
    path: str | os.PathLike,
    fmt: str | None = None,
    inputs: Iterable[str | os.PathLike] = (),
) -> int:
    """Write all records atomically: a killed or failed run leaves no partial output, and
    nothing this tool did not write is overwritten (see `check_output`)."""
    fmt = infer_format(path, fmt)
    inputs = [i for i in inputs if i]
    count = 0
    if fmt == "jsonl":
        with atomic_path(path, inputs=inputs) as tmp, open(tmp, "w", encoding="utf-8") as out:
            for record in records:
                out.write(to_json_line(record))
                out.write("\n")
                count += 1
        return count
    rows = list(records)
    with atomic_path(path, directory=fmt == "dataset", inputs=inputs) as tmp:
        dataset = _hf_dataset(rows)
        if fmt == "parquet":
            dataset.to_parquet(str(tmp))
        else:
            dataset.save_to_disk(str(tmp))
    return len(rows)


def json_lines(path: str | os.PathLike, errors: str = "strict") -> Iterator[tuple[int, Any]]:
    """(line number, value) for every non-blank line of a JSON Lines file; a missing file,
    bytes that are not UTF-8 or a bad line is a DataError that names the file (and line)."""
    try:
        with open(path, "rb") as handle:
            for number, raw in enumerate(handle, start=1):
                try:
                    line = raw.decode("utf-8", errors=errors)
                except UnicodeDecodeError:
                    raise DataError(f"{path}:{number}: not valid UTF-8") from None
                if not line.strip():
                    continue
                try:
                    yield number, json.loads(line)
                except json.JSONDecodeError as exc:
                    raise DataError(f"{path}:{number}: not valid JSON ({exc.msg})") from None
                except RecursionError:
                    raise DataError(f"{path}:{number}: JSON nested too deeply") from None
    except OSError as exc:
        raise DataError(f"{path}: {exc.strerror}") from None


def _read_jsonl(path: Path) -> Iterator[dict]:
    for number, row in json_lines(path):
        if not isinstance(row, dict):
            raise DataError(f"{path}:{number}: expected a JSON object")
        yield normalise(row, f"{path}:{number}")


def _read_table(rows: Iterable[dict], path: Path) -> Iterator[dict]:
    for number, row in enumerate(rows):
        yield normalise(row, f"{path} row {number}")


def read_records(path: str | os.PathLike) -> Iterator[dict]:
    """Records from a .jsonl, a .parquet (official HF files included) or a `datasets` folder."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"no such file or folder: {path}")
    fmt = "dataset" if path.is_dir() else infer_format(path)
    if fmt == "jsonl":
        return _read_jsonl(path)
    if fmt == "parquet":
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(path)
        except Exception as exc:  # pyarrow raises several types for corrupt files
            raise DataError(f"{path}: not a readable Parquet file ({exc})") from None
        return _read_table(table.to_pylist(), path)
    from datasets import Image, List, load_from_disk

    try:
        dataset = load_from_disk(str(path))
    except Exception as exc:
        raise DataError(f"{path}: not a readable datasets folder ({exc})") from None
    for key, feature in dataset.features.items():
        if is_image_field(key):
            undecoded = (
                List(Image(decode=False)) if hasattr(feature, "feature") else Image(decode=False)
            )
            dataset = dataset.cast_column(key, undecoded)
    return _read_table(dataset, path)
