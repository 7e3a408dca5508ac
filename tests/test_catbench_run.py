from __future__ import annotations

import ast
import csv
import json

import pytest
from conftest import run_main

from common.errors import ConfigError
from data_gen.procedures import catbench_prompt
from evals.cli import main
from rewards.catbench import score_responses


def test_a_plus_e_prompts_match_every_dumped_model_input(catbench_dir):
    checked = 0
    for path in sorted((catbench_dir / "reference_answers").glob("*/*.csv")):
        with open(path, newline="", encoding="utf-8") as handle:
            for row in csv.DictReader(handle):
                question = {
                    "title": row["title"],
                    "steps": ast.literal_eval(row["steps"]),
                    "binary_question": row["binary_question"],
                }
                nl = row.get("prompt_key", "basic_binary_explain").endswith("_nl") or (
                    "gemini" in path.parent.name
                )
                assert catbench_prompt(question, "A+E", nl) == row["model_input"], path
                checked += 1
    assert checked > 4000


@pytest.mark.parametrize("setting", ["A", "E+A"])
def test_other_settings_keep_the_layout(setting):
    q = {
        "title": "toast",
        "steps": ["Cut bread.", "Toast it."],
        "binary_question": "Must Step 2 happen after Step 1?",
    }
    text = catbench_prompt(q, setting)
    assert text.startswith("Given a goal, a procedure")
    assert "\n\nGoal: toast\n\nProcedure:\n1. Cut bread.\n2. Toast it.\n\n\n" in text
    assert q["binary_question"] in text


def test_run_on_a_balanced_subset_completes_and_scores(catbench_dir, tiny_model, tmp_path):
    out = tmp_path / "cat"
    questions = catbench_dir / "catbench_test_real_2840.jsonl"
    cmd = [
        "catbench",
        "run",
        "--model",
        str(tiny_model),
        "--questions",
        str(questions),
        "--setting",
        "A",
        "--subset",
        "200",
        "--max-tokens",
        "4",
        "--batch-size",
        "32",
        "--output",
        str(out),
    ]
    proc = run_main(main, *cmd)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [json.loads(x) for x in (out / "catbench-A.jsonl").read_text().splitlines()]
    assert len(rows) == 200 and len({r["example_id"] for r in rows}) == 200
    assert all("response" in r and r["model_input"].startswith("Given a goal") for r in rows)
    summary = json.loads((out / "summary.json").read_text())["catbench/A"]
    assert summary["n"] == 200 and summary["status"] == "complete"
    assert summary["tc_pairs"] == 100  # both directions of every pair in the subset
    rescored = json.loads(run_main(main, "catbench", "score", str(out / "catbench-A.jsonl")).stdout)
    assert rescored == score_responses(rows, "A")
    assert {k: summary[k] for k in rescored} == rescored


def test_unreadable_question_file_is_one_line_error(tmp_path, tiny_model):
    bad = tmp_path / "q.jsonl"
    bad.write_text('{"title": "x"}\n')
    cmd = [
        "catbench",
        "run",
        "--model",
        str(tiny_model),
        "--questions",
        str(bad),
        "--output",
        str(tmp_path / "o"),
    ]
    proc = run_main(main, *cmd)
    assert proc.returncode == 2 and f"{bad}:1: steps: missing" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_a_question_asked_twice_is_refused_naming_both_lines(catbench_dir, tmp_path):
    from common.errors import DataError
    from evals.catbench_run import load_questions

    real = (catbench_dir / "catbench_test_real_2840.jsonl").read_text().splitlines()
    first = json.loads(real[0])
    again = dict(first, label=1 - first["label"], question_idx=99)  # and contradicting it
    path = tmp_path / "q.jsonl"
    path.write_text("\n".join([real[0], real[1], "", json.dumps(again)]) + "\n")
    with pytest.raises(DataError) as info:
        load_questions(str(path))
    message = str(info.value)
    assert message.startswith(f"{path}:4: the same question as {path}:1 (plan ")
    assert "steps 2 and 14, after" in message and "\n" not in message
    # the same pair asked the other way round, or the same pair of another plan, is another
    other_way = json.loads(next(line for line in real if '"direction": "before"' in line))
    renamed = dict(first, title=first["title"] + " (2)")
    path.write_text("\n".join([real[0], json.dumps(renamed), json.dumps(other_way)]) + "\n")
    assert len(load_questions(str(path))) == 3


