"""A base that can look things up: the freshly built embedded model pretrained in place on
generic synthetic skills (`data_gen.skills`: numbered recall, copying, find-the-line,
counting), no domain data, before any domain's warm start. Short contexts first: 1 to 5
lines for the first 40% of the steps, growing to 1 to `skills_lines` by 70%."""

from __future__ import annotations

import random
import sys
import time
from pathlib import Path

from common.files import write_json
from data_gen.skills import KINDS, skill_row, skill_rows

BATCH = 32
LEARNING_RATE = 1e-3
FIRST_LINES = 5
CHECKS = 64  # fixed check rows per kind, at the most lines
REPORT = "skills.json"


def value_words(tokenizer) -> list[str]:
    """The tokenizer's whole words of three letters or more that are one token after a space:
    the values the skills draw from (sorted, so every process draws the same)."""
    space = "Ġ"  # ByteLevel's space
    return sorted(
        t[1:]
        for t in tokenizer.get_vocab()
        if t.startswith(space) and t[1:].isalpha() and len(t) > 3
    )


def lines_at(step: int, steps: int, max_lines: int) -> int:
    """The most lines a row may have at `step` of `steps`."""
    flat, full = 0.4 * steps, 0.7 * steps
    if step < flat or max_lines <= FIRST_LINES:
        return min(FIRST_LINES, max_lines)
    share = min(1.0, (step - flat) / (full - flat))
    return round(FIRST_LINES + share * (max_lines - FIRST_LINES))


def check_rows(words: list[str], lines: int) -> tuple[list[dict], list[str]]:
    """CHECKS rows of each kind with `lines` lines, drawn apart from training rows, and
    their kinds."""
    rows, kinds = [], []
    for kind in KINDS:
        for i in range(CHECKS):
            rows.append(skill_row(random.Random(f"skills-check/{kind}/{i}"), kind, lines, words))
            kinds.append(kind)
    return rows, kinds


def pretrain_skills(path: Path, steps: int, max_lines: int, seed: int) -> dict[str, float]:
    """Train the model saved in `path` on `steps` batches of skill rows and save it there,
    with REPORT: the training's CPU and wall seconds, and the share of check rows per kind
    written exactly (teacher-forced argmax) at 10 lines and at the most, which it returns."""
    import torch
    from tqdm import tqdm
    from transformers import AutoModelForCausalLM, AutoTokenizer

    from train.torch_loop import exact_share, trainer

    tokenizer = AutoTokenizer.from_pretrained(path)
    model = AutoModelForCausalLM.from_pretrained(path, dtype=torch.float32)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    step, _ = trainer(model, tokenizer, {"learning_rate": LEARNING_RATE}, steps)
    words = value_words(tokenizer)
    done = 0
    with tqdm(total=steps, desc="skills base", unit="step", disable=None) as bar:
        while done < steps:
            most = lines_at(done, steps, max_lines)
            rows = skill_rows(seed, words, KINDS, (1, most), start=done * BATCH)
            loss = step([next(rows) for _ in range(BATCH)])
            done += 1
            bar.update()
            bar.set_postfix(loss=f"{loss:.3f}", lines=most, refresh=False)
    spent = {
        "cpu_s": round(time.process_time() - cpu0, 2),
        "wall_s": round(time.perf_counter() - wall0, 2),
    }
    exact = {}
    for lines in sorted({min(10, max_lines), max_lines}):
        rows, kinds = check_rows(words, lines)
        shares = exact_share(model, tokenizer, rows, kinds)
        exact.update({f"{kind}@{lines}": share for kind, share in shares.items()})
    model.save_pretrained(path)
    write_json(path / REPORT, {"steps": steps, "max_lines": max_lines, **spent, "exact": exact})
    print(f"skills base: exact {exact}", file=sys.stderr, flush=True)
    return exact
