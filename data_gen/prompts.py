"""Prompt layouts shared by domains: the MET-Bench action-sequence prompt and the compact
numbered training prompt.

MET-Bench chess/shell prompt: one user message. Text: instructions, the question, the initial
state, one action per line, then the question again. Image: the same header as a text part,
then one image per action, a caption before every image after the first, and the question
after the last caption.
"""

from __future__ import annotations

import base64
from collections.abc import Sequence

from common.errors import ConfigError
from data_gen.images import DATA_URL

MODALITIES = ("text", "image")


def image_part(png: bytes) -> dict:
    url = DATA_URL + base64.b64encode(png).decode("ascii")
    return {"type": "image_url", "image_url": {"url": url}}


def check_images(example: dict) -> list[bytes]:
    """The task's action images; one-line error unless there is one per action."""
    images = example.get("image_actions") or []
    if len(images) < len(example["actions"]):
        raise ConfigError(
            f"{example.get('example_id')}: image modality needs an image per action "
            f"({len(images)} images for {len(example['actions'])} actions); generate with --images"
        )
    return images


def action_messages(
    example: dict,
    instructions: str,
    question: str,
    caption: str,
    modality: str = "text",
    heading: str = "Here are the moves played:",
) -> list[dict]:
    """Chat messages in the MET-Bench layout for a task (actions already cut to N)."""
    header = (
        f"{instructions}\n{question}\nThe initial state is: {example['initial_state']}\n{heading}\n"
    )
    if modality == "text":
        body = "".join(f"{action}\n" for action in example["actions"])
        return [{"role": "user", "content": f"{header}{body}\n{question}"}]
    if modality != "image":
        raise ConfigError(f"unknown modality {modality!r} (choose from text, image)")
    images = check_images(example)
    parts: list[dict] = []
    block = header
    for png in images[: len(example["actions"])]:
        parts.append({"type": "text", "text": block})
        parts.append(image_part(png))
        block = f"{caption}\n"
    parts.append({"type": "text", "text": f"{block}\n{question}"})
    return [{"role": "user", "content": parts}]


def perception_messages(question: str, caption: str, png: bytes) -> list[dict]:
    """One action image between its question, asked twice as in the MET-Bench layout."""
    parts = [
        {"type": "text", "text": f"{question}\n"},
        image_part(png),
        {"type": "text", "text": f"{caption}\n\n{question}"},
    ]
    return [{"role": "user", "content": parts}]


def numbered_image_prompt(name: str, initial: object, images: Sequence[bytes]) -> list[dict]:
    """The numbered training prompt with one image in place of each action line: one user
    message whose text parts are exactly the text prompt's, image parts between them."""
    parts: list[dict] = []
    block = f"{name} start {initial}\n"
    for k, png in enumerate(images, start=1):
        parts.append({"type": "text", "text": f"{block}{k}. "})
        parts.append(image_part(png))
        block = "\n"
    parts.append({"type": "text", "text": f"{block}?\n"})
    return [{"role": "user", "content": parts}]


def compact_prompt(name: str, initial: object, lines: Sequence[str], last: str = "?") -> str:
    """Compact prompt for small models trained from scratch: the start, one line each, then
    the question line."""
    return "\n".join([f"{name} start {initial}", *lines, last]) + "\n"


def numbered_prompt(name: str, initial: object, lines: Sequence[str], last: str = "?") -> str:
    """The compact prompt with numbered lines, one per action.

    The numbers make every line unique, so a model writing a step-by-step trace can find
    action k by its number instead of counting lines among many identical ones."""
    numbered = [f"{k}. {line}" for k, line in enumerate(lines, start=1)]
    return compact_prompt(name, initial, numbered, last)
