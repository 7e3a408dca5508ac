"""Domains by name. A new domain is one module and one line here."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from data_gen import chess_game, shell_game
from data_gen.config import ConfigError, from_dict


@dataclass(frozen=True)
class Domain:
    name: str
    config_cls: type
    generate: Callable[..., Iterator[dict]]  # (config, split, seed, n, start=0)
    instructions: Callable[[dict], str]  # MET-Bench domain instructions for an example
    question: Callable[[dict, str], str]  # MET-Bench question for (example, style)
    caption: str  # text that precedes each action image after the first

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
}


def get_domain(name: str) -> Domain:
    try:
        return DOMAINS[name]
    except KeyError:
        raise ConfigError(
            f"unknown domain {name!r} (choose from {', '.join(sorted(DOMAINS))})"
        ) from None
