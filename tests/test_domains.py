"""The contract every registered domain keeps (parametrized over the registry)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from data_gen.cli import main as data_gen_main
from data_gen.domain import domains, get_domain, scorer_for, task_messages
from data_gen.tasks import ActionCounts, select_examples, training_tasks
from rewards.functions import reward_func
from rewards.metbench import summarize

ROOT = Path(__file__).resolve().parent.parent
NAMES = sorted(domains())
N = 40


def _config(spec, **extra):
    options = {"actions": 12} if spec.takes("actions") else {}
    return spec.config(**options, **extra)


def _tasks(spec, split="test", n=N):
    records = spec.generate(_config(spec), split, 3, n)
    return [spec.cut(r, 6 if spec.has_actions else None) for r in records]


def test_the_built_in_domains_are_registered():
    assert {"boxes", "chess", "minecraft", "procedure", "shell"} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_records_other_seed_other_records(name):
    spec = get_domain(name)
    a = [json.dumps(r, default=str) for r in spec.generate(_config(spec), "train", 5, 10)]
    b = [json.dumps(r, default=str) for r in spec.generate(_config(spec), "train", 5, 10)]
    c = [json.dumps(r, default=str) for r in spec.generate(_config(spec), "train", 6, 10)]
    later = [json.dumps(r, default=str) for r in spec.generate(_config(spec), "train", 5, 4, 6)]
    assert a == b and a != c and later == a[6:]


@pytest.mark.parametrize("name", NAMES)
def test_training_tasks_share_no_fingerprint_with_the_test_selection(name):
    spec = get_domain(name)
    n = 6 if spec.has_actions else None
    selected = select_examples(spec.generate(_config(spec), "test", 0, 400), spec, 150, n)
    held_out = {e["fingerprint"] for e in selected}
    train = list(spec.generate(_config(spec), "train", 0, 400))
    tasks = list(training_tasks(train, spec, ActionCounts((n or 1,)), exclude=held_out))
    assert len(held_out) == 150 and len(tasks) > 300
    assert not {t["fingerprint"] for t in tasks} & held_out


def _rows(spec, tasks):
    return [dict(t, domain=spec.name, target=str(t["target"])) for t in tasks]


@pytest.mark.parametrize("name", NAMES)
def test_oracle_scores_one_and_a_wrong_answer_zero(name):
    spec = get_domain(name)
    tasks = _tasks(spec)
    oracle = [spec.write_trace(t) for t in tasks]
    # a wrong answer: the oracle of another task with a different target; where many answers
    # are right (another goal's plan may make this goal on its way), the oracle without the
    # step that makes the goal
    wrong = [
        spec.write_trace(dict(t, oracle_plan=t["oracle_plan"][:-1]))
        if name == "plan"
        else next(spec.write_trace(o) for o in tasks if str(o["target"]) != str(t["target"]))
        for t in tasks
    ]
    rows = _rows(spec, tasks)
    columns = {k: [r.get(k) for r in rows] for k in {k for r in rows for k in r}}
    correctness = reward_func("correctness", scorer_for)
    assert correctness(None, oracle, **columns) == [1.0] * N
    assert correctness(None, wrong, **columns) == [0.0] * N
    right = summarize([dict(r, response=o) for r, o in zip(rows, oracle, strict=True)], spec.scorer)
    assert right["accuracy"] == 1.0 and right["invalid_pred_count"] == 0
    bad = summarize([dict(r, response=w) for r, w in zip(rows, wrong, strict=True)], spec.scorer)
    assert bad.get("exact_match", bad["accuracy"]) == 0.0 and bad["invalid_pred_count"] == 0


@pytest.mark.parametrize("name", NAMES)
def test_trace_round_trips_through_its_checker(name):
    spec = get_domain(name)
    if spec.scorer.trace is None:
        pytest.skip(f"{name} has no step trace")
    for task in _tasks(spec, n=10):
        trace = spec.write_trace(task)
        assert spec.scorer.trace(trace, task) == 1.0
        lines = trace.splitlines()
        assert spec.scorer.trace("\n".join(lines[1:]), task) < 1.0  # a missing step counts


@pytest.mark.parametrize("name", NAMES)
def test_paper_and_training_prompts_end_with_the_question(name):
    spec = get_domain(name)
    task = _tasks(spec, n=1)[0]
    for style in spec.styles:
        (message,) = task_messages(task, spec, "text", style)
        text = message["content"]
        assert text.rstrip().endswith(
            spec.messages(task, "text", style)[0]["content"].strip()[-60:]
        )
        if spec.scorer.answer_line:
            assert "FINAL ANSWER" in text.strip().splitlines()[-1]
    assert task_messages(task, spec, "text", "paper") == task_messages(
        task, spec, "text", spec.paper_style
    )
    assert "?" in task_messages(task, spec, "text", "training").strip().splitlines()[-1]


@pytest.mark.parametrize("name", NAMES)
def test_bad_options_give_one_line_errors(name, tmp_path, capsys):
    spec = get_domain(name)
    out = str(tmp_path / "x.jsonl")
    assert data_gen_main([name, "--split", "test", "--n", "0", "--out", out]) == 2
    option = "--actions" if spec.takes("actions") else "--noise"
    value = "0" if spec.takes("actions") else "7"
    assert data_gen_main([name, "--split", "test", "--n", "2", option, value, "--out", out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("error:") for line in err)


@pytest.mark.parametrize("name", NAMES)
def test_official_score_reward_equals_the_benchmark_per_example_score(name):
    spec = get_domain(name)
    tasks = _tasks(spec, n=20)
    rows = _rows(spec, tasks)
    answers = [spec.write_trace(t) for t in tasks[1:]] + [spec.write_trace(tasks[0])]
    columns = {k: [r.get(k) for r in rows] for k in {k for r in rows for k in r}}
    got = reward_func("official_score", scorer_for)(None, answers, **columns)
    for row, answer, value in zip(rows, answers, got, strict=True):
        m = spec.scorer.example_metrics(row, answer)
        assert value == pytest.approx(m["successes"] / m["trials"])


@pytest.mark.parametrize("name", NAMES)
def test_the_training_prompt_tokenizes_the_same_alone_and_before_its_answer(name, tiny_model):
    """The embedded tokenizer never merges across the prompt/answer boundary, so the model
    answers after the same tokens in training (prompt + trace) as at test time (prompt)."""
    from transformers import AutoTokenizer

    _assert_prompt_tokens_kept_before_the_trace(
        AutoTokenizer.from_pretrained(tiny_model), get_domain(name)
    )


def _assert_prompt_tokens_kept_before_the_trace(tokenizer, spec) -> None:
    for task in _tasks(spec, n=5):
        prompt = task_messages(task, spec, "text", "training")
        alone = tokenizer(prompt)["input_ids"]
        joined = tokenizer(prompt + spec.write_trace(task))["input_ids"]
        assert joined[: len(alone)] == alone


@pytest.fixture(scope="module")
def whole_numbers_tokenizer():
    from train.default_model import build_tokenizer

    return build_tokenizer(512, NAMES, whole_numbers=True)


@pytest.mark.parametrize("name", NAMES)
def test_with_whole_numbers_too_the_prompt_tokenizes_the_same_before_its_answer(
    name, whole_numbers_tokenizer
):
    _assert_prompt_tokens_kept_before_the_trace(whole_numbers_tokenizer, get_domain(name))


def test_whole_numbers_make_line_10_one_token_apart_from_line_1(whole_numbers_tokenizer):
    from train.default_model import build_tokenizer

    line = "10. 1 swap 3: 2 > 1\n"
    digits = build_tokenizer(512, ["shell"])
    for tokenizer, start in ((digits, ["1", "0", "."]), (whole_numbers_tokenizer, ["10", "."])):
        ids = tokenizer(line)["input_ids"]
        assert tokenizer.convert_ids_to_tokens(ids)[: len(start)] == start
        assert tokenizer.decode(ids) == line
    # the space before a digit stays its own token: "3" is one token after a space or not
    pieces = whole_numbers_tokenizer.convert_ids_to_tokens(
        whole_numbers_tokenizer(" 3")["input_ids"]
    )
    assert pieces == ["Ġ", "3"]


@pytest.mark.parametrize("name", NAMES)
def test_the_no_tracking_baseline_answers_the_start_state(name):
    spec = get_domain(name)
    for task in _tasks(spec, n=10):
        response = spec.baseline_response(task)
        if response is None:
            continue
        start = dict(task, target=task["states"][0], n_actions=0)
        if name == "boxes":
            from data_gen.domains.boxes import statement

            start["target"] = statement(int(task["box"]), task["states"][0][int(task["box"])])
        answer = spec.scorer.parse(response, start)
        assert answer is not None and spec.scorer.correct(answer, start), response
