"""The Hugging Face backend: a local causal LM (or VLM), with an optional LoRA adapter,
generating greedily in batches and stopping each row after its FINAL ANSWER line."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from common.errors import ConfigError
from data_gen.images import decode_png, split_images
from evals.backends import Prompt, chat_text, has_images
from evals.precision import choose, generation_options, hidden_size, torch_dtype
from rewards.metbench import answer_line_end, through_answer_line

TEXT_MODEL_REFUSAL = (
    "{model} is a text model and image prompts need a vision-language model (one whose config "
    "has a vision_config); use --modalities text"
)


class _AnswerLineStop:
    """Per-row stop once the generated text holds a complete `FINAL ANSWER: ...` line."""

    def __init__(self, tokenizer: Any, prompt_len: int, rows: int) -> None:
        self.tokenizer = tokenizer
        self.prompt_len = prompt_len
        self.text = [""] * rows
        self.done: list[bool] = [False] * rows

    def __call__(self, input_ids: Any, scores: Any, **kwargs: Any) -> Any:
        import torch

        if input_ids.shape[1] > self.prompt_len:
            last = input_ids[:, -1].tolist()
            for i, token in enumerate(last):
                if self.done[i]:
                    continue
                piece = self.tokenizer.decode([token], skip_special_tokens=True)
                self.text[i] += piece
                if "\n" in piece and answer_line_end(self.text[i]) is not None:
                    self.done[i] = True
        return torch.tensor(self.done, dtype=torch.bool, device=input_ids.device)


class HFBackend:
    """Any causal LM or vision-language model by name or local path, optionally with a PEFT
    LoRA adapter. A vision-language model (its config has a `vision_config`) loads with
    `AutoModelForImageTextToText` and `AutoProcessor` and reads the images of image prompts;
    a text model answers image prompts with a one-line refusal."""

    def __init__(
        self,
        model: str,
        adapter: str | None = None,
        revision: str = "main",
        max_tokens: int = 512,
        batch_size: int = 16,
        temperature: float = 0.0,
        stop_at_answer: bool = True,
        device: str = "auto",
        dtype: str = "auto",
        seed: int = 0,
        needs_images: bool = False,
    ) -> None:
        import torch
        from transformers import (
            AutoConfig,
            AutoModelForCausalLM,
            AutoModelForImageTextToText,
            AutoProcessor,
            AutoTokenizer,
        )

        self.max_tokens = max_tokens
        self.batch_size = batch_size
        self.temperature = temperature
        self.stop_at_answer = stop_at_answer
        self.seed = seed
        if device == "auto":
            device = "cuda" if torch.cuda.is_available() else "cpu"
        self.device = device
        from evals.models import is_vision_config, resolve_model

        model = resolve_model(model)
        try:
            config = AutoConfig.from_pretrained(model, revision=revision)
            self.processor = None
            if is_vision_config(config):
                self.processor = AutoProcessor.from_pretrained(model, revision=revision)
                self.tokenizer = self.processor.tokenizer
                loader = AutoModelForImageTextToText
            else:
                self.tokenizer = AutoTokenizer.from_pretrained(model, revision=revision)
                loader = AutoModelForCausalLM
            self.dtype = choose(dtype, device, hidden_size(config)).dtype
            self.model = loader.from_pretrained(
                model, revision=revision, dtype=torch_dtype(self.dtype)
            )
        except (OSError, ValueError) as exc:
            raise ConfigError(f"cannot load model {model!r}: {_first_line(exc)}") from None
        if needs_images and self.processor is None:
            raise ConfigError(TEXT_MODEL_REFUSAL.format(model=model))
        if adapter is not None:
            from peft import PeftModel

            try:
                self.model = PeftModel.from_pretrained(self.model, adapter).merge_and_unload()
            except (OSError, ValueError) as exc:
                raise ConfigError(f"cannot load adapter {adapter!r}: {_first_line(exc)}") from None
        self.model.to(device).eval()
        self._setup()

    def _setup(self) -> None:
        self.tokenizer.padding_side = "left"
        if self.tokenizer.pad_token is None:
            self.tokenizer.pad_token = self.tokenizer.eos_token
        config = getattr(self.model.config, "text_config", None) or self.model.config
        self.limit = getattr(config, "max_position_embeddings", None)

    @classmethod
    def from_model(
        cls, model: Any, processing_class: Any, max_tokens: int = 512, batch_size: int = 16
    ) -> HFBackend:
        """Wrap a model already in memory (e.g. one being trained) without loading anything;
        `processing_class` is its tokenizer, or its processor for a vision-language model."""
        backend = cls.__new__(cls)
        backend.model = model
        vision = hasattr(processing_class, "image_processor")
        backend.processor = processing_class if vision else None
        backend.tokenizer = processing_class.tokenizer if vision else processing_class
        backend.max_tokens, backend.batch_size = max_tokens, batch_size
        backend.temperature, backend.stop_at_answer, backend.seed = 0.0, True, 0
        weight = next(model.parameters())
        backend.device, backend.dtype = str(weight.device), str(weight.dtype).removeprefix("torch.")
        backend._setup()
        return backend

    def prompt_text(self, prompt: Prompt) -> str:
        """Chat-templated text when the tokenizer has a template, else the raw text; a text
        prompt (the training style) is the user's message, as the trainer sends it. For a
        vision-language model, the processor's template, with its image placeholders."""
        if self.processor is not None and not isinstance(prompt, str):
            return self._vision_text(split_images(prompt)[0])
        return chat_text(self.tokenizer, prompt)

    def _vision_text(self, messages: list[dict]) -> str:
        return self.processor.apply_chat_template(
            messages, add_generation_prompt=True, tokenize=False
        )

    def _text_and_images(self, prompt: Prompt) -> tuple[str, list]:
        """The prompt's text and its decoded images (its image parts read once)."""
        if self.processor is None or isinstance(prompt, str):
            return self.prompt_text(prompt), []
        messages, pngs = split_images(prompt)
        return self._vision_text(messages), [decode_png(png) for png in pngs]

    def _encode(self, text: str, images: list) -> dict:
        if self.processor is None:
            return self.tokenizer([text], add_special_tokens=True)
        return self.processor(text=[text], images=[images] if images else None)

    def generate(self, prompts: Sequence[Prompt]) -> list[dict]:
        results: list[dict | None] = [None] * len(prompts)
        encoded = []
        for i, prompt in enumerate(prompts):
            if has_images(prompt) and self.processor is None:
                results[i] = {
                    "error": "ValueError",
                    "status_code": None,
                    "error_detail": "text model given image inputs; use --modalities text",
                }
                continue
            text, images = self._text_and_images(prompt)
            ids = list(self._encode(text, images)["input_ids"][0])
            if self.limit is not None and len(ids) + self.max_tokens > self.limit:
                detail = (
                    f"prompt of {len(ids)} tokens + max_tokens {self.max_tokens} exceeds "
                    f"max_position_embeddings {self.limit}"
                )
                results[i] = {"error": "ValueError", "status_code": None, "error_detail": detail}
                continue
            encoded.append((i, ids, text, images))
        # similar lengths share a batch; prompts with images and without are batched apart
        encoded.sort(key=lambda item: -len(item[1]))
        groups = [[e for e in encoded if bool(e[3]) == flag] for flag in (False, True)]
        for group in groups:
            for start in range(0, len(group), self.batch_size):
                batch = group[start : start + self.batch_size]
                for (i, *_), out in zip(batch, self._generate_batch(batch), strict=True):
                    results[i] = out
        return results  # type: ignore[return-value]

    def _inputs(self, batch: list[tuple]) -> dict:
        """Left-padded model inputs of a batch (pixel values too for a VLM's images)."""
        if self.processor is not None:
            texts = [text for _, _, text, _ in batch]
            images = [imgs for *_, imgs in batch] if batch[0][3] else None
            return dict(
                self.processor(text=texts, images=images, padding=True, return_tensors="pt")
            )
        ids = {"input_ids": [ids for _, ids, *_ in batch]}
        return dict(self.tokenizer.pad(ids, padding=True, return_tensors="pt"))

    def _generate_batch(self, batch: list[tuple]) -> list[dict]:
        import torch
        from transformers import StoppingCriteriaList

        pad = self.tokenizer.pad_token_id
        inputs = self._inputs(batch)
        width = inputs["input_ids"].shape[1]
        stop = _AnswerLineStop(self.tokenizer, width, len(batch))
        kwargs: dict[str, Any] = {"do_sample": False}
        if self.temperature > 0:
            torch.manual_seed(self.seed)
            kwargs = {"do_sample": True, "temperature": self.temperature}
        with torch.inference_mode():
            output = self.model.generate(
                **{k: v.to(self.device) for k, v in inputs.items()},
                max_new_tokens=self.max_tokens,
                pad_token_id=pad,
                eos_token_id=self.tokenizer.eos_token_id,
                stopping_criteria=StoppingCriteriaList([stop]) if self.stop_at_answer else None,
                top_p=None,
                top_k=None,
                **generation_options(self.device, self.dtype),
                **kwargs,
            )
        results = []
        eos = self.tokenizer.eos_token_id
        for row, (_, ids, *_) in enumerate(batch):
            new = output[row, width:].tolist()
            if eos in new:
                new = new[: new.index(eos) + 1]
                reason = "stop"
            elif stop.done[row]:
                reason = "stop"
            else:
                while new and new[-1] == pad:
                    new.pop()
                reason = "length" if len(new) >= self.max_tokens else "stop"
            # the token that ended the answer line may carry more text: the answer ends there
            text = through_answer_line(self.tokenizer.decode(new, skip_special_tokens=True))
            usage = {"prompt_tokens": len(ids), "completion_tokens": len(new)}
            results.append({"response": text, "finish_reason": reason, "usage": usage})
        return results


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
