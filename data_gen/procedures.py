"""Procedure step DAGs: the English Recipe Flow Graph Corpus loader and CaT-Bench-schema
dependency questions from any step DAG (a pair is dependent iff a directed path joins it)."""

from __future__ import annotations

import random
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from common.errors import ConfigError, DataError
from common.text import text_key
from data_gen.records import record_int
from rewards.catbench import SETTINGS
from rewards.catbench import direction as question_direction

# The CaT-Bench prompts. The A+E text (and its `nl` variant) is the `model_input` column of the
# authors' answer dumps; A and E+A follow the layout with the request adapted.
_INTRO = (
    "Given a goal, a procedure to achieve that goal and a question about the steps in the "
    "procedure, you are required to answer the "
)
_JSON_AE = (
    'Format your answer as JSON with the key value pairs "binary_answer": "yes/no answer to Q1", '
    '"why_answer": "one sentence answer to Q2"'
)
_JSON_EA = (
    'Format your answer as JSON with the key value pairs "why_answer": "one sentence answer to '
    'Q1", "binary_answer": "yes/no answer to Q2"'
)
_NL_AE = (
    "Format your answer as follows:\n\nAnswer 1: yes/no\nAnswer 2: your answer in one sentence\n\n"
)


def catbench_prompt(question: dict, setting: str = "A+E", nl: bool = False) -> str:
    if setting not in SETTINGS:
        raise ConfigError(f"unknown setting {setting!r} (choose from {', '.join(SETTINGS)})")
    steps = "\n".join(f"{i}. {step}" for i, step in enumerate(question["steps"], start=1))
    plural = "question in one sentence" if setting == "A" else "questions"
    body = f"{_INTRO}{plural}.\n\nGoal: {question['title']}\n\nProcedure:\n{steps}\n\n\n"
    q = question["binary_question"]
    if setting == "A":
        return f"{body}{q} Answer with yes or no.\n\n"
    if setting == "A+E":
        return f"{body}1. {q}\n2. Explain why or why not.\n\n{_NL_AE if nl else _JSON_AE}"
    return f"{body}1. Explain why or why not: {q}\n2. {q}\n\n{_JSON_EA}"


@dataclass
class StepDAG:
    """Steps in text order and edges u -> v between step indices (0-based)."""

    title: str
    steps: list[str]
    edges: set[tuple[int, int]] = field(default_factory=set)
    source: str = ""

    @property
    def backward_edges(self) -> list[tuple[int, int]]:
        """Edges that point back in the text (u > v): the spec's flagged plans."""
        return sorted((u, v) for u, v in self.edges if u > v)

    def reachable(self) -> list[set[int]]:
        """reach[u] = every step with a directed path from u (not u itself unless on a cycle)."""
        succ: list[set[int]] = [set() for _ in self.steps]
        for u, v in self.edges:
            succ[u].add(v)
        reach: list[set[int]] = []
        for start in range(len(self.steps)):
            seen: set[int] = set()
            stack = list(succ[start])
            while stack:
                node = stack.pop()
                if node not in seen:
                    seen.add(node)
                    stack.extend(succ[node] - seen)
            reach.append(seen)
        return reach

    def dependent_pairs(self) -> set[tuple[int, int]]:
        """Pairs (i < j) joined by a directed path in either direction."""
        reach = self.reachable()
        n = len(self.steps)
        return {(i, j) for i in range(n) for j in range(i + 1, n) if j in reach[i] or i in reach[j]}


def _lines(path: Path) -> Iterator[tuple[int, list[str]]]:
    try:
        text = path.read_bytes().decode("utf-8", errors="replace")
    except OSError as exc:
        raise DataError(f"{path}: {exc.strerror}") from None
    for number, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if line and not line.startswith("#"):
            yield number, line.split()


