from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import run_main

from common.files import OUTPUT_MARKER
from data_gen.domain import get_domain
from data_gen.records import read_records
from evals.cli import main
from evals.metbench_run import MetbenchOptions, plan, summarize_task, trace_budget


def evals(*argv: str, check: bool = True) -> subprocess.CompletedProcess:
    proc = run_main(main, *argv)
    if check:
        assert proc.returncode == 0, proc.stderr[-2000:]
    return proc


def _run_args(model, out, *extra):
    return [
        "metbench",
        "run",
        "--model",
        str(model),
        "--domains",
        "shell",
        "chess",
        "--limit",
        "12",
        "--actions",
        "3",
        "--prompt",
        "training",
        "--max-tokens",
        "24",
        "--batch-size",
        "4",
        "--output",
        str(out),
        *extra,
    ]


def test_run_writes_official_files_and_summary_equals_rescoring(tiny_model, tmp_path):
    out = tmp_path / "run"
    evals(*_run_args(tiny_model, out))
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        OUTPUT_MARKER,
        "chess-selection.json",
        "chess-text.jsonl",
        "config.json",
        "shell-selection.json",
        "shell-text.jsonl",
        "summary.json",
    ]
    summary = json.loads((out / "summary.json").read_text())
    for domain in ("shell", "chess"):
        rows = [
            json.loads(line) for line in (out / f"{domain}-text.jsonl").read_text().splitlines()
        ]
        assert len(rows) == 12 and len({r["example_id"] for r in rows}) == 12
        for field in (
            "domain",
            "modality",
            "prompt",
            "example_id",
            "source_row",
            "fingerprint",
            "target",
            "initial_state",
            "response",
            "finish_reason",
            "usage",
        ):
            assert field in rows[0], field
        rescored = json.loads(evals("metbench", "score", str(out / f"{domain}-text.jsonl")).stdout)
        entry = summary[f"{domain}/text"]  # the official key: one number of actions
        assert {k: v for k, v in entry.items() if k not in ("expected", "status")} == rescored
        assert entry["status"] == "complete" and entry["expected"] == 12
        manifest = json.loads((out / f"{domain}-selection.json").read_text())
        assert manifest["actions"] == 3 and manifest["split"] == "test"
        assert [e["example_id"] for e in manifest["examples"]] == [r["example_id"] for r in rows]
    config = json.loads((out / "config.json").read_text())
    assert config["model"] == str(tiny_model) and "code_sha256" in config
    assert not (out / ".running").exists()


def test_sweep_over_action_counts(tiny_model, tmp_path):
    out = tmp_path / "sweep"
    evals(
        "metbench",
        "run",
        "--model",
        str(tiny_model),
        "--domains",
        "shell",
        "--limit",
        "5",
        "--actions",
        "2",
        "4",
        "--prompt",
        "training",
        "--max-tokens",
        "8",
        "--output",
        str(out),
    )
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(summary) == ["shell/text@2", "shell/text@4"]
    assert (out / "shell-text@2.jsonl").exists() and (out / "shell-selection@4.json").exists()


