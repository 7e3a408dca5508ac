"""The skills-base store: the rebuild command at a tiny budget, a run that takes its base from
an entry instead of pretraining, a damaged entry built again, entry names that follow what
the weights depend on, and the shipped entries fitting the quickstart as the code builds it."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from tests.conftest import ROOT, TINY, run_main
from train import base_store, skills_base
from train.base_store import (
    BUILT_WITH,
    KEY,
    SHIPPED,
    STORE_ENV,
    WEIGHTS,
    base_domains,
    base_key,
    built_with,
    entry_name,
)
from train.config import load_config
from train.default_model import TinyModelConfig, build_default_model

QUICKSTART = ROOT / "configs" / "quickstart.yaml"
SHIPPED_SEEDS = (0, 1, 2)  # the README's quickstart seeds


def _refuse_pretraining(monkeypatch: pytest.MonkeyPatch) -> None:
    """From here on, pretrain_skills fails the test if called."""

    def refuse(*args, **kwargs):
        raise AssertionError("pretrained instead of taking the stored base")

    monkeypatch.setattr(skills_base, "pretrain_skills", refuse)


@pytest.fixture
def no_pretraining(monkeypatch):
    _refuse_pretraining(monkeypatch)


def _tiny_skills_config(seed: int = 0) -> TinyModelConfig:
    return TinyModelConfig(**TINY, skills_steps=2, skills_lines=6, seed=seed)


def test_the_rebuild_command_at_a_tiny_budget(tmp_path, monkeypatch):
    store = tmp_path / "store"
    result = run_main(
        base_store.main,
        *("--config", str(QUICKSTART), "--set", "model.embedded.skills_steps=2"),
        *("--set", "model.embedded.skills_lines=6"),
        *("--seeds", "0", "1", "--out", str(store)),
    )
    assert result.returncode == 0, result.stderr
    entries = [Path(line) for line in result.stdout.split()]
    assert len(entries) == 2 and all(base_store.whole(e) for e in entries)
    keys = [json.loads((e / KEY).read_text()) for e in entries]
    assert [k["model"]["seed"] for k in keys] == [0, 1]
    assert all(k["model"]["skills_steps"] == 2 for k in keys)
    assert all(k[BUILT_WITH] == built_with() for k in keys)
    named = [{n: v for n, v in k.items() if n not in ("files", BUILT_WITH)} for k in keys]
    assert [entry_name(k) for k in named] == [e.name for e in entries]
    assert (entries[0] / WEIGHTS).read_bytes() != (entries[1] / WEIGHTS).read_bytes()
    # a run of the same config finds seed 1's entry and pretrains nothing
    _refuse_pretraining(monkeypatch)
    cfg = load_config(
        QUICKSTART, ["model.embedded.skills_steps=2", "model.embedded.skills_lines=6"]
    )
    config = dataclasses.replace(cfg.model.embedded, seed=1)
    folder = tmp_path / "run"
    used = base_store.build_base(config, base_domains(cfg), folder, roots=[store])
    assert used == entries[1]
    assert (folder / WEIGHTS).read_bytes() == (entries[1] / WEIGHTS).read_bytes()
    assert json.loads((folder / skills_base.REPORT).read_text())["entry"] == entries[1].name


def test_a_run_stores_its_base_and_the_next_run_takes_it(tmp_path, monkeypatch):
    import torch
    from transformers import AutoModelForCausalLM

    from train.main import prepare_base_model

    monkeypatch.setenv(STORE_ENV, str(tmp_path / "store"))
    small = ["model.embedded.skills_steps=2", "model.embedded.skills_lines=6"]
    cfg = load_config(ROOT / "configs" / "smoke.yaml", small)
    first = Path(prepare_base_model(cfg, tmp_path / "run-a", is_main=True))
    (entry,) = (tmp_path / "store").iterdir()
    assert base_store.whole(entry)
    _refuse_pretraining(monkeypatch)
    second = Path(prepare_base_model(cfg, tmp_path / "run-b", is_main=True))
    assert (second / WEIGHTS).read_bytes() == (first / WEIGHTS).read_bytes()
    model = AutoModelForCausalLM.from_pretrained(second)
    fresh = tmp_path / "fresh"
    build_default_model(fresh, cfg.model.embedded, base_domains(cfg))
    init = AutoModelForCausalLM.from_pretrained(fresh)
    trained = dict(model.named_parameters())
    assert all(not torch.equal(p, trained[n]) for n, p in init.named_parameters())


def test_a_damaged_entry_is_built_again(tmp_path, monkeypatch):
    monkeypatch.setenv(STORE_ENV, str(tmp_path / "store"))
    config, domains = _tiny_skills_config(), ["shell"]
    entry = base_store.build_base(config, domains, tmp_path / "a")
    assert entry is not None
    weights = entry / WEIGHTS
    weights.write_bytes(weights.read_bytes()[:-10])
    assert not base_store.whole(entry)
    calls = []
    real = skills_base.pretrain_skills
    monkeypatch.setattr(skills_base, "pretrain_skills", lambda *a: calls.append(a) or real(*a))
    again = base_store.build_base(config, domains, tmp_path / "b")
    assert len(calls) == 1 and again == entry and base_store.whole(entry)


def test_entry_names_follow_what_the_weights_depend_on(tmp_path):
    def name(folder: str, domains: list[str], **changes) -> str:
        config = dataclasses.replace(_tiny_skills_config(), **changes)
        path = build_default_model(tmp_path / folder, config, domains)
        return entry_name(base_key(path, config))

    same = name("a", ["shell"])
    assert name("b", ["shell"]) == same  # the tokenizer and key are built the same each time
    assert name("c", ["shell"], seed=1) != same
    assert name("d", ["shell"], skills_steps=3) != same
    assert name("e", ["shell", "chess"]) != same  # another tokenizer


def test_the_model_without_a_skills_base_uses_no_store(tmp_path, monkeypatch):
    monkeypatch.setenv(STORE_ENV, str(tmp_path / "store"))
    config = dataclasses.replace(_tiny_skills_config(), skills_steps=0)
    assert base_store.build_base(config, ["shell"], tmp_path / "run") is None
    assert not (tmp_path / "store").exists()
    result = run_main(base_store.main, "--config", str(ROOT / "configs" / "smoke.yaml"))
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "skills_steps is 0" in result.stderr


@pytest.mark.parametrize("seed", SHIPPED_SEEDS)
def test_the_shipped_entries_fit_the_quickstart(tmp_path, seed, no_pretraining):
    """Fails when the tokenizer, the model settings or the skills rows change: rebuild the
    shipped entries with `make bases`. Skipped under another tokenizers release than the
    one that built them."""
    import torch
    from safetensors.torch import load_file
    from transformers import AutoModelForCausalLM

    tokenizers = built_with()["tokenizers"]
    for entry in sorted(SHIPPED.iterdir()):
        built = json.loads((entry / KEY).read_text())[BUILT_WITH]["tokenizers"]
        if built != tokenizers:  # its tokenizer.json may differ; runs then build their own
            pytest.skip(f"the shipped bases were built with tokenizers {built}, not {tokenizers}")
    cfg = load_config(QUICKSTART)
    config = dataclasses.replace(cfg.model.embedded, seed=seed)
    domains = base_domains(cfg)
    key = base_key(build_default_model(tmp_path / "fresh", config, domains), config)
    entry = base_store.find(entry_name(key), [SHIPPED])
    assert entry is not None, f"no shipped base fits seed {seed}: run `make bases`"
    recorded = json.loads((entry / KEY).read_text())
    assert {k: v for k, v in recorded.items() if k not in ("files", BUILT_WITH)} == key
    folder = tmp_path / "run"
    assert base_store.build_base(config, domains, folder, roots=[SHIPPED]) == entry
    report = json.loads((entry / skills_base.REPORT).read_text())
    assert report["steps"] == config.skills_steps and report["cpu_s"] > 0
    state = AutoModelForCausalLM.from_pretrained(folder).state_dict()
    shipped = load_file(entry / WEIGHTS)
    assert shipped and all(torch.equal(state[name], t) for name, t in shipped.items())
