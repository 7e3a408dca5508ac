"""Tokens of each domain's training prompt and oracle trace, in a model's tokenizer.

A trace a small model must write costs generation steps in every eval and GRPO rollout, and
its completion budget (`grpo.max_completion_length`, `eval.max_tokens`) must hold it. Prints,
per domain at a number of actions, the mean and largest count over held-out tasks of the
prompt (under the model's chat template, as the trainer and the evals send it) and of the
trace. Run: python benchmarks/trace_tokens.py [--model smollm2-135m-instruct] [--actions 10]
"""

from __future__ import annotations

import argparse
import statistics

from data_gen.domain import domains, task_messages
from data_gen.tasks import select_examples
from evals.backends import chat_text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", default="smollm2-135m-instruct")
    parser.add_argument("--actions", type=int, default=10)
    parser.add_argument("--n", type=int, default=100, help="tasks per domain")
    parser.add_argument("--domains", nargs="+", default=None, help="default: every domain")
    args = parser.parse_args()

    from transformers import AutoTokenizer

    from evals.models import resolve_model

    tok = AutoTokenizer.from_pretrained(resolve_model(args.model))
    print(f"{args.model}: tokens per task ({args.n} held-out tasks, {args.actions} actions)")
    print(f"{'domain':<10} {'prompt mean':>11} {'max':>5} {'trace mean':>11} {'max':>5}")
    for name in args.domains or list(domains()):
        spec = domains()[name]
        actions = args.actions if spec.has_actions else None
        records = spec.generate(spec.config(), "test", 0, args.n * 4)
        tasks = select_examples(records, spec, args.n, actions)
        prompts, traces = [], []
        for task in tasks:
            prompt = chat_text(tok, task_messages(task, spec, "text", "training"))
            prompts.append(len(tok(prompt)["input_ids"]))
            traces.append(len(tok(spec.write_trace(task))["input_ids"]))
        print(
            f"{name:<10} {statistics.mean(prompts):>11.1f} {max(prompts):>5} "
            f"{statistics.mean(traces):>11.1f} {max(traces):>5}"
        )


if __name__ == "__main__":
    main()
