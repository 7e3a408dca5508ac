"""Verifier-ranked sampling (planning-augmented decoding): sample k responses per held-out
example, rank them by the domain's answer-free score (`Scorer.rank`, for plans the planning
score) plus the mean token log-probability, and score the top one. The accuracy at each k
beside greedy decoding, on the same examples, is the no-training reference a trained model
must beat. Samples for the largest k are drawn once; k = 1, 4, ... use their first k."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from common.config import Seed, check_range
from common.errors import ConfigError
from common.files import atomic_path, own_folder, write_json
from data_gen.domain import domains, get_domain, task_messages
from evals.metbench_run import MetbenchOptions, base_row, plan, prompt_style
from evals.paired import compare, example_scores
from evals.precision import generation_options
from rewards.metbench import through_answer_line
from rewards.stats import wilson_interval


def ranked_domains() -> list[str]:
    return [name for name, spec in domains().items() if spec.scorer.rank is not None]


@dataclass
class RerankOptions:
    domains: list[str] = field(
        default_factory=ranked_domains, metadata={"help": "domains whose scorer ranks"}
    )
    ks: list[int] = field(default_factory=lambda: [1, 4, 16], metadata={"help": "samples"})
    limit: int = field(default=100, metadata={"help": "held-out examples per domain"})
    temperature: float = field(default=1.0, metadata={"help": "sampling temperature"})
    prompt: str = field(default="paper", metadata={"help": "paper, training or a style"})
    seed: Seed = field(default=0, metadata={"help": "seed of the test split and the samples"})
    max_tokens: int = field(default=512, metadata={"help": "new tokens per response"})
    against: list[str] = field(
        default_factory=list,
        metadata={"help": "eval folders (a training run's evals/final, ...) to compare k with"},
    )

    def validate(self) -> None:
        for name in self.domains:
            if get_domain(name).scorer.rank is None:
                raise ConfigError(
                    f"{name}'s scorer has no answer-free rank; choose from "
                    f"{', '.join(ranked_domains()) or 'none'}"
                )
        if not self.ks or any(k < 1 for k in self.ks):
            raise ConfigError("ks must be one or more numbers of samples >= 1")
        check_range("limit", self.limit, 1, 100_000)
        check_range("max_tokens", self.max_tokens, 1, 1_000_000)
        if not 0 < self.temperature <= 2:
            raise ConfigError(f"temperature must be in (0, 2], got {self.temperature}")
        for folder in self.against:
            for name in self.domains:
                if not (Path(folder) / f"{name}-text.jsonl").is_file():
                    raise ConfigError(f"against: {folder} holds no {name}-text.jsonl to compare")


def sample(backend: Any, prompt: Any, k: int, temperature: float, seed: int) -> list[dict]:
    """k sampled responses of one prompt with their mean token log-probability under the
    sampling distribution; each cut after its answer line."""
    import torch
    from transformers import StoppingCriteriaList

    from evals.backends.hf import _AnswerLineStop

    tokenizer = backend.tokenizer
    ids = tokenizer([backend.prompt_text(prompt)], return_tensors="pt")["input_ids"]
    width = ids.shape[1]
    stop = _AnswerLineStop(tokenizer, width, k)
    torch.manual_seed(seed)
    with torch.inference_mode():
        out = backend.model.generate(
            input_ids=ids.to(backend.device),
            attention_mask=torch.ones_like(ids).to(backend.device),
            do_sample=True,
            temperature=temperature,
            top_p=None,
            top_k=None,
            num_return_sequences=k,
            max_new_tokens=backend.max_tokens,
            pad_token_id=tokenizer.pad_token_id,
            eos_token_id=tokenizer.eos_token_id,
            stopping_criteria=StoppingCriteriaList([stop]),
            output_scores=True,
            return_dict_in_generate=True,
            **generation_options(backend.device, backend.dtype),
        )
        logp = backend.model.compute_transition_scores(
            out.sequences, out.scores, normalize_logits=True
        )
    samples = []
    for row in range(k):
        new = out.sequences[row, width:].tolist()
        steps = len(new)
        for end, token in enumerate(new):
            if token in (tokenizer.eos_token_id, tokenizer.pad_token_id):
                steps = end + (token == tokenizer.eos_token_id)
                break
        values = [v for v in logp[row, :steps].tolist() if math.isfinite(v)]
        text = through_answer_line(tokenizer.decode(new[:steps], skip_special_tokens=True))
        samples.append({"response": text, "mean_logprob": sum(values) / max(1, len(values))})
    return samples


def pick(samples: list[dict], row: dict, rank: Any) -> int:
    """The index of the sample with the highest rank + mean log-probability (first on ties)."""
    scores = [rank(s["response"], row) + s["mean_logprob"] for s in samples]
    return max(range(len(samples)), key=lambda i: (scores[i], -i))


def _accuracy(values: list[int]) -> dict:
    low, high = wilson_interval(sum(values), len(values))
    return {"accuracy": sum(values) / len(values), "ci_lower": low, "ci_upper": high}


def _paired(ours: dict[str, int], other: dict[str, float]) -> dict | None:
    """k's picks against another decoding or eval on the examples both scored."""
    test = compare(ours, other)
    if test is None:
        return None
    return {
        "difference": test.difference,
        "ci": [test.ci_lower, test.ci_upper],
        "p_value": test.p_value,
        "test": test.test,
        "n": test.n,
    }


