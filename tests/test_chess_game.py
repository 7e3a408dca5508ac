from __future__ import annotations

import random
import re

import chess
import chess.pgn
import pytest

from common.errors import ConfigError
from data_gen.domains.chess.board import FenTracker
from data_gen.domains.chess.domain import DOMAIN as CHESS
from data_gen.domains.chess.domain import ChessConfig
from data_gen.domains.chess.pgn import pgn_split, read_pgn_games
from data_gen.domains.chess.policies import choose_move

generate = CHESS.generate


def assert_replays(record: dict) -> None:
    board = chess.Board(record["initial_state"])
    assert record["states"][0] == board.fen()
    assert len(record["states"]) == len(record["actions"]) + 1
    for i, uci in enumerate(record["actions"]):
        move = chess.Move.from_uci(uci)
        assert move in board.legal_moves, (record["example_id"], i, uci)
        board.push(move)
        assert board.fen() == record["states"][i + 1], (record["example_id"], i)
    assert record["final_state"] == record["states"][-1]


def test_thousand_records_replay_with_python_chess():
    records = list(generate(ChessConfig(actions=100), "train", 7, 1000))
    assert len(records) == 1000
    assert [r["example_id"] for r in records[:2]] == ["chess-train-000000", "chess-train-000001"]
    for record in records:
        assert len(record["actions"]) == 100
        assert record["initial_state"] == chess.STARTING_FEN
        assert_replays(record)


def test_earlier_start_varies_initial_state_and_replays():
    records = list(generate(ChessConfig(actions=30, start="earlier"), "test", 1, 50))
    initial = {r["initial_state"] for r in records}
    assert len(initial) > 40
    assert chess.STARTING_FEN not in initial
    for record in records:
        assert_replays(record)


def test_fen_tracker_matches_board_fen_on_random_long_games():
    rng = random.Random(3)
    plies = promotions = castles = en_passants = 0
    for _ in range(300):
        board, reference = chess.Board(), chess.Board()
        tracker = FenTracker(board)
        for _ in range(250):
            moves = list(reference.legal_moves)
            if not moves:
                break
            move = rng.choice(moves)
            promotions += bool(move.promotion)
            castles += reference.is_castling(move)
            en_passants += reference.is_en_passant(move)
            tracker.push(move)
            reference.push(move)
            plies += 1
            assert tracker.fen() == reference.fen()
    # the sample must exercise the special moves the tracker handles
    assert promotions > 50 and castles > 10 and en_passants > 3, (promotions, castles, en_passants)


def test_fen_tracker_from_fen_with_odd_castling_rights():
    board = chess.Board("r3k2r/8/8/8/8/8/8/R3K1R1 w KQkq - 0 1")
    tracker = FenTracker(board)
    reference = chess.Board(board.fen())
    for uci in ["e1c1", "e8g8", "g1g8"]:
        tracker.push(chess.Move.from_uci(uci))
        reference.push(chess.Move.from_uci(uci))
        assert tracker.fen() == reference.fen()


def _features(policy: str) -> tuple[float, float]:
    captures = moves = castled = 0
    for record in generate(ChessConfig(actions=60, policy=policy), "train", 11, 60):
        board = chess.Board(record["initial_state"])
        for uci in record["actions"]:
            move = chess.Move.from_uci(uci)
            captures += board.is_capture(move)
            castled += board.is_castling(move)
            moves += 1
            board.push(move)
    return captures / moves, castled / 60


def test_mixed_policy_is_not_uniform_random():
    mixed_capture, mixed_castle = _features("mixed")
    random_capture, random_castle = _features("random")
    assert mixed_capture > 1.3 * random_capture
    assert mixed_castle > random_castle


def test_choose_move_none_only_without_legal_moves():
    mate = chess.Board("7k/6Q1/6K1/8/8/8/8/8 b - - 0 1")
    assert mate.is_checkmate()
    assert choose_move(mate, random.Random(0), "mixed") is None
    board = chess.Board()
    assert choose_move(board, random.Random(0), "mixed") in board.legal_moves


