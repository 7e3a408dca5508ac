"""What `--out` will and will not overwrite, and what a killed or failed run leaves behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from common.files import OUTPUT_MARKER
from data_gen.cli import main
from data_gen.records import MAX_ROWS, read_records

ARGS = ["shell", "--split", "train", "--n", "2", "--actions", "5"]


def test_unrelated_folder_is_never_replaced(tmp_path, capsys):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "notes.txt").write_text("keep me")
    assert main([*ARGS, "--out", str(folder)]) == 2
    assert "not written by this tool" in capsys.readouterr().err
    assert (folder / "notes.txt").read_text() == "keep me"


def test_working_directory_as_output_is_refused(tmp_path, monkeypatch, capsys):
    (tmp_path / "precious.py").write_text("x = 1")
    monkeypatch.chdir(tmp_path)
    assert main([*ARGS, "--out", "."]) == 2
    assert (tmp_path / "precious.py").read_text() == "x = 1"
    assert capsys.readouterr().err.count("\n") == 1


def test_folder_this_tool_wrote_is_replaced(tmp_path):
    out = tmp_path / "ds"
    assert main([*ARGS, "--out", str(out)]) == 0
    assert (out / OUTPUT_MARKER).exists()
    assert main([*ARGS[:4], "3", *ARGS[5:], "--out", str(out)]) == 0
    assert len(list(read_records(out))) == 3
    assert [p.name for p in tmp_path.iterdir()] == ["ds"]


def test_empty_folder_may_be_used(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    assert main([*ARGS, "--out", str(out)]) == 0
    assert len(list(read_records(out))) == 2


def test_file_output_onto_a_folder_is_refused(tmp_path, capsys):
    folder = tmp_path / "x.jsonl"
    folder.mkdir()
    (folder / "a").write_text("a")
    assert main([*ARGS, "--out", str(folder)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert (folder / "a").exists()


def test_output_equal_to_the_pgn_input_is_refused(tmp_path, capsys):
    pgn = tmp_path / "g.pgn"
    text = '[Event "x"]\n\n1. e4 e5 2. Nf3 Nc6 3. Bb5 a6 *\n'
    pgn.write_text(text)
    argv = ["chess", "--split", "train", "--n", "1", "--actions", "2", "--pgn", str(pgn)]
    assert main([*argv, "--format", "jsonl", "--out", str(pgn)]) == 2
    assert "would overwrite the input" in capsys.readouterr().err
    assert pgn.read_text() == text


def test_output_inside_or_around_an_input_folder_is_refused(tmp_path, catbench_dir, capsys):
    erfgc = catbench_dir / "erfgc"
    for out in (erfgc, erfgc / "q.jsonl", catbench_dir):
        assert main(["procedures", "--erfgc", str(erfgc), "--out", str(out)]) == 2
        assert "would overwrite the input" in capsys.readouterr().err


def test_format_must_agree_with_the_suffix(tmp_path, capsys):
    out = tmp_path / "a.jsonl"
    assert main([*ARGS, "--format", "parquet", "--out", str(out)]) == 2
    assert "does not match" in capsys.readouterr().err
    assert not out.exists()


def test_failed_log_folder_leaves_nothing(tmp_path, monkeypatch):
    from data_gen.crafting import episodes

    real, calls = episodes.sim_episode, []

    def dying(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(episodes, "sim_episode", dying)
    assert main(["minecraft-logs", "--n", "5", "--out", str(tmp_path / "logs")]) == 130
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(episodes, "sim_episode", real)
    assert main(["minecraft-logs", "--n", "2", "--out", str(tmp_path / "logs")]) == 0
    assert sorted(p.name for p in (tmp_path / "logs").iterdir()) == [
        OUTPUT_MARKER,
        "sim-train-000000.jsonl",
        "sim-train-000001.jsonl",
    ]


def _temp_files(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_sigterm_removes_the_temporary_file(tmp_path):
    out = tmp_path / "big.jsonl"
    argv = ["-m", "data_gen", "shell", "--split", "train", "--n", str(MAX_ROWS)]
    proc = subprocess.Popen(
        [sys.executable, *argv, "--out", str(out)], stderr=subprocess.DEVNULL, env=os.environ
    )
    deadline = time.monotonic() + 60
    while not _temp_files(tmp_path) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _temp_files(tmp_path), "the generator never started writing"
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 130
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["plain", "q.jsonl"])
def test_reference_output_onto_its_inputs_is_refused(tmp_path, catbench_dir, name, capsys):
    from evals.cli import main as evals_main

    model_dir = catbench_dir / "reference_answers" / "gpt-4o-2024-05-13"
    questions = catbench_dir / "catbench_test_real_2840.jsonl"
    argv = ["catbench", "reference", "--questions", str(questions), "--model-dir", str(model_dir)]
    assert evals_main([*argv, "--out", str(model_dir / name)]) == 2
    assert "would overwrite the input" in capsys.readouterr().err
