"""Complete answer sets rebuilt from the CaT-Bench authors' error dumps.

`reference_answers/<model>/` holds only the wrong answers of a model (dependent questions it
answered "no", non-dependent ones it answered "yes"); every other question was answered
correctly. The rebuilt rows carry an A+E JSON `response`, so `evals catbench score` on them
reproduces the paper's figures for that model.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from common.errors import DataError
from common.text import text_key


def _key(title: str, pair: list[int], question_type: str) -> tuple:
    return text_key(title), tuple(pair), question_type


def _response(answer: str, why: str) -> str:
    return json.dumps({"binary_answer": answer, "why_answer": why})


def reference_rows(questions: list[dict], model_dir: str | Path) -> list[dict]:
    model_dir = Path(model_dir)
    files = sorted(model_dir.glob("*.csv"))
    if not files:
        raise DataError(f"no answer dumps (*.csv) in {model_dir}")
    wrong: dict[tuple, dict] = {}
    for path in files:
        with open(path, newline="", encoding="utf-8") as handle:
            for number, row in enumerate(csv.DictReader(handle), start=2):
                try:
                    key = _key(
                        row["title"],
                        json.loads(row["step_pair_idx_asked_about"]),
                        row["question_type"],
                    )
                except (KeyError, ValueError) as exc:
                    raise DataError(f"{path}:{number}: bad answer row ({exc})") from None
                wrong[key] = row
    by_key = {
        _key(q["title"], q["step_pair_idx_asked_about"], q["question_type"]): q for q in questions
    }
    missing = [k for k in wrong if k not in by_key]
    if missing:
        raise DataError(f"{model_dir}: {len(missing)} answers match no question, e.g. {missing[0]}")
    rows = []
    for key, question in by_key.items():
        if key in wrong:
            answer = wrong[key]
            response = _response(answer["binary_answer"], answer.get("why_answer", ""))
        else:
            response = _response("yes" if int(question["label"]) == 1 else "no", "")
        rows.append(dict(question, response=response, setting="A+E", model_name=model_dir.name))
    return rows
