from __future__ import annotations

import subprocess
import sys

import pytest

from data_gen.cli import main
from data_gen.records import read_records

ARGS = ["--split", "train", "--n", "20", "--actions", "30"]


def run(*argv: str) -> int:
    return main(list(argv))


@pytest.mark.parametrize(
    "domain,extra", [("shell", ["--images", "5"]), ("chess", ["--images", "3"])]
)
@pytest.mark.parametrize("suffix", [".jsonl", ".parquet"])
def test_same_seed_same_bytes_different_seed_different_records(tmp_path, domain, extra, suffix):
    a, b, c = (tmp_path / f"{x}{suffix}" for x in "abc")
    assert run(domain, *ARGS, *extra, "--seed", "4", "--out", str(a)) == 0
    assert run(domain, *ARGS, *extra, "--seed", "4", "--out", str(b)) == 0
    assert run(domain, *ARGS, *extra, "--seed", "5", "--out", str(c)) == 0
    assert a.read_bytes() == b.read_bytes()
    games_a = [r["actions"] for r in read_records(a)]
    games_c = [r["actions"] for r in read_records(c)]
    assert len(games_a) == 20
    assert (
        all(x != y for x, y in zip(games_a, games_c, strict=True))
        if domain == "chess"
        else games_a != games_c
    )


def test_dataset_folder_output(tmp_path):
    out = tmp_path / "shell_ds"
    assert run("shell", *ARGS, "--out", str(out), "--format", "dataset") == 0
    assert len(list(read_records(out))) == 20


def _bad_pgn(tmp_path) -> str:
    path = tmp_path / "bad.pgn"
    path.write_text("1. e4 e5 2. Ke3 *\n")
    return str(path)


@pytest.mark.parametrize(
    "argv,message",
    [
        (["dice", *ARGS], "invalid choice"),
        (
            ["shell", "--split", "train", "--n", "0", "--out", "{out}"],
            "--n must be an integer in 1..10000000, got 0",
        ),
        (["shell", *ARGS[:4], "--actions", "0", "--out", "{out}"], "actions must be"),
        (["chess", *ARGS[:4], "--actions", "5000", "--out", "{out}"], "actions must be"),
        (["shell", *ARGS, "--n-shells", "12", "--out", "{out}"], "n_shells"),
        (["shell", *ARGS, "--out", "{pgn}/out.jsonl"], "cannot create output folder"),
        (["shell", *ARGS, "--out", "{tmp}/out.csv"], "cannot tell the format"),
        (["chess", *ARGS, "--pgn", "{pgn}", "--out", "{out}"], "malformed"),
        (["chess", *ARGS, "--pgn", "{tmp}/none.pgn", "--out", "{out}"], "cannot read PGN"),
    ],
)
def test_bad_input_one_line_error_exit_2_no_output(tmp_path, argv, message):
    out = tmp_path / "out.jsonl"
    subs = {"out": str(out), "tmp": str(tmp_path), "pgn": _bad_pgn(tmp_path)}
    argv = [a.format(**subs) for a in argv]
    proc = subprocess.run(
        [sys.executable, "-m", "data_gen", *argv], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert message in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.pgn"]


def test_unwritable_output_is_an_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert run("shell", *ARGS, "--out", str(blocker / "out.jsonl")) == 2
    assert "cannot create output folder" in capsys.readouterr().err


def test_missing_output_folders_are_created(tmp_path):
    out = tmp_path / "a" / "b" / "out.jsonl"
    assert run("shell", *ARGS, "--out", str(out)) == 0
    assert len(list(read_records(out))) == 20
