"""Chess: games played with python-chess, or read from PGN, as MET-Bench records."""

from __future__ import annotations

import hashlib
import random
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal

import chess
import chess.pgn
from PIL import ImageDraw

from common.config import check_range
from common.errors import ConfigError, DataError
from data_gen.domain import ActionDomain
from data_gen.images import GREEN, INK, RED, draw_text, new_canvas, png_bytes, text_size
from rewards.perception import Perception
from rewards.scorers import chess_scorer
from rewards.trace import step_score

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


# --- FEN bookkeeping -------------------------------------------------------------------------

_RANKS: dict[str, str] = {}


def _rank_fen(cells: str) -> str:
    """'r.bqkb.r' -> 'r1bqkb1r', memoised (rank strings repeat across games)."""
    out = _RANKS.get(cells)
    if out is None:
        parts, empty = [], 0
        for c in cells:
            if c == ".":
                empty += 1
            else:
                if empty:
                    parts.append(str(empty))
                    empty = 0
                parts.append(c)
        if empty:
            parts.append(str(empty))
        out = _RANKS[cells] = "".join(parts)
    return out


_CORNERS = chess.BB_A1 | chess.BB_H1 | chess.BB_A8 | chess.BB_H8


class FenTracker:
    """Keeps `board.fen()` up to date incrementally: a move changes at most four squares, so
    only the one or two ranks it touches are rewritten instead of all 64 squares.

    `fen()` equals `board.fen()`; the tests check this on every ply of generated and PGN games.
    """

    __slots__ = ("_castling", "_rights", "_simple", "board", "fens", "rows")

    def __init__(self, board: chess.Board) -> None:
        self.board = board
        cells = ["."] * 64
        for square, piece in board.piece_map().items():
            cells[square] = piece.symbol()
        self.rows = ["".join(cells[r * 8 : r * 8 + 8]) for r in range(8)]
        self.fens = [_rank_fen(row) for row in self.rows]
        self._rights = board.castling_rights
        self._castling = board.castling_xfen()
        # With clean rights on corner rooks (any normal game) castling text changes only when
        # the rights do; otherwise it is recomputed after every move.
        self._simple = (
            not board.chess960
            and board.castling_rights == board.clean_castling_rights()
            and not board.castling_rights & ~_CORNERS
        )

    def _set(self, square: int, symbol: str) -> None:
        r, f = square >> 3, square & 7
        row = self.rows[r]
        self.rows[r] = row[:f] + symbol + row[f + 1 :]

    def push(self, move: chess.Move) -> None:
        board = self.board
        src, dst = move.from_square, move.to_square
        symbol = self.rows[src >> 3][src & 7]
        if move.promotion:
            symbol = chess.piece_symbol(move.promotion)
            symbol = symbol.upper() if board.turn else symbol
        touched = {src >> 3, dst >> 3}
        if symbol in "Kk" and (
            abs((src & 7) - (dst & 7)) == 2
            or board.rooks & board.occupied_co[board.turn] >> dst & 1
        ):
            # Castling, written e1g1 or king-takes-rook: the king lands on the g or c file.
            base = src & ~7
            king_side = (dst & 7) > (src & 7)
            rook_src = dst if board.rooks >> dst & 1 else base + (7 if king_side else 0)
            self._set(src, ".")
            self._set(rook_src, ".")
            self._set(base + (6 if king_side else 2), symbol)
            self._set(base + (5 if king_side else 3), "R" if board.turn else "r")
        else:
            if symbol in "Pp" and (src & 7) != (dst & 7) and not board.occupied >> dst & 1:
                captured = dst - 8 if board.turn else dst + 8  # en passant
                self._set(captured, ".")
                touched.add(captured >> 3)
            self._set(src, ".")
            self._set(dst, symbol)
        board.push(move)
        for r in touched:
            self.fens[r] = _rank_fen(self.rows[r])
        rights = board.castling_rights
        if rights != self._rights or (rights and not self._simple):
            self._rights = rights
            self._castling = board.castling_xfen()

    def fen(self) -> str:
        board, r = self.board, self.fens
        ep = board.ep_square
        ep_name = chess.SQUARE_NAMES[ep] if ep is not None and board.has_legal_en_passant() else "-"
        turn = "w" if board.turn else "b"
        return (
            f"{r[7]}/{r[6]}/{r[5]}/{r[4]}/{r[3]}/{r[2]}/{r[1]}/{r[0]} {turn} {self._castling} "
            f"{ep_name} {board.halfmove_clock} {board.fullmove_number}"
        )


