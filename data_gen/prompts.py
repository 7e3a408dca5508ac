"""MET-Bench prompts (the paper's layout) and the compact training prompt.

MET-Bench chess/shell prompt: one user message. Text: instructions, the question, the initial
state, one action per line, then the question again. Image: the same header as a text part,
then one image per action, a caption before every image after the first, and the question
after the last caption.
"""

from __future__ import annotations

import base64

from data_gen.config import ConfigError
from data_gen.records import DATA_URL
from data_gen.registry import get_domain

STYLES = ("zero-shot", "chain-of-thought")
MODALITIES = ("text", "image")
# The official `paper` prompt: chain-of-thought for Minecraft, zero-shot for Chess and Shell.
PAPER_STYLE = {"chess": "zero-shot", "shell": "zero-shot", "minecraft": "chain-of-thought"}


def resolve_style(domain: str, style: str) -> str:
    if style == "paper":
        return PAPER_STYLE[domain]
    if style not in (*STYLES, "fen-trace"):
        raise ConfigError(
            f"unknown prompt style {style!r} (choose from paper, {', '.join(STYLES)})"
        )
    return style


def _image_part(png: bytes) -> dict:
    url = DATA_URL + base64.b64encode(png).decode("ascii")
    return {"type": "image_url", "image_url": {"url": url}}


def metbench_messages(
    example: dict, domain: str, modality: str = "text", style: str = "paper"
) -> list[dict]:
    """Chat messages for a chess or shell example (actions already cut to N)."""
    spec = get_domain(domain)
    question = spec.question(example, resolve_style(domain, style))
    header = (
        f"{spec.instructions(example)}\n{question}\n"
        f"The initial state is: {example['initial_state']}\nHere are the moves played:\n"
    )
    if modality == "text":
        body = "".join(f"{action}\n" for action in example["actions"])
        return [{"role": "user", "content": f"{header}{body}\n{question}"}]
    if modality != "image":
        raise ConfigError(f"unknown modality {modality!r} (choose from text, image)")
    images = example.get("image_actions") or []
    if len(images) < len(example["actions"]):
        raise ConfigError(
            f"{example.get('example_id')}: image modality needs an image per action "
            f"({len(images)} images for {len(example['actions'])} actions); generate with --images"
        )
    parts: list[dict] = []
    block = header
    for png in images[: len(example["actions"])]:
        parts.append({"type": "text", "text": block})
        parts.append(_image_part(png))
        block = f"{spec.caption}\n"
    parts.append({"type": "text", "text": f"{block}\n{question}"})
    return [{"role": "user", "content": parts}]


def training_prompt(example: dict) -> str:
    """Compact prompt for small models trained from scratch: one action per line."""
    lines = [f"{example['domain']} start {example['initial_state']}", *example["actions"], "?"]
    return "\n".join(lines) + "\n"
