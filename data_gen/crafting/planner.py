"""Plans in the crafting world: a start state (inventory, the blocks within reach, the equipped
item), plan text in the simulator's action words, execution by the simulator, and the planner
repair of planning-augmented semantic parsing (its Algorithm 1): before each action whose
preconditions fail, insert the oracle's steps toward them; after the last, the oracle's steps
to the goal. The counts it gives (syntax errors, precondition errors, inserted steps, goal
reached) are the planning score."""

from __future__ import annotations

import copy
import re
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

from data_gen.crafting.recipes import BLOCKS, ITEMS, PLACEABLE, RECIPES, SMELTS
from data_gen.crafting.sim import (
    Simulator,
    World,
    craft,
    equip,
    facing,
    goal_action,
    mine,
    place,
    smelt,
)

PLAN_VERBS = ("mine", "craft", "smelt", "place", "equip")
STATIONS = ("crafting_table", "furnace")
MAX_REPAIR = 64  # oracle steps inserted before one action (or to the goal) at most
NODE_SIZE = 1_000_000  # a block within reach never runs out
_NUMBERED = re.compile(r"^\s*(?:\d{1,3}[.)]|[-*])\s*")


@lru_cache(maxsize=1)
def actions_by_text() -> dict[str, dict]:
    """Every plan action by its text, lower-cased: the simulator's own action words."""
    acts = [mine(b) for b in BLOCKS]
    acts += [craft(item) for item, r in RECIPES.items() if r.verb == "craft"]
    acts += [smelt(item) for item in SMELTS]
    acts += [place(item) for item in PLACEABLE]
    acts += [equip(item) for item in sorted(ITEMS | {"air"})]
    return {a["text"].lower(): a for a in acts}


def parse_action(line: str) -> dict | None:
    """The action a plan line names (a leading `3.` or `-` and a final full stop allowed);
    None for a line that is not one."""
    text = _NUMBERED.sub("", line).strip().rstrip(".").strip()
    return actions_by_text().get(" ".join(text.lower().split()))


@dataclass(frozen=True)
class Start:
    inventory: tuple[tuple[str, int], ...]
    reach: tuple[str, ...]  # blocks within reach (BLOCKS names)
    equipped: str = "air"

    @classmethod
    def of(cls, inventory: dict[str, int], reach: list[str], equipped: str = "air") -> Start:
        return cls(tuple(sorted(inventory.items())), tuple(sorted(reach)), equipped)


class ReachSimulator(Simulator):
    """The simulator in a world where the start's blocks, and every placed station, are within
    reach: no walking. The cell in front stays free, so the oracle never needs to turn."""

    def __init__(self, start: Start) -> None:
        super().__init__(0, dict(start.inventory))
        self.world = World()
        front = facing(self.yaw)
        self.cells = [
            (self.x + dx, self.z + dz)
            for dx in (-1, 0, 1)
            for dz in (-1, 0, 1)
            if (dx, dz) != front
        ]
        for block, cell in zip(start.reach, self.cells, strict=False):
            self.world.nodes[cell] = [block, NODE_SIZE]
        self.equipped = start.equipped

    def place_cell(self, item: str) -> tuple[int, int] | str:
        """A station goes to a free cell within reach other than the one in front."""
        if item not in STATIONS:
            return super().place_cell(item)
        free = [c for c in self.cells if c not in self.world.stations]
        return free[0] if free else "no room within reach"


def _failed(events: list[dict]) -> bool:
    return any(e["kind"] == "fail" for e in events)


def _toward(sim: Simulator, act: dict) -> dict | None:
    """The oracle's next step toward `act`'s preconditions (None: nothing it can do)."""
    name, item = act["name"], act.get("item")
    if name == "mine":
        target, more = BLOCKS[item].drop, 1
    elif name in ("craft", "smelt"):
        recipe = RECIPES.get(item) if name == "craft" else SMELTS.get(item)
        target, more = item, recipe.count if recipe else 1
    else:  # place, equip: hold one
        target, more = item, 1 - sim.inventory.get(item, 0)
    return goal_action(sim, target, sim.inventory.get(target, 0) + more)


def _run_oracle(sim: Simulator, next_step: Callable[[Simulator], dict | None]) -> tuple[int, bool]:
    """Apply the oracle's steps `next_step(sim)` gives until it gives None: (steps applied,
    whether it got there; not when it asks for a step that is not a plan action, one that
    fails, or more than MAX_REPAIR)."""
    for count in range(MAX_REPAIR + 1):
        act = next_step(sim)
        if act is None:
            return count, True
        if count == MAX_REPAIR or act["name"] not in PLAN_VERBS or _failed(sim.step(act)[1]):
            return count, False
    return MAX_REPAIR, False


def oracle_plan(start: Start, goal: str, count: int = 1) -> list[str] | None:
    """The oracle's plan (`goal_action` until the goal is held); None when it cannot reach it."""
    sim = ReachSimulator(start)
    steps: list[str] = []
    for _ in range(4 * MAX_REPAIR):
        act = goal_action(sim, goal, count)
        if act is None:
            break
        if act["name"] not in PLAN_VERBS or _failed(sim.step(act)[1]):
            return None
        steps.append(act["text"])
    return steps if sim.inventory.get(goal, 0) >= count else None


@dataclass(frozen=True)
class PlanScore:
    lines: int  # non-empty plan lines
    syntax_errors: int  # lines that name no plan action
    precondition_errors: int  # actions whose inputs, station or tool were missing
    inserted: int  # oracle steps the repair inserted (before actions and to the goal)
    goal: bool  # the plan as written reaches the goal
    repairable: bool  # the repaired plan reaches the goal

    @property
    def executable(self) -> bool:
        return self.lines > 0 and self.syntax_errors == 0 and self.precondition_errors == 0

    @property
    def ran(self) -> int:
        return self.lines - self.syntax_errors - self.precondition_errors

    @property
    def executability(self) -> float:
        """Share of the repaired plan the model wrote and that ran: 1 for a plan that runs and
        reaches the goal, 0 for an empty one."""
        total = self.lines + self.inserted
        return self.ran / total if total and self.repairable else 0.0


@lru_cache(maxsize=4096)
def score_plan(lines: tuple[str, ...], start: Start, goal: str, count: int = 1) -> PlanScore:
    """Execute a plan as written (failed actions change nothing) and, beside it, repaired:
    an action the oracle cannot make possible (a block out of reach) is left out."""
    written, fixed = ReachSimulator(start), ReachSimulator(start)
    syntax = errors = inserted = 0
    for line in lines:
        act = parse_action(line)
        if act is None:
            syntax += 1
            continue
        written.step(act)
        if not _failed(fixed.step(act)[1]):
            continue
        errors += 1
        saved = copy.deepcopy(fixed)
        added, ready = _run_oracle(fixed, lambda sim, act=act: _until(sim, act))
        if ready and not _failed(fixed.step(act)[1]):
            inserted += added
        else:
            fixed = saved  # the oracle cannot make it possible: left out, nothing inserted
    added, reached = _run_oracle(fixed, lambda sim: goal_action(sim, goal, count))
    return PlanScore(
        lines=len(lines),
        syntax_errors=syntax,
        precondition_errors=errors,
        inserted=inserted + added,
        goal=written.inventory.get(goal, 0) >= count,
        repairable=reached,
    )


def _until(sim: Simulator, act: dict) -> dict | None:
    """The oracle's next step toward `act`, None once `act` itself is what it would do."""
    step = _toward(sim, act)
    if step is None or (step["name"], step.get("item")) == (act["name"], act.get("item")):
        return None
    return step