# --- Move policies ---------------------------------------------------------------------------

_VALUE = (0, 1, 3, 3, 5, 9, 0)  # by piece type; index 0 unused
_HOME_MINORS = {chess.WHITE: chess.BB_RANK_1, chess.BLACK: chess.BB_RANK_8}
_CENTRE_PAWNS = {
    chess.WHITE: chess.BB_D2 | chess.BB_E2 | chess.BB_C2,
    chess.BLACK: chess.BB_D7 | chess.BB_E7 | chess.BB_C7,
}


def _random_piece_move(board: chess.Board, rng: random.Random) -> chess.Move | None:
    """Pick a random piece that can move, then one of its legal moves; None if none can."""
    squares = list(chess.scan_forward(board.occupied_co[board.turn]))
    while squares:
        square = squares.pop(rng.randrange(len(squares)))
        moves = list(board.generate_legal_moves(from_mask=chess.BB_SQUARES[square]))
        if moves:
            return rng.choice(moves)
    return None


def _capture(board: chess.Board, rng: random.Random) -> chess.Move | None:
    captures = list(board.generate_legal_captures())
    if not captures:
        return None
    if rng.random() < 0.25:
        return rng.choice(captures)

    def gain(move: chess.Move) -> tuple[int, float]:
        victim = board.piece_type_at(move.to_square) or chess.PAWN
        return 8 * _VALUE[victim] - _VALUE[board.piece_type_at(move.from_square)], rng.random()

    return max(captures, key=gain)


def _check(board: chess.Board, rng: random.Random) -> chess.Move | None:
    """A move that puts the piece itself on a square attacking the enemy king."""
    us = board.turn
    king = board.king(not us)
    if king is None:
        return None
    occ = board.occupied
    diag = chess.BB_DIAG_ATTACKS[king][chess.BB_DIAG_MASKS[king] & occ]
    line = (
        chess.BB_RANK_ATTACKS[king][chess.BB_RANK_MASKS[king] & occ]
        | chess.BB_FILE_ATTACKS[king][chess.BB_FILE_MASKS[king] & occ]
    )
    targets = {
        chess.PAWN: chess.BB_PAWN_ATTACKS[not us][king],
        chess.KNIGHT: chess.BB_KNIGHT_ATTACKS[king],
        chess.BISHOP: diag,
        chess.ROOK: line,
        chess.QUEEN: diag | line,
    }
    to_mask = targets[chess.PAWN] | targets[chess.KNIGHT] | diag | line
    ours = board.occupied_co[us] & ~board.kings
    checks = [
        m
        for m in board.generate_legal_moves(from_mask=ours, to_mask=to_mask)
        if not m.promotion and targets[board.piece_type_at(m.from_square)] >> m.to_square & 1
    ]
    return rng.choice(checks) if checks else None


def _develop(board: chess.Board, rng: random.Random) -> chess.Move | None:
    us = board.turn
    minors = (board.knights | board.bishops) & board.occupied_co[us] & _HOME_MINORS[us]
    pawns = board.pawns & board.occupied_co[us] & _CENTRE_PAWNS[us]
    moves = list(board.generate_legal_moves(from_mask=minors | pawns))
    moves += board.generate_castling_moves()
    return rng.choice(moves) if moves else None


def choose_move(board: chess.Board, rng: random.Random, policy: str) -> chess.Move | None:
    """The next move under `policy`, or None when the side to move has no legal move."""
    if policy == "mixed":
        r = rng.random()
        move = None
        if r < 0.35:
            move = _capture(board, rng)
        elif r < 0.45:
            move = _check(board, rng)
        elif r < 0.80 and board.fullmove_number <= 10:
            move = _develop(board, rng)
        if move is not None:
            return move
    move = _random_piece_move(board, rng)
    if move is not None and move.promotion and move.promotion != chess.QUEEN and rng.random() < 0.9:
        move = chess.Move(move.from_square, move.to_square, chess.QUEEN)
    return move


def _finished(board: chess.Board, captured: bool) -> bool:
    """Game-over rules other than 'no legal move', checked only when they can change."""
    if captured and board.is_insufficient_material():
        return True
    if board.halfmove_clock >= 150:
        return True
    return board.halfmove_clock >= 16 and board.is_fivefold_repetition()


