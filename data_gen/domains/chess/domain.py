"""Chess: games played with python-chess, or read from PGN, as MET-Bench records; the
official prompt, the scorer and the copy-the-start-board baseline."""

from __future__ import annotations

import random
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Literal

import chess
from common.config import check_range
from common.errors import ConfigError, DataError
from data_gen import prompts
from data_gen.domain import ActionDomain
from data_gen.domains.chess import trace
from data_gen.domains.chess.board import FenTracker
from data_gen.domains.chess.pgn import pgn_split, read_pgn_games
from data_gen.domains.chess.policies import play
from data_gen.domains.chess.render import render_move
from rewards.perception import Perception
from rewards.scorers import chess_scorer

NAME = "chess"
MAX_ACTIONS = 1000
MAX_ATTEMPTS = 200


@dataclass
class ChessConfig:
    actions: int = field(default=100, metadata={"help": "plies per record"})
    policy: Literal["mixed", "random"] = field(
        default="mixed",
        metadata={"help": "move policy: 'mixed' prefers captures, checks and development"},
    )
    start: Literal["standard", "earlier"] = field(
        default="standard",
        metadata={"help": "'earlier' starts each game from a position reached in another game"},
    )
    pgn: str | None = field(
        default=None, metadata={"help": "take real games from this PGN file", "input": True}
    )
    test_percent: int = field(
        default=10, metadata={"help": "with --pgn, the share of games (by hash) in the test split"}
    )
    images: int = field(default=0, metadata={"help": "render PNGs for the first K actions"})

    def validate(self) -> None:
        check_range("actions", self.actions, 1, MAX_ACTIONS)
        check_range("images", self.images, 0, self.actions)
        check_range("test_percent", self.test_percent, 1, 99)
        if self.pgn is not None and self.start != "standard":
            raise ConfigError("--start earlier cannot be combined with --pgn")


def _record(idx: int, split: str, actions: list[str], states: list[str], images: int) -> dict:
    record = {
        "example_id": f"{NAME}-{split}-{idx:06d}",
        "initial_state": states[0],
        "actions": actions,
        "states": states,
        "final_state": states[-1],
    }
    if images:
        record["image_actions"] = [render_move(a) for a in actions[:images]]
    return record


def _start_board(config: ChessConfig, rng: random.Random) -> chess.Board | None:
    board = chess.Board()
    if config.start == "earlier":
        # A position reached in an earlier game: play a prefix game and continue from it.
        if play(board, rng.randint(8, 60), rng, config.policy) is None:
            return None
        board = chess.Board(board.fen())
    return board


def _from_pgn(config: ChessConfig, split: str, n: int, start: int) -> Iterator[dict]:
    idx = kept = 0
    for board, moves in read_pgn_games(config.pgn):
        if len(moves) < config.actions:
            continue  # too short: skipped, never padded
        ucis = [m.uci() for m in moves]
        if pgn_split(ucis, config.test_percent) != split:
            continue
        if idx >= start:
            tracker = FenTracker(board)
            states = [tracker.fen()]
            for move in moves[: config.actions]:
                tracker.push(move)
                states.append(tracker.fen())
            yield _record(idx, split, ucis[: config.actions], states, config.images)
            kept += 1
            if kept == n:
                return
        idx += 1
    if kept < n:
        raise ConfigError(
            f"{config.pgn}: only {kept} {split} games of at least {config.actions} plies, "
            f"asked for {n}"
        )


# MET-Bench prompt text (Cohen & Mooney, MIT licence).
_INSTRUCTIONS = (
    "You are a helpful assistant that tracks chess moves in a game and produces the final FEN.\n"
)
_QUESTIONS = {
    "zero-shot": (
        "Now what is the final FEN? Only output the FEN and nothing else. If there are no moves "
        "you must still just predict the FEN. Start the next message with FINAL ANSWER:"
    ),
    "chain-of-thought": (
        "What is the final FEN? Think step by step then output the final FEN as "
        "FINAL ANSWER: [FEN HERE]."
    ),
    "fen-trace": (
        "Track the game one move at a time. After each move, write the board placement FEN using "
        "exactly this format: BOARD_AFTER_MOVE_1: [board placement FEN], BOARD_AFTER_MOVE_2: "
        "[board placement FEN], and so on. A board placement FEN has 8 ranks separated by '/', "
        "with digits for empty squares. After all moves, output the final full FEN as "
        "FINAL ANSWER: [FEN HERE]."
    ),
}
CAPTION = "The move is from the green square to the red square."


def _move_fields(start: str, end: str, promotion: str = "") -> dict[str, str]:
    return {"start": start, "end": end, "move": f"{start}{end}{promotion.lower()}"}


