"""Crafting plans the simulator executes: from a start state (inventory, the blocks within
reach, the equipped item) and a goal (`obtain 1 stone_pickaxe`), the answer is a plan, one
action per line in the simulator's action words, then `FINAL ANSWER: done`. Many plans are
right: the simulator runs the one written, and the planner repair counts what it lacks
(`data_gen.crafting.planner`). Start states are states of episodes (simulated per seed, or
real MineRL / VPT / mclog logs); record i depends only on (split, seed, i)."""

from __future__ import annotations

import json
import random
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import lru_cache

from common.errors import ConfigError, DataError
from data_gen.crafting import mclog, planner
from data_gen.crafting.episodes import EpisodeConfig, sim_episode
from data_gen.crafting.logs import FORMATS, load_log, log_paths
from data_gen.crafting.recipes import BLOCKS, ITEMS, family
from data_gen.domain import Domain
from data_gen.records import fingerprint
from rewards import metbench
from rewards.scorers import Scorer

NAME = "plan"
STARTS = f"{NAME}/starts"  # the stream of simulated episodes the start states come from
TIERS = {
    "wood": ("planks", "stick", "crafting_table", "wooden_pickaxe", "wooden_axe"),
    "stone": ("cobblestone", "stone_pickaxe", "stone_axe", "furnace", "torch"),
    "iron": ("iron_ore", "iron_ingot", "iron_pickaxe", "iron_axe"),
}
TIER_OF = {goal: tier for tier, goals in TIERS.items() for goal in goals}
EXTRA_REACH = 0.3  # chance that a block the oracle does not need is within reach too
ANSWER = "FINAL ANSWER: done"


@dataclass
class PlanConfig(EpisodeConfig):
    """Start states are states of episodes: simulated ones (`goal`, `noise`), or real logs."""

    goal: str | None = field(
        default=None,
        metadata={
            "help": "the goal of the simulated episodes the start states come from (default: "
            "varied); each task's goal is drawn from --tiers"
        },
    )

    tiers: list[str] = field(
        default_factory=lambda: list(TIERS), metadata={"help": "goal tiers: wood, stone, iron"}
    )
    episodes: str | None = field(
        default=None,
        metadata={
            "help": "take start states, and the goals their players went on to reach, from "
            "this folder of logs",
            "input": True,
        },
    )
    episode_format: str = field(default="mclog", metadata={"help": ", ".join(FORMATS)})

    def validate(self) -> None:
        super().validate()
        unknown = sorted(set(self.tiers) - set(TIERS))
        if not self.tiers or unknown:
            raise ConfigError(f"tiers must be some of {', '.join(TIERS)}, got {self.tiers}")
        if self.episode_format not in FORMATS:
            raise ConfigError(f"episode_format must be one of {', '.join(FORMATS)}")


@lru_cache(maxsize=4)
def _real_episodes(folder: str, episode_format: str) -> tuple[mclog.Episode, ...]:
    paths = log_paths(folder, episode_format)
    if not paths:
        raise DataError(f"{folder}: no {episode_format} episodes")
    return tuple(load_log(p, episode_format) for p in paths)


def _start_states(ep: mclog.Episode) -> list[tuple[dict[str, int], str]]:
    """(inventory, equipped) before each step of an episode, in the crafting world's items."""
    out = []
    for inventory, state in zip(mclog.inventories(ep), mclog.states(ep), strict=True):
        inv: dict[str, int] = {}
        for item, k in inventory.items():
            name = family(item)
            if name in ITEMS and k > 0:
                inv[name] = inv.get(name, 0) + k
        equipped = family(state.get("equipped") or "air")
        out.append((inv, equipped if equipped in inv else "air"))
    return out


def _mined(plan: list[str]) -> set[str]:
    return {a["item"] for line in plan if (a := planner.parse_action(line))["name"] == "mine"}


def _obtained_later(states: list[tuple[dict[str, int], str]], k: int) -> set[str]:
    """The items the player went on to obtain after state k (not held at k, held later)."""
    held = states[k][0]
    return {i for inv, _ in states[k + 1 :] for i, n in inv.items() if n > 0 and not held.get(i)}


def make_task(
    rng: random.Random,
    states: list[tuple[dict[str, int], str]],
    tiers: list[str],
    episode_goals: bool = False,
) -> dict | None:
    """A goal and a start from one episode's states, the blocks in reach those the oracle
    mines (and others by chance); None when no goal is left to reach from a drawn state.
    With `episode_goals` the goal is an item the episode's player went on to obtain."""
    k = rng.randrange(len(states))
    inventory, equipped = states[k]
    goals = [g for t in tiers for g in TIERS[t] if not inventory.get(g)]
    if episode_goals:
        later = _obtained_later(states, k)
        goals = [g for g in goals if g in later]
    if not goals:
        return None
    goal = rng.choice(goals)
    full = planner.oracle_plan(planner.Start.of(inventory, list(BLOCKS), equipped), goal)
    if not full:
        return None
    needed = _mined(full)
    reach = sorted(needed | {b for b in BLOCKS if b not in needed and rng.random() < EXTRA_REACH})
    start = planner.Start.of(inventory, reach, equipped)
    plan = planner.oracle_plan(start, goal)
    if not plan:
        return None
    return {
        "goal": goal,
        "count": 1,
        "inventory": dict(start.inventory),
        "reach": reach,
        "equipped": equipped,
        "tier": TIER_OF[goal],
        "oracle_plan": plan,
    }


