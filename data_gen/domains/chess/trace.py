"""The chess training prompt and trace, laid out for a small model to update a board.

A board is position-aligned: 8 rows, rank 8 first, each its rank then 8 squares (`.` empty),
so square e4 is always the same number of tokens after its rank and from the same square of
the board before. A move names its piece, then its squares (`3. N g1 f3`, `9. P e7 e8 q`).
Prompt: `chess start <side castling ep clocks>`, the start board, the numbered moves, `?`.
Trace: per move k, `k. <move k>` copied by its number, then the board after it; then each
rank of the last board as its FEN piece (`6 1p1p4/`), written right under the board so each
is converted from the row with its label; then the answer, the full FEN, those pieces joined
(the official answer; only the boards are the trace's steps).
"""

from __future__ import annotations

import re

from rewards import metbench
from rewards.trace import step_score

RANKS = "87654321"
# Each character of a FEN placement (a rank before a `/`, or up to 8 after one): one token
# each, so the answer's FEN is written square by square from the last board, not in pieces
# such as `RNBQKB` that BPE would learn from the corpus.
_FEN = "[1-8pnbrqkPNBRQK]"
FEN_CHARACTER = f"{_FEN}(?={_FEN}*/)|(?<={'|'.join('/' + _FEN * i for i in range(8))}){_FEN}"
# A move's squares after their space (` g1`): one token each, not the file then a digit that
# is also a rank label and a move number.
SQUARES = tuple(f" {file}{rank}" for file in "abcdefgh" for rank in RANKS)
_ROW = r"[1-8](?: \S){8}"
# `k. <move>` then the 8 rows of a board
_STEP = re.compile(rf"^(\d{{1,4}})\. [^\n]*\n((?:{_ROW}\n){{7}}{_ROW})$", re.MULTILINE)


def board(fen: str) -> str:
    """A FEN's placement as 8 aligned rows: `8 r n b q k b n r` ... `1 R N B Q K B N R`."""
    squares = metbench.squares(fen)
    return "\n".join(
        f"{rank} {' '.join(squares[8 * i : 8 * i + 8])}" for i, rank in enumerate(RANKS)
    )


def rank_pieces(fen: str) -> str:
    """The last board's ranks as FEN pieces, one per line, each after its rank and before a
    `/` (so the tokenizer's FEN rule writes it character by character): `8 rnbqkbnr/`."""
    return "\n".join(
        f"{rank} {piece}/" for rank, piece in zip(RANKS, fen.split()[0].split("/"), strict=True)
    )


def _index(square: str) -> int:
    return 8 * RANKS.index(square[1]) + "abcdefgh".index(square[0])


def move_line(uci: str, fen: str) -> str:
    """A UCI move as its piece (from the FEN before it) and squares: `N g1 f3`."""
    piece = metbench.squares(fen)[_index(uci[:2])]
    return " ".join([piece, uci[:2], uci[2:4], *([uci[4:]] if uci[4:] else [])])


def start(task: dict) -> str:
    """The start as the prompt writes it: the FEN's other fields, then its board."""
    fields = task["initial_state"].split()[1:]
    return f"{' '.join(fields)}\n{board(task['initial_state'])}"


def move_lines(task: dict) -> list[str]:
    return [move_line(uci, fen) for uci, fen in zip(task["actions"], task["states"], strict=False)]


def write_trace(task: dict) -> str:
    steps = [
        f"{k}. {line}\n{board(task['states'][k])}"
        for k, line in enumerate(move_lines(task), start=1)
    ]
    last = rank_pieces(task["states"][len(task["actions"])])
    return "\n".join([*steps, last, f"FINAL ANSWER: {task['target']}"])


def check_trace(text: str, row: dict) -> float | None:
    """The share of moves whose board after it is written right (all 64 squares)."""
    states = row["states"]
    expected = [board(states[k]) for k in range(1, len(row["actions"]) + 1)]
    return step_score(((int(m[1]), m[2]) for m in _STEP.finditer(text)), expected)
