"""Property tests: rewards never raise and stay in [0, 1]; the fast FEN check is exact."""

from __future__ import annotations

import math

import chess
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from data_gen.domain import scorer_for
from rewards.functions import REWARDS, reward_func
from rewards.metbench import fen_window_ok, parse_chess_fen, parse_choice

REWARD_FUNCS = {name: reward_func(name, scorer_for) for name in REWARDS}

E4 = "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq e3 0 1"
ROWS = {
    "chess": {
        "domain": "chess",
        "target": E4,
        "initial_state": chess.STARTING_FEN,
        "actions": ["e2e4"],
        "states": [chess.STARTING_FEN, E4],
    },
    "shell": {
        "domain": "shell",
        "target": 2,
        "initial_state": 1,
        "actions": ["1 swap 2"],
        "states": [1, 2],
    },
    "minecraft": {"domain": "minecraft", "target": 3},
    "catbench": {"domain": "catbench", "target": 1, "setting": "A+E"},
    "inventory": {"domain": "inventory", "target": '{"log": 2}'},
    "count": {"domain": "count", "target": 4},
}


def _check_all(text: str) -> None:
    for row in ROWS.values():
        cols = {k: [v] for k, v in row.items()}
        for name, func in REWARD_FUNCS.items():
            (value,) = func(prompts=["p"], completions=[text], **cols)
            assert value is None or (math.isfinite(value) and 0.0 <= value <= 1.0), (name, value)
            (value,) = func(
                prompts=["p"], completions=[[{"role": "assistant", "content": text}]], **cols
            )
            assert value is None or 0.0 <= value <= 1.0


fragments = st.sampled_from(
    [
        "FINAL ANSWER:",
        "final answer",
        "\\boxed{",
        "}",
        "{",
        "[",
        "]",
        "(",
        ")",
        "\n",
        " ",
        "```",
        E4,
        E4.split()[0],
        "w",
        "b",
        "KQkq",
        "-",
        "0",
        "1",
        "2",
        "3",
        "yes",
        "no",
        "Answer 1:",
        '{"binary_answer": "',
        '"',
        "BOARD_AFTER_MOVE_1:",
        "1. 1 swap 2: 1 > 2",
        "\u212a",
        "~",
        "/",
    ]
)
adversarial = st.lists(st.one_of(fragments, st.text(max_size=8)), max_size=40).map("".join)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.text(), adversarial))
def test_rewards_never_raise_and_stay_in_unit_interval(text):
    _check_all(text)


def test_rewards_on_empty_huge_and_nested_inputs():
    for text in [
        "",
        " ",
        "\n" * 1000,
        "{" * 100_000,
        "[" * 100_000 + "]" * 100_000,
        '{"binary_answer": ' * 50_000,
        "final answer: " * 70_000,
        ("FINAL ANSWER: " + E4 + " ") * 12_000,
        "x" * 1_000_000,
        "\u212a/" * 500_000,
        "1. 1 swap 2: 1 > 2\n" * 60_000,
    ]:
        _check_all(text)  # a hang fails on pytest's timeout; speed: benchmarks/bench_rewards.py


tokens = st.one_of(
    st.sampled_from(
        [
            "w",
            "b",
            "-",
            "KQkq",
            "Kq",
            "k",
            "e3",
            "a9",
            "0",
            "1",
            "+1",
            "-1",
            "01",
            "1_0",
            "\u0663",
            "x",
            "KQkqK",
            "AHah",
        ]
    ),
    st.lists(st.sampled_from(list("pnbrqkPNBRQK12345678~/x\u212a")), min_size=1, max_size=24).map(
        "".join
    ),
    st.sampled_from(
        [
            E4.split()[0],
            "8/8/8/8/8/8/8/8",
            "Q~7/8/8/8/8/8/8/K6k",
            "44/8/8/8/8/8/8/8",
            "~8/8/8/8/8/8/8/8",
            "7/8/8/8/8/8/8/8",
            "8/8/8/8/8/8/8",
        ]
    ),
    st.text(min_size=1, max_size=6).filter(lambda t: not any(c.isspace() for c in t)),
)


@settings(max_examples=2000, deadline=None)
@given(st.lists(tokens, min_size=6, max_size=6))
def test_fast_fen_check_agrees_with_python_chess(window):
    try:
        chess.Board(" ".join(window))
        accepted = True
    except ValueError:
        accepted = False
    assert fen_window_ok(window, 0) == accepted, window


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=200))
def test_parsers_return_expected_types(text):
    fen = parse_chess_fen(text)
    assert fen is None or isinstance(fen, str)
    assert parse_choice(text, 3) in (None, 1, 2, 3)
