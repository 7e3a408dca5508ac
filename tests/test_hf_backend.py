"""The local Hugging Face backend: left-padded batches give what each prompt gives alone."""

from __future__ import annotations

import torch


def test_a_left_padded_batch_generates_what_each_prompt_generates_alone(tiny_model):
    from evals.backends.hf import HFBackend

    swaps = ["1 swap 2", "2 swap 3", "1 swap 3"] * 3
    prompts = [f"The ball is under shell 1. {', '.join(swaps[:n])}. Where?" for n in (1, 4, 9)]
    backend = HFBackend(str(tiny_model), max_tokens=12, batch_size=3, stop_at_answer=False)
    batched = backend.generate(prompts)
    alone = [backend.generate([p])[0] for p in prompts]
    assert [r["response"] for r in batched] == [r["response"] for r in alone]
    assert [r["usage"] for r in batched] == [r["usage"] for r in alone]

    ids = [[5, 6, 7], [8]]
    inputs = backend._inputs([(0, ids[0], "", []), (1, ids[1], "", [])])
    pad = backend.tokenizer.pad_token_id
    assert torch.equal(inputs["input_ids"], torch.tensor([[5, 6, 7], [pad, pad, 8]]))
    assert torch.equal(inputs["attention_mask"], torch.tensor([[1, 1, 1], [0, 0, 1]]))
