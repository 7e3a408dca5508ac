"""Model backends: local Hugging Face models (`hf`, batched greedy generation) and
OpenAI-compatible chat endpoints (`api`, concurrent requests with retries).

`generate(prompts)` takes chat messages (or plain prompt strings) and returns one dict per
prompt, in order: `{"response", "finish_reason", "usage"}` on success, or `{"error",
"status_code"[, "error_detail"]}`. Request bodies and credentials are never returned. This
module holds the prompt shapes both read.
"""

from __future__ import annotations

from typing import Any

Prompt = str | list[dict]


def as_messages(prompt: Prompt) -> list[dict]:
    """A prompt as chat messages: a plain string (the training style) is the user's message,
    as the trainer sends it to a model with a chat template and the hf backend evaluates it."""
    return [{"role": "user", "content": prompt}] if isinstance(prompt, str) else prompt


def message_text(messages: Prompt) -> str:
    """Plain text of a prompt: the string itself, or the text parts of its messages."""
    if isinstance(messages, str):
        return messages
    parts = []
    for message in messages:
        content = message["content"]
        if isinstance(content, str):
            parts.append(content)
        else:
            parts.extend(p["text"] for p in content if p.get("type") == "text")
    return "".join(parts)


def chat_text(tokenizer: Any, prompt: Prompt) -> str:
    """A text prompt as a model reads it: under the tokenizer's chat template, the assistant's
    turn opened, when it has one (a plain string is the user's message), else the raw text."""
    if not getattr(tokenizer, "chat_template", None):
        return message_text(prompt)
    messages = [{"role": m["role"], "content": message_text([m])} for m in as_messages(prompt)]
    return tokenizer.apply_chat_template(messages, add_generation_prompt=True, tokenize=False)


def has_images(messages: Prompt) -> bool:
    return not isinstance(messages, str) and any(
        isinstance(m["content"], list) and any(p.get("type") == "image_url" for p in m["content"])
        for m in messages
    )
