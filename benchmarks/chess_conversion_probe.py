"""Can the embedded model learn the chess trace's last step alone: a position-aligned board
to its ranks as FEN pieces (`6 1p1p4/`), then those pieces joined into the answer's FEN?

Trains the config's embedded model (its tokenizer and initialisation) by a plain torch loop
(AdamW, the warm start's learning rate and batch size) on rows whose prompt is a FEN's other
fields and its board, from a generated training game, and whose completion is the trace's
end for it (`trace.rank_pieces`, then `FINAL ANSWER: <FEN>`); every `--every` steps it
prints, on boards of test-split games whose placement no training row has, the
teacher-forced share written exactly: the 8 pieces, the answer given the right pieces, and
the whole completion (what greedy decoding writes).
  python benchmarks/chess_conversion_probe.py --config configs/chess.yaml --steps 2000
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
PER_GAME = 8  # boards drawn from each game (of its 101 states)


def rows(split: str, n: int, seed: int) -> list[dict]:
    """`n` boards, `PER_GAME` from each generated game of `split`, each a prompt and its
    trace's end."""
    from data_gen.domain import get_domain
    from data_gen.domains.chess import trace

    domain = get_domain("chess")
    rng = random.Random(f"conversion/{split}/{seed}")
    games = domain.generate(domain.config_cls(), split, seed, -(-n // PER_GAME))
    fens = [fen for record in games for fen in rng.sample(record["states"], PER_GAME)]
    return [
        {
            "placement": fen.split()[0],
            "prompt": f"{' '.join(fen.split()[1:])}\n{trace.board(fen)}\n",
            "completion": f"{trace.rank_pieces(fen)}\nFINAL ANSWER: {fen}",
        }
        for fen in fens[:n]
    ]


def segment_shares(model, tokenizer, check: list[dict]) -> dict[str, float]:
    """Teacher-forced share of `check` rows whose pieces, answer and whole completion are
    each the argmax at every token."""
    from train.torch_loop import teacher_forced

    marker = tokenizer("\nFINAL ANSWER:")["input_ids"][-1]  # the `:` that ends the marker
    right = {"pieces": 0, "answer": 0, "whole": 0}
    for ok, tokens in teacher_forced(model, tokenizer, check):
        split = int((tokens == marker).nonzero()[-1])  # the answer follows it
        right["pieces"] += bool(ok[:split].all())
        right["answer"] += bool(ok[split:].all())
        right["whole"] += bool(ok.all())
    return {k: round(v / len(check), 3) for k, v in right.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True)
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--every", type=int, default=200)
    parser.add_argument("--checks", type=int, default=256, help="test-split boards checked")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    from warm_start_probe import recipe_model

    from train.torch_loop import trainer

    cfg, tokenizer, model = recipe_model(args.config, args.set, args.seed)
    options = cfg.warm_start.options
    batch = options["per_device_train_batch_size"]
    train = rows("train", args.steps * batch, args.seed)
    seen = {row["placement"] for row in train}
    check = [r for r in rows("test", 2 * args.checks, args.seed) if r["placement"] not in seen]
    check = check[: args.checks]
    train_step, _ = trainer(model, tokenizer, options, args.steps)
    cpu0 = time.process_time()
    for step in range(args.steps):
        loss = train_step(train[step * batch : (step + 1) * batch])
        if (step + 1) % args.every == 0:
            point = {
                "step": step + 1,
                "loss": round(loss, 4),
                "exact": segment_shares(model, tokenizer, check),
                "cpu_min": round((time.process_time() - cpu0) / 60, 2),
            }
            print(json.dumps(point), flush=True)


if __name__ == "__main__":
    main()
