from __future__ import annotations

import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml
from conftest import catbench_file, run_main

from common.files import COMPLETE, OUTPUT_MARKER
from evals.metbench_run import held_out_fingerprints
from train import stages
from train.config import load_config
from train.data import TaskPool

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.yaml"


def _summary(out: Path, name: str) -> dict:
    return json.loads((out / "evals" / name / "summary.json").read_text())


def test_grpo_steps_change_lora_weights_and_not_the_base(tmp_path, tiny_model, monkeypatch):
    from rewards import functions
    from rewards.functions import RewardSpec

    # An untrained model's completions differ in length, so a length reward gives every
    # group its spread without a warm start.
    monkeypatch.setitem(
        functions.REWARDS, "length", (lambda text, row, scorer: len(text) / 1000, 0.0)
    )
    cfg = load_config(SMOKE)
    cfg.output_dir = str(tmp_path)
    cfg.rewards = [RewardSpec("length", 1.0)]
    cfg.grpo.actions = "1..2"
    cfg.curriculum.enabled = False
    cfg.grpo.steps = 3
    cfg.grpo.trl["save_strategy"] = "no"  # no checkpoint, no eval hook: about the update
    pool = TaskPool(
        cfg.data, stages.max_actions(cfg), held_out_fingerprints(cfg.eval.metbench_options())
    )
    trainer = stages.build_grpo_trainer(cfg, str(tiny_model), pool, tmp_path, "cpu", None)
    before = {n: p.detach().clone() for n, p in trainer.model.named_parameters()}
    trainer.train()
    after = dict(trainer.model.named_parameters())
    lora = [n for n in before if "lora_" in n]
    base = [n for n in before if "lora_" not in n]
    assert lora and base
    assert any(not torch.equal(before[n], after[n]) for n in lora)
    assert all(torch.equal(before[n], after[n]) for n in base)
    assert all(not after[n].requires_grad for n in base)


def _train(out: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "train", "--config", str(SMOKE), "--output-dir", str(out), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900)


def _in_process(out: Path, *extra: str) -> subprocess.CompletedProcess:
    """`python -m train` on the smoke config in this process (a new interpreter would only
    repeat the imports): resumes and refusals. Runs that are killed, and the uninterrupted
    run a resumed one is compared with, are subprocesses."""
    from train.main import main

    return run_main(main, "--config", str(SMOKE), "--output-dir", str(out), *extra)


def _refused(out: Path, *extra: str) -> str:
    """A run that must be refused before any work: its one error line."""
    proc = _in_process(out, *extra)
    assert proc.returncode == 2, proc.stderr[-3000:]
    (line,) = proc.stderr.strip().splitlines()
    return line


