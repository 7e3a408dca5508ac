"""A plain torch training loop on prompt/completion rows: the tokenised batch and one AdamW
step, shared by the skills base and the warm-start probe."""

from __future__ import annotations

from collections.abc import Callable


def encode(tokenizer, rows: list[dict]):
    """Left-aligned prompt + completion + EOS ids, labels on the completion only."""
    import torch

    ids, labels = [], []
    for row in rows:
        prompt = tokenizer(row["prompt"])["input_ids"]
        completion = tokenizer(row["completion"])["input_ids"] + [tokenizer.eos_token_id]
        ids.append(prompt + completion)
        labels.append([-100] * len(prompt) + completion)
    width = max(map(len, ids))
    x = torch.full((len(ids), width), tokenizer.pad_token_id)
    y = torch.full((len(ids), width), -100)
    mask = torch.zeros((len(ids), width), dtype=torch.long)
    for i, (a, b) in enumerate(zip(ids, labels, strict=True)):
        x[i, : len(a)], y[i, : len(b)], mask[i, : len(a)] = torch.tensor(a), torch.tensor(b), 1
    return x, y, mask


def trainer(
    model, tokenizer, options: dict, steps: int
) -> tuple[Callable[[list[dict]], float], object]:
    """AdamW (TrainingArguments' defaults: no weight decay, gradient norm clipped at 1) with
    `options`' learning rate and schedule over `steps`: a function that trains one step on a
    batch of rows and returns its loss, and the scheduler."""
    import torch
    from transformers import get_scheduler

    optimizer = torch.optim.AdamW(model.parameters(), lr=options["learning_rate"], weight_decay=0)
    scheduler = get_scheduler(
        options.get("lr_scheduler_type", "constant"),
        optimizer,
        num_warmup_steps=options.get("warmup_steps", 0),
        num_training_steps=steps,
        scheduler_specific_kwargs=options.get("lr_scheduler_kwargs") or {},
    )

    def step(rows: list[dict]) -> float:
        x, y, mask = encode(tokenizer, rows)
        loss = model(input_ids=x, attention_mask=mask, labels=y).loss
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        optimizer.step()
        scheduler.step()
        optimizer.zero_grad()
        return loss.item()

    return step, scheduler


def teacher_forced(model, tokenizer, rows: list[dict]):
    """Per row, whether each token is the argmax given the oracle prefix (True where nothing
    is scored), and the tokens it predicts, in the same positions."""
    import torch

    model.eval()
    try:
        with torch.no_grad():
            for i in range(0, len(rows), 64):
                x, y, mask = encode(tokenizer, rows[i : i + 64])
                pred = model(input_ids=x, attention_mask=mask).logits[:, :-1].argmax(-1)
                target = y[:, 1:]
                yield from zip((pred == target) | (target == -100), x[:, 1:], strict=True)
    finally:
        model.train()


def exact_share(model, tokenizer, rows: list[dict], domains: list[str]) -> dict[str, float]:
    """Per domain, the share of rows whose whole completion is the teacher-forced argmax."""
    right: dict[str, list[bool]] = {}
    for domain, (ok, _) in zip(domains, teacher_forced(model, tokenizer, rows), strict=True):
        right.setdefault(domain, []).append(bool(ok.all()))
    return {d: round(sum(v) / len(v), 3) for d, v in sorted(right.items())}
