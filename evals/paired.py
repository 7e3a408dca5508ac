"""Paired comparisons of evals scored on the same held-out examples: per-example scores read
back from the response files and scored by the domain's scorer (as the summary is), then the
paired test of `rewards.stats.paired` on the examples both evals scored."""

from __future__ import annotations

from pathlib import Path

from data_gen.domain import get_domain, scorer_for
from evals.rundir import RunDir
from evals.summaries import KEY
from rewards import perception
from rewards.stats import Paired, paired


def rows_file(key: str) -> str:
    """The response file of a summary key: `shell/text@5` -> `shell-text@5.jsonl`."""
    m = KEY.match(key)
    domain, modality = m["task"].split("/")
    return f"{domain}-{modality}" + (f"@{m['n']}" if m["n"] else "") + ".jsonl"


def example_scores(folder: Path, key: str, baseline: bool = False) -> dict[str, float]:
    """Per-example official score (successes / trials; for perception, the whole action) by
    example id of one task of an eval folder; with `baseline`, the domain's no-tracking answer
    scored on the same rows. Rows that failed (an `error`) are left out, as the summary leaves
    them out."""
    name = rows_file(key)
    if not (Path(folder) / name).exists():
        return {}
    scores = {}
    for row in RunDir(folder).read_rows(name):
        if row.get("error"):
            continue
        if row.get("task") == perception.TASK:  # the whole action named right, or not
            if baseline:
                return {}
            scores[row["example_id"]] = perception.action_score(
                get_domain(row["domain"]).perception, row
            )
            continue
        if baseline:
            response = get_domain(row["domain"]).baseline_response(row)
            if response is None:
                return {}
        else:
            response = row.get("response")
        metrics = scorer_for(row).example_metrics(row, response)
        scores[row["example_id"]] = metrics["successes"] / metrics["trials"]
    return scores


def compare(a: dict[str, float], b: dict[str, float]) -> Paired | None:
    """`a` against `b` on the examples both scored; None when they share none."""
    common = sorted(a.keys() & b.keys())
    if not common:
        return None
    return paired([a[i] for i in common], [b[i] for i in common])


def compare_evals(a: Path, b: Path, key: str) -> Paired | None:
    """Eval folder `a` against eval folder `b` on one task."""
    return compare(example_scores(a, key), example_scores(b, key))


def compare_baseline(a: Path, key: str) -> Paired | None:
    """Eval folder `a` against the no-tracking answer on the same examples."""
    return compare(example_scores(a, key), example_scores(a, key, baseline=True))


def cell(result: Paired | None) -> str:
    """A table cell: the verdict, the difference with its interval and the p-value."""
    if result is None:
        return "n/a"
    return f"{result.verdict()}: {result.text()} (n={result.n})"
