"""A domain that lives outside this repository, registered through the entry-point group."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

PLUGIN = '''
import random
from dataclasses import dataclass, field

from data_gen.domain import ActionDomain
from rewards.scorers import choice_scorer


@dataclass
class CounterConfig:
    actions: int = field(default=20, metadata={"help": "steps per record"})


class CounterDomain(ActionDomain):
    """A counter on a dial of 5 positions, moved by `add k` actions."""

    name = "counter"
    config_cls = CounterConfig
    scorer = choice_scorer(lambda row: 5)
    record_actions = 20

    def generate(self, config, split, seed, n, start=0):
        for idx in range(start, start + n):
            rng = random.Random(f"counter/{split}/{seed}/{idx}")
            state = rng.randint(1, 5)
            states, actions = [state], []
            for _ in range(config.actions):
                k = rng.randint(1, 4)
                state = (state - 1 + k) % 5 + 1
                actions.append(f"add {k}")
                states.append(state)
            yield {"example_id": f"counter-{split}-{idx:06d}", "initial_state": states[0],
                   "actions": actions, "states": states, "final_state": state}

    def instructions(self, example):
        return "A dial shows 1 to 5; each action turns it forward by k positions.\\n"

    def question(self, example, style):
        return "Where is the dial now? Start the next message with FINAL ANSWER:"

    def write_trace(self, task):
        return f"FINAL ANSWER: {task['target']}"


DOMAIN = CounterDomain()
'''


def _install(tmp_path):
    tmp_path.mkdir()
    (tmp_path / "counter_domain.py").write_text(PLUGIN)
    info = tmp_path / "counter_domain-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: counter-domain\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[statetrack.domains]\ncounter = counter_domain:DOMAIN\n"
    )
    return dict(os.environ, PYTHONPATH=str(tmp_path))


def _run(env, *argv):
    return subprocess.run(
        [sys.executable, *argv], capture_output=True, text=True, env=env, timeout=300
    )


def test_plugin_domain_generates_scores_and_runs_the_benchmark(tmp_path, tiny_model):
    env = _install(tmp_path / "site")
    out = tmp_path / "counter.jsonl"
    proc = _run(env, "-m", "data_gen", "counter", "--split", "test", "--n", "5", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    check = textwrap.dedent(
        f"""
        import json
        from data_gen.domain import get_domain, scorer_for
        from rewards.functions import reward_func
        spec = get_domain("counter")
        tasks = [spec.cut(json.loads(line), 3) for line in open({str(out)!r})]
        columns = {{"domain": ["counter"] * 5, "target": [str(t["target"]) for t in tasks]}}
        oracle = [spec.write_trace(t) for t in tasks]
        print(json.dumps(reward_func("correctness", scorer_for)(None, oracle, **columns)))
        """
    )
    proc = _run(env, "-c", check)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == [1.0] * 5
    run = tmp_path / "run"
    argv = ["-m", "evals", "metbench", "run", "--model", str(tiny_model), "--domains", "counter"]
    argv += ["--actions", "3", "--limit", "2", "--max-tokens", "8", "--output", str(run)]
    proc = _run(env, *argv)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((run / "summary.json").read_text())["counter/text"]
    assert summary["count"] == 2 and summary["status"] == "complete"
    rows = [json.loads(line) for line in (run / "counter-text.jsonl").read_text().splitlines()]
    assert [r["domain"] for r in rows] == ["counter", "counter"]


def test_without_the_plugin_the_domain_is_unknown(tmp_path):
    proc = _run(dict(os.environ), "-m", "data_gen", "counter", "--split", "test", "--n", "1")
    assert proc.returncode == 2 and "invalid choice: 'counter'" in proc.stderr