def test_games_shorter_than_requested_are_skipped_not_padded():
    # At 250 plies many games end first; every record must still be a legal 250-ply game
    # (a padded game would contain a move after the end, which fails the replay).
    for record in generate(ChessConfig(actions=250), "test", 0, 10):
        assert len(record["actions"]) == 250
        assert_replays(record)


def _write_pgn(path, games: list[list[str]]) -> None:
    with open(path, "w") as out:
        for moves in games:
            game = chess.pgn.Game()
            node = game
            for uci in moves:
                node = node.add_variation(chess.Move.from_uci(uci))
            print(game, file=out, end="\n\n")


def test_pgn_games_become_records_and_short_games_are_skipped(tmp_path):
    long_games = [r["actions"] for r in generate(ChessConfig(actions=40), "train", 5, 40)]
    short = ["f2f3", "e7e5", "g2g4", "d8h4"]
    pgn = tmp_path / "games.pgn"
    _write_pgn(pgn, [short, *long_games])
    train = list(generate(ChessConfig(actions=40, pgn=str(pgn)), "train", 0, 30))
    test_split = [g for g in long_games if pgn_split(g, 10) == "test"]
    test = (
        list(generate(ChessConfig(actions=40, pgn=str(pgn)), "test", 0, len(test_split)))
        if test_split
        else []
    )
    assert len(train) == 30
    seen = {tuple(r["actions"]) for r in train} | {tuple(r["actions"]) for r in test}
    assert tuple(short) not in seen
    assert {tuple(r["actions"]) for r in train}.isdisjoint({tuple(r["actions"]) for r in test})
    for record in train + test:
        assert_replays(record)


def test_pgn_split_is_stable_and_roughly_proportional():
    rng = random.Random(0)
    games = [[f"{rng.random():.6f}"] for _ in range(2000)]
    share = sum(pgn_split(g, 10) == "test" for g in games) / len(games)
    assert 0.07 < share < 0.13
    assert [pgn_split(g, 10) for g in games[:50]] == [pgn_split(g, 10) for g in games[:50]]


def test_malformed_pgn_raises_config_error(tmp_path):
    pgn = tmp_path / "bad.pgn"
    pgn.write_text('[Event "x"]\n\n1. e4 e5 2. Ke3 *\n')
    with pytest.raises(ConfigError, match="malformed"):
        list(read_pgn_games(str(pgn)))
    empty = tmp_path / "empty.pgn"
    empty.write_text("")
    with pytest.raises(ConfigError, match="no PGN games"):
        list(read_pgn_games(str(empty)))


@pytest.mark.parametrize(
    "kwargs",
    [{"actions": 0}, {"actions": 1001}, {"images": 5, "actions": 4}, {"policy": "greedy"}],
)
def test_bad_config_values_are_rejected(kwargs):
    from common.config import from_dict

    with pytest.raises(ConfigError):
        from_dict(ChessConfig, kwargs)


def _layout_tasks() -> list[dict]:
    """Tasks at 12 moves from standard and earlier starts (castles, captures, promotions)."""
    records = [
        *generate(ChessConfig(actions=40), "train", 5, 20),
        *generate(ChessConfig(actions=40, start="earlier"), "train", 5, 40),
    ]
    return [CHESS.cut(r, 12) for r in records]


def _placement(board_text: str) -> str:
    """A board block back to a FEN placement (the inverse of `trace.board`)."""
    ranks = []
    for line, rank in zip(board_text.splitlines(), "87654321", strict=True):
        label, *squares = line.split(" ")
        assert label == rank and len(squares) == 8 and all(len(s) == 1 for s in squares)
        ranks.append(re.sub(r"\.+", lambda m: str(len(m[0])), "".join(squares)))
    return "/".join(ranks)