def load_erfgc(base: str | Path, title: str | None = None) -> StepDAG:
    """One recipe from `<base>.list` and `<base>.flow`; one step = one (step, sent), in file
    order."""
    base = Path(base)
    list_path, flow_path = base.with_name(base.name + ".list"), base.with_name(base.name + ".flow")
    order: dict[tuple[str, str], int] = {}
    tokens: list[list[str]] = []
    for number, parts in _lines(list_path):
        if len(parts) < 4:
            raise DataError(f"{list_path}:{number}: expected 'step sent offset token POS NE'")
        key = (parts[0], parts[1])
        if key not in order:
            order[key] = len(order)
            tokens.append([])
        tokens[order[key]].append(parts[3])
    edges: set[tuple[int, int]] = set()
    for number, parts in _lines(flow_path):
        if len(parts) != 7:
            raise DataError(f"{flow_path}:{number}: expected 7 fields, got {len(parts)}")
        src, dst = (parts[0], parts[1]), (parts[4], parts[5])
        if src not in order or dst not in order:
            raise DataError(f"{flow_path}:{number}: edge endpoint not in {list_path.name}")
        u, v = order[src], order[dst]
        if u != v:
            edges.add((u, v))
    steps = [" ".join(t) for t in tokens]
    return StepDAG(title or base.name, steps, edges, source=str(base))


def load_erfgc_dir(root: str | Path) -> list[StepDAG]:
    """Every recipe under `root` (any depth) that has both a .list and a .flow file."""
    root = Path(root)
    if not root.is_dir():
        raise DataError(f"{root}: no such directory")
    bases = sorted(p.with_suffix("") for p in root.rglob("*.flow"))
    dags = [load_erfgc(b) for b in bases if b.with_name(b.name + ".list").exists()]
    if not dags:
        raise DataError(f"{root}: no .list/.flow recipe pairs found")
    for dag in dags:
        dag.source = str(Path(dag.source).relative_to(root))
    return dags


BINARY_QUESTION = "Must Step {x} happen {rel} Step {y}?"
QUESTION_FIELDS = ("title", "steps", "step_pair_idx_asked_about", "binary_question", "label")


def asked_order(i: int, j: int, way: str) -> tuple[int, int, str]:
    """(x, y, rel) of "Must Step x happen rel Step y?" about steps i < j (0-based)."""
    return (j + 1, i + 1, "after") if way == "after" else (i + 1, j + 1, "before")


def question_key(row: dict) -> tuple:
    """What makes a checked CaT-Bench question itself: its plan (title and steps), the step
    pair and the direction asked; two rows with one key ask the same question."""
    return (
        row["title"],
        tuple(row["steps"]),
        tuple(row["step_pair_idx_asked_about"]),
        question_direction(row),
    )


def check_question(row: dict) -> None:
    """Raise DataError("FIELD: why") unless `row` is a CaT-Bench question: text steps, a pair
    of them (i < j), a binary question that asks about that pair in its direction, a 0/1
    label. Every question of the real test file passes."""
    for name in QUESTION_FIELDS:
        if name not in row:
            raise DataError(f"{name}: missing")
    if not isinstance(row["title"], str):
        raise DataError("title: must be text")
    steps = row["steps"]
    if not isinstance(steps, list) or len(steps) < 2:
        raise DataError("steps: must be a list of at least 2 steps")
    if not all(isinstance(step, str) and step.strip() for step in steps):
        raise DataError("steps: every step must be a non-empty text")
    pair = row["step_pair_idx_asked_about"]
    if not isinstance(pair, list) or len(pair) != 2:
        raise DataError("step_pair_idx_asked_about: must be a list of 2 step indices")
    i, j = (record_int(k, "step_pair_idx_asked_about", 0, len(steps) - 1) for k in pair)
    if i >= j:
        raise DataError(f"step_pair_idx_asked_about: {pair} must be increasing")
    way = question_direction(row)
    if way not in ("before", "after"):
        raise DataError(f"direction: must be before or after, got {way!r}")
    x, y, rel = asked_order(i, j, way)
    asked = BINARY_QUESTION.format(x=x, y=y, rel=rel)
    if row["binary_question"] != asked:
        raise DataError(
            f"binary_question: {row['binary_question']!r} does not ask about "
            f"step_pair_idx_asked_about {pair} ({way}), which is {asked!r}"
        )
    label = row["label"]
    if isinstance(label, bool) or label not in (0, 1, "0", "1"):
        raise DataError(f"label: must be 0 or 1, got {label!r}")


