"""The lm-evaluation-harness tasks score what `evals metbench run` / `catbench run` score."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from common.errors import ConfigError
from data_gen.domain import domains, get_domain
from data_gen.records import read_records
from evals import lm_harness
from evals.cli import main
from evals.metbench_run import MetbenchOptions, plan, summarize_task
from rewards.metbench import through_answer_line

LIMIT = 6
TOKENS = 24


def _lm_eval_installed() -> None:
    pytest.importorskip("lm_eval", reason="lm-eval is not installed (pip install -e '.[lm-eval]')")


def _lm_eval(args: list[str], out: Path) -> dict:
    """`lm_eval ARGS` offline in a subprocess (as a user runs it); its results by task."""
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", TOKENIZERS_PARALLELISM="0")
    proc = subprocess.run(
        [sys.executable, "-m", "lm_eval", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    (results_file,) = out.rglob("results_*.json")
    return json.loads(results_file.read_text())["results"]


@pytest.fixture(scope="module")
def task_folder(tmp_path_factory, catbench_dir) -> Path:
    out = tmp_path_factory.mktemp("lm") / "tasks"
    questions = catbench_dir / "catbench_test_real_2840.jsonl"
    assert main(["lm-eval-tasks", "--out", str(out), "--questions", str(questions)]) == 0
    return out


def test_the_folder_holds_a_task_per_domain_and_catbench(task_folder, capsys):
    names = sorted(p.stem for p in task_folder.glob("*.yaml"))
    images = [f"statetrack_{d}_image" for d, spec in domains().items() if spec.takes("images")]
    assert {"statetrack_shell_image", "statetrack_chess_image"} <= set(images)
    assert names == sorted([*(f"statetrack_{d}" for d in [*domains(), "catbench"]), *images])
    assert "doc_to_image" in (task_folder / "statetrack_shell_image.yaml").read_text()
    text = (task_folder / "statetrack_chess.yaml").read_text()
    assert 'dataset_kwargs: {"domain": "chess"}' in text
    assert "!function evals.lm_harness.accuracy" in text
    assert "!function evals.lm_harness.exact_match" in text  # the scorer's extras
    text = (task_folder / "statetrack_plan.yaml").read_text()
    for metric in ("executable_rate", "plan_goal", "plan_executability"):
        assert f"!function evals.lm_harness.{metric}\n    higher_is_better: true" in text
    assert "evals.lm_harness.mean_inserted\n    higher_is_better: false" in text


def test_oracle_answers_score_one_by_the_domain_summary():
    """The aggregates are the official summary's keys over the task's rows: oracle traces
    score 1.0, and a corrupted answer for one example lowers it by that example's share."""
    for name in ("shell", "boxes", "minecraft", "procedure", "chess", "plan"):
        spec = get_domain(name)
        docs = list(lm_harness.metbench_dataset(name, limit=4, prompt="training")["test"])
        (selection,) = plan(MetbenchOptions(domains=[name], limit=4))
        rows = []
        for doc, example in zip(docs, selection.examples, strict=True):
            assert doc["example_id"] == example["example_id"]
            answered = lm_harness.metbench_results(doc, [spec.write_trace(example)])
            rows.append(answered["accuracy"])
        assert lm_harness.accuracy(rows) == 1.0, name
        for reward, _ in spec.scorer.rewards:  # each mean is the reward's, 1 for the oracle
            assert getattr(lm_harness, reward)(rows) == 1.0, (name, reward)
        rows[0] = dict(rows[0], response="FINAL ANSWER: ?")
        expected = summarize_task(rows, spec)
        assert lm_harness.accuracy(rows) == expected["accuracy"] < 1.0, name
        assert lm_harness.accuracy_ci_lower(rows) == expected["accuracy_ci_lower"]


