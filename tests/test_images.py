from __future__ import annotations

import io

import chess
import pytest
from PIL import Image

from data_gen.domains.chess import DARK, LIGHT, render_move, square_box
from data_gen.images import GREEN, RED


def _colour(img: Image.Image, square: int) -> tuple[int, int, int]:
    x0, y0, x1, y1 = square_box(square)
    return img.getpixel(((x0 + x1) // 2, (y0 + y1) // 2))


@pytest.mark.parametrize("uci", ["e2e4", "g8f6", "a1h8", "e1g1", "h7h8q"])
def test_chess_image_origin_green_destination_red_rest_plain(uci):
    move = chess.Move.from_uci(uci)
    img = Image.open(io.BytesIO(render_move(uci))).convert("RGB")
    for square in chess.SQUARES:
        colour = _colour(img, square)
        if square == move.from_square:
            assert colour == GREEN
        elif square == move.to_square:
            assert colour == RED
        else:
            light = (chess.square_file(square) + chess.square_rank(square)) % 2 == 1
            assert colour == (LIGHT if light else DARK), chess.square_name(square)


def test_chess_image_orientation_white_at_bottom():
    img = Image.open(io.BytesIO(render_move("a1h8"))).convert("RGB")
    (ax, ay, _, _), (hx, hy, _, _) = square_box(chess.A1), square_box(chess.H8)
    assert ax < hx and ay > hy  # a1 bottom-left, h8 top-right
    assert img.getpixel((ax + 5, ay + 5)) == GREEN


def test_png_bytes_are_deterministic():
    render_move.cache_clear()
    first = render_move("b1c3")
    render_move.cache_clear()
    assert render_move("b1c3") == first