def start_of(row: dict) -> planner.Start:
    return planner.Start.of(dict(row["inventory"]), list(row["reach"]), row["equipped"])


def plan_lines(text: str) -> tuple[str, ...] | None:
    """The non-empty lines before the first FINAL ANSWER marker; None without one."""
    marker = metbench.FINAL_ANSWER.search(text)
    if marker is None:
        return None
    return tuple(line.strip() for line in text[: marker.start()].splitlines() if line.strip())


def plan_score(plan: tuple[str, ...], row: dict) -> planner.PlanScore:
    return planner.score_plan(plan, start_of(row), row["goal"], int(row.get("count", 1)))


def _answers(text: str, row: dict) -> list[str]:
    tails = {t.strip().rstrip(".").lower() for t in metbench.final_answer_tails(text)}
    return sorted(tails) if len(tails) > 1 else []


def _scored(text: str, row: dict) -> planner.PlanScore | None:
    plan = plan_lines(text)
    if plan is None or len(_answers(text, row)) > 1:
        return None  # no answer, or several different ones
    return plan_score(plan, row)


def _metrics(row: dict, response: object) -> dict:
    plan = plan_lines(str(response or ""))
    s = plan_score(plan or (), row)
    oracle = len(row["oracle_plan"])
    return {
        "invalid_pred": int(plan is None),
        "successes": int(s.goal),
        "trials": 1,
        "executable": int(s.executable),
        "inserted": s.inserted,
        "length_ratio": s.lines / oracle if s.goal else None,
    }


def _summary(results: list[dict]) -> dict:
    ratios = [r["length_ratio"] for r in results if r.get("length_ratio") is not None]
    out = {
        "executable_rate": sum(r["executable"] for r in results) / len(results),
        "mean_inserted": sum(r["inserted"] for r in results) / len(results),
    }
    if ratios:
        out["length_ratio"] = sum(ratios) / len(ratios)
    return out


def _rank(text: str, row: dict) -> float:
    """The planning score: minus the syntax errors, precondition errors and inserted steps."""
    s = plan_score(plan_lines(text) or (), row)
    return -float(s.syntax_errors + s.precondition_errors + s.inserted)


def _goal(text: str, row: dict) -> float:
    s = _scored(text, row)
    return float(s is not None and s.goal)


def _executability(text: str, row: dict) -> float:
    s = _scored(text, row)
    return 0.0 if s is None else s.executability


SCORER = Scorer(
    parse=lambda text, row: plan_lines(text),
    partial=lambda plan, row: plan_score(plan, row).executability,
    correct=lambda plan, row: plan_score(plan, row).goal,
    answers=_answers,
    metrics=_metrics,
    extras=(
        ("executable_rate", "executable plans"),
        ("mean_inserted", "inserted steps (mean)"),
        ("length_ratio", "length / oracle's (goal reached)"),
    ),
    lower_is_better=("mean_inserted", "length_ratio"),
    summary=_summary,
    rewards=(("plan_goal", _goal), ("plan_executability", _executability)),
    rank=_rank,
)

_INSTRUCTIONS = (
    "You are playing Minecraft. Everything listed as within reach can be mined without "
    "moving, and a crafting table or furnace you place is within reach. Write a plan, one "
    "action per line, from these actions: Mine <block>, Craft <count> <item>, Smelt 1 <item>, "
    "Place <item>, Equip <item>. Crafting tools and furnaces needs a placed crafting table, "
    "smelting needs a placed furnace and fuel, and mining stone or coal ore needs a wooden "
    "pickaxe or better equipped, iron ore a stone pickaxe or better."
)


def _words(item: str) -> str:
    return item.replace("_", " ")


def _inventory_text(inventory: dict) -> str:
    return ", ".join(f"{k} {_words(i)}" for i, k in sorted(inventory.items())) or "nothing"


def _goal_text(row: dict) -> str:
    return f"obtain {int(row.get('count', 1))} {_words(row['goal'])}"


