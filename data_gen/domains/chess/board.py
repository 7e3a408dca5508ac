"""FEN bookkeeping: a board's FEN kept up to date move by move, rewriting only the ranks a
move touches."""

from __future__ import annotations

import chess

_RANKS: dict[str, str] = {}


def rank_fen(cells: str) -> str:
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
        self.fens = [rank_fen(row) for row in self.rows]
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
            self.fens[r] = rank_fen(self.rows[r])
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