def test_lm_eval_equals_the_runners_on_every_domain(
    tiny_model, task_folder, catbench_dir, tmp_path
):
    """`lm_eval --model hf` with the shipped tasks: the same responses, example by example,
    and the same figures to the last digit as `evals metbench run` and `catbench run`."""
    _lm_eval_installed()
    names = list(domains())
    out = tmp_path / "lm"
    tasks = ",".join(f"statetrack_{n}" for n in [*names, "catbench"])
    lm_args = [
        *("--model", "hf", "--model_args", f"pretrained={tiny_model},dtype=float32"),
        *("--device", "cpu", "--include_path", str(task_folder), "--tasks", tasks),
        *("--batch_size", "1", "--metadata", json.dumps({"limit": LIMIT, "prompt": "training"})),
        *("--gen_kwargs", f"max_gen_toks={TOKENS}", "--output_path", str(out), "--log_samples"),
    ]
    results = _lm_eval(lm_args, out)

    run = tmp_path / "run"
    common = ["--model", str(tiny_model), "--max-tokens", str(TOKENS), "--batch-size", "1"]
    met = ["--domains", *names, "--limit", str(LIMIT), "--prompt", "training"]
    assert main(["metbench", "run", *common, *met, "--output", str(run)]) in (0, 1)
    summary = json.loads((run / "summary.json").read_text())
    questions = str(catbench_dir / "catbench_test_real_2840.jsonl")
    cat = tmp_path / "cat"
    asked = ["--questions", questions, "--setting", "A", "--limit", str(LIMIT)]
    assert main(["catbench", "run", *common, *asked, "--output", str(cat)]) in (0, 1)
    cat_summary = json.loads((cat / "summary.json").read_text())

    for name in names:
        key = f"{name}/text"
        for metric in lm_harness.task_metrics(get_domain(name)):
            if metric in summary[key]:  # the official metrics and the scorer's extras
                got = results[f"statetrack_{name}"][f"{metric},none"]
                assert got == summary[key][metric], (key, metric)
        rows = {r["example_id"]: r for r in read_records(run / f"{name}-text.jsonl")}
        (samples,) = out.rglob(f"samples_statetrack_{name}_*.jsonl")
        answered = list(read_records(samples))
        assert len(answered) == len(rows) == LIMIT
        for sample in answered:
            row = rows[sample["doc"]["example_id"]]
            assert through_answer_line(sample["resps"][0][0]) == row["response"]
    for metric in lm_harness.CATBENCH_METRICS:
        got = results["statetrack_catbench"][f"{metric},none"]
        assert got == cat_summary["catbench/A"][metric], metric


def test_lm_eval_on_a_vlm_equals_the_runner_on_image_actions(tiny_vlm, tmp_path):
    """`lm_eval --model hf-multimodal` on the image tasks, through `evals lm-eval` in this
    process: the same responses and figures as `evals metbench run --modalities image` on the
    same examples."""
    _lm_eval_installed()
    names = [d for d, spec in domains().items() if spec.takes("images")]
    out = tmp_path / "lm"
    lm_args = [
        *("--model", "hf-multimodal", "--model_args", f"pretrained={tiny_vlm},dtype=float32"),
        *("--device", "cpu", "--batch_size", "1"),
        *("--tasks", ",".join(f"statetrack_{n}_image" for n in names)),
        *("--metadata", json.dumps({"limit": LIMIT, "prompt": "training", "actions": 3})),
        *("--gen_kwargs", f"max_gen_toks={TOKENS}", "--output_path", str(out), "--log_samples"),
    ]
    assert main(["lm-eval", "--out", str(tmp_path / "tasks"), *lm_args]) == 0
    (results_file,) = out.rglob("results_*.json")
    results = json.loads(results_file.read_text())["results"]
    run = tmp_path / "run"
    met = ["--model", str(tiny_vlm), "--max-tokens", str(TOKENS), "--batch-size", "1"]
    met += ["--domains", *names, "--modalities", "image", "--actions", "3"]
    met += ["--limit", str(LIMIT), "--prompt", "training", "--output", str(run)]
    assert main(["metbench", "run", *met]) in (0, 1)
    summary = json.loads((run / "summary.json").read_text())
    for name in names:
        for metric in lm_harness.METBENCH_METRICS:
            got = results[f"statetrack_{name}_image"][f"{metric},none"]
            assert got == summary[f"{name}/image"][metric], (name, metric)
        rows = {r["example_id"]: r for r in read_records(run / f"{name}-image.jsonl")}
        (samples,) = out.rglob(f"samples_statetrack_{name}_image_*.jsonl")
        for sample in read_records(samples):
            row = rows[sample["doc"]["example_id"]]
            assert through_answer_line(sample["resps"][0][0]) == row["response"]


