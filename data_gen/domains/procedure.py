"""Step-order questions as a domain: CaT-Bench-schema records from simulated crafting plans
("Must Step 7 happen after Step 2?"), asked with CaT-Bench's setting-A prompt and scored by
its yes/no scorer. No CaT-Bench recipe is ever a task, so training here and scoring the real
CaT-Bench questions measures transfer. Record i depends only on (split, seed, i): one pair of
plan i, dependent or not with equal odds."""

from __future__ import annotations

import argparse
import dataclasses
import json
import random
import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from common.config import check_range, seed_option
from common.errors import ConfigError
from data_gen.crafting.episodes import GOAL_CHOICES, EpisodeConfig, sim_episode
from data_gen.crafting.plans import crafting_dag
from data_gen.domain import Domain
from data_gen.procedures import (
    QUESTION_FIELDS,
    asked_order,
    catbench_prompt,
    check_question,
    compare_labels,
    load_erfgc_dir,
    questions,
)
from data_gen.records import fingerprint, read_records, write_records
from rewards.catbench import direction
from rewards.scorers import CATBENCH
from rewards.trace import step_score

NAME = "procedure"
PLANS = f"{NAME}/plans"  # the stream of simulated episodes the plans come from


@dataclass
class ProcedureConfig(EpisodeConfig):
    """The simulated episodes' options; plans come from goal-directed play, so no noise."""

    noise: float = field(default=0.0, metadata={"help": "share of exploratory actions, 0..1"})


# Trace: the two steps the question names, in its order (`Step x: <text>`), then the yes/no.
# Copying a step by its number is the shell trace's lookup; the answer is then read off two
# short step texts side by side. Crafting steps hold no standalone "yes" or "no", so the
# answer is the response's first one, as CaT-Bench's setting-A parser reads it.
_STEP = re.compile(r"^Step (\d{1,3}): (.+)$", re.MULTILINE)


def asked_steps(row: dict) -> list[tuple[int, str]]:
    """(number, text) of the steps the question names, in the question's order."""
    x, y, _ = asked_order(*row["step_pair_idx_asked_about"], direction(row))
    return [(k, row["steps"][k - 1]) for k in (x, y)]


def check_trace(text: str, row: dict) -> float | None:
    """The share of the asked steps copied right; a line for any other step counts against."""
    asked = asked_steps(row)
    slot = {number: k for k, (number, _) in enumerate(asked, 1)}
    written = ((slot.get(int(m[1]), -int(m[1])), m[2].strip()) for m in _STEP.finditer(text))
    return step_score(written, [text for _, text in asked])


def _procedures(args: argparse.Namespace) -> str:
    dags = load_erfgc_dir(args.erfgc)
    rows = questions(dags, balance=args.balance, seed=args.seed)
    count = write_records(rows, args.out, inputs=[args.erfgc, args.check])
    flagged = sum(1 for d in dags if d.backward_edges)
    message = f"wrote {count} questions from {len(dags)} plans to {args.out}"
    message += f" ({flagged} plans have backward edges)"
    if args.check:
        report = compare_labels(dags, read_records(args.check))
        for item in report["disagreements"]:
            print(json.dumps(item), file=sys.stderr)
        message += f"; labels agree on {report['agree']}/{report['n']} ({report['rate']:.2%})"
    return message


def _crafting(args: argparse.Namespace) -> str:
    check_range("--n", args.n, 1, 10_000_000)
    plans = [
        crafting_dag(sim_episode(PLANS, "train", args.seed, j, args.goal, 0.0))
        for j in range(args.n)
    ]
    count = write_records(questions(plans), args.out)
    return f"wrote {count} questions from {args.n} crafting plans to {args.out}"


class ProcedureDomain(Domain):
    name = NAME
    config_cls = ProcedureConfig
    scorer = dataclasses.replace(
        CATBENCH, trace=check_trace, trace_fields=("steps", "step_pair_idx_asked_about")
    )
    has_actions = False
    styles = ("A",)
    paper_style = "A"
    row_fields = ("label", "steps", "step_pair_idx_asked_about", "direction")
    tokenizer_records = 60
    record_fields = QUESTION_FIELDS

    def check_record(self, record: dict) -> None:
        check_question(record)

    def generate(
        self, config: ProcedureConfig, split: str, seed: int, n: int, start: int = 0
    ) -> Iterator[dict]:
        config.validate()
        for idx in range(start, start + n):
            rng = random.Random(f"{NAME}/{split}/{seed}/{idx}")
            dag = crafting_dag(sim_episode(PLANS, split, seed, idx, config.goal, config.noise))
            rows = list(questions([dag]))
            want = rng.random() < 0.5
            pool = [r for r in rows if bool(r["label"]) == want] or rows
            row = rng.choice(pool)
            yield {**row, "example_id": f"{NAME}-{split}-{idx:06d}", "source": f"sim-{split}-{idx}"}

    def fingerprint(self, record: dict, n: int | None = None) -> str:
        """The plan's steps, the pair asked about and the direction."""
        return fingerprint(
            [record["steps"], record["step_pair_idx_asked_about"], record["direction"]]
        )

    def cut(self, record: dict, n: int | None = None, where: str = "record") -> dict:
        return dict(record, domain=NAME, target=int(record["label"]))

    def messages(self, example: dict, modality: str, style: str) -> list[dict]:
        if modality != "text":
            raise ConfigError(f"{NAME} questions are text only")
        return [{"role": "user", "content": catbench_prompt(example, style)}]

    def training_prompt(self, example: dict) -> str:
        return catbench_prompt(example, "A")

    def write_trace(self, task: dict) -> str:
        lines = [f"Step {k}: {text}" for k, text in asked_steps(task)]
        return "\n".join([*lines, "Yes." if int(task["target"]) else "No."])

    def tokenizer_texts(self) -> list[str]:
        rows = self.generate(ProcedureConfig(), "train", 0, self.tokenizer_records)
        return [text for row in rows for text in (self.training_prompt(row), "Yes. No.")]

    def add_commands(self, sub: Any) -> None:
        p = sub.add_parser("procedures", help="CaT-Bench questions from recipe flow graphs")
        p.add_argument("--erfgc", required=True, help="folder of .list/.flow files")
        p.add_argument("--out", required=True)
        p.add_argument("--balance", action="store_true", help="sample dependent pairs to match")
        p.add_argument("--seed", type=seed_option, default=0)
        p.add_argument("--check", help="CaT-Bench questions to compare labels with (erfgc_recipe)")
        p.set_defaults(handler=_procedures)

        p = sub.add_parser("crafting-deps", help="CaT-Bench questions from crafting plans")
        p.add_argument("--n", type=int, required=True, help="number of plans")
        p.add_argument("--seed", type=seed_option, default=0)
        p.add_argument("--goal", choices=GOAL_CHOICES, default=None, help="default: one per plan")
        p.add_argument("--out", required=True)
        p.set_defaults(handler=_crafting)


DOMAIN = ProcedureDomain()
