"""TRL's own scripts as clients: an exported dataset trains with `trl sft` and `trl grpo` (the
project's rewards by dotted path), the LoRA weights change, and bad input is one line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from data_gen.records import read_records
from train.config import load_config
from train.export import FILE, export, main

ROOT = Path(__file__).resolve().parent.parent
TRL = str(Path(sys.executable).parent / "trl")
CONFIG = """
model: {name: embedded}
data: {tasks: [{domain: shell}], records: 400}
grpo: {actions: "1"}
eval: {domains: [shell], actions: [10], limit: 20}
"""


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("export")
    (folder / "c.yaml").write_text(CONFIG)
    assert main(["--config", str(folder / "c.yaml"), "--n", "256", "--out", str(folder / "d")]) == 0
    return folder / "d"


def _trl(command: str, model: Path, dataset: Path, out: Path, *extra: str, script: bool = False):
    """`trl <command>` with its recipe under configs/trl/, or with `script` the training
    script it launches in a subprocess (`python -m trl.scripts.<command>`), whose exit status
    and stderr are the script's own."""
    head = [sys.executable, "-m", f"trl.scripts.{command}"] if script else [TRL, command]
    recipe = ROOT / "configs" / "trl" / f"{command}-shell.yaml"
    args = ["--config", recipe, "--model_name_or_path", model, "--dataset_name", dataset]
    args += ["--output_dir", out, *extra]
    return subprocess.run(
        [*head, *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=900
    )


def test_the_export_holds_what_the_rewards_read_and_is_the_same_on_a_second_call(
    exported, tmp_path
):
    from data_gen.domain import scorer_for
    from rewards.functions import reward_func

    rows = list(read_records(exported / FILE))
    assert len(rows) == 256 and {"prompt", "domain", "target", "meta", "completion"} <= set(rows[0])
    again = export(load_config(exported.parent / "c.yaml"), 256, tmp_path / "again")
    assert list(read_records(again)) == rows  # the same seed, the same rows
    # the oracle completion earns every reward in full
    columns = {k: [r[k] for r in rows] for k in ("domain", "target", "meta")}
    for name in ("correctness", "trace", "format"):
        scores = reward_func(name, scorer_for)(None, [r["completion"] for r in rows], **columns)
        assert scores == [1.0] * len(rows), name


def test_trl_sft_then_trl_grpo_with_the_rewards_by_dotted_path(exported, tiny_model, tmp_path):
    from safetensors.torch import load_file

    sft = tmp_path / "sft"
    proc = _trl(
        "sft", tiny_model, exported, sft,
        "--max_steps", "120",  # enough for answers that are sometimes right
        "--learning_rate", "5e-3",
        "--per_device_train_batch_size", "16",
        script=True,  # what `trl sft` runs (the `trl` launcher itself is run for grpo below)
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = tmp_path / "grpo"
    proc = _trl(
        "grpo", sft, exported, out,
        "--max_steps", "2",
        "--per_device_train_batch_size", "16",
        "--num_generations", "8",
        "--max_completion_length", "24",
        "--num_iterations", "1",
        "--save_steps", "1000",
        "--learning_rate", "1e-2",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    lora_b = {
        k: v for k, v in load_file(out / "adapter_model.safetensors").items() if "lora_B" in k
    }
    assert lora_b and any(v.abs().sum() > 0 for v in lora_b.values())  # B starts at zero


def test_a_dataset_without_the_reward_columns_stops_in_one_line(exported, tiny_model, tmp_path):
    bare = tmp_path / "bare"
    bare.mkdir()
    rows = [{"prompt": r["prompt"]} for r in read_records(exported / FILE)][:32]
    (bare / FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))
    proc = _trl(
        "grpo", tiny_model, bare, tmp_path / "o",
        "--max_steps", "1",
        "--per_device_train_batch_size", "8",
        "--num_generations", "8",
        "--max_completion_length", "8",
        script=True,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr
    assert "the dataset has no domain, target column; write it with python -m train.export" in (
        proc.stderr
    )


def test_bad_export_options_are_one_line_errors(tmp_path, capsys):
    assert main(["--config", str(tmp_path / "missing.yaml"), "--n", "4", "--out", "x"]) == 2
    assert main(["--config", str(ROOT / "configs" / "smoke-image.yaml"), "--n", "4", "--out", "x"])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("error:") for line in err), err
    assert "python -m train" in err[1]


TEXT_CONFIGS = sorted(
    p.name
    for p in (ROOT / "configs").glob("*.yaml")
    if "image" not in load_config(p).data.modalities
)


@pytest.mark.parametrize("name", TEXT_CONFIGS)
def test_the_export_is_the_trainers_own_grpo_prompt_stream(name, tmp_path, monkeypatch):
    """The rows the GRPO trainer is handed (its train_dataset, built by the training code)
    and the export's, for every shipped text config, on a smaller record pool."""
    import itertools
    from types import SimpleNamespace

    import trl

    from train import stages

    cfg = load_config(ROOT / "configs" / name)
    # a smaller pool, fewer held-out examples to exclude: the same for both sides
    cfg.data.records, cfg.eval.limit, cfg.eval.sweep_limit = 300, 20, 10
    handed = {}

    class Trainer:  # records what the training code hands TRL's trainer
        model = None  # no weights: nothing to merge for generation

        def __init__(self, **kwargs):
            handed.update(kwargs)

    monkeypatch.setattr(trl, "GRPOTrainer", Trainer)
    monkeypatch.setattr(stages, "processing_class", lambda policy: None)
    monkeypatch.setattr(stages, "EvalHook", lambda *a, **k: SimpleNamespace(trainer=None))
    monkeypatch.setattr(stages, "generate_from_merged_copy", lambda policy: None)
    pool = stages.task_pool(cfg)
    curriculum = stages.Curriculum(cfg.curriculum) if cfg.curriculum.enabled else None
    stages.build_grpo_trainer(cfg, "policy", pool, tmp_path / "run", "cpu", curriculum)
    trained = list(itertools.islice(handed["train_dataset"], 48))
    exported = list(read_records(export(cfg, 48, tmp_path / "export")))
    keys = ("prompt", "domain", "target", "meta")
    assert [[r[k] for k in keys] for r in exported] == [[r[k] for k in keys] for r in trained]
    assert len({r["prompt"] for r in exported}) > 1