def test_a_balanced_subset_holds_both_directions_of_half_dependent_pairs(catbench_dir):
    from evals.catbench_run import balanced_subset, load_questions

    questions = load_questions(str(catbench_dir / "catbench_test_real_2840.jsonl"))
    chosen = balanced_subset(questions, 200)
    picked = [questions[i] for i in chosen]
    assert len(picked) == 200 and chosen == sorted(chosen)
    assert sum(q["label"] for q in picked) == 100
    assert sum(q["direction"] == "before" for q in picked) == 100
    pairs = {}
    for q in picked:
        pairs.setdefault((q["plan_idx"], tuple(q["step_pair_idx_asked_about"])), []).append(q)
    assert len(pairs) == 100 and all(len(v) == 2 for v in pairs.values())
    assert len({q["plan_idx"] for q in picked}) > 20  # spread over recipes, not the first few
    assert balanced_subset(questions, 200) == chosen
    assert set(chosen) < set(balanced_subset(questions, 400))
    with pytest.raises(ConfigError, match="at most 2840"):
        balanced_subset(questions, 2844)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"subset": 6}, "multiple of 4"),
        ({"subset": 8, "limit": 8}, "exclude each other"),
    ],
)
def test_bad_subset_options_are_one_line_errors(options, message, tmp_path):
    import yaml

    from evals.catbench_run import CatbenchOptions
    from train.config import load_config

    with pytest.raises(ConfigError, match=message):
        CatbenchOptions(questions="q.jsonl", **options)
    text = yaml.safe_dump({"eval": {"catbench": {"questions": "q.jsonl", **options}}})
    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=f"eval.catbench: .*{message}") as caught:
        load_config(path)
    assert "--" not in str(caught.value)  # named by its keys, not its flags


def test_auto_reads_the_named_file_else_the_hub_when_it_answers(tmp_path, monkeypatch):
    from huggingface_hub import HfApi

    from evals.catbench_run import AUTO, HUB, resolve_questions

    questions = tmp_path / "q.jsonl"
    questions.write_text("{}\n")
    monkeypatch.setenv("STATETRACK_CATBENCH", str(questions))
    assert resolve_questions(AUTO) == str(questions)
    monkeypatch.setenv("STATETRACK_CATBENCH", str(tmp_path / "gone.jsonl"))
    with pytest.raises(ConfigError, match=r"^\$STATETRACK_CATBENCH: .*gone\.jsonl is not a file"):
        resolve_questions(AUTO)
    monkeypatch.delenv("STATETRACK_CATBENCH")
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    assert resolve_questions(AUTO) is None  # nothing to read: the caller skips CaT-Bench
    with pytest.raises(ConfigError, match=r"--questions: the hub dataset .* did not answer"):
        resolve_questions("vanyacohen/CaT-Bench")  # named: an error, not a skip
    asked = []
    monkeypatch.setattr(HfApi, "dataset_info", lambda self, repo, **kw: asked.append((repo, kw)))
    assert resolve_questions(AUTO) == HUB == "vanyacohen/CaT-Bench@d0583ba"
    assert resolve_questions("vanyacohen/CaT-Bench") == HUB  # the official id is pinned
    assert resolve_questions("someone/other@v2") == "someone/other@v2"
    assert [(repo, kw["revision"]) for repo, kw in asked] == [
        ("vanyacohen/CaT-Bench", "d0583ba"),
        ("vanyacohen/CaT-Bench", "d0583ba"),
        ("someone/other", "v2"),
    ]
    with pytest.raises(ConfigError, match=r"--questions: .*missing\.jsonl is not a file"):
        resolve_questions(str(tmp_path / "missing.jsonl"))  # a file path never goes to the hub


def test_hub_questions_load_at_their_revision_and_are_checked(catbench_dir, monkeypatch):
    """The hub release numbers `plan_idx` by row, so a plan is known by its title and steps;
    its rows are checked like a file's."""
    import datasets

    from common.errors import DataError
    from evals.catbench_run import HUB, balanced_subset, load_questions

    local = load_questions(str(catbench_dir / "catbench_test_real_2840.jsonl"))
    rows = [dict(q, plan_idx=i, question_idx=i) for i, q in enumerate(local)]
    asked = []

    def load_dataset(repo, split, revision):
        asked.append((repo, split, revision))
        return rows

    monkeypatch.setattr(datasets, "load_dataset", load_dataset)
    hub = load_questions(HUB)
    assert asked == [("vanyacohen/CaT-Bench", "test", "d0583ba")] and hub == rows
    assert balanced_subset(hub, 200) == balanced_subset(local, 200)
    rows[7] = dict(rows[7], label=2)
    with pytest.raises(DataError, match=r"^vanyacohen/CaT-Bench@d0583ba question 8: label"):
        load_questions(HUB)


def test_catbench_run_with_no_questions_to_read_is_one_line(tiny_model, tmp_path, monkeypatch):
    monkeypatch.delenv("STATETRACK_CATBENCH", raising=False)
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    out = tmp_path / "cat"
    proc = run_main(main, "catbench", "run", "--model", str(tiny_model), "--output", str(out))
    assert proc.returncode == 2
    (line,) = proc.stderr.strip().splitlines()
    assert "no CaT-Bench questions: STATETRACK_CATBENCH is not set" in line
    assert not out.exists()
