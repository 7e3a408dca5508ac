"""The all-domains config's training tasks never include an example its eval hook scores, in any
domain and at any length of the sweep, and no CaT-Bench recipe is ever training data."""

from __future__ import annotations

import functools
import random
from pathlib import Path

from common.text import text_key
from data_gen.domain import get_domain
from data_gen.tasks import ActionCounts
from evals.metbench_run import plan
from train import stages
from train.config import load_config
from train.data import TaskPool, sft_rows

ROOT = Path(__file__).resolve().parent.parent
ALL_DOMAINS = ROOT / "configs" / "all-domains.yaml"


@functools.cache
def _plan() -> tuple:
    cfg = load_config(ALL_DOMAINS)
    selections = plan(cfg.eval.metbench_options())
    return cfg, selections, frozenset(e["fingerprint"] for s in selections for e in s.examples)


def _pool_and_plan():
    """The config, a new task pool that excludes the eval's examples, the selections and the
    fingerprints of the examples they hold."""
    cfg, selections, held = _plan()
    # records long enough for the sweep lengths too, so that tasks of every scored length are drawn
    pool = TaskPool(cfg.data, max(20, stages.max_actions(cfg)), set(held))
    return cfg, pool, selections, held


def test_no_training_task_is_a_scored_example_in_any_domain():
    cfg, pool, selections, held = _pool_and_plan()
    scored = {(s.domain.name, s.actions) for s in selections}
    names = {t.domain for t in cfg.data.tasks}
    assert {d for d, _ in scored} == names  # every trained domain is scored
    assert {n for _, n in scored if n is not None} == {5, 10, 20}
    rng = random.Random(1)
    seen: dict[str, int] = {}
    for counts in (cfg.warm_start.actions, cfg.grpo.actions, "5", "20"):
        for _ in range(600):
            task = pool.task(rng, ActionCounts.parse(counts))
            spec = get_domain(task["domain"])
            n = task.get("n_actions")
            assert spec.fingerprint(task, n) not in held, (task["domain"], n)
            seen[task["domain"]] = seen.get(task["domain"], 0) + 1
    assert set(seen) == names


def test_held_out_examples_would_be_drawn_without_the_exclusion():
    """The exclusion is doing work: short shell tasks repeat, so an unfiltered pool draws
    scored examples (this is what the previous test guards against)."""
    cfg, _, _, held = _pool_and_plan()
    open_pool = TaskPool(cfg.data, stages.max_actions(cfg), set())
    rng = random.Random(2)
    hits = 0
    for _ in range(3000):
        task = open_pool.task(rng, ActionCounts.parse("5"))
        spec = get_domain(task["domain"])
        hits += spec.fingerprint(task, task.get("n_actions")) in held
    assert hits > 0


def test_no_catbench_recipe_is_training_data(catbench_dir):
    from evals.catbench_run import load_questions

    questions = load_questions(str(catbench_dir / "catbench_test_real_2840.jsonl"))
    titles = {text_key(q["title"]) for q in questions}
    steps = {text_key(s) for q in questions for s in q["steps"] if len(s.split()) > 2}
    assert titles and steps
    cfg, pool, _, _ = _pool_and_plan()
    rows = sft_rows(pool, ActionCounts.parse(cfg.warm_start.actions), 400, cfg.data.seed)
    procedure = [r for r in rows if "Procedure:" in str(r["prompt"])]
    assert len(procedure) > 20
    for row in procedure:
        text = str(row["prompt"])
        goal = text.split("Goal: ", 1)[1].split("\n", 1)[0]
        assert text_key(goal) not in titles
        listed = [line.split(". ", 1)[1] for line in text.splitlines() if ". " in line[:5]]
        assert listed and not {text_key(s) for s in listed} & steps
