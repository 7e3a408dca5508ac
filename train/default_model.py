"""The embedded default: a small Llama-style decoder and a byte-level BPE tokenizer trained
locally on the task vocabulary, saved as an ordinary Hugging Face checkpoint folder, so every
later stage loads it with `from_pretrained` exactly like a downloaded model."""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from common.config import Seed, check_range


@dataclass
class TinyModelConfig:
    hidden_size: int = field(default=128, metadata={"help": "model width"})
    layers: int = field(default=2, metadata={"help": "decoder layers"})
    heads: int = field(default=4, metadata={"help": "attention heads"})
    intermediate_size: int = field(default=384, metadata={"help": "MLP width"})
    vocab_size: int = field(
        default=1024, metadata={"help": "BPE vocabulary size (at most, before tokenizer_words)"}
    )
    whole_numbers: bool = field(
        default=False,
        metadata={"help": "a number is one piece, which BPE may merge (`10` one token)"},
    )
    max_positions: int = field(default=4096, metadata={"help": "context length"})
    rotary_fraction: float = field(
        default=1.0,
        metadata={
            "help": "share of each head's dimensions that RoPE rotates (its fastest); the rest "
            "match by content alone, at any distance"
        },
    )
    seed: Seed = field(default=0, metadata={"help": "initialisation seed"})
    skills_steps: int = field(
        default=0,
        metadata={
            "help": "pretrain the built model on generic synthetic skills (no domain data) "
            "for this many steps before the warm start; 0: off (train.skills_base)"
        },
    )
    skills_lines: int = field(
        default=25, metadata={"help": "the most numbered lines a skills row grows to"}
    )
    # A vision-language model instead: a SigLIP-style encoder, trained from scratch like the
    # decoder, feeding the decoder through a LLaVA projector.
    vision: bool = field(default=False, metadata={"help": "build the tiny VLM (LLaVA-style)"})
    image_size: int = field(default=36, metadata={"help": "images are resized to this square"})
    patch_size: int = field(
        default=18, metadata={"help": "encoder patch; tokens per image = (size/patch)^2"}
    )
    vision_hidden_size: int = field(default=64, metadata={"help": "encoder width"})
    vision_layers: int = field(default=2, metadata={"help": "encoder layers"})

    def validate(self) -> None:
        check_range("model.hidden_size", self.hidden_size, 8, 4096)
        check_range("model.layers", self.layers, 1, 64)
        check_range("model.heads", self.heads, 1, 64)
        check_range("model.intermediate_size", self.intermediate_size, 8, 16384)
        check_range("model.vocab_size", self.vocab_size, 300, 65536)
        check_range("model.max_positions", self.max_positions, 128, 65536)
        check_range("model.embedded.skills_steps", self.skills_steps, 0, 1_000_000)
        check_range("model.embedded.skills_lines", self.skills_lines, 1, 99)
        from common.errors import ConfigError

        if not 0 <= self.rotary_fraction <= 1:
            raise ConfigError(
                f"model.embedded.rotary_fraction must be in [0, 1], got {self.rotary_fraction}"
            )
        if self.vision and self.skills_steps:
            raise ConfigError("model.embedded.skills_steps is for the text model, not vision: true")
        if self.hidden_size % self.heads:
            raise ConfigError("model.hidden_size must be divisible by model.heads")
        check_range("model.embedded.image_size", self.image_size, 4, 1024)
        check_range("model.embedded.patch_size", self.patch_size, 1, self.image_size)
        check_range("model.embedded.vision_hidden_size", self.vision_hidden_size, 8, 4096)
        check_range("model.embedded.vision_layers", self.vision_layers, 1, 64)
        if self.image_size % self.patch_size:
            raise ConfigError("model.embedded.image_size must be a multiple of patch_size")
        if self.vision_hidden_size % 4:
            raise ConfigError("model.embedded.vision_hidden_size must be a multiple of 4 (heads)")

    @property
    def image_tokens(self) -> int:
        """Tokens each image takes in the prompt."""
        return (self.image_size // self.patch_size) ** 2


def tokenizer_corpus(names: Sequence[str]) -> list[str]:
    """Prompts, traces and answers of the named domains' formats, from fixed seeds."""
    from data_gen.domain import get_domain

    return [text for name in names for text in get_domain(name).tokenizer_texts()]


# The word split ByteLevel applies by default (GPT-2's)
_BYTE_LEVEL_WORDS = r"'s|'t|'re|'ve|'m|'ll|'d| ?\p{L}+| ?\p{N}+| ?[^\s\p{L}\p{N}]+|\s+(?!\S)|\s+"
EOS, PAD, IMAGE = "<|endoftext|>", "<|pad|>", "<image>"
# The VLM's chat template: the raw prompt, as the text model reads it, with IMAGE where each
# image goes; an assistant turn ends with EOS. No role markers, so a text prompt reads the
# same to the text model and to the VLM.
VLM_CHAT_TEMPLATE = (
    "{% for m in messages %}{% if m['content'] is string %}{{ m['content'] }}{% else %}"
    "{% for p in m['content'] %}{% if p['type'] == 'image' %}" + IMAGE + "{% else %}"
    "{{ p['text'] }}{% endif %}{% endfor %}{% endif %}"
    "{% if m['role'] == 'assistant' %}{{ eos_token }}{% endif %}{% endfor %}"
)


def build_tokenizer(vocab_size: int, names: Sequence[str], whole_numbers: bool = False):
    from tokenizers import Regex, Tokenizer, decoders, models, pre_tokenizers, trainers
    from transformers import PreTrainedTokenizerFast

    tok = Tokenizer(models.BPE())
    # Digits split out one by one, so "2" is the same token after a space or not: shell positions,
    # swap labels, FEN digits and squares all read alike. With `whole_numbers` a run of digits
    # is one piece (still apart from the space before it), so BPE may learn the frequent ones
    # as single tokens: line 10's number is then one key, not `1` (line 1's key) then `0`.
    # Newlines are single tokens too: a prompt ending in a blank line ("...\n\n", as
    # CaT-Bench's does) then tokenizes the same alone and followed by its answer, so the
    # token the model answers after in training is the one it sees at test time. A domain's
    # `tokenizer_split` matches are single tokens (chess: each character of a FEN placement);
    # `tokenizer_words` are one token each, digits kept in (chess's squares: ` g1`).
    from data_gen.domain import get_domain

    splits = "|".join(filter(None, (get_domain(n).tokenizer_split for n in names)))
    single = [pre_tokenizers.Split(Regex(splits), behavior="isolated")] if splits else []
    # longest first (an alternation takes the first match), ties by name: the same ids in every
    # process, whatever its hash seed
    words = sorted(
        {w for n in names for w in get_domain(n).tokenizer_words}, key=lambda w: (-len(w), w)
    )
    if words:  # ByteLevel's own regex would split a word's letters from its digits
        word = "|".join(map(re.escape, words))
        pieces = [
            pre_tokenizers.Split(Regex(word + (r"|\d+" if whole_numbers else r"|\d")), "isolated"),
            pre_tokenizers.Split(Regex(f"{word}|{_BYTE_LEVEL_WORDS}"), "isolated"),
            pre_tokenizers.ByteLevel(add_prefix_space=False, use_regex=False),
        ]
    else:
        pieces = [
            pre_tokenizers.Digits(individual_digits=not whole_numbers),
            pre_tokenizers.ByteLevel(add_prefix_space=False),
        ]
    tok.pre_tokenizer = pre_tokenizers.Sequence(
        [*single, pre_tokenizers.Split("\n", behavior="isolated"), *pieces]
    )
    tok.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=vocab_size,
        special_tokens=[PAD, EOS],
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
        show_progress=False,
    )
    tok.train_from_iterator(tokenizer_corpus(names), trainer)
    tok = _merged(tok, words)
    return PreTrainedTokenizerFast(
        tokenizer_object=tok, eos_token=EOS, pad_token=PAD, padding_side="left"
    )


