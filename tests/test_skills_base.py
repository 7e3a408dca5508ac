"""The generic-skills base: rows deterministic per seed and answerable from their prompt, the
length schedule, and the build at a tiny budget through the run's own base-model step."""

from __future__ import annotations

import json
import random
from itertools import islice
from pathlib import Path

import pytest

from common.errors import ConfigError
from data_gen.skills import KINDS, skill_row, skill_rows
from train.skills_base import FIRST_LINES, REPORT, lines_at

WORDS = ["ball", "cup", "red", "tree"]
ROOT = Path(__file__).resolve().parent.parent


def _body(prompt: str) -> list[str]:
    """The prompt's numbered (or labelled) lines, between its heading and its question."""
    return prompt.split("\n")[1:-2]


def test_rows_are_deterministic_per_seed_and_index():
    first = list(islice(skill_rows(0, WORDS, KINDS, (1, 12)), 40))
    assert first == list(islice(skill_rows(0, WORDS, KINDS, (1, 12)), 40))
    assert first[10:] == list(islice(skill_rows(0, WORDS, KINDS, (1, 12), start=10), 30))
    assert first != list(islice(skill_rows(1, WORDS, KINDS, (1, 12)), 40))


@pytest.mark.parametrize("kind", KINDS)
def test_each_kind_is_answered_by_its_own_prompt(kind):
    for i in range(50):
        lines = 1 + i % 20
        row = skill_row(random.Random(i), kind, lines, WORDS)
        body, question = _body(row["prompt"]), row["prompt"].split("\n")[-2]
        assert len(body) == lines
        if kind == "copy":
            assert row["completion"].split("\n") == body
            assert body == [line for k, line in enumerate(body, 1) if line.startswith(f"{k}. ")]
        elif kind == "recall":
            asked = question.split()[1:]
            assert row["completion"].split("\n") == [body[int(k) - 1] for k in asked]
            assert len(set(asked)) == len(asked)
        elif kind == "find":
            assert row["completion"] in body
            assert question == "find " + row["completion"].split(" => ")[0]
        else:
            assert row["completion"] == str(lines)


def test_bad_inputs_are_one_line_errors():
    with pytest.raises(ConfigError, match="unknown skill"):
        skill_row(random.Random(0), "sort", 3, WORDS)
    with pytest.raises(ConfigError, match="line counts"):
        next(skill_rows(0, WORDS, KINDS, (5, 2)))
    with pytest.raises(ConfigError, match="at least one word"):
        next(skill_rows(0, [], KINDS, (1, 2)))


def test_contexts_start_short_and_grow_to_the_most_lines():
    most = [lines_at(step, 1000, 25) for step in range(1000)]
    assert most[0] == most[399] == FIRST_LINES
    assert most == sorted(most)
    assert most[700] == most[-1] == 25
    assert lines_at(900, 1000, 3) == 3


def test_the_run_builds_the_base_at_a_tiny_budget(tmp_path):
    import torch
    from transformers import AutoModelForCausalLM

    from train.config import load_config
    from train.main import prepare_base_model

    weights = {}
    for steps in (0, 2):
        cfg = load_config(ROOT / "configs" / "smoke.yaml")
        cfg.model.embedded.skills_steps = steps
        base = prepare_base_model(cfg, tmp_path / f"run-{steps}", is_main=True)
        model = AutoModelForCausalLM.from_pretrained(base)
        weights[steps] = {n: p.detach().clone() for n, p in model.named_parameters()}
        report = Path(base) / REPORT
        assert report.exists() == bool(steps)
    exact = json.loads(report.read_text())["exact"]
    assert sorted(exact) == sorted(f"{k}@{n}" for k in KINDS for n in (10, 25))
    assert all(0 <= share <= 1 for share in exact.values())
    assert weights[0].keys() == weights[2].keys()
    changed = [n for n in weights[0] if not torch.equal(weights[0][n], weights[2][n])]
    assert len(changed) == len(weights[0])  # every tensor trained, the same initialisation


def test_the_vision_model_takes_no_skills_base():
    from train.default_model import TinyModelConfig

    with pytest.raises(ConfigError, match="skills_steps"):
        TinyModelConfig(vision=True, skills_steps=10).validate()
