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


# MET-Bench Minecraft prompt text (Cohen & Mooney, MIT licence).
_MC_TEXT = (
    "You are evaluating a Minecraft gameplay trajectory. You will see a JSON game-state snapshot "
    "and an action that was performed. Your task is to identify which of the candidate game "
    "states is the correct next state after the action was taken."
)
_MC_IMAGE = (
    "You are evaluating a Minecraft gameplay trajectory. You will see a first-person screenshot "
    "from the game and an action that was performed. Your task is to identify which of the "
    "candidate images shows the correct next frame after the action was taken."
)


def _mc_question(action: str, n: int, style: str, image: bool) -> str:
    what = (
        f"Which image (1-{n}) shows the correct next frame"
        if image
        else (f"Which game state (1-{n}) is the correct next state")
    )
    if style == "chain-of-thought":
        thing = "scene" if image else "game state"
        return (
            f'{what} after the action "{action}"? Think step by step about how the {thing} '
            f"should change given the action, then output your answer as FINAL ANSWER: [1-{n}]."
        )
    return (
        f'{what} after the action "{action}"? Output only a single number 1-{n}. '
        "Start the next message with FINAL ANSWER:"
    )


def minecraft_messages(example: dict, modality: str = "text", style: str = "paper") -> list[dict]:
    """MET-Bench Minecraft next-state prompt: input state, action, numbered candidates."""
    style = resolve_style("minecraft", style)
    action, candidates = example["action"], example["candidate_states"]
    if modality == "text":
        text = (
            f"{_MC_TEXT}\n\nAction performed: {action}\n\nInput state:\n"
            f"{example['initial_state']}\n\nCandidate next states:"
        )
        for i, state in enumerate(candidates, start=1):
            text += f"\n\nChoice {i}:\n{state}"
        text += "\n\n" + _mc_question(action, len(candidates), style, image=False)
        return [{"role": "user", "content": text}]
    if modality != "image":
        raise ConfigError(f"unknown modality {modality!r} (choose from text, image)")
    images = example.get("image_candidate_states")
    if not images or example.get("image_initial_state") is None:
        raise ConfigError(f"{example.get('example_id')}: image modality needs screenshots")
    parts = [
        {"type": "text", "text": f"{_MC_IMAGE}\n\nAction performed: {action}\n\nInput frame:"},
        _image_part(example["image_initial_state"]),
        {"type": "text", "text": "\nCandidate next frames:"},
    ]
    for i, png in enumerate(images, start=1):
        parts += [{"type": "text", "text": f"\nChoice {i}:"}, _image_part(png)]
    parts.append(
        {"type": "text", "text": "\n" + _mc_question(action, len(images), style, image=True)}
    )
    return [{"role": "user", "content": parts}]


def task_messages(example: dict, domain: str, modality: str, style: str) -> str | list[dict]:
    """The prompt for any MET-Bench-style task; style `training` gives the compact format."""
    if style == "training":
        if modality != "text":
            raise ConfigError("the training prompt is text only")
        return training_prompt(dict(example, domain=domain))
    if domain == "minecraft":
        return minecraft_messages(example, modality, style)
    return metbench_messages(example, domain, modality, style)


def training_prompt(example: dict) -> str:
    """Compact prompt for small models trained from scratch: numbered actions, one per line.

    The numbers make every line unique, so a model writing a step-by-step trace can find
    action k by its number instead of counting lines among many identical ones."""
    lines = [f"{example['domain']} start {example['initial_state']}"]
    if example["domain"] == "minecraft":  # one action, numbered candidate next states
        lines.append(f"action {example['action']}")
        lines += [f"{k}. {c}" for k, c in enumerate(example["candidate_states"], start=1)]
        return "\n".join([*lines, "?"]) + "\n"
    lines += [f"{k}. {action}" for k, action in enumerate(example["actions"], start=1)]
    return "\n".join([*lines, "?"]) + "\n"
