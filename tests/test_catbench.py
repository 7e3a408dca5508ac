from __future__ import annotations

import json
import subprocess
import sys

import pytest

from data_gen.records import read_records
from evals.catbench_reference import reference_rows
from rewards.catbench import metrics, parse_answer, score_responses

J = json.dumps
CASES = [
    # answer only (A)
    ("Yes", "A", 1),
    ("No", "A", 0),
    ("YES", "A", 1),
    (" no \n", "A", 0),
    ("yes.", "A", 1),
    ("No, it does not.", "A", 0),
    ("The answer is no", "A", 0),
    ("Yes and no", "A", 1),  # first standalone word
    ("I don't know", "A", None),  # 'know' holds 'no' but not as a word
    ("Not necessarily", "A", None),
    ("Nope", "A", None),
    ("Yess", "A", None),
    ("", "A", None),
    (None, "A", None),
    # answer + explain (A+E): JSON
    (J({"binary_answer": "yes", "why_answer": "Because."}), "A+E", 1),
    (J({"binary_answer": "no", "why_answer": "No link."}), "A+E", 0),
    (J({"binary_answer": "Yes", "why_answer": ""}), "A+E", 1),
    (J({"binary_answer": "No.", "why_answer": ""}), "A+E", 0),
    (J({"binary_answer": True}), "A+E", 1),
    (J({"binary_answer": False}), "A+E", 0),
    (J({"why_answer": "yes it must", "binary_answer": "no"}), "A+E", 0),
    (J({"why_answer": "yes it must"}), "A+E", None),  # never read the explanation
    (J({"binary_answer": "maybe"}), "A+E", None),
    (J({"binary_answer": ""}), "A+E", None),
    (J({"binary_answer": 1}), "A+E", None),
    ("```json\n" + J({"binary_answer": "no", "why_answer": "x"}) + "\n```", "A+E", 0),
    ("```\n" + J({"binary_answer": "yes"}) + "\n```", "A+E", 1),
    ("Here is my answer: " + J({"binary_answer": "yes", "why_answer": "."}), "A+E", 1),
    ('{"binary_answer": "yes", "why_answer": "unterminated', "A+E", 1),
    ('{"binary_answer": "no"', "A+E", 0),
    ("[" + J({"binary_answer": "no"}) + "]", "A+E", 0),
    ("Yes", "A+E", None),  # not the requested format
    ("{{{{", "A+E", None),
    # answer + explain: the two-line variant
    ("Answer 1: yes\nAnswer 2: The base goes first.", "A+E", 1),
    ("Answer 1: No\nAnswer 2: ...", "A+E", 0),
    ("**Answer 1:** Yes\n**Answer 2:** because", "A+E", 1),
    ("answer 1 - no", "A+E", 0),
    ("Answer 2: yes", "A+E", None),
    # explain then answer (E+A)
    (J({"why_answer": "The dough must rest.", "binary_answer": "yes"}), "E+A", 1),
    (J({"why_answer": "no reason at all", "binary_answer": "yes"}), "E+A", 1),
    (J({"why_answer": "Yes, it must."}), "E+A", None),
]


@pytest.mark.parametrize("response,setting,expected", CASES)
def test_catbench_answer_parser(response, setting, expected):
    assert parse_answer(response, setting) == expected


def test_table_is_large_enough():
    assert len(CASES) >= 40


def _q(label, direction, pair, prediction, title="plan"):
    kind = "dependent" if label else "nondependent"
    return {
        "title": title,
        "step_pair_idx_asked_about": pair,
        "label": label,
        "direction": direction,
        "question_type": f"{kind}_real_{direction}",
        "type": "real",
        "prediction": prediction,
    }


def test_metrics_on_a_small_hand_checked_set():
    rows = [
        _q(1, "before", [0, 1], 1),
        _q(1, "after", [0, 1], 1),  # dep, right, consistent
        _q(1, "before", [0, 2], 0),
        _q(1, "after", [0, 2], 1),  # dep, one wrong, inconsistent
        _q(0, "before", [1, 2], 1),
        _q(0, "after", [1, 2], 1),  # nondep, both wrong, consistent
        _q(0, "before", [2, 3], 0),
        _q(0, "after", [2, 3], None),  # nondep, one unparsed
    ]
    m = metrics(rows)
    # Dep: TP 3 of 4 gold yes; 5 predicted yes -> P 3/5, R 3/4
    assert m["dep"]["precision"] == pytest.approx(3 / 5) and m["dep"]["recall"] == 0.75
    # NonDep: TP 1 (the parsed 'no'); predicted no 2; gold no 4
    assert m["nondep"]["precision"] == 0.5 and m["nondep"]["recall"] == 0.25
    f1 = lambda p, r: 2 * p * r / (p + r)  # noqa: E731
    assert m["macro_f1"] == pytest.approx((f1(0.6, 0.75) + f1(0.5, 0.25)) / 2)
    assert m["tc"] == 50.0 and m["tc_pairs"] == 4 and m["tc_unparsed_pairs"] == 1
    assert m["tc_dep"] == 50.0 and m["tc_nondep"] == 50.0
    assert m["unparsed"] == 1 / 8 and m["yes_rate"] == 5 / 8 and m["n"] == 8
    assert m["by_direction"]["before"]["n"] == 4


def test_always_yes_on_a_balanced_set():
    rows = [
        _q(label, d, [i, i + 1], 1)
        for i, label in enumerate([1, 0] * 10)
        for d in ("before", "after")
    ]
    m = metrics(rows)
    assert m["dep"]["f1"] == pytest.approx(2 / 3) and m["nondep"]["f1"] == 0.0
    assert m["macro_f1"] == pytest.approx(1 / 3) and m["tc"] == 100.0


PAPER = {
    # model: (dep P/R/F1, nondep P/R/F1, macro F1, TC%) from the paper's Tables 3.4 and 3.5
    "gpt-4o-2024-05-13": ((0.66, 0.86, 0.75), (0.80, 0.57, 0.66), 0.70, 67.46),
    "gpt-4-turbo-2024-04-09": (None, None, None, 55.00),
    "Meta-Llama3-8B-Instruct": (None, None, None, 55.77),
}


@pytest.mark.parametrize("model", sorted(PAPER))
def test_rescoring_the_authors_answers_reproduces_the_paper(catbench_dir, tmp_path, model):
    questions = list(read_records(catbench_dir / "catbench_test_real_2840.jsonl"))
    rows = reference_rows(questions, catbench_dir / "reference_answers" / model)
    assert len(rows) == 2840
    path = tmp_path / "answers.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    proc = subprocess.run(
        [sys.executable, "-m", "evals", "catbench", "score", str(path)],
        capture_output=True,
        text=True,
        check=True,
    )
    m = json.loads(proc.stdout)
    assert m == score_responses(rows)
    dep, nondep, macro, tc = PAPER[model]
    assert m["n"] == 2840 and m["unparsed"] == 0.0
    assert round(m["tc"], 2) == tc
    if dep is not None:
        assert tuple(round(m["dep"][k], 2) for k in ("precision", "recall", "f1")) == dep
        assert tuple(round(m["nondep"][k], 2) for k in ("precision", "recall", "f1")) == nondep
        assert round(m["macro_f1"], 2) == macro
    for key in ("dep", "nondep", "macro_f1", "tc", "unparsed", "yes_rate", "n"):
        assert key in m
