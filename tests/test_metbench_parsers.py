"""Table-driven checks of the MET-Bench parsers against the official rules (spec §5)."""

from __future__ import annotations

import pytest

from rewards.metbench import answer_line_end, parse_chess_fen, parse_choice, through_answer_line

START = "rnbqkbnr/pppppppp/8/8/8/8/PPPPPPPP/RNBQKBNR w KQkq - 0 1"
E4 = "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq e3 0 1"
E4_PLACEMENT = E4.split()[0]
EMPTY = "8/8/8/8/8/8/8/8 w - - 0 1"

CHESS_CASES = [
    # accepted forms
    (f"FINAL ANSWER: {E4}", E4),
    (f"final answer: {E4}", E4),
    (f"Final Answer: `{E4}`", E4),
    (f"FINAL ANSWER: **{E4}**", E4),
    (f"FINAL ANSWER: [{E4}]", E4),
    (f"FINAL ANSWER: \\boxed{{{E4}}}", E4),
    (f"FINAL ANSWER: \\boxed {E4}", E4),
    (f"FINAL ANSWER: {E4}.", E4),
    (f"FINAL ANSWER: {E4};", E4),
    (f'FINAL ANSWER: "{E4}"', E4),
    (f"FINAL ANSWER: '{E4}'", E4),
    (f"FINAL ANSWER: ({E4})", E4),
    (f"FINAL ANSWER: {{{E4}}}", E4),
    (f"FINAL ANSWER:{E4}", E4),
    (f"The final answer is {E4}", E4),
    (f"{E4} is my final answer", E4),
    (f"Final answer (FEN): {E4}", E4),
    (f"FINAL ANSWER: {E4} extra words after it", E4),
    (f"FINAL ANSWER: {E4} 7", E4),
    (f"FINAL ANSWER: {E4.replace(' ', ', ')}", E4),
    (f"FINAL ANSWER: {E4.replace(' ', chr(0xA0))}", E4),
    (f"FINAL ANSWER: {EMPTY}", EMPTY),  # parseable though not a legal position
    ("FINAL ANSWER: 8/8/8/8/8/8/8/K7 w - - 0 0", "8/8/8/8/8/8/8/K7 w - - 0 0"),
    ("FINAL ANSWER: Q~7/8/8/8/8/8/8/K6k w - - 0 1", "Q~7/8/8/8/8/8/8/K6k w - - 0 1"),
    ("FINAL ANSWER: 8/8/8/8/8/8/8/\u212a7 w - - 0 1", "8/8/8/8/8/8/8/\u212a7 w - - 0 1"),
    ("FINAL ANSWER: 8/8/8/8/8/8/8/K7 w - - +3 1", "8/8/8/8/8/8/8/K7 w - - +3 1"),
    # bottom-up: the lowest qualifying line wins; unqualified lines are skipped
    (f"FINAL ANSWER: {START}\nthinking\nFINAL ANSWER: {E4}", E4),
    (f"FINAL ANSWER: {E4}\nFINAL ANSWER: not a fen", E4),
    (f"FINAL ANSWER: {START}\nFINAL ANSWER: {E4} {START}", START),  # two FENs: line rejected
    (f"FINAL ANSWER: {E4}\n{START}", E4),  # a FEN without FINAL ANSWER is ignored
    # rejected forms
    (f"FINAL ANSWER: {E4} {START}", None),  # two FENs on one line
    (f"FINAL ANSWER:\n{E4}", None),  # FEN on the line after the answer
    (f"FINAL ANSWER:\n```\n{E4}\n```", None),
    (E4, None),  # no final-answer line
    (f"FINAL ANSWER: {E4_PLACEMENT}", None),  # placement only
    (f"FINAL ANSWER: {E4_PLACEMENT} b KQkq e3 0", None),  # five fields
    (f"FINALANSWER: {E4}", None),
    (f"final  answer: {E4}", None),
    (f"FINAL ANSWER: {E4_PLACEMENT} x KQkq - 0 1", None),  # bad side to move
    (f"FINAL ANSWER: {E4_PLACEMENT} b KQxq - 0 1", None),  # bad castling
    (f"FINAL ANSWER: {E4_PLACEMENT} b KQkq e9 0 1", None),  # bad en passant square
    (f"FINAL ANSWER: {E4_PLACEMENT} b KQkq - -1 1", None),  # negative clock
    (f"FINAL ANSWER: {E4_PLACEMENT} b KQkq - 0 x", None),
    ("FINAL ANSWER: 8/8/8/8/8/8/8 w - - 0 1", None),  # seven ranks
    ("FINAL ANSWER: 7/8/8/8/8/8/8/8 w - - 0 1", None),  # a rank of 7 squares
    ("FINAL ANSWER: 9/8/8/8/8/8/8/8 w - - 0 1", None),
    ("FINAL ANSWER: 44/8/8/8/8/8/8/8 w - - 0 1", None),  # two digits in a row
    ("FINAL ANSWER: ~8/8/8/8/8/8/8/8 w - - 0 1", None),  # '~' not after a piece
    ("FINAL ANSWER: 8/8/8/8/8/8/8/X7 w - - 0 1", None),
    ("FINAL ANSWER:", None),
    ("", None),
]