def run(options: RerankOptions, backend: Any, out: str) -> dict:
    """Greedy and ranked-of-k accuracy per domain into `out` (summary.json, samples.jsonl)."""
    folder = own_folder(out)
    k_max = max(options.ks)
    summary: dict[str, dict] = {}
    lines = []
    selection_options = MetbenchOptions(
        domains=options.domains, limit=options.limit, seed=options.seed, prompt=options.prompt
    )
    for selection in plan(selection_options):
        spec = selection.domain
        style = prompt_style(selection_options, spec)
        scorer = spec.scorer
        prompts = [task_messages(e, spec, "text", style) for e in selection.examples]
        greedy = backend.generate(prompts)
        right: dict[str, list[int]] = {"greedy": []} | {f"k={k}": [] for k in options.ks}
        examples = tqdm(selection.examples, desc=f"{spec.name} samples", disable=None)
        for i, (example, prompt) in enumerate(zip(examples, prompts, strict=True)):
            row = base_row(example, spec, "text", style, None)
            answer_free = {k: v for k, v in row.items() if k != "target"}
            samples = sample(backend, prompt, k_max, options.temperature, options.seed + i)
            scored = [scorer.example_metrics(row, s["response"])["successes"] for s in samples]
            right["greedy"].append(scorer.example_metrics(row, greedy[i]["response"])["successes"])
            chosen = {}
            for k in options.ks:
                best = pick(samples[:k], answer_free, scorer.rank)
                right[f"k={k}"].append(scored[best])
                chosen[k] = best
            lines.append(
                {
                    "example_id": example["example_id"],
                    "domain": spec.name,
                    "greedy": greedy[i]["response"],
                    "samples": samples,
                    "successes": scored,
                    "chosen": chosen,
                }
            )
        task = {name: _accuracy(values) for name, values in right.items()}
        ids = [e["example_id"] for e in selection.examples]
        for k in options.ks:
            ours = dict(zip(ids, right[f"k={k}"], strict=True))
            greedy_right = dict(zip(ids, right["greedy"], strict=True))
            task[f"k={k}"]["against_greedy"] = _paired(ours, greedy_right)
            for evals in options.against:
                other = example_scores(Path(evals), f"{spec.name}/text")
                task[f"k={k}"].setdefault("against", {})[evals] = _paired(ours, other)
        task["n"] = len(selection.examples)
        summary[spec.name] = task
    with atomic_path(folder / "samples.jsonl") as tmp:
        tmp.write_text("".join(json.dumps(line) + "\n" for line in lines))
    write_json(folder / "summary.json", {"options": asdict(options), "results": summary})
    return summary


def _cell(test: dict | None) -> str:
    if not test:
        return "n/a"
    return (
        f"{test['difference']:+.3f} [{test['ci'][0]:+.3f}, {test['ci'][1]:+.3f}], "
        f"p={test['p_value']:.3g}"
    )


def table(summary: dict, against: list[str] = ()) -> str:
    """Markdown: accuracy [95% interval] per decoding, and each k against greedy and against
    each eval folder (paired, on the same examples)."""
    out = [
        "| domain | decoding | accuracy [95% CI] | against greedy (paired) |"
        + "".join(f" against {folder} |" for folder in against)
    ]
    out.append("|---|---|---|---|" + "---|" * len(against))
    for name, task in summary.items():
        for decoding, cell in task.items():
            if not isinstance(cell, dict):
                continue
            versus = cell.get("against", {})
            extra = "".join(
                f" {_cell(versus.get(f)) if 'against_greedy' in cell else ''} |" for f in against
            )
            greedy = _cell(cell["against_greedy"]) if "against_greedy" in cell else ""
            out.append(
                f"| {name} | {decoding} | {cell['accuracy']:.3f} "
                f"[{cell['ci_lower']:.3f}, {cell['ci_upper']:.3f}] | {greedy} |{extra}"
            )
    return "\n".join(out)