def question(dag: StepDAG, i: int, j: int, label: int, direction: str, idx: int = 0) -> dict:
    """A CaT-Bench-schema question about steps i < j (0-based)."""
    kind = "dependent" if label else "nondependent"
    x, y, rel = asked_order(i, j, direction)
    why = (
        f"Why must Step {x} happen {rel} Step {y}?"
        if label
        else f"Why is it not necessary for Step {x} to happen {rel} Step {y}?"
    )
    return {
        "plan_idx": idx,
        "title": dag.title,
        "question_idx": idx,
        "steps": list(dag.steps),
        "question_type": f"{kind}_real_{direction}",
        "step_pair_idx_asked_about": [i, j],
        "binary_question": BINARY_QUESTION.format(x=x, y=y, rel=rel),
        "why_question": why,
        "label": label,
        "type": "real",
        "direction": direction,
        "source": dag.source,
    }


def questions(
    dags: Iterable[StepDAG],
    balance: bool = False,
    seed: int = 0,
    directions: Sequence[str] = ("after", "before"),
) -> Iterator[dict]:
    """Every step pair of every plan with >= 2 steps, in both directions. With `balance`, the
    dependent pairs are sampled down (seeded) to the number of non-dependent ones, as the
    CaT-Bench authors did."""
    plans = [d for d in dags if len(d.steps) >= 2]
    chosen: list[tuple[StepDAG, int, int, int]] = []
    dep_all: list[tuple[StepDAG, int, int, int]] = []
    for dag in plans:
        dep = dag.dependent_pairs()
        n = len(dag.steps)
        for i in range(n):
            for j in range(i + 1, n):
                item = (dag, i, j, int((i, j) in dep))
                (dep_all if item[3] else chosen).append(item)
    if balance:
        rng = random.Random(seed)
        keep = set(rng.sample(range(len(dep_all)), min(len(dep_all), len(chosen))))
        dep_all = [x for k, x in enumerate(dep_all) if k in keep]
    items = dep_all + chosen
    idx = 0
    for direction in directions:
        for dag, i, j, label in items:
            yield question(dag, i, j, label, direction, idx)
            idx += 1


def compare_labels(dags: Iterable[StepDAG], rows: Iterable[dict]) -> dict:
    """Our label for every released question (matched by `erfgc_recipe`, or by title and step
    text), the agreement rate and the disagreements."""
    by_source = {d.source: d for d in dags}
    by_text = {tuple(text_key(s) for s in d.steps): d for d in by_source.values()}
    pairs = {d.source: d.dependent_pairs() for d in by_source.values()}
    agree, n, disagreements = 0, 0, []
    for row in rows:
        dag = by_source.get(row.get("erfgc_recipe", "")) or by_text.get(
            tuple(text_key(s) for s in row["steps"])
        )
        if dag is None:
            raise DataError(f"no flow graph for plan {row.get('title')!r}")
        i, j = row["step_pair_idx_asked_about"]
        ours = int((i, j) in pairs[dag.source])
        n += 1
        if ours == int(row["label"]):
            agree += 1
        else:
            disagreements.append(
                {
                    "recipe": dag.source,
                    "pair": [i, j],
                    "direction": row.get("direction"),
                    "released": int(row["label"]),
                    "ours": ours,
                    "backward_edges": dag.backward_edges,
                }
            )
    return {"agree": agree, "n": n, "rate": agree / max(n, 1), "disagreements": disagreements}
