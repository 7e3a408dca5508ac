"""A seeded, recipe-true Minecraft simulator: an abstract grid world with resource nodes, crafting
that needs a table or furnace in reach, mining that needs the right tool, durability, typed
failures, movement and turning. Output is the canonical log (`mclog/1`)."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import Any

from data_gen.crafting.recipes import (
    BLOCKS,
    DROPS,
    FUEL,
    PLACEABLE,
    RECIPES,
    SMELTS,
    TIER_NAME,
    TOOLS,
    durability,
    tool_tier,
)

REACH = 1  # Chebyshev distance to a node or station that can be used
OFFSETS = {"forward": 0, "right": 90, "back": 180, "left": -90}


def norm_yaw(yaw: float) -> float:
    """Degrees in (-180, 180]; 0 = +z (south), 90 = -x (west)."""
    yaw = math.fmod(yaw, 360.0)
    if yaw > 180:
        yaw -= 360
    elif yaw <= -180:
        yaw += 360
    return yaw + 0.0


def facing(yaw: float) -> tuple[int, int]:
    """The unit (dx, dz) of a heading rounded to 90 degrees."""
    r = math.radians(round(yaw / 90) * 90)
    return round(-math.sin(r)), round(math.cos(r))


def heading(yaw: float) -> str:
    """A compass word: yaw 0 = south (+z), 90 = west (-x)."""
    return {(0, 1): "south", (-1, 0): "west", (0, -1): "north", (1, 0): "east"}[facing(yaw)]


def action(name: str, text: str, **fields: Any) -> dict:
    return {"name": name, **fields, "text": text}


def _plural(item: str, count: int) -> str:
    text = item.replace("_", " ")
    return text if count == 1 or text.endswith("s") else text + "s"


@dataclass
class World:
    nodes: dict[tuple[int, int], list] = field(default_factory=dict)  # (x, z) -> [block, left]
    stations: dict[tuple[int, int], str] = field(default_factory=dict)
    fuel: dict[tuple[int, int], float] = field(default_factory=dict)  # furnace -> smelts left

    @classmethod
    def generate(cls, rng: random.Random, spawn: tuple[int, int], radius: int = 16) -> World:
        world = cls()
        counts = {"log": 8, "stone": 6, "coal_ore": 4, "iron_ore": 4, "diamond_ore": 2, "dirt": 3}
        amounts = {"log": (3, 6), "stone": (6, 14), "coal_ore": (2, 5), "iron_ore": (2, 4)}
        for block, k in counts.items():
            for _ in range(k):
                while True:
                    pos = (
                        spawn[0] + rng.randint(-radius, radius),
                        spawn[1] + rng.randint(-radius, radius),
                    )
                    if pos not in world.nodes and pos != spawn:
                        break
                low, high = amounts.get(block, (1, 3))
                world.nodes[pos] = [block, rng.randint(low, high)]
        return world

    def nearest(self, pos: tuple[int, int], block: str) -> tuple[int, int] | None:
        best, dist = None, 1 << 30
        for p, (b, left) in self.nodes.items():
            if b == block and left > 0:
                d = max(abs(p[0] - pos[0]), abs(p[1] - pos[1]))
                if d < dist:
                    best, dist = p, d
        return best


def within(a: tuple[int, int], b: tuple[int, int], reach: int = REACH) -> bool:
    return abs(a[0] - b[0]) <= reach and abs(a[1] - b[1]) <= reach


class Simulator:
    """State + `step(action) -> (delta, events)`. Every state field is the value after the step."""

    def __init__(self, seed: int, inventory: dict[str, int] | None = None) -> None:
        self.rng = random.Random(seed)
        spawn = (self.rng.randint(-1000, 1000), self.rng.randint(-1000, 1000))
        self.world = World.generate(self.rng, spawn)
        self.inventory: dict[str, int] = {k: v for k, v in (inventory or {}).items() if v > 0}
        self.x, self.y, self.z = spawn[0], 64, spawn[1]
        self.yaw, self.pitch = 0.0, 0.0
        self.equipped = "air"
        self.damage: dict[str, int] = {}

    # --- state -----------------------------------------------------------------------------
    @property
    def cell(self) -> tuple[int, int]:
        return self.x, self.z

    def state(self) -> dict:
        return {
            "inventory": dict(sorted(self.inventory.items())),
            "pos": [self.x, self.y, self.z],
            "yaw": self.yaw,
            "pitch": self.pitch,
            "equipped": self.equipped,
            "health": None,
            "food": None,
        }

    def station_near(self, kind: str) -> tuple[int, int] | None:
        for pos, k in self.world.stations.items():
            if k == kind and within(pos, self.cell):
                return pos
        return None

    def _add(self, delta: dict[str, int], item: str, count: int) -> None:
        left = self.inventory.get(item, 0) + count
        if left:
            self.inventory[item] = left
        else:
            del self.inventory[item]
        d = delta.get(item, 0) + count
        if d:
            delta[item] = d
        else:
            delta.pop(item, None)

    def _missing(self, inputs: tuple[tuple[str, int], ...]) -> str | None:
        for item, k in inputs:
            have = self.inventory.get(item, 0)
            if have < k:
                return f"missing {k - have} {item}"
        return None

    # --- dynamics --------------------------------------------------------------------------
    def step(self, act: dict) -> tuple[dict[str, int], list[dict]]:
        delta: dict[str, int] = {}
        name = act["name"]
        reason = getattr(self, "_" + name)(act, delta)
        if isinstance(reason, str):
            return delta, [{"kind": "fail", "item": act.get("item"), "reason": reason}]
        return delta, reason

    def _noop(self, act: dict, delta: dict) -> list:
        return []

    def _move(self, act: dict, delta: dict) -> list:
        blocks = int(act["blocks"])
        dx, dz = facing(self.yaw + OFFSETS[act["direction"]])
        self.x += dx * blocks
        self.z += dz * blocks
        return [{"kind": "move", "count": blocks}]

    def _turn(self, act: dict, delta: dict) -> list:
        self.yaw = norm_yaw(self.yaw + act["degrees"])
        return [{"kind": "turn", "count": int(act["degrees"])}]

    def _look(self, act: dict, delta: dict) -> list:
        self.pitch = max(-90.0, min(90.0, self.pitch + act["degrees"]))
        return [{"kind": "turn", "count": int(act["degrees"])}]

    def _mine(self, act: dict, delta: dict) -> list | str:
        block = BLOCKS.get(act["item"])
        if block is None:
            return f"{act['item']} cannot be mined"
        pos = None
        for p, (b, left) in self.world.nodes.items():
            if b == block.name and left > 0 and within(p, self.cell):
                pos = p
                break
        if pos is None:
            return f"no {block.name} within reach"
        if tool_tier(self.equipped) < block.tier:
            return f"needs {TIER_NAME[block.tier]} or better (holding {self.equipped})"
        self.world.nodes[pos][1] -= 1
        self._add(delta, block.drop, 1)
        events = [{"kind": "mine", "item": block.drop, "count": 1}]
        tool = self.equipped
        if tool in TOOLS:
            used = self.damage.get(tool, 0) + 1
            if used >= (durability(tool) or 0):
                self.damage[tool] = 0
                self._add(delta, tool, -1)
                events.append({"kind": "break", "item": tool, "count": 1})
                if tool not in self.inventory:
                    self.equipped = "air"
            else:
                self.damage[tool] = used
        return events

    def _craft(self, act: dict, delta: dict) -> list | str:
        recipe = RECIPES.get(act["item"])
        if recipe is None or recipe.verb != "craft":
            return f"no crafting recipe for {act['item']}"
        if recipe.station and self.station_near(recipe.station) is None:
            return f"no {recipe.station} within reach"
        missing = self._missing(recipe.inputs)
        if missing:
            return missing
        for item, k in recipe.inputs:
            self._add(delta, item, -k)
        self._add(delta, recipe.output, recipe.count)
        return [{"kind": "craft", "item": recipe.output, "count": recipe.count}]

    def _smelt(self, act: dict, delta: dict) -> list | str:
        recipe = SMELTS.get(act["item"])
        if recipe is None:
            return f"no smelting recipe for {act['item']}"
        furnace = self.station_near("furnace")
        if furnace is None:
            return "no furnace within reach"
        missing = self._missing(recipe.inputs)
        if missing:
            return missing
        ((src, _),) = recipe.inputs
        credit = self.world.fuel.get(furnace, 0.0)
        fuel = None
        if credit < 1:
            for item in FUEL:
                if self.inventory.get(item, 0) > (1 if item == src else 0):
                    fuel = item
                    break
            if fuel is None:
                return "no fuel"
            credit += FUEL[fuel]
        self.world.fuel[furnace] = credit - 1
        events = []
        if fuel:
            self._add(delta, fuel, -1)
            events.append({"kind": "use", "item": fuel, "count": 1})
        self._add(delta, src, -1)
        self._add(delta, recipe.output, 1)
        return [*events, {"kind": "smelt", "item": recipe.output, "count": 1}]

    def place_cell(self, item: str) -> tuple[int, int] | str:
        """Where a placed item goes (the cell in front), or why it cannot be placed."""
        dx, dz = facing(self.yaw)
        pos = (self.x + dx, self.z + dz)
        if pos in self.world.nodes or pos in self.world.stations:
            return "the block in front is occupied"
        return pos

    def _place(self, act: dict, delta: dict) -> list | str:
        item = act["item"]
        if item not in PLACEABLE:
            return f"{item} cannot be placed"
        if self.inventory.get(item, 0) < 1:
            return f"no {item} in inventory"
        pos = self.place_cell(item)
        if isinstance(pos, str):
            return pos
        self._add(delta, item, -1)
        if item in ("crafting_table", "furnace"):
            self.world.stations[pos] = item
        if self.equipped == item and item not in self.inventory:
            self.equipped = "air"
        return [{"kind": "place", "item": item, "count": 1}]

    def _equip(self, act: dict, delta: dict) -> list | str:
        item = act["item"]
        if item != "air" and self.inventory.get(item, 0) < 1:
            return f"no {item} in inventory"
        self.equipped = item
        return [{"kind": "equip", "item": item}]

    def _drop(self, act: dict, delta: dict) -> list | str:
        item, count = act["item"], act.get("count", 1)
        if self.inventory.get(item, 0) < count:
            return f"missing {count - self.inventory.get(item, 0)} {item}"
        self._add(delta, item, -count)
        if self.equipped == item and item not in self.inventory:
            self.equipped = "air"
        return [{"kind": "drop", "item": item, "count": count}]


# --- actions as text ---------------------------------------------------------------------
def move(direction: str, blocks: int) -> dict:
    unit = "block" if blocks == 1 else "blocks"
    word = {"forward": "Walk forward", "back": "Walk back", "left": "Strafe left"}
    verb = word.get(direction, "Strafe right")
    return action("move", f"{verb} {blocks} {unit}", direction=direction, blocks=blocks)


def turn(degrees: int) -> dict:
    side = "right" if degrees > 0 else "left"
    return action("turn", f"Turn {side} {abs(degrees)} degrees", degrees=degrees)


def craft(item: str) -> dict:
    recipe = RECIPES.get(item)
    count = recipe.count if recipe else 1
    return action("craft", f"Craft {count} {_plural(item, count)}", item=item)


def smelt(item: str) -> dict:
    return action("smelt", f"Smelt 1 {item.replace('_', ' ')}", item=item)


def mine(block: str) -> dict:
    return action("mine", f"Mine {block.replace('_', ' ')}", item=block)


def place(item: str) -> dict:
    return action("place", f"Place {item.replace('_', ' ')}", item=item)


def equip(item: str) -> dict:
    return action("equip", f"Equip {item.replace('_', ' ')}", item=item)


def drop(item: str, count: int = 1) -> dict:
    return action("drop", f"Drop {count} {_plural(item, count)}", item=item, count=count)


# --- policies ----------------------------------------------------------------------------
def _go_to(sim: Simulator, target: tuple[int, int]) -> dict:
    dx, dz = target[0] - sim.x, target[1] - sim.z
    if abs(dx) >= abs(dz):
        want, dist = (-90 if dx > 0 else 90), abs(dx)
    else:
        want, dist = (0 if dz > 0 else 180), abs(dz)
    diff = int(norm_yaw(want - round(sim.yaw / 90) * 90))
    if diff:
        return turn(diff if diff != 180 else 180)
    return move("forward", max(1, dist - 1))


def goal_action(sim: Simulator, target: str, count: int = 1) -> dict | None:
    """The next action toward holding `count` of `target` (None when held)."""
    inv = sim.inventory
    if inv.get(target, 0) >= count:
        return None
    if target in DROPS:
        block = DROPS[target]
        if tool_tier(sim.equipped) < block.tier:
            for tier in range(block.tier, 4):
                tool = TIER_NAME[tier]
                if inv.get(tool, 0):
                    return equip(tool)
            return goal_action(sim, TIER_NAME[block.tier])
        node = sim.world.nearest(sim.cell, block.name)
        if node is None:
            return None  # the world has run out
        return mine(block.name) if within(node, sim.cell) else _go_to(sim, node)
    recipe = RECIPES.get(target) or SMELTS.get(target)
    if recipe is None:
        return None
    batches = -(-(count - inv.get(target, 0)) // recipe.count)
    for item, k in recipe.inputs:
        sub = goal_action(sim, item, k * batches)
        if sub is not None:
            return sub
    if recipe.verb == "smelt" and not sim.world.fuel.get(sim.station_near("furnace") or (0, 0)):
        src = recipe.inputs[0][0]
        if not any(inv.get(f, 0) > (1 if f == src else 0) for f in FUEL):
            return goal_action(sim, "coal")
    if recipe.station and sim.station_near(recipe.station) is None:
        placed = [p for p, k in sim.world.stations.items() if k == recipe.station]
        if placed:
            nearest = min(placed, key=lambda p: max(abs(p[0] - sim.x), abs(p[1] - sim.z)))
            if max(abs(nearest[0] - sim.x), abs(nearest[1] - sim.z)) <= 6:
                return _go_to(sim, nearest)
        if inv.get(recipe.station, 0):
            dx, dz = facing(sim.yaw)
            ahead = (sim.x + dx, sim.z + dz)
            if ahead in sim.world.nodes or ahead in sim.world.stations:
                return turn(90)
            return place(recipe.station)
        return goal_action(sim, recipe.station)
    return craft(target) if recipe.verb == "craft" else smelt(target)


def random_action(sim: Simulator, rng: random.Random) -> dict:
    """An exploratory action: it may well fail, which the log records with a reason."""
    kind = rng.random()
    items = sorted(sim.inventory) or ["log"]
    if kind < 0.3:
        return move(rng.choice(list(OFFSETS)), rng.randint(1, 6))
    if kind < 0.45:
        return turn(rng.choice([-90, 90, 180]))
    if kind < 0.6:
        return craft(rng.choice(sorted(RECIPES)))
    if kind < 0.7:
        return mine(rng.choice(sorted(BLOCKS)))
    if kind < 0.8:
        return equip(rng.choice([*items, "air"]))
    if kind < 0.87:
        return smelt(rng.choice(sorted(SMELTS)))
    if kind < 0.93:
        return place(rng.choice(list(PLACEABLE)))
    return drop(rng.choice(items), 1)


GOALS = ("wooden_pickaxe", "stone_pickaxe", "furnace", "torch", "iron_ingot", "iron_pickaxe")


def episode(
    seed: int,
    goal: str | None = None,
    noise: float = 0.1,
    max_steps: int = 400,
    inventory: dict[str, int] | None = None,
) -> tuple[dict, list[tuple[dict, dict[str, int], list[dict], dict]], Simulator]:
    """(initial state, [(action, delta, events, state after)], simulator) for one episode."""
    sim = Simulator(seed, inventory)
    rng = random.Random(f"policy-{seed}")
    goal = goal or rng.choice(GOALS)
    initial = sim.state()
    steps = []
    for _ in range(max_steps):
        act = goal_action(sim, goal)
        if act is None:
            break
        if rng.random() < noise:
            act = random_action(sim, rng)
        delta, events = sim.step(act)
        steps.append((act, delta, events, sim.state()))
    sim.goal = goal  # type: ignore[attr-defined]
    return initial, steps, sim