def test_killed_run_resumes_with_exactly_one_row_per_example(tiny_model, tmp_path):
    out = tmp_path / "killed"
    args = [
        "metbench",
        "run",
        "--model",
        str(tiny_model),
        "--domains",
        "shell",
        "--limit",
        "60",
        "--actions",
        "3",
        "--prompt",
        "training",
        "--max-tokens",
        "64",
        "--batch-size",
        "1",
        "--no-stop-at-answer",
        "--output",
        str(out),
    ]
    proc = subprocess.Popen(
        [sys.executable, "-m", "evals", *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    rows_file = out / "shell-text.jsonl"
    deadline = time.time() + 300
    while time.time() < deadline:
        if rows_file.exists() and rows_file.read_text().count("\n") >= 8:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = rows_file.read_text().splitlines()
    assert 8 <= len(before) < 60
    # a failed row to retry, and a write cut short by the kill
    failed = json.loads(before[0]) | {"error": "Timeout"}
    failed.pop("response")
    with open(rows_file, "a") as handle:
        handle.write(json.dumps(failed) + "\n" + '{"domain": "shell", "exampl')
    assert (out / ".running").exists()  # left behind by the killed process
    evals(*args, "--resume")
    rows = [json.loads(line) for line in rows_file.read_text().splitlines()]
    ids = [r["example_id"] for r in rows]
    assert len(ids) == 60 == len(set(ids))
    assert not any(r.get("error") for r in rows)
    selection = json.loads((out / "shell-selection.json").read_text())
    assert sorted(ids) == sorted(e["example_id"] for e in selection["examples"])
    summary = json.loads((out / "summary.json").read_text())["shell/text"]
    assert summary["count"] == 60 and summary["status"] == "complete"
    assert summary == summarize_task(rows, get_domain("shell")) | {
        "expected": 60,
        "status": "complete",
    }


@pytest.mark.parametrize(
    "setup,argv_extra,message",
    [
        ("run", [], "already holds a run"),
        ("run", ["--resume", "--limit", "7"], "changed configuration (limit)"),
        (None, ["--resume"], "no run to resume"),
    ],
)
def test_resume_rules(tiny_model, tmp_path, setup, argv_extra, message):
    out = tmp_path / "r"
    base = _run_args(tiny_model, out)[:-2]
    base = [a for a in base]
    if setup:
        evals(*base, "--output", str(out))
    argv = list(base)
    if "--limit" in argv_extra:
        i = argv.index("--limit")
        argv[i + 1] = "7"
        argv_extra = [a for a in argv_extra if a not in ("--limit", "7")]
    proc = evals(*argv, *argv_extra, "--output", str(out), check=False)
    assert proc.returncode == 2
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_resume_reproduces_the_run_on_the_same_data_and_refuses_a_changed_file(
    tiny_model, tmp_path
):
    data, out = tmp_path / "shell.jsonl", tmp_path / "r"

    def write(seed: int) -> None:
        spec = get_domain("shell")
        records = spec.generate(spec.config(actions=3), "test", seed, 5)
        data.write_text("".join(json.dumps(r) + "\n" for r in records))

    args = ["metbench", "run", "--model", str(tiny_model), "--domains", "shell", "--limit", "5"]
    args += ["--actions", "3", "--max-tokens", "8", "--data", f"shell={data}"]
    args += ["--output", str(out)]
    write(0)
    evals(*args)
    rows_file = out / "shell-text.jsonl"
    rows = rows_file.read_bytes()
    summary = json.loads((out / "summary.json").read_text())
    # as if killed after two rows, with a write cut short: the same data resumes to the same run
    rows_file.write_bytes(b"".join(rows.splitlines(keepends=True)[:2]) + b'{"domain": "sh')
    (out / "summary.json").unlink()
    evals(*args, "--resume")
    assert rows_file.read_bytes() == rows
    assert json.loads((out / "summary.json").read_text()) == summary
    rescored = json.loads(evals("metbench", "score", str(rows_file)).stdout)
    assert {k: v for k, v in summary["shell/text"].items() if k in rescored} == rescored
    write(1)  # the same path and the same example ids, other examples
    proc = evals(*args, "--resume", check=False)
    assert proc.returncode == 2 and f"{data} changed since the run started" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert rows_file.read_bytes() == rows  # nothing rewritten


def test_resume_refuses_rows_whose_input_is_not_in_the_selection(tiny_model, tmp_path):
    # generated data: what a generator change between the two runs would leave behind
    out = tmp_path / "r"
    args = ["metbench", "run", "--model", str(tiny_model), "--domains", "shell", "--limit", "3"]
    args += ["--actions", "3", "--max-tokens", "8", "--output", str(out)]
    evals(*args)
    rows_file = out / "shell-text.jsonl"
    rows = [json.loads(line) for line in rows_file.read_text().splitlines()]
    rows[1]["fingerprint"] = "0" * 64
    rows_file.write_text("".join(json.dumps(r) + "\n" for r in rows))
    proc = evals(*args, "--resume", check=False)
    assert proc.returncode == 2 and "not in this selection" in proc.stderr, proc.stderr


def test_repeated_example_ids_are_an_error_naming_the_row():
    from common.errors import DataError
    from data_gen.tasks import select_examples

    spec = get_domain("shell")
    a, b = spec.generate(spec.config(actions=3), "test", 0, 2)
    with pytest.raises(DataError, match="test row 1: example_id 'x' repeats test row 0"):
        select_examples([dict(a, example_id="x"), dict(b, example_id="x")], "shell", 2, 3)


def test_bad_model_and_bad_options_are_one_line_errors(tmp_path, capsys):
    for argv, message in [
        (["--model", str(tmp_path / "nope")], "cannot load model"),
        (["--model", "x", "--actions", "0"], "--actions must lie"),
        (["--model", "x", "--data", "dice=a"], "dice is not among --domains (shell)"),
        (["--model", "x", "--data", "a.jsonl"], "--data takes KEY=VALUE, got 'a.jsonl'"),
        (["--model", "x", "--limits", "shell=x"], "--limits shell=x: 'x' is not an integer"),
        (["--model", "x", "--domains", "dice"], "--domains: unknown domain 'dice'"),
        (["--model", "x", "--data", "boxes=a.jsonl"], "boxes is not among --domains (shell)"),
        (["--model", "x", "--modalities", "image"], "cannot load model 'x'"),
    ]:
        code = main(
            ["metbench", "run", "--domains", "shell", "--output", str(tmp_path / "o"), *argv]
        )
        err = capsys.readouterr().err
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_an_unreachable_hub_is_one_line(tmp_path, capsys, monkeypatch):
    """A hub id with no route to the hub: huggingface_hub's retry warnings are not printed
    (its waits between retries skipped here)."""
    import huggingface_hub.constants
    import huggingface_hub.utils._http

    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", False)
    waits = []
    monkeypatch.setattr(huggingface_hub.utils._http.time, "sleep", waits.append)
    argv = ["metbench", "run", "--domains", "shell", "--output", str(tmp_path / "o")]
    code = main([*argv, "--model", "x"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot load model 'x'" in err and len(err.strip().splitlines()) == 1, err
    assert waits  # the hub was asked, and retried


def test_local_official_files_load_through_data_option(tiny_model, tmp_path):
    from data_gen.domains.shell import DOMAIN as SHELL
    from data_gen.domains.shell import ShellConfig
    from data_gen.records import write_records

    path = tmp_path / "shell-full-test.parquet"
    write_records(SHELL.generate(ShellConfig(), "test", 9, 30), path)
    out = tmp_path / "local"
    evals(
        "metbench",
        "run",
        "--model",
        str(tiny_model),
        "--domains",
        "shell",
        "--limit",
        "6",
        "--actions",
        "5",
        "--prompt",
        "training",
        "--max-tokens",
        "8",
        "--data",
        f"shell={path}",
        "--output",
        str(out),
    )
    manifest = json.loads((out / "shell-selection.json").read_text())
    assert manifest["dataset"] == str(path)
    first = next(read_records(path))
    rows = [json.loads(x) for x in (out / "shell-text.jsonl").read_text().splitlines()]
    assert rows[0]["example_id"] == first["example_id"]
    assert rows[0]["target"] == first["states"][5]


def test_minecraft_runs_offline_on_the_generated_test_split(tiny_model, tmp_path):
    out = tmp_path / "mc"
    evals(
        "metbench",
        "run",
        "--model",
        str(tiny_model),
        "--domains",
        "minecraft",
        "--limit",
        "5",
        "--prompt",
        "zero-shot",
        "--max-tokens",
        "8",
        "--output",
        str(out),
    )
    rows = [json.loads(x) for x in (out / "minecraft-text.jsonl").read_text().splitlines()]
    assert len(rows) == 5 and all(1 <= r["target"] <= 4 for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["minecraft/text"]["count"] == 5
    manifest = json.loads((out / "minecraft-selection.json").read_text())
    assert manifest["dataset"] == "generated:minecraft"


def _race(worker: int, root: str, trials: int, barrier, results) -> None:
    from common.errors import ConfigError
    from evals.rundir import RunDir

    for trial in range(trials):
        barrier.wait()
        rundir = RunDir(f"{root}/{trial}")
        try:
            rundir.__enter__()
        except ConfigError:
            owned = False
        else:
            owned = True
        barrier.wait()  # both have tried while the winner still holds the lock
        if owned:
            rundir.__exit__()
        results.put((trial, worker, owned))


def test_two_processes_racing_for_a_run_folder_never_both_own_it(tmp_path):
    import multiprocessing

    trials = 200
    ctx = multiprocessing.get_context("fork")
    barrier, results = ctx.Barrier(2), ctx.Queue()
    procs = [
        ctx.Process(target=_race, args=(w, str(tmp_path), trials, barrier, results))
        for w in range(2)
    ]
    for p in procs:
        p.start()
    owners: dict[int, int] = {}
    for _ in range(2 * trials):
        trial, _, owned = results.get(timeout=60)
        owners[trial] = owners.get(trial, 0) + owned
    for p in procs:
        p.join(timeout=60)
    assert sorted(set(owners.values())) == [1]  # exactly one owner in every trial
    assert not any((tmp_path / str(t) / ".running").exists() for t in range(trials))


def test_sweep_counts_get_the_sweep_limit_and_keys_keep_their_count():
    options = MetbenchOptions(
        domains=["shell", "minecraft"], actions=[10], sweep=[5, 20], limit=30, sweep_limit=7
    )
    selections = {(s.domain.name, s.actions): s for s in plan(options)}
    assert sorted(selections, key=str) == sorted(
        [("shell", 5), ("shell", 10), ("shell", 20), ("minecraft", None)], key=str
    )
    assert len(selections["shell", 10].examples) == 30
    assert len(selections["shell", 5].examples) == len(selections["shell", 20].examples) == 7
    assert len(selections["minecraft", None].examples) == 30  # no actions: no sweep
    assert selections["shell", 20].suffix == "@20" and selections["minecraft", None].suffix == ""
    single = plan(MetbenchOptions(domains=["shell"], actions=[10], limit=3))
    assert [s.suffix for s in single] == [""]  # one count: the official key shell/text


def test_trace_budget_covers_the_longest_oracle_trace(tiny_model):
    from transformers import AutoTokenizer

    tokenizer = AutoTokenizer.from_pretrained(tiny_model)
    (selection,) = plan(MetbenchOptions(domains=["chess"], actions=[6], limit=4))
    longest = max(
        len(tokenizer(selection.domain.write_trace(e))["input_ids"]) for e in selection.examples
    )
    budget = trace_budget(selection, tokenizer, 8)
    assert longest < budget <= longest * 1.25 + 8
    assert trace_budget(selection, tokenizer, 10 * longest) == 10 * longest
