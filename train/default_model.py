"""The embedded default: a small Llama-style decoder and a byte-level BPE tokenizer trained
locally on the task vocabulary, saved as an ordinary Hugging Face checkpoint folder, so every
later stage loads it with `from_pretrained` exactly like a downloaded model."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from common.config import check_range


@dataclass
class TinyModelConfig:
    hidden_size: int = field(default=128, metadata={"help": "model width"})
    layers: int = field(default=2, metadata={"help": "decoder layers"})
    heads: int = field(default=4, metadata={"help": "attention heads"})
    intermediate_size: int = field(default=384, metadata={"help": "MLP width"})
    vocab_size: int = field(default=1024, metadata={"help": "BPE vocabulary size (at most)"})
    max_positions: int = field(default=4096, metadata={"help": "context length"})
    seed: int = field(default=0, metadata={"help": "initialisation seed"})

    def validate(self) -> None:
        check_range("model.hidden_size", self.hidden_size, 8, 4096)
        check_range("model.layers", self.layers, 1, 64)
        check_range("model.heads", self.heads, 1, 64)
        check_range("model.intermediate_size", self.intermediate_size, 8, 16384)
        check_range("model.vocab_size", self.vocab_size, 300, 65536)
        check_range("model.max_positions", self.max_positions, 128, 65536)
        if self.hidden_size % self.heads:
            from common.errors import ConfigError

            raise ConfigError("model.hidden_size must be divisible by model.heads")


def tokenizer_corpus(names: Sequence[str]) -> list[str]:
    """Prompts, traces and answers of the named domains' formats, from fixed seeds."""
    from data_gen.domain import get_domain

    return [text for name in names for text in get_domain(name).tokenizer_texts()]


EOS, PAD = "<|endoftext|>", "<|pad|>"


def build_tokenizer(vocab_size: int, names: Sequence[str] = ("shell", "chess")):
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers
    from transformers import PreTrainedTokenizerFast

    tok = Tokenizer(models.BPE())
    # Digits split out one by one, so "2" is the same token after a space or not: shell positions,
    # swap labels, FEN digits and squares all read alike.
    # Newlines are single tokens too: a prompt ending in a blank line ("...\n\n", as
    # CaT-Bench's does) then tokenizes the same alone and followed by its answer, so the
    # token the model answers after in training is the one it sees at test time.
    tok.pre_tokenizer = pre_tokenizers.Sequence(
        [
            pre_tokenizers.Split("\n", behavior="isolated"),
            pre_tokenizers.Digits(individual_digits=True),
            pre_tokenizers.ByteLevel(add_prefix_space=False),
        ]
    )
    tok.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=vocab_size,
        special_tokens=[PAD, EOS],
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
        show_progress=False,
    )
    tok.train_from_iterator(tokenizer_corpus(names), trainer)
    return PreTrainedTokenizerFast(
        tokenizer_object=tok, eos_token=EOS, pad_token=PAD, padding_side="left"
    )


def build_default_model(
    out_dir: str | Path,
    config: TinyModelConfig | None = None,
    domains: Sequence[str] = ("shell", "chess"),
) -> Path:
    """Write tokenizer + randomly initialised model to `out_dir` (created) and return it;
    the tokenizer is trained on the formats of `domains`."""
    import torch
    from transformers import LlamaConfig, LlamaForCausalLM

    config = config or TinyModelConfig()
    config.validate()
    out = Path(out_dir)
    tokenizer = build_tokenizer(config.vocab_size, domains)
    torch.manual_seed(config.seed)
    model_config = LlamaConfig(
        vocab_size=len(tokenizer),
        hidden_size=config.hidden_size,
        intermediate_size=config.intermediate_size,
        num_hidden_layers=config.layers,
        num_attention_heads=config.heads,
        num_key_value_heads=config.heads,
        max_position_embeddings=config.max_positions,
        tie_word_embeddings=True,
        pad_token_id=tokenizer.pad_token_id,
        eos_token_id=tokenizer.eos_token_id,
        bos_token_id=None,
    )
    model = LlamaForCausalLM(model_config)
    model.generation_config.pad_token_id = tokenizer.pad_token_id
    model.generation_config.eos_token_id = tokenizer.eos_token_id
    out.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(out)
    tokenizer.save_pretrained(out)
    return out