def test_the_training_board_is_the_fen_placement_aligned_and_moves_name_their_piece():
    from data_gen.domains.chess import trace

    for task in _layout_tasks():
        prompt = CHESS.training_prompt(task).splitlines()
        assert prompt[0] == "chess start " + " ".join(task["initial_state"].split()[1:])
        assert _placement("\n".join(prompt[1:9])) == task["initial_state"].split()[0]
        board = chess.Board(task["initial_state"])
        for k, uci in enumerate(task["actions"], start=1):
            move = chess.Move.from_uci(uci)
            piece = board.piece_at(move.from_square).symbol()
            promotion = [chess.piece_symbol(move.promotion)] if move.promotion else []
            assert prompt[8 + k] == f"{k}. " + " ".join([piece, uci[:2], uci[2:4], *promotion])
            board.push(move)
        assert prompt[-1] == "?"
        for fen in task["states"]:
            assert _placement(trace.board(fen)) == fen.split()[0]


def test_the_trace_writes_each_move_then_its_board_and_corruption_costs():
    for task in _layout_tasks()[:30]:
        text, prompt = CHESS.write_trace(task), CHESS.training_prompt(task).splitlines()
        lines, n = text.splitlines(), len(task["actions"])
        assert len(lines) == 9 * n + 9 and lines[-1] == f"FINAL ANSWER: {task['target']}"
        # the last board's ranks as FEN pieces, each after its label; joined, the answer's
        pieces = [line.split(" ") for line in lines[9 * n : 9 * n + 8]]
        assert [label for label, _ in pieces] == list("87654321")
        assert all(piece.endswith("/") for _, piece in pieces)
        assert "".join(piece for _, piece in pieces)[:-1] == task["target"].split()[0]
        for k in range(1, n + 1):
            assert lines[9 * (k - 1)] == prompt[8 + k]  # the move, copied by its number
            board = "\n".join(lines[9 * (k - 1) + 1 : 9 * k])
            assert _placement(board) == task["states"][k].split()[0]
        assert CHESS.scorer.trace(text, task) == 1.0
        row, header = 9 * 5 + 3, 9 * 5  # a square of move 6's board; move 6's line
        wrong_square = lines[row][:-1] + ("." if lines[row][-1] != "." else "q")
        for k, bad, score in (
            (row, wrong_square, (n - 1) / n),
            (row, lines[row][:-2], (n - 1) / n),  # a row of 7 squares: no board
            (header, lines[header].replace("6.", "7.", 1), (n - 2) / n),  # 6 missing, 7 twice
        ):
            corrupted = "\n".join([*lines[:k], bad, *lines[k + 1 :]])
            assert CHESS.scorer.trace(corrupted, task) == score, bad


def test_the_embedded_tokenizer_is_the_same_in_every_process():
    import os
    import subprocess
    import sys

    code = (
        "from train.default_model import build_tokenizer; "
        "print(build_tokenizer(512, ['shell', 'chess']).backend_tokenizer.to_str())"
    )
    vocabs = [
        subprocess.run(
            [sys.executable, "-c", code],
            env={**os.environ, "PYTHONHASHSEED": seed},
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        for seed in ("1", "2", "3")
    ]
    assert vocabs[0] and vocabs[0] == vocabs[1] == vocabs[2]


def test_the_embedded_tokenizer_writes_each_fen_character_and_each_move_square_as_a_token():
    from train.default_model import build_tokenizer

    tokenizer = build_tokenizer(512, ["chess", "boxes"], whole_numbers=True)
    assert all(len(tokenizer(square)["input_ids"]) == 1 for square in CHESS.tokenizer_words)
    for task in _layout_tasks()[:20]:
        for line in CHESS.training_prompt(task).splitlines()[9:-1]:  # `3. N g1 f3`
            _, piece, *squares = line.split(" ")
            pieces = tokenizer.convert_ids_to_tokens(tokenizer(line)["input_ids"])
            assert pieces[-len(squares) - 2 :] == [".", "Ġ" + piece, *("Ġ" + s for s in squares)]
        for fen in task["states"]:
            line = f"FINAL ANSWER: {fen}"
            ids = tokenizer(line)["input_ids"]
            pieces = tokenizer.convert_ids_to_tokens(ids)
            placement = fen.split()[0]
            assert pieces[3 : 4 + len(placement)] == ["Ġ", *placement], pieces
            assert pieces[4 + len(placement)] == "Ġ" + fen.split()[1]  # the side to move
            assert tokenizer.decode(ids) == line


def _benchmark(name: str, monkeypatch):
    """A script of benchmarks/ as a module, with benchmarks/ on the path as when it runs."""
    import importlib
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parent.parent / "benchmarks"))
    return importlib.import_module(name)