DOMAINS = ("shell", "chess", "boxes", "minecraft", "procedure")
# the smoke config's CaT-Bench questions are `auto`: scored where STATETRACK_CATBENCH names
# the file (as in CI), skipped in one line where nothing can be read
CATBENCH = catbench_file() is not None
KEYS = [
    *(f"{d}/text@{n}" for d in ("shell", "chess", "boxes") for n in (2, 3)),
    "minecraft/text",
    "procedure/text",
    *(["catbench/A"] if CATBENCH else []),
]


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory) -> Path:
    """One uninterrupted run of the smoke config (4 GRPO steps), shared by the tests below (one
    module runs in one xdist worker): each reads it, and the control writes only into its own
    `sft-control/`."""
    out = tmp_path_factory.mktemp("smoke") / "run"
    proc = _train(out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    skipped = [line for line in proc.stderr.splitlines() if "CaT-Bench skipped" in line]
    assert len(skipped) == (0 if CATBENCH else 1), skipped
    return out


def test_pipeline_evaluates_every_domain(smoke_run):
    out = smoke_run
    for name in ("base", "warm-start", "checkpoint-2", "checkpoint-4", "final"):
        summary = _summary(out, name)
        assert sorted(summary) == sorted(KEYS), name
        assert summary["shell/text@3"]["count"] == 20 and summary["shell/text@2"]["count"] == 4
        assert summary["shell/text@3"]["accuracy_ci_method"] == "wilson"
        assert summary["catbench/A"]["n"] == 8 if CATBENCH else "catbench/A" not in summary
        copy = summary["chess/text@3"]["baseline"]  # copy-the-start-board, same examples
        assert 0.5 < copy["accuracy"] < 1 and copy["accuracy_ci_lower"] < copy["accuracy"]
    for step in (2, 4):
        ckpt = out / f"checkpoint-{step}"
        assert (ckpt / "adapter_model.safetensors").exists()
        assert json.loads((ckpt / "curriculum.json").read_text())["level"] in (0, 1)
    state = json.loads((out / "final" / "trainer_state.json").read_text())
    logged = [h for h in state["log_history"] if "eval/shell/text@3/accuracy" in h]
    assert [h["step"] for h in logged] == [2, 4]
    rewards = {k for h in state["log_history"] for k in h if k.startswith("rewards/")}
    assert "rewards/partial_credit:chess+boxes/mean" in rewards
    assert list((out / "completions").glob("completions_*.parquet"))
    assert list(out.glob("runs/*/events.out.tfevents.*"))  # TensorBoard logs
    report = (out / "report.md").read_text()
    for name in ("base", "warm-start", "checkpoint-2", "checkpoint-4", "final"):
        assert f"| {name} |" in report
    pngs = ["curves.png", "rewards.png", "accuracy_vs_actions.png"]
    for png in [*pngs, *(["catbench.png"] if CATBENCH else [])]:
        assert (out / png).stat().st_size > 1000, png
    assert ("## CaT-Bench" in (out / "report.md").read_text()) == CATBENCH
    assert "## Sample completions" in report and "### checkpoint-4" in report
    card = (out / "README.md").read_text()
    assert "Base model: `embedded`" in card and "(report.md)" in card and "None" not in card
    assert (out / "final" / "adapter_model.safetensors").exists()
    # training seconds at every eval, cumulative (evals left out), and their table
    points = json.loads((out / "compute.json").read_text())["points"]
    assert all(p["dtype"] == "float32" for p in points)  # `auto`: the embedded model is narrow
    assert json.loads((out / "config.json").read_text())["model"]["dtype"] == "auto"
    evals = [p for p in points if p["eval"]]
    # the final adapter is the last checkpoint: its eval is copied, not rerun
    assert [p["eval"] for p in evals] == ["base", "warm-start", "checkpoint-2", "checkpoint-4"]
    assert evals[0]["cpu_s"] == 0 and evals[1]["cpu_s"] > 0
    assert all(a["cpu_s"] <= b["cpu_s"] for a, b in itertools.pairwise(evals))
    assert "## Held-out accuracy per training CPU-minute" in report
    # the warm start's checks, per domain; a level per domain not reached: no early stop
    checks = [p for p in points if p.get("check_accuracy")]
    assert [p["step"] for p in checks] == [10, 20]
    assert set(checks[0]["check_accuracy"]) <= set(DOMAINS)
    # held-out: no training prompt is a test example
    test_ids = {
        json.loads(x)["fingerprint"]
        for x in (out / "evals" / "base" / "shell-text@3.jsonl").read_text().splitlines()
    }
    assert len(test_ids) == 20
    assert "already holds a run" in _refused(out)


def test_the_sft_control_matches_grpo_compute_from_the_same_warm_start(smoke_run):
    out = smoke_run
    state = json.loads((out / "final" / "trainer_state.json").read_text())
    points = json.loads((out / "compute.json").read_text())["points"]
    warm = (out / "warm-start" / COMPLETE).stat().st_mtime_ns
    control = _train(out, "--control", "sft")
    assert control.returncode == 0, control.stderr[-3000:]
    assert (out / "warm-start" / COMPLETE).stat().st_mtime_ns == warm  # reused
    folder = out / "sft-control"
    for name in ("checkpoint-2", "checkpoint-4", "final"):
        assert sorted(json.loads((folder / "evals" / name / "summary.json").read_text())) == (
            sorted(KEYS)
        )
    assert (folder / "checkpoint-4" / "adapter_model.safetensors").exists()
    history = json.loads((folder / "trainer_state.json").read_text())["log_history"]
    assert {h["learning_rate"] for h in history if "learning_rate" in h} == {0.001}
    assert max(h["step"] for h in history) == 4
    budget = json.loads((folder / "budget.json").read_text())  # token-matched to GRPO's samples
    sampled = [
        h["completions/mean_length"] for h in state["log_history"] if "completions/mean_length" in h
    ]
    assert budget["matched"] == "tokens"
    assert budget["grpo_sampled_tokens"] == round(sum(sampled) * 8)  # 8 completions a batch
    assert budget["grpo_sampled_tokens"] <= budget["trace_tokens"]
    assert budget["batch"] == -(-budget["traces"] * budget["passes"] // 4)
    report = (out / "report.md").read_text()
    assert "`sft-control:final`" in report
    verdicts = report.split("## Did GRPO help?")[1].split("##")[0]
    assert "(step 4)" in verdicts and verdicts.count("| shell/text@3 |") == 1
    assert verdicts.count("| shell/text@2 |") == 1  # the sweep's length is judged too
    (row,) = [line for line in verdicts.splitlines() if line.startswith("| shell/text@3 |")]
    assert row.count("p=") == 3 and "(n=20)" in row  # paired: warm start, control, no tracking
    control_points = json.loads((folder / "compute.json").read_text())["points"]
    warm_cpu = next(p["cpu_s"] for p in points if p["eval"] == "warm-start")
    assert [p["eval"] for p in control_points] == ["checkpoint-2", "checkpoint-4"]
    assert control_points[0]["cpu_s"] > warm_cpu  # the control starts from the warm start
    assert "--resume" in _refused(out, "--control", "sft")  # a second control needs it
    # a resumed control keeps the budget it was trained on (here: one stored with fewer traces)
    stored = dict(budget, traces=budget["traces"] - 1, batch=budget["batch"] + 1)
    (folder / "budget.json").write_text(json.dumps(stored))
    resumed = _in_process(out, "--control", "sft", "--resume")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert json.loads((folder / "budget.json").read_text()) == stored
    assert f"SFT control: {json.dumps(stored)}" in resumed.stdout
    assert not (folder / "checkpoint-5").exists()  # a finished control trains no further step
    # --max-steps below the last saved step is refused before anything runs
    assert "below the last saved step" in _refused(out, "--resume", "--max-steps", "2")
    assert not (out / "checkpoint-5").exists() and not (out / "checkpoint-3").exists()


def _kill_after_checkpoint_2(cmd: list[str], out: Path) -> Path:
    """Start a training run and SIGKILL it once checkpoint-2 has been evaluated."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    marker = out / "evals" / "checkpoint-2" / "summary.json"
    deadline = time.time() + 600
    while time.time() < deadline and not marker.exists() and proc.poll() is None:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    return marker


def test_a_killed_run_resumes_and_reproduces_the_uninterrupted_one(tmp_path, smoke_run):
    import pyarrow.parquet as pq
    from safetensors.torch import load_file

    clean, out = smoke_run, tmp_path / "killed"
    # a --set that changes nothing the run does (the default, explicit), but is stored with it
    same = ("--set", "grpo.logging_steps=1")
    cmd = [sys.executable, "-m", "train", "--config", str(SMOKE), "--output-dir", str(out), *same]
    marker = _kill_after_checkpoint_2(cmd, out)
    assert marker.exists() and not (out / "checkpoint-4").exists()
    # the kill may land mid-eval: only evals that finished every task count as done
    done_before = {p.name for p in (out / "evals").iterdir() if (p / COMPLETE).exists()}
    stamps = {n: (out / "evals" / n / "summary.json").stat().st_mtime_ns for n in done_before}
    warm = (out / "warm-start" / COMPLETE).stat().st_mtime_ns
    stored = json.loads((out / "config.json").read_text())["grpo"]["trl"]
    assert stored.pop("logging_steps") == 1 and stored == load_config(SMOKE).grpo.trl
    assert "changed config (grpo)" in _refused(out, "--resume")  # the stored config is resolved
    resumed = _in_process(out, "--resume", *same)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    # finished work is not redone
    assert (out / "warm-start" / COMPLETE).stat().st_mtime_ns == warm
    for name, stamp in stamps.items():
        if name != "final":
            assert (out / "evals" / name / "summary.json").stat().st_mtime_ns == stamp, name
    for step in (2, 4):
        assert _summary(out, f"checkpoint-{step}")["shell/text@3"]["status"] == "complete"
        rows = (out / "evals" / f"checkpoint-{step}" / "shell-text@3.jsonl").read_text()
        assert rows.count("\n") == 20  # one row per example, never duplicated
    state = json.loads((out / "checkpoint-4" / "trainer_state.json").read_text())
    steps = [h["step"] for h in state["log_history"] if "rewards/correctness/mean" in h]
    assert steps == sorted(set(steps)) and steps[-1] == 4
    # the same prompts, completions, rewards, adapter weights, curriculum and scores as the
    # uninterrupted run
    for step in range(1, 5):
        name = f"completions/completions_{step:05d}.parquet"
        a, b = (_no_nan(pq.read_table(d / name).to_pylist()) for d in (clean, out))
        assert a == b, f"step {step}: completions or rewards differ"
    for step in (2, 4):
        weights = [
            load_file(d / f"checkpoint-{step}" / "adapter_model.safetensors") for d in (clean, out)
        ]
        assert all((weights[0][k] == weights[1][k]).all() for k in weights[0])
        curricula = [
            json.loads((d / f"checkpoint-{step}" / "curriculum.json").read_text())
            for d in (clean, out)
        ]
        assert curricula[0] == curricula[1], f"step {step}: curriculum state differs"
        assert _summary(clean, f"checkpoint-{step}") == _summary(out, f"checkpoint-{step}")
    # a finished run, copied elsewhere, resumes there and trains no further step
    moved = tmp_path / "moved"
    shutil.copytree(out, moved)
    resumed_moved = _in_process(moved, "--resume", *same)
    assert resumed_moved.returncode == 0, resumed_moved.stderr[-3000:]
    assert not (moved / "checkpoint-5").exists()


def test_resume_refuses_a_changed_config(tmp_path):
    out = tmp_path / "r"
    (out).mkdir()
    (out / OUTPUT_MARKER).touch()
    (out / "config.json").write_text(json.dumps({"output_dir": "elsewhere"}))
    assert "changed config" in _refused(out, "--resume")


@pytest.mark.smoke
def test_two_process_cpu_launch_writes_one_report(tmp_path):
    """The smoke config's training under two processes; its evals (the main process's alone)
    on the shell game only."""
    out, config = tmp_path / "ddp", tmp_path / "ddp.yaml"
    recipe = yaml.safe_load(SMOKE.read_text())
    recipe["eval"] |= {"domains": ["shell"], "sweep": [], "limits": {}, "catbench": None}
    config.write_text(yaml.safe_dump(recipe))
    cmd = [
        sys.executable,
        "-m",
        "accelerate.commands.launch",
        "--config_file",
        str(ROOT / "configs" / "accelerate" / "cpu-2.yaml"),
        "-m",
        "train",
        "--config",
        str(config),
        "--output-dir",
        str(out),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("report: ") == 1
    assert (out / "report.md").exists()
    for name in ("base", "warm-start", "checkpoint-2", "checkpoint-4", "final"):
        assert _summary(out, name)["shell/text"]["status"] == "complete"
    state = json.loads((out / "checkpoint-4" / "trainer_state.json").read_text())
    assert state["global_step"] == 4


def _no_nan(rows: list[dict]) -> list[dict]:
    """NaN (a reward that does not score the row's domain) as None, so equal rows compare equal."""
    return [{k: None if v != v else v for k, v in row.items()} for row in rows]