def test_lm_eval_errors_are_one_line(tiny_model, tmp_path, capsys):
    _lm_eval_installed()
    base = ["lm-eval", "--out", str(tmp_path / "t"), "--model", "hf"]
    base += ["--model_args", f"pretrained={tiny_model}"]
    argv = list(sys.argv)
    assert main([*base, "--tasks", "statetrack_shel"]) == 2
    assert sys.argv == argv  # lm_eval's argv is set for its own CLI and put back
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("error: lm_eval: Tasks not found: statetrack_shel; the statetrack")
    assert main([*base, "--tasks", "statetrack_shell", "--metadata", '{"limit": 0}']) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err == (
        "error: statetrack_shell, from lm_eval's --metadata: --limit must lie in 1..1,000,000, "
        "got 0"
    )
    # an image task on a text model: lm-eval's own refusal, in one line, no traceback
    assert main([*base, "--tasks", "statetrack_shell_image", "--limit", "2"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("error: lm_eval: Attempted to run tasks")
    # every other command still refuses arguments it does not know
    with pytest.raises(SystemExit) as stop:
        main(["report", "x", "--bogus"])
    assert stop.value.code == 2
    assert "unrecognized arguments: --bogus" in capsys.readouterr().err


BAD_METADATA = {
    '{"limit": "2"}': "limit must be an integer, got '2'",
    '{"limit": 2.7}': "limit must be an integer, got 2.7",
    '{"actions": 2.5}': "actions must be an integer, got 2.5",
    '{"seed": "x"}': "seed must be an integer, got 'x'",
    '{"seed": null}': "seed must be an integer, got None",
    '{"seed": 1.5}': "seed must be an integer, got 1.5",
    '{"seed": true}': "seed must be an integer, got True",
    '{"seed": -1}': "seed must be an integer in 0..4294967295, got -1",
    '{"seed": 4294967296}': "seed must be an integer in 0..4294967295, got 4294967296",
    '{"domain": "chess"}': "'domain' is each task's own; choose tasks with --tasks",
    '{"limt": 2}': "unknown key 'limt' (did you mean 'limit'?)",
    '{"limit": 2': "--metadata: not JSON",
    "[1, 2]": "--metadata must be a JSON object, got list",
}


@pytest.mark.parametrize("metadata", sorted(BAD_METADATA))
def test_bad_metadata_is_one_line_before_lm_eval_starts(metadata, tmp_path, capsys, monkeypatch):
    import lm_eval.__main__

    monkeypatch.setattr(lm_eval.__main__, "cli_evaluate", lambda: pytest.fail("lm_eval ran"))
    argv = ["lm-eval", "--out", str(tmp_path / "t"), "--model", "hf", "--tasks", "statetrack_shell"]
    assert main([*argv, "--metadata", metadata]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and BAD_METADATA[metadata] in err, err


# the cases that reach a task function when lm_eval is called directly (it parses --metadata
# itself, and its mapping holds the model's arguments too, so unknown keys are its own)
DIRECT = [k for k in sorted(BAD_METADATA) if k.startswith('{"') and k.endswith("}")]
DIRECT = [k for k in DIRECT if not ("domain" in k or "limt" in k)]


@pytest.mark.parametrize("metadata", DIRECT)
def test_the_task_functions_check_their_metadata_as_the_wrapper_does(metadata):
    from evals.lm_harness import metbench_dataset

    with pytest.raises(ConfigError) as info:
        metbench_dataset("shell", **json.loads(metadata), pretrained="some/model", version=1)
    message = str(info.value)
    assert message.startswith("statetrack_shell, from lm_eval's --metadata: ")
    assert BAD_METADATA[metadata] in message


def test_lm_eval_without_tasks_is_one_line(tmp_path, capsys):
    assert main(["lm-eval", "--out", str(tmp_path / "t"), "--model", "hf"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: lm_eval needs --tasks")
