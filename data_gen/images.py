"""Deterministic PNG rendering for action images, with a built-in bitmap font.

A fixed 5x7 glyph table (not a system font) keeps the bytes identical on every machine.
"""

from __future__ import annotations

import base64
import io
from functools import lru_cache

from PIL import Image, ImageDraw

from common.errors import DataError

RGB = tuple[int, int, int]
DATA_URL = "data:image/png;base64,"  # how JSON Lines records and prompts carry a PNG


def is_image_field(key: str) -> bool:
    """Record fields named `image_*` hold images."""
    return key.startswith("image_")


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


def image_bytes(url: str) -> bytes:
    """The PNG bytes of a data URL (`data:image/png;base64,...`)."""
    if not url.startswith(DATA_URL):
        raise ValueError(f"not a PNG data URL: {url[:40]!r}")
    return base64.b64decode(url[len(DATA_URL) :])


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# What Pillow raises on bytes it cannot read: unknown formats, truncated or corrupt data.
_UNREADABLE = (OSError, ValueError, TypeError, SyntaxError, Image.DecompressionBombError)


def as_png(data: bytes, where: str) -> bytes:
    """PNG bytes of an image in any format Pillow reads (JPEG, WebP, ...); PNG passes through
    unchanged. Anything else is a DataError naming `where`."""
    if data.startswith(PNG_SIGNATURE):
        return data
    try:
        with Image.open(io.BytesIO(data)) as image:
            return png_bytes(image.convert("RGB"))
    except _UNREADABLE:
        raise DataError(
            f"{where}: not an image (PNG, JPEG or another format Pillow reads)"
        ) from None


def check_decodes(example: dict) -> None:
    """Every image of a task (its `image_*` fields) decodes in full; a DataError names the
    example and the field, `image_actions[3]` for the fourth action's."""
    for key, value in example.items():
        if not is_image_field(key) or value is None:
            continue
        many = isinstance(value, list)
        for k, png in enumerate(value if many else [value]):
            try:
                with Image.open(io.BytesIO(png)) as image:
                    image.load()
            except _UNREADABLE:
                name = f"{key}[{k}]" if many else key
                raise DataError(
                    f"{example.get('example_id')}: {name}: not a readable image"
                ) from None


@lru_cache(maxsize=1024)
def decode_png(png: bytes) -> Image.Image:
    """The RGB image of PNG bytes, decoded once (action images repeat)."""
    return Image.open(io.BytesIO(png)).convert("RGB")


def split_images(messages: list[dict]) -> tuple[list[dict], list[bytes]]:
    """Chat messages as vision-language processors take them: every `image_url` part becomes
    an `{"type": "image"}` placeholder, and the PNG bytes of the images are returned in
    order."""
    out, images = [], []
    for message in messages:
        content = message["content"]
        if isinstance(content, list):
            parts = []
            for part in content:
                if part.get("type") == "image_url":
                    images.append(image_bytes(part["image_url"]["url"]))
                    parts.append({"type": "image"})
                else:
                    parts.append(part)
            content = parts
        out.append({**message, "content": content})
    return out, images