@pytest.mark.parametrize("response,expected", CHESS_CASES)
def test_chess_fen_parser(response, expected):
    assert parse_chess_fen(response) == expected


CHOICE_CASES = [
    # (response, maximum, expected)
    ("2", 3, 2),
    ("FINAL ANSWER: 2", 3, 2),
    ("FINAL ANSWER: **2**", 3, 2),
    ("**FINAL ANSWER:** 2", 3, 2),
    ("\\boxed{2}", 3, 2),
    ("FINAL ANSWER: \\boxed{2}", 3, 2),
    ("[2]", 3, 2),
    ("FINAL ANSWER: `2`", 3, 2),
    ("FINAL ANSWER: {2}", 3, 2),
    ("Choice 2.", 3, 2),
    ("FINAL ANSWER: Shell 3", 3, 3),
    ("FINAL ANSWER: shell #1", 3, 1),
    ("FINAL ANSWER: shell2", 3, 2),
    ("FINAL ANSWER: candidate 2!", 3, 2),
    ("FINAL ANSWER: Choice #2", 3, 2),
    ("FINAL ANSWER: CHOICE 2", 3, 2),
    ("FINAL ANSWER: 2.", 3, 2),
    ("FINAL ANSWER: 2!", 3, 2),
    ("FINAL ANSWER: 2 ", 3, 2),
    ("final answer:2", 3, 2),
    ("Final   Answer  :   2", 3, 2),
    ("FINAL ANSWER:\n2", 3, 2),  # the marker's trailing whitespace spans the newline
    ("FINAL ANSWER: 2\nBecause the ball moved.", 3, 2),
    ("FINAL ANSWER: 2\r\n", 3, 2),
    ("Reasoning first.\nFINAL ANSWER: 3", 3, 3),
    ("FINAL ANSWER: 1\nFINAL ANSWER: 3", 3, 3),  # the last marker wins
    ("final answer: 2 final answer: 1", 3, 1),
    ("The answer is 2. FINAL ANSWER: 2", 3, 2),
    ("FINAL ANSWER: 4", 4, 4),
    ("Choice 4", 4, 4),
    # rejected
    ("12", 3, None),
    ("1 or 2", 3, None),
    ("FINAL ANSWER: 2 or 3", 3, None),
    ("0", 3, None),
    ("2.5", 3, None),
    ("(2)", 3, None),
    ("FINAL ANSWER 2", 3, None),  # no colon
    ("4", 3, None),  # out of range for shell
    ("5", 4, None),
    ("", 3, None),
    ("   ", 3, None),
    ("FINAL ANSWER:", 3, None),
    ("FINAL ANSWER: 2?", 3, None),
    ("FINAL ANSWER: 2..", 3, None),
    ("FINAL ANSWER: 2 !", 3, None),
    ("FINAL ANSWER: -2", 3, None),
    ("FINAL ANSWER: 2, 3", 3, None),
    ("FINAL ANSWER: [1, 2, or 3]", 3, None),
    ("FINAL ANSWER: \uff12", 3, None),  # full-width digit
    ("FINAL ANSWER: The ball is under shell 2", 3, None),
    ("I think 2", 3, None),
    ("FINAL ANSWER: \\boxed{\\text{2}}", 3, None),
    ("FINAL ANSWER: 2\nFINAL ANSWER: maybe", 3, None),  # the last marker decides
    (None, 3, None),
]


@pytest.mark.parametrize("response,maximum,expected", CHOICE_CASES)
def test_choice_parser(response, maximum, expected):
    assert parse_choice(response, maximum) == expected


def test_tables_are_large_enough():
    assert len(CHESS_CASES) >= 40 and len(CHOICE_CASES) >= 40


@pytest.mark.parametrize(
    ("text", "end"),
    [
        ("1. a\nFINAL ANSWER: 2\nFINAL ANSWER: 3\n", 21),
        ("FINAL ANSWER:\n2\nmore", 16),  # the marker's spaces take the newline
        ("FINAL ANSWER: 2", None),  # no newline yet: the line may go on
        ("FINAL ANSWER: \n", None),  # nothing answered yet
        ("no answer\n", None),
    ],
)
def test_a_response_ends_at_its_first_complete_answer_line(text, end):
    assert answer_line_end(text) == end
    assert through_answer_line(text) == text[:end]
