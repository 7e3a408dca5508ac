"""Fuzz every command's options: for each option, values generated from its kind (the wrong
type, out of range, empty, non-UTF-8, a truncated or garbage file) exit 2 with one line on
stderr and write nothing. The base command lines are valid and cheap, so a bad value that is
let through shows as a run that starts (exit 0 or output written), not as a slow test."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from conftest import ROOT, run_main

from data_gen.cli import main as data_gen
from evals.cli import main as evals
from train.export import main as export
from train.main import main as train

SMOKE = str(ROOT / "configs" / "smoke.yaml")
NON_UTF8 = "\udcff\udcfe"  # the str Python makes of argv bytes that are not UTF-8

BAD: dict[str, list[str]] = {
    "int": ["", "x", "1.5", "1e3", "-1", "99999999999999999999", NON_UTF8],
    "seed": ["", "x", "1.5", "-1", "4294967296", NON_UTF8],
    "count": ["", "x", "1.5", "0", "-3", "99999999999999999999", NON_UTF8],  # must be >= 1
    "choice": ["", "bogus", NON_UTF8],
    "float": ["", "x", "nan", "-1", NON_UTF8],
    "assignment": ["", "nokey", "grpo.stepz=3", "grpo.steps=ten", "=3", NON_UTF8],
    "file": ["MISSING", "EMPTY", "GARBAGE", "NON_UTF8", "TRUNCATED", "FOLDER"],
}
FILES = {
    "EMPTY": b"",
    "GARBAGE": b"\x00\x01\x02 not a thing",
    "NON_UTF8": b"\xff\xfe\xfd",
    "TRUNCATED": b'{"model": {"name": "embed',
}


def _file(kind: str, tmp: Path) -> str:
    path = tmp / f"input-{kind.lower()}.yaml"
    if kind == "FOLDER":
        path.mkdir()
    elif kind in FILES:
        path.write_bytes(FILES[kind])
    return str(path)


# command -> (main, argv with {option} left out and an output under OUT, options by kind)
COMMANDS = {
    "train": (
        train,
        ["--config", SMOKE, "--output-dir", "OUT"],
        {
            "--max-steps": "count",
            "--seed": "seed",
            "--modalities": "choice",
            "--set": "assignment",
            "--config": "file",
        },
    ),
    "train.export": (
        export,
        ["--config", SMOKE, "--n", "2", "--out", "OUT"],
        {"--n": "count", "--seed": "seed", "--config": "file"},
    ),
    "data_gen shell": (
        data_gen,
        ["shell", "--split", "test", "--n", "2", "--actions", "3", "--out", "OUT/r.jsonl"],
        {
            "--n": "count",
            "--seed": "seed",
            "--actions": "count",
            "--n-shells": "count",
            "--split": "choice",
            "--format": "choice",
        },
    ),
    "data_gen crafting-deps": (
        data_gen,
        ["crafting-deps", "--n", "2", "--out", "OUT/q.jsonl"],
        {"--n": "count", "--seed": "seed", "--goal": "choice"},
    ),
    "evals metbench run": (
        evals,
        ["metbench", "run", "--model", "MODEL", "--domains", "shell", "--limit", "1"],
        {
            "--limit": "count",
            "--actions": "count",
            "--seed": "seed",
            "--max-tokens": "count",
            "--batch-size": "count",
            "--domains": "choice",
            "--prompt": "choice",
            "--dtype": "choice",
            "--timeout": "float",
            "--temperature": "float",
        },
    ),
    "evals catbench run": (
        evals,
        ["catbench", "run", "--model", "MODEL", "--questions", "QUESTIONS", "--limit", "1"],
        {"--limit": "int", "--subset": "int", "--setting": "choice", "--questions": "file"},
    ),
    "evals metbench score": (evals, ["metbench", "score"], {"": "file"}),
    "evals catbench score": (evals, ["catbench", "score"], {"": "file"}),
    "evals report": (evals, ["report"], {"": "file"}),
}


def _cases():
    for command, (_, _, options) in COMMANDS.items():
        for option, kind in options.items():
            for value in BAD[kind]:
                yield pytest.param(command, option, value, id=f"{command}:{option}={value!r}")


def _argv(command: str, option: str, value: str, tmp: Path, model: Path) -> list[str]:
    _, base, options = COMMANDS[command]
    if options[option] == "file":
        value = _file(value, tmp)
    argv = list(base)
    if option in argv:  # replace the base's value
        i = argv.index(option)
        del argv[i : i + 2]
    argv += [value] if option == "" else [option, value]
    questions = tmp / "questions.jsonl"
    questions.write_text("")
    out = tmp / "out"
    swap = {"OUT": str(out), "MODEL": str(model), "QUESTIONS": str(questions)}
    return [swap.get(a, a.replace("OUT/", f"{out}/")) for a in argv]


@pytest.mark.parametrize(("command", "option", "value"), list(_cases()))
def test_a_bad_value_exits_2_in_one_line_writing_nothing(
    command, option, value, tmp_path, tiny_model
):
    main = COMMANDS[command][0]
    before = set(tmp_path.rglob("*"))
    argv = _argv(command, option, value, tmp_path, tiny_model)
    made = set(tmp_path.rglob("*")) - before  # the inputs this case made
    proc = run_main(main, *argv)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, (argv, proc.stderr[-500:])
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists(), sorted(map(str, (tmp_path / "out").rglob("*")))
    assert set(tmp_path.rglob("*")) - before - made == set()


def test_every_kind_has_values_and_every_command_options():
    assert all(BAD.values()) and all(options for *_, options in COMMANDS.values())
    assert len(list(itertools.islice(_cases(), 400))) > 150
