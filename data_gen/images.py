"""Deterministic PNG rendering for action images, with a built-in bitmap font.

A fixed 5x7 glyph table (not a system font) keeps the bytes identical on every machine.
"""

from __future__ import annotations

import io

from PIL import Image, ImageDraw

RGB = tuple[int, int, int]

GREEN: RGB = (0, 200, 0)
RED: RGB = (220, 0, 0)
INK: RGB = (20, 20, 20)

_GLYPHS = {
    "1": ["..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###."],
    "2": [".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####"],
    "3": ["####.", "....#", "....#", ".###.", "....#", "....#", "####."],
    "4": ["...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#."],
    "5": ["#####", "#....", "####.", "....#", "....#", "#...#", ".###."],
    "6": [".###.", "#....", "#....", "####.", "#...#", "#...#", ".###."],
    "7": ["#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#..."],
    "8": [".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###."],
    "9": [".###.", "#...#", "#...#", ".####", "....#", "....#", ".###."],
    "a": [".....", ".....", ".###.", "....#", ".####", "#...#", ".####"],
    "b": ["#....", "#....", "####.", "#...#", "#...#", "#...#", "####."],
    "c": [".....", ".....", ".####", "#....", "#....", "#....", ".####"],
    "d": ["....#", "....#", ".####", "#...#", "#...#", "#...#", ".####"],
    "e": [".....", ".....", ".###.", "#...#", "#####", "#....", ".###."],
    "f": ["..##.", ".#...", ".#...", "####.", ".#...", ".#...", ".#..."],
    "g": [".....", ".####", "#...#", "#...#", ".####", "....#", ".###."],
    "h": ["#....", "#....", "####.", "#...#", "#...#", "#...#", "#...#"],
}
GLYPH_W, GLYPH_H = 5, 7


def draw_text(draw: ImageDraw.ImageDraw, x: int, y: int, text: str, scale: int, fill: RGB) -> None:
    """Draw `text` with its top-left corner at (x, y), each glyph pixel `scale` px wide."""
    for ch in text:
        for row, bits in enumerate(_GLYPHS[ch]):
            for col, bit in enumerate(bits):
                if bit == "#":
                    x0, y0 = x + col * scale, y + row * scale
                    draw.rectangle([x0, y0, x0 + scale - 1, y0 + scale - 1], fill=fill)
        x += (GLYPH_W + 1) * scale


def text_size(text: str, scale: int) -> tuple[int, int]:
    return (len(text) * (GLYPH_W + 1) - 1) * scale, GLYPH_H * scale


def png_bytes(image: Image.Image) -> bytes:
    out = io.BytesIO()
    image.save(out, format="PNG", compress_level=6)
    return out.getvalue()


def new_canvas(width: int, height: int, fill: RGB = (255, 255, 255)) -> Image.Image:
    return Image.new("RGB", (width, height), fill)
