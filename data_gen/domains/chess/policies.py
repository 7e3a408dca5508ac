"""Move policies (random, or one that prefers captures, checks and development) and games
played with them."""

from __future__ import annotations

import random

import chess
from data_gen.domains.chess.board import FenTracker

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
