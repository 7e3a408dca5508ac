"""Domains by name. A new domain is one module and one line here."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from data_gen import chess_game, minecraft_game, shell_game
from data_gen.config import ConfigError, from_dict


@dataclass(frozen=True)
class Domain:
    name: str
    config_cls: type
    generate: Callable[..., Iterator[dict]]  # (config, split, seed, n, start=0)
    # MET-Bench text of the action-sequence domains (Minecraft rows have their own prompt)
    instructions: Callable[[dict], str] | None = None
    question: Callable[[dict, str], str] | None = None
    caption: str = ""

    def takes(self, option: str) -> bool:
        """Whether the domain's config has this option (e.g. `actions`, `images`)."""
        return any(f.name == option for f in dataclasses.fields(self.config_cls))

    def config(self, **values: Any) -> Any:

        return from_dict(self.config_cls, values, where=self.name)


DOMAINS: dict[str, Domain] = {
    "chess": Domain(
        "chess",
        chess_game.ChessConfig,
        chess_game.generate,
        chess_game.instructions,
        chess_game.question,
        chess_game.CAPTION,
    ),
    "shell": Domain(
        "shell",
        shell_game.ShellConfig,
        shell_game.generate,
        shell_game.instructions,
        shell_game.question,
        shell_game.CAPTION,
    ),
    "minecraft": Domain("minecraft", minecraft_game.MinecraftConfig, minecraft_game.generate),
}


def get_domain(name: str) -> Domain:
    try:
        return DOMAINS[name]
    except KeyError:
        raise ConfigError(
            f"unknown domain {name!r} (choose from {', '.join(sorted(DOMAINS))})"
        ) from None