def _merged(tok, words: Sequence[str]):
    """`tok` with merges appended (last, so lowest priority) that make each of `words` one
    token: BPE learns the frequent ones, not a rare square such as ` a8`."""
    from tokenizers import Tokenizer

    spec = json.loads(tok.to_str())
    vocab, merges = spec["model"]["vocab"], spec["model"]["merges"]
    known = {tuple(m) for m in merges}
    for word in words:
        pieces = tok.encode(word).tokens
        while len(pieces) > 1:
            pair, pieces = (pieces[0], pieces[1]), [pieces[0] + pieces[1], *pieces[2:]]
            if pair not in known:
                known.add(pair)
                merges.append(list(pair))
                vocab.setdefault(pieces[0], len(vocab))
    return Tokenizer.from_str(json.dumps(spec))


def build_default_model(
    out_dir: str | Path,
    config: TinyModelConfig | None,
    domains: Sequence[str],
) -> Path:
    """Write tokenizer + randomly initialised model to `out_dir` (created) and return it;
    the tokenizer is trained on the formats of `domains`. With `config.vision`, the model is
    the tiny VLM and a processor is saved beside it."""
    import torch
    from transformers import LlamaConfig, LlamaForCausalLM

    config = config or TinyModelConfig()
    config.validate()
    out = Path(out_dir)
    tokenizer = build_tokenizer(config.vocab_size, domains, config.whole_numbers)
    if config.vision:
        tokenizer.add_special_tokens({"additional_special_tokens": [IMAGE]})
    torch.manual_seed(config.seed)
    text_config = LlamaConfig(
        vocab_size=len(tokenizer),
        hidden_size=config.hidden_size,
        intermediate_size=config.intermediate_size,
        num_hidden_layers=config.layers,
        num_attention_heads=config.heads,
        num_key_value_heads=config.heads,
        max_position_embeddings=config.max_positions,
        rope_parameters=_rope(config.rotary_fraction),
        tie_word_embeddings=True,
        pad_token_id=tokenizer.pad_token_id,
        eos_token_id=tokenizer.eos_token_id,
        bos_token_id=None,
    )
    if config.vision:
        model, processor = _vision_model(config, text_config, tokenizer)
    else:
        model, processor = LlamaForCausalLM(text_config), tokenizer
    model.generation_config.pad_token_id = tokenizer.pad_token_id
    model.generation_config.eos_token_id = tokenizer.eos_token_id
    out.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(out)
    processor.save_pretrained(out)
    return out


