"""Action images: an empty board with the move's origin square green, its destination red."""

from __future__ import annotations

from functools import lru_cache

from PIL import ImageDraw

import chess
from data_gen.images import GREEN, INK, RED, draw_text, new_canvas, png_bytes, text_size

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