def play(
    board: chess.Board, plies: int, rng: random.Random, policy: str
) -> tuple[list[str], list[str]] | None:
    """Play `plies` moves from `board`; (uci moves, fens incl. the initial) or None if it ends."""
    tracker = FenTracker(board)
    actions, states = [], [tracker.fen()]
    for _ in range(plies):
        move = choose_move(board, rng, policy)
        if move is None:
            return None
        captured = bool(board.occupied & chess.BB_SQUARES[move.to_square])
        tracker.push(move)
        actions.append(move.uci())
        states.append(tracker.fen())
        if _finished(board, captured):
            return None
    return actions, states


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


def generate(config: ChessConfig, split: str, seed: int, n: int, start: int = 0) -> Iterator[dict]:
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


# --- Action images ---------------------------------------------------------------------------

SQUARE_PX, MARGIN = 40, 24
BOARD_PX = 8 * SQUARE_PX
LIGHT, DARK = (240, 217, 181), (181, 136, 99)


def square_box(square: int) -> tuple[int, int, int, int]:
    """Pixel box (x0, y0, x1, y1) of a square, white at the bottom (a1 bottom-left)."""
    file, rank = chess.square_file(square), chess.square_rank(square)
    x0 = MARGIN + file * SQUARE_PX
    y0 = MARGIN + (7 - rank) * SQUARE_PX
    return x0, y0, x0 + SQUARE_PX - 1, y0 + SQUARE_PX - 1


@lru_cache(maxsize=4096)
def render_move(uci: str) -> bytes:
    """An empty board with coordinates; origin square green, destination square red."""
    move = chess.Move.from_uci(uci)
    size = BOARD_PX + 2 * MARGIN
    image = new_canvas(size, size)
    draw = ImageDraw.Draw(image)
    for square in chess.SQUARES:
        colour = LIGHT if (chess.square_file(square) + chess.square_rank(square)) % 2 else DARK
        if square == move.from_square:
            colour = GREEN
        elif square == move.to_square:
            colour = RED
        draw.rectangle(square_box(square), fill=colour)
    for i in range(8):
        for label, (x, y) in (
            ("abcdefgh"[i], (MARGIN + i * SQUARE_PX + SQUARE_PX // 2, size - MARGIN // 2)),
            ("12345678"[i], (MARGIN // 2, MARGIN + (7 - i) * SQUARE_PX + SQUARE_PX // 2)),
        ):
            w, h = text_size(label, 2)
            draw_text(draw, x - w // 2, y - h // 2, label, 2, INK)
    return png_bytes(image)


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


def instructions(example: dict) -> str:
    return _INSTRUCTIONS


def question(example: dict, style: str) -> str:
    if style not in _QUESTIONS:
        raise ConfigError(
            f"unknown chess prompt style {style!r} (choose from {', '.join(_QUESTIONS)})"
        )
    return _QUESTIONS[style]


# Trace: one `BOARD_AFTER_MOVE_k: <placement FEN>` line per move (the MET-Bench fen-trace style).
_STEP = re.compile(r"BOARD_AFTER_MOVE_(\d{1,4})\s*:\s*\[?\s*([^\s\]]+)")


def write_trace(task: dict) -> str:
    states = task["states"]
    lines = [
        f"BOARD_AFTER_MOVE_{k}: {states[k].split()[0]}" for k in range(1, len(task["actions"]) + 1)
    ]
    return "\n".join([*lines, f"FINAL ANSWER: {task['target']}"])


def check_trace(text: str, row: dict) -> float | None:
    states = row["states"]
    expected = [states[k].split()[0] for k in range(1, len(row["actions"]) + 1)]
    return step_score(((int(m[1]), m[2]) for m in _STEP.finditer(text)), expected)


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
)  # the training trace writes boards, not moves: its perception needs the paper prompt


class ChessDomain(ActionDomain):
    name = NAME
    config_cls = ChessConfig
    scorer = chess_scorer(trace=check_trace)
    styles = tuple(_QUESTIONS)
    hub = ("vanyacohen/MET-Bench-Chess", "904aa58057bf84e0521424f8578f1cae6e6a8ac6")
    hub_image_columns = (("image_actions", "images"),)
    tokenizer_records = 100
    caption = CAPTION
    perception = PERCEPTION
    reference_accuracy = (("GPT-4o", 0.942), ("GPT-4.1", 0.981), ("Llama 4 Maverick", 0.824))

    generate = staticmethod(generate)
    instructions = staticmethod(instructions)
    question = staticmethod(question)
    write_trace = staticmethod(write_trace)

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