def _rope(fraction: float) -> dict | None:
    """Llama's RoPE (None: its default); below 1, "proportional" RoPE rotates the first
    (fastest) `fraction` of each head's dimension pairs and leaves the rest unrotated (at
    Llama's default rope_theta, which transformers fills in)."""
    if fraction == 1:
        return None
    return {"rope_type": "proportional", "partial_rotary_factor": fraction}


def _vision_model(config: TinyModelConfig, text_config, tokenizer):
    """LLaVA: a SigLIP vision encoder (no class token, so every patch is an image token),
    a two-layer projector and the Llama decoder; the processor resizes each image to a
    square and writes `image_tokens` IMAGE tokens in its place."""
    from transformers import (
        LlavaConfig,
        LlavaForConditionalGeneration,
        LlavaProcessor,
        SiglipVisionConfig,
    )
    from transformers.models.siglip.image_processing_pil_siglip import SiglipImageProcessorPil

    image_id = tokenizer.convert_tokens_to_ids(IMAGE)
    vision_config = SiglipVisionConfig(
        hidden_size=config.vision_hidden_size,
        intermediate_size=2 * config.vision_hidden_size,
        num_hidden_layers=config.vision_layers,
        num_attention_heads=4,
        image_size=config.image_size,
        patch_size=config.patch_size,
    )
    model_config = LlavaConfig(
        vision_config=vision_config,
        text_config=text_config,
        image_token_index=image_id,
        image_seq_length=config.image_tokens,
        vision_feature_select_strategy="full",
        vision_feature_layer=-1,
        tie_word_embeddings=True,
    )
    model = LlavaForConditionalGeneration(model_config)
    size = {"height": config.image_size, "width": config.image_size}
    processor = LlavaProcessor(
        image_processor=SiglipImageProcessorPil(size=size),
        tokenizer=tokenizer,
        patch_size=config.patch_size,
        vision_feature_select_strategy="full",
        chat_template=VLM_CHAT_TEMPLATE,
        image_token=IMAGE,
        num_additional_image_tokens=0,
    )
    return model, processor
