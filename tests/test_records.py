from __future__ import annotations

import pytest

from common.errors import DataError
from common.files import FILES_WRITTEN
from data_gen.domains.chess.domain import DOMAIN as CHESS
from data_gen.domains.chess.domain import ChessConfig
from data_gen.domains.shell import DOMAIN as SHELL
from data_gen.domains.shell import ShellConfig
from data_gen.records import read_records, write_records
from data_gen.tasks import select_examples

chess_records = CHESS.generate
shell_records = SHELL.generate


@pytest.mark.parametrize("name", ["out.jsonl", "out.parquet", "out_dataset"])
def test_round_trip_keeps_records_and_image_bytes(tmp_path, name):
    records = list(chess_records(ChessConfig(actions=12, images=3), "test", 0, 5))
    path = tmp_path / name
    assert write_records(records, path) == 5
    assert list(read_records(path)) == records


def test_official_hf_schema_parquet_loads_through_the_same_reader(tmp_path):
    from datasets import Dataset, Features, Image, List, Value

    records = list(shell_records(ShellConfig(actions=12, images=12), "test", 0, 30))
    features = Features(
        {
            "example_id": Value("string"),
            "initial_state": Value("int64"),
            "actions": List(Value("string")),
            "image_actions": List(Image()),
            "states": List(Value("int64")),
            "final_state": Value("int64"),
        }
    )
    rows = [
        dict(r, image_actions=[{"bytes": b, "path": None} for b in r["image_actions"]])
        for r in records
    ]
    path = tmp_path / "full-test.parquet"
    Dataset.from_list(rows, features=features).to_parquet(str(path))
    loaded = list(read_records(path))
    assert loaded == records
    assert select_examples(loaded, "shell", 20, 10) == select_examples(records, "shell", 20, 10)


def test_corrupt_jsonl_names_file_and_line(tmp_path):
    path = tmp_path / "bad.jsonl"
    path.write_text('{"example_id": "a"}\n{"example_id": \n')
    with pytest.raises(DataError, match=r"bad\.jsonl:2: not valid JSON"):
        list(read_records(path))


def test_missing_input_is_a_data_error(tmp_path):
    with pytest.raises(DataError, match="no such file"):
        read_records(tmp_path / "absent.jsonl")


def test_failed_write_leaves_no_file(tmp_path):
    def broken():
        yield from shell_records(ShellConfig(), "train", 0, 3)
        raise RuntimeError("generator died")

    path = tmp_path / "out.jsonl"
    with pytest.raises(RuntimeError):
        write_records(broken(), path)
    assert list(tmp_path.iterdir()) == []


def test_write_replaces_existing_output_atomically(tmp_path):
    path = tmp_path / "out.jsonl"
    write_records(shell_records(ShellConfig(), "train", 0, 3), path)
    write_records(shell_records(ShellConfig(), "train", 0, 5), path)
    assert len(list(read_records(path))) == 5
    # no temporary file left; the output noted as this tool's, so the second write could replace it
    assert sorted(p.name for p in tmp_path.iterdir()) == [FILES_WRITTEN, "out.jsonl"]
    (tmp_path / FILES_WRITTEN).unlink()  # now it reads as a file of the user's
    with pytest.raises(DataError, match="not written by this tool"):
        write_records(shell_records(ShellConfig(), "train", 0, 3), path)
    assert len(list(read_records(path))) == 5