def test_the_trace_analysis_scores_the_oracle_fully_and_finds_a_wrong_move(monkeypatch):
    module = _benchmark("chess_traces", monkeypatch)
    tasks = _layout_tasks()[:10]
    rows = [
        {"response": CHESS.write_trace(t), "target": t["target"], "initial_state": t["states"][0]}
        for t in tasks
    ]
    figures = module.trace_errors(rows, tasks)
    assert figures["valid_fen"] == figures["last_board_squares"] == 1.0
    assert figures["answer_is_last_board"] == figures["answer_is_pieces"] == 1.0
    assert figures["pieces_written"] == 10 and figures["pieces_convert_own_rows"] == 1.0
    assert figures["move_right"] == figures["board_right"] == [1.0] * 12
    lines = rows[0]["response"].splitlines()
    lines[9 * 2] = "3. P a2 a3"  # move 3 copied wrong; its board and the rest as before
    rows[0] = dict(rows[0], response="\n".join(lines))
    figures = module.trace_errors(rows, tasks)
    assert figures["move_right"][2] == 0.9 and figures["board_right"] == [1.0] * 12
    # an answer that is not the last board written: its conversion counts as wrong
    trace = rows[1]["response"].rsplit("FINAL ANSWER: ", 1)[0]
    rows[1] = dict(rows[1], response=f"{trace}FINAL ANSWER: {tasks[1]['states'][0]}")
    figures = module.trace_errors(rows, tasks)
    assert figures["answer_is_last_board"] == figures["answer_is_pieces"] == 0.9
    # a rank piece that is not its row converted (rank 8 of the last board)
    lines = rows[2]["response"].splitlines()
    at = 9 * len(tasks[2]["actions"])
    assert lines[at].startswith("8 ")
    lines[at] = "8 8/"
    rows[2] = dict(rows[2], response="\n".join(lines))
    figures = module.trace_errors(rows, tasks)
    assert figures["pieces_convert_own_rows"] == round(1 - 1 / 80, 3)


def test_the_conversion_probe_scores_its_segments_apart(monkeypatch):
    import torch

    from train.default_model import build_tokenizer

    module = _benchmark("chess_conversion_probe", monkeypatch)
    rows = module.rows("test", 12, 0)
    assert rows == module.rows("test", 12, 0)  # the same boards for the same seed
    assert len({r["placement"] for r in rows}) > 1
    tokenizer = build_tokenizer(512, ["chess"])
    colon = tokenizer("\nFINAL ANSWER:")["input_ids"][-1]

    class Oracle(torch.nn.Module):
        """Puts the most weight on each next input token; after `:` only when `answer`."""

        def __init__(self, answer: bool) -> None:
            super().__init__()
            self.answer = answer

        def forward(self, input_ids, attention_mask):
            nxt = torch.roll(input_ids, -1, dims=1)
            if not self.answer:
                after = (input_ids == colon).long().cumsum(1) > 0
                nxt = torch.where(after, (nxt + 1) % len(tokenizer), nxt)
            logits = torch.nn.functional.one_hot(nxt, len(tokenizer)).float()
            return type("Out", (), {"logits": logits})()

    shares = module.segment_shares(Oracle(answer=True), tokenizer, rows)
    assert shares == {"pieces": 1.0, "answer": 1.0, "whole": 1.0}
    shares = module.segment_shares(Oracle(answer=False), tokenizer, rows)
    assert shares == {"pieces": 1.0, "answer": 0.0, "whole": 0.0}
