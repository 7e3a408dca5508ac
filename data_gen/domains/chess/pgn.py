"""Real games from PGN files, each assigned to a split by a hash of its moves."""

from __future__ import annotations

import hashlib
from collections.abc import Iterator

import chess
import chess.pgn
from common.errors import ConfigError


def pgn_split(moves: list[str], test_percent: int) -> str:
    """Assign a PGN game to a split by a hash of its moves, so splits never share a game."""
    digest = hashlib.sha256(" ".join(moves).encode()).digest()
    return "test" if int.from_bytes(digest[:8], "big") % 100 < test_percent else "train"


class _StrictGameBuilder(chess.pgn.GameBuilder):
    """Raise on the first illegal or ambiguous move instead of logging and carrying on."""

    def handle_error(self, error: Exception) -> None:
        raise error


def read_pgn_games(path: str) -> Iterator[tuple[chess.Board, list[chess.Move]]]:
    """(starting board, mainline moves) per game; a malformed game raises ConfigError."""
    try:
        handle = open(path, encoding="utf-8", errors="replace")  # noqa: SIM115
    except OSError as exc:
        raise ConfigError(f"cannot read PGN file {path}: {exc.strerror}") from None
    with handle:
        number = 0
        while True:
            try:
                game = chess.pgn.read_game(handle, Visitor=_StrictGameBuilder)
            except ValueError as exc:  # python-chess move and FEN errors are ValueErrors
                raise ConfigError(f"{path}: game {number + 1} is malformed: {exc}") from None
            if game is None:
                if number == 0:
                    raise ConfigError(f"{path}: no PGN games found")
                return
            number += 1
            yield game.board(), list(game.mainline_moves())
