"""Where held-out chess traces go wrong: per move, the share of traces that copy the move right
and that write its board right (all 64 squares), the last board's square accuracy against the
answer, the share of valid final FENs (the official parse), the share of answers whose
placement is the last board written, converted right (whether or not that board is), and of
the rank pieces written under the last board (`6 1p1p4/`), the share that convert the row
with their label and the share of answers that are those pieces joined.

Reads an eval file a training run wrote (`RUN/evals/STAGE/chess-text@N.jsonl`, the training
prompt) and rebuilds each example's moves from the generated test split it came from:
  python benchmarks/chess_traces.py runs/chess/evals/final/chess-text@10.jsonl [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from data_gen.domains.chess.board import rank_fen
from data_gen.domains.chess.domain import DOMAIN
from data_gen.domains.chess.trace import board, move_line
from rewards import metbench

BLOCK = 9  # a move's line, then the 8 rows of its board


def _share(right: list[int], seen: list[int]) -> list[float]:
    return [round(r / s, 3) if s else 0.0 for r, s in zip(right, seen, strict=True)]


def trace_errors(rows: list[dict], tasks: list[dict]) -> dict:
    """Per-move and answer figures of `rows` (eval rows) against their `tasks` (cut records)."""
    n = max(len(t["actions"]) for t in tasks)
    seen, moves, boards = [0] * n, [0] * n, [0] * n
    squares = written = valid = converted = pieces = own_pieces = joined = 0
    for row, task in zip(rows, tasks, strict=True):
        lines = row["response"].split("\n")
        for k, uci in enumerate(task["actions"]):
            block = lines[BLOCK * k : BLOCK * (k + 1)]
            if len(block) < BLOCK:
                break
            seen[k] += 1
            moves[k] += block[0] == f"{k + 1}. {move_line(uci, task['states'][k])}"
            boards[k] += "\n".join(block[1:]) == board(task["states"][k + 1])
        last = len(task["actions"]) - 1
        ranks = [r.split(" ") for r in lines[BLOCK * last + 1 : BLOCK * (last + 1)]]
        got = "".join("".join(r[1:]) for r in ranks)
        if len(ranks) == 8 and all(len(r) == 9 for r in ranks) and len(got) == 64:
            written += 1
            want = metbench.squares(task["target"])
            squares += sum(a == b for a, b in zip(got, want, strict=True))
            fen = metbench.parse_chess_fen(row["response"])
            placement = None if fen is None else fen.split()[0]
            own = [rank_fen("".join(r[1:])) for r in ranks]
            converted += placement == "/".join(own)
            under = [r.split(" ") for r in lines[BLOCK * (last + 1) : BLOCK * (last + 1) + 8]]
            if [r[0] for r in under] == [r[0] for r in ranks] and all(len(r) == 2 for r in under):
                written_pieces = [r[1].removesuffix("/") for r in under]
                pieces += 1
                own_pieces += sum(a == b for a, b in zip(written_pieces, own, strict=True))
                joined += placement == "/".join(written_pieces)
        metrics = metbench.score_chess(row["target"], row["response"], row["initial_state"])
        valid += not metrics["invalid_pred"]
    return {
        "examples": len(rows),
        "valid_fen": round(valid / len(rows), 3),
        "last_board_written": written,
        "last_board_squares": round(squares / (64 * written), 3) if written else None,
        "answer_is_last_board": round(converted / written, 3) if written else None,
        "pieces_written": pieces,
        "pieces_convert_own_rows": round(own_pieces / (8 * pieces), 3) if pieces else None,
        "answer_is_pieces": round(joined / pieces, 3) if pieces else None,
        "move_right": _share(moves, seen),
        "board_right": _share(boards, seen),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("eval_file", type=Path)
    parser.add_argument("--seed", type=int, default=0, help="the eval's seed (eval.seed)")
    args = parser.parse_args()
    if not args.eval_file.is_file():
        sys.exit(f"error: no eval file {args.eval_file}")
    try:
        rows = [json.loads(line) for line in args.eval_file.read_text().splitlines() if line]
    except json.JSONDecodeError as error:
        sys.exit(f"error: {args.eval_file} is not JSON lines ({error})")
    last = max(int(r["example_id"].rsplit("-", 1)[1]) for r in rows)
    records = {
        r["example_id"]: r for r in DOMAIN.generate(DOMAIN.config(), "test", args.seed, last + 1)
    }
    tasks = [DOMAIN.cut(records[r["example_id"]], r["n_actions"]) for r in rows]
    for row, task in zip(rows, tasks, strict=True):
        if task["target"] != row["target"]:
            sys.exit(f"{row['example_id']}: not the test split of seed {args.seed}")
    print(json.dumps(trace_errors(rows, tasks)))


if __name__ == "__main__":
    main()
