from __future__ import annotations

import io

import chess
import pytest
from PIL import Image

from data_gen.domains.chess.render import DARK, LIGHT, render_move, square_box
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


# --- image fields read from files: converted to PNG, or one line naming the field ----------


def _url(data: bytes, kind: str = "png") -> str:
    import base64

    return f"data:image/{kind};base64," + base64.b64encode(data).decode()


def _write(path, images: list) -> dict:
    """A 3-swap shell record with these image fields, written as one JSON line."""
    import json

    from data_gen.domain import get_domain

    spec = get_domain("shell")
    record = next(spec.generate(spec.config(actions=3), "test", 0, 1))
    path.write_text(json.dumps({**record, "image_actions": images}) + "\n")
    return record


def test_a_jpeg_data_url_is_read_as_the_same_picture_in_png(tmp_path):
    from data_gen.images import PNG_SIGNATURE, decode_png
    from data_gen.records import read_records

    png = render_move("e2e4")
    jpeg = io.BytesIO()
    Image.open(io.BytesIO(png)).convert("RGB").save(jpeg, format="JPEG", quality=95)
    path = tmp_path / "r.jsonl"
    _write(path, [_url(png), _url(png), _url(jpeg.getvalue(), "jpeg")])
    (read,) = read_records(path)
    assert read["image_actions"][:2] == [png, png]  # PNG passes through unchanged
    converted = read["image_actions"][2]
    assert converted.startswith(PNG_SIGNATURE) and converted != png
    assert decode_png(converted).size == decode_png(png).size


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("data:image/png;base64,@@not base64@@", "not valid base64"),
        (_url(b"hello"), "not an image"),
        ("a picture", "not an image data URL"),
        (42, "not an image"),
    ],
)
def test_an_image_field_that_is_not_an_image_names_the_file_line_and_field(
    tmp_path, value, message
):
    from common.errors import DataError
    from data_gen.records import read_records

    path = tmp_path / "r.jsonl"
    _write(path, [_url(render_move("e2e4")), value])
    with pytest.raises(DataError, match=rf"r\.jsonl:1: image_actions\[1\]: .*{message}"):
        list(read_records(path))


def test_a_corrupt_png_and_an_imageless_domain_stop_an_image_run_before_it_starts(
    tmp_path, tiny_model, capsys
):
    from evals.cli import main

    good = render_move("e2e4")
    broken = good[: len(good) // 2]  # the PNG signature, then a cut-off body
    data = tmp_path / "shell.jsonl"
    record = _write(data, [_url(good), _url(broken), _url(good)])
    out = tmp_path / "o"
    argv = ["metbench", "run", "--model", str(tiny_model), "--modalities", "image"]
    argv += ["--limit", "1", "--actions", "3", "--output", str(out)]
    assert main([*argv, "--domains", "shell", "--data", f"shell={data}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{record['example_id']}: image_actions[1]" in err[0], err
    assert not out.exists()
    assert main([*argv, "--domains", "boxes"]) == 2  # boxes has no action images
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "boxes's generator renders no images" in err[0], err
    assert not out.exists()  # nothing left behind: the corrected command is not refused
