"""How many image tokens the embedded VLM's encoder needs to learn to read a shell swap image.

For each patch size, a fresh tiny VLM (36x36 images) is trained on one-action prompts
(`shell start p / 1. <image> / ?`) to write the swap the image shows, and the teacher-forced
accuracy of the swap's four tokens is printed every 25 steps on the training batch, side by
side for the patch sizes (9, 4 and 1 image tokens per image by default).

Run: python benchmarks/probe_image_tokens.py [--patches 12 18 36] [--steps 300] [--lr 1e-3]
"""

from __future__ import annotations

import argparse
import random
import tempfile

import torch

from data_gen.domains.shell import render_swap
from data_gen.images import decode_png
from train.default_model import TinyModelConfig, build_default_model

SWAPS = ("1 swap 2", "1 swap 3", "2 swap 3")


def probe(patch: int, steps: int, lr: float, batch: int = 32) -> list[tuple[int, float, float]]:
    """(step, loss, accuracy) every 25 steps."""
    from transformers import AutoModelForImageTextToText, AutoProcessor

    with tempfile.TemporaryDirectory() as folder:
        config = TinyModelConfig(vision=True, image_size=36, patch_size=patch)
        path = build_default_model(folder, config, ["shell"])
        model = AutoModelForImageTextToText.from_pretrained(path)
        processor = AutoProcessor.from_pretrained(path)
    images = {s: decode_png(render_swap(s)) for s in SWAPS}
    optimizer = torch.optim.AdamW(model.parameters(), lr=lr)
    rng = random.Random(0)
    out = []
    for step in range(1, steps + 1):
        swaps = [rng.choice(SWAPS) for _ in range(batch)]
        starts = [rng.randint(1, 3) for _ in range(batch)]
        texts = [
            f"shell start {p}\n1. <image>\n?\n1. {p} {s}"
            for p, s in zip(starts, swaps, strict=True)
        ]
        inputs = processor(
            text=texts, images=[[images[s]] for s in swaps], return_tensors="pt", padding=True
        )
        labels = inputs["input_ids"].clone()
        labels[:, :-4] = -100  # the swap's tokens: first shell, " swap", " ", second shell
        result = model(**inputs, labels=labels)
        result.loss.backward()
        optimizer.step()
        optimizer.zero_grad()
        if step % 25 == 0:
            predicted = result.logits[:, -5:-1].argmax(-1)
            right = (predicted == inputs["input_ids"][:, -4:]).all(1).float().mean().item()
            out.append((step, result.loss.item(), right))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--patches", type=int, nargs="+", default=[12, 18, 36])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--lr", type=float, default=1e-3)
    args = parser.parse_args()
    results = {p: probe(p, args.steps, args.lr) for p in args.patches}
    header = "step | " + " | ".join(f"patch {p} ({(36 // p) ** 2} tokens)" for p in args.patches)
    print(header)
    for i, (step, *_) in enumerate(results[args.patches[0]]):
        cells = [f"loss {results[p][i][1]:.3f} acc {results[p][i][2]:.2f}" for p in args.patches]
        print(f"{step} | " + " | ".join(cells))


if __name__ == "__main__":
    main()