class PlanDomain(Domain):
    name = NAME
    config_cls = PlanConfig
    scorer = SCORER
    has_actions = False
    styles = ("zero-shot",)
    row_fields = ("goal", "count", "inventory", "reach", "equipped", "oracle_plan")
    record_fields = ("goal", "inventory", "reach", "equipped", "oracle_plan")
    tokenizer_records = 100

    def generate(
        self, config: PlanConfig, split: str, seed: int, n: int, start: int = 0
    ) -> Iterator[dict]:
        config.validate()
        real = _real_episodes(config.episodes, config.episode_format) if config.episodes else ()
        for idx in range(start, start + n):
            rng = random.Random(f"{NAME}/{split}/{seed}/{idx}")
            for attempt in range(1000):
                if real:
                    ep = real[rng.randrange(len(real))]
                else:
                    j = idx * 1000 + attempt
                    ep = sim_episode(STARTS, split, seed, j, config.goal, config.noise)
                task = make_task(rng, _start_states(ep), config.tiers, episode_goals=bool(real))
                if task is not None:
                    break
            else:
                raise DataError(f"{NAME}: no reachable goal from the episodes' states")
            yield {
                "example_id": f"{NAME}-{split}-{idx:06d}",
                **task,
                "source": ep.header["episode_id"],
            }

    def check_record(self, record: dict) -> None:
        """Fields of the right types and values, and the oracle plan the oracle's own from the
        start state (so it runs and reaches the goal)."""
        super().check_record(record)
        goal, tier = record["goal"], record.get("tier")
        if not isinstance(goal, str) or goal not in TIER_OF:
            raise DataError(f"goal: {goal!r} is not one of {', '.join(TIER_OF)}")
        if tier is not None and tier != TIER_OF[goal]:
            raise DataError(f"tier: {tier!r} is not the goal's ({TIER_OF[goal]})")
        count = record.get("count", 1)
        if not isinstance(count, int) or isinstance(count, bool) or not 1 <= count <= 64:
            raise DataError(f"count: must be an integer in 1..64, got {count!r}")
        inventory = record["inventory"]
        if not isinstance(inventory, dict) or not all(
            i in ITEMS and isinstance(k, int) and not isinstance(k, bool) and k > 0
            for i, k in inventory.items()
        ):
            raise DataError("inventory: must map crafting items to positive counts")
        reach = record["reach"]
        if (
            not isinstance(reach, list)
            or not all(isinstance(b, str) and b in BLOCKS for b in reach)
            or len(set(reach)) != len(reach)
        ):
            raise DataError(f"reach: must be a list of distinct blocks ({', '.join(BLOCKS)})")
        equipped = record["equipped"]
        if not isinstance(equipped, str) or (equipped != "air" and equipped not in inventory):
            raise DataError("equipped: must be air or an item in the inventory")
        oracle = record["oracle_plan"]
        if not isinstance(oracle, list) or not all(isinstance(a, str) for a in oracle):
            raise DataError("oracle_plan: must be a list of action texts")
        expected = planner.oracle_plan(start_of(record), goal, count)
        if expected is None:
            raise DataError("goal: no plan reaches it from the start state")
        if oracle != expected:
            raise DataError("oracle_plan: is not the oracle's plan from the start state")

    def fingerprint(self, record: dict, n: int | None = None) -> str:
        """The goal and the start state."""
        return fingerprint(
            [
                record["goal"],
                int(record.get("count", 1)),
                sorted(record["inventory"].items()),
                sorted(record["reach"]),
                record["equipped"],
            ]
        )

    def cut(self, record: dict, n: int | None = None, where: str = "record") -> dict:
        return dict(record, domain=NAME, target=_goal_text(record))

    def messages(self, example: dict, modality: str, style: str) -> list[dict]:
        if modality != "text":
            raise ConfigError(f"{NAME} tasks are text only")
        text = (
            f"{_INSTRUCTIONS}\n\nInventory: {_inventory_text(example['inventory'])}\n"
            f"Equipped: {_words(example['equipped'])}\n"
            f"Within reach: {', '.join(_words(b) for b in example['reach']) or 'nothing'}\n"
            f"Goal: {_goal_text(example)}\n\n"
            f"Write the plan, one action per line, then the line {ANSWER}"
        )
        return [{"role": "user", "content": text}]

    def training_prompt(self, example: dict) -> str:
        return (
            f"have: {_inventory_text(example['inventory'])}\n"
            f"hold: {_words(example['equipped'])}\n"
            f"reach: {', '.join(_words(b) for b in example['reach']) or 'nothing'}\n"
            f"{_goal_text(example)}?\n"
        )

    def write_trace(self, task: dict) -> str:
        return "\n".join([*task["oracle_plan"], ANSWER])

    def tokenizer_texts(self) -> list[str]:
        records = self.generate(PlanConfig(), "train", 0, self.tokenizer_records)
        rows = [self.cut(r) for r in records]
        texts = [t for row in rows for t in (self.training_prompt(row), self.write_trace(row))]
        texts += [self.messages(row, "text", "zero-shot")[0]["content"] for row in rows[:20]]
        return [*texts, json.dumps(sorted(planner.actions_by_text()))]


DOMAIN = PlanDomain()