_NAMED_MOVE = re.compile(r"\b([a-h][1-8])\s*[-x]?\s*([a-h][1-8])(?:=?([qrbnQRBN])\b)?")


def _named_move(text: str) -> dict[str, str] | None:
    """The move an answer names: UCI (`e2e4`, `e7e8q`) or `e2-e4`, the first one in it."""
    match = _NAMED_MOVE.search(text)
    return None if match is None else _move_fields(match[1], match[2], match[3] or "")


PERCEPTION = Perception(
    fields=("start", "end", "move"),
    truth=lambda uci: _move_fields(uci[:2], uci[2:4], uci[4:]),
    parse=_named_move,
    question=(
        "Which move does this image show? Output it in UCI notation (the start square, then "
        "the end square, then the promotion piece if any, e.g. e2e4) as FINAL ANSWER: <move>."
    ),
)  # the training prompt writes a board, not a FEN: its perception needs the paper prompt


class ChessDomain(ActionDomain):
    name = NAME
    config_cls = ChessConfig
    scorer = chess_scorer(trace=trace.check_trace)
    styles = tuple(_QUESTIONS)
    hub = ("vanyacohen/MET-Bench-Chess", "904aa58057bf84e0521424f8578f1cae6e6a8ac6")
    hub_image_columns = (("image_actions", "images"),)
    tokenizer_records = 100
    tokenizer_split = trace.FEN_CHARACTER
    tokenizer_words = trace.SQUARES
    caption = CAPTION
    perception = PERCEPTION
    reference_accuracy = (("GPT-4o", 0.942), ("GPT-4.1", 0.981), ("Llama 4 Maverick", 0.824))

    def generate(
        self, config: ChessConfig, split: str, seed: int, n: int, start: int = 0
    ) -> Iterator[dict]:
        """Records `start..start+n-1`; games that end before `actions` plies are skipped."""
        config.validate()
        if config.pgn is not None:
            yield from _from_pgn(config, split, n, start)
            return
        for idx in range(start, start + n):
            for attempt in range(MAX_ATTEMPTS):
                rng = random.Random(f"{NAME}/{split}/{seed}/{idx}/{attempt}")
                board = _start_board(config, rng)
                game = None if board is None else play(board, config.actions, rng, config.policy)
                if game is not None:
                    yield _record(idx, split, *game, config.images)
                    break
            else:
                raise ConfigError(f"no game of {config.actions} plies in {MAX_ATTEMPTS} attempts")

    def instructions(self, example: dict) -> str:
        return _INSTRUCTIONS

    def question(self, example: dict, style: str) -> str:
        if style not in _QUESTIONS:
            raise ConfigError(
                f"unknown chess prompt style {style!r} (choose from {', '.join(_QUESTIONS)})"
            )
        return _QUESTIONS[style]

    def training_prompt(self, example: dict) -> str:
        return prompts.numbered_prompt(self.name, trace.start(example), trace.move_lines(example))

    def image_training_prompt(self, example: dict) -> list[dict]:
        images = prompts.check_images(example)[: len(example["actions"])]
        return prompts.numbered_image_prompt(self.name, trace.start(example), images)

    def write_trace(self, task: dict) -> str:
        return trace.write_trace(task)

    def baseline_response(self, example: dict) -> str:
        return f"FINAL ANSWER: {example['initial_state']}"  # copy the start board

    # A state is compared by its placement, side to move and castling rights (the first three
    # FEN fields): the clocks and the en-passant field are written differently by different
    # tools. A stored state that equals a replayed board's is a valid FEN.
    @staticmethod
    def _key(board: chess.Board) -> str:
        return f"{board.board_fen()} {'wb'[not board.turn]} {board.castling_xfen()}"

    def state_key(self, value: object, name: str) -> str:
        if not isinstance(value, str):
            raise DataError(f"{name}: {value!r} is not a FEN")
        return " ".join(value.split()[:3])

    def replay(self, record: dict) -> Iterator[str]:
        fen = record["initial_state"]
        try:
            board = chess.Board(fen) if isinstance(fen, str) else None  # not Board(None)
        except ValueError:
            board = None
        if board is None:
            raise DataError(f"initial_state: {fen!r} is not a FEN")
        yield self._key(board)
        for k, uci in enumerate(record["actions"]):
            try:
                move = chess.Move.from_uci(uci)
            except ValueError:
                raise DataError(f"actions[{k}]: {uci!r} is not a UCI move") from None
            if not board.is_legal(move):
                raise DataError(f"actions[{k}]: {uci} is not legal after actions[:{k}]")
            board.push(move)
            yield self._key(board)


DOMAIN = ChessDomain()
