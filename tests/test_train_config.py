from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from common.config import from_dict
from common.errors import ConfigError
from rewards.functions import RewardSpec
from train.config import TrainConfig, load_config
from train.main import main

SMOKE = Path(__file__).resolve().parent.parent / "configs" / "smoke.yaml"

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize(
    "path", sorted([*(ROOT / "configs").glob("*.yaml"), *(ROOT / "configs" / "gpu").glob("*.yaml")])
)
def test_shipped_configs_load(path):
    assert isinstance(load_config(path), TrainConfig)


BAD = [
    ("surprise: 1\n", "unknown key 'surprise'"),
    ("grpo: {stepz: 3}\n", "unknown key 'stepz'"),
    ("grpo: {steps: ten}\n", "grpo.steps must be an integer"),
    ("rewards: [{name: accuracy}]\n", "unknown reward 'accuracy'"),
    ("rewards: [{name: correctness, weight: 0}]\n", "every weight is 0"),
    (
        "grpo: {per_device_train_batch_size: 6, num_generations: 4}\n",
        "not divisible by num_generations 4",
    ),
    ("grpo: {num_generations: 1}\n", "num_generations must be"),
    ("curriculum: {levels: ['1..200']}\n", "action counts must lie"),
    ("curriculum: {raise_above: 0.2, lower_below: 0.5}\n", "lower_below < raise_above"),
    ("data: {tasks: [{domain: poker}]}\n", "unknown domain 'poker'"),
    ("data: {tasks: [{weight: 2}]}\n", "data.tasks[0]: domain is required"),
    ("data: {tasks: [{domain: shell, options: {n_shells: 12}}]}\n", "n_shells"),
    ("eval: {actions: [0]}\n", "eval.actions"),
    ("eval: {resume: true}\n", "eval: unknown key 'resume'"),  # the program's, not the config's
    ("eval: {data: {chess: x.jsonl}}\n", "chess is not among eval.domains (shell)"),
    ("lora: {target_modules: 7}\n", "lora.target_modules"),
    (
        "warm_start: {one_domain_batches: true, train_sampling_strategy: random}\n",
        "one_domain_batches needs the warm-start rows in order",
    ),
    ("warm_start: {stop_accuracy: 1.5}\n", "warm_start.stop_accuracy must be in (0, 1]"),
    ("warm_start: {stop_accuracy: {shell: 0}}\n", "warm_start.stop_accuracy.shell must be"),
    ("warm_start: {stop_accuracy: {chess: 0.5}}\n", "stop_accuracy.chess: not trained"),
    ("warm_start: {stop_accuracy: {}}\n", "name at least one domain"),
    ("warm_start: {stop_accuracy: {shell: high}}\n", "stop_accuracy.shell must be a number"),
    ("warm_start: {stop_on: lines}\n", "warm_start.stop_on"),
    ("data: {tasks: [{domain: shell, from_step: 5}]}\n", "at least one source needs from_step 0"),
    (
        "data: {tasks: [{domain: shell}, {domain: boxes, from_step: 5000}]}\n",
        "from_step 5000 is not before warm_start.steps",
    ),
    (
        "data: {tasks: [{domain: shell}, {domain: boxes, from_step: 5}]}\n"
        "warm_start: {train_sampling_strategy: random}\n",
        "from_step needs the warm-start rows in order",
    ),
    ("data: {seed: -1}\n", "data.seed must be an integer in 0..4294967295, got -1"),
    ("data: {seed: '3'}\n", "data.seed must be an integer, got '3'"),
    ("grpo: {seed: 4294967296}\n", "grpo.seed must be an integer in 0..4294967295"),
    ("grpo: {seed: true}\n", "grpo.seed must be an integer, got True"),
    ("model: {embedded: {seed: 1.5}}\n", "seed must be an integer, got 1.5"),
    ("eval: {seed: -2}\n", "eval.seed must be an integer in 0..4294967295"),
    ("grpo: [1, 2\n", "not valid YAML"),
    ("- just\n- a list\n", "must be a mapping"),
]


@pytest.mark.parametrize("text,message", BAD)
def test_bad_configs_fail_with_one_line(tmp_path, capsys, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["--config", str(path), "--output-dir", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("seed", ["-1", "4294967296", "x", "1.5"])
def test_a_bad_seed_flag_is_refused_before_anything_is_built(seed, tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as stop:
        main(["--config", str(SMOKE), "--seed", seed, "--output-dir", str(out)])
    assert stop.value.code == 2 and not out.exists()
    err = capsys.readouterr().err
    assert f"--seed: must be an integer in 0..4294967295, got '{seed}'" in err
    assert len(err.strip().splitlines()) == 1, err


def test_missing_config_file(tmp_path, capsys):
    assert main(["--config", str(tmp_path / "nope.yaml")]) == 2
    assert "config file not found" in capsys.readouterr().err


def test_missing_model_and_absent_lora_targets_fail_before_training(tmp_path, tiny_model, capsys):
    cases = [
        (f"model: {{name: {tmp_path / 'no-such-model'}}}\n", "not found"),
        (
            f"model: {{name: {tiny_model}}}\nlora: {{target_modules: [q_proj, c_attn]}}\n",
            "lora.target_modules ['c_attn'] not in the model",
        ),
    ]
    for text, message in cases:
        path = tmp_path / "c.yaml"
        path.write_text(text)
        assert main(["--config", str(path), "--output-dir", str(tmp_path / "out")]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], lines
        assert not (tmp_path / "out" / "checkpoint-1").exists()


def test_generation_batch_counts_every_process(monkeypatch):
    monkeypatch.setenv("WORLD_SIZE", "2")
    from common.config import from_dict

    with pytest.raises(ConfigError, match="x 2 process"):
        from_dict(TrainConfig, {"grpo": {"per_device_train_batch_size": 3, "num_generations": 4}})
    from_dict(TrainConfig, {"grpo": {"per_device_train_batch_size": 2, "num_generations": 4}})


def test_trl_and_peft_options_pass_through_with_checked_names():
    cfg = from_dict(
        TrainConfig,
        {
            "grpo": {"loss_type": "grpo", "epsilon_high": 0.28, "steps": 3},
            "warm_start": {"weight_decay": 0.01},
            "lora": {"r": 8, "use_rslora": True},
        },
    )
    assert cfg.grpo.options["loss_type"] == "grpo" and cfg.grpo.options["epsilon_high"] == 0.28
    assert cfg.warm_start.options["weight_decay"] == 0.01
    assert cfg.lora.options["use_rslora"] is True and cfg.lora.options["lora_alpha"] == 32
    with pytest.raises(ConfigError, match="did you mean 'loss_type'"):
        from_dict(TrainConfig, {"grpo": {"los_type": "grpo"}})
    with pytest.raises(ConfigError, match="finite"):
        from_dict(TrainConfig, {"grpo": {"learning_rate": float("inf")}})
    with pytest.raises(ConfigError, match="set by the project"):
        from_dict(TrainConfig, {"grpo": {"max_steps": 5}})
    with pytest.raises(ConfigError, match="must be an integer"):
        from_dict(TrainConfig, {"grpo": {"num_generations": "eight"}})


def test_held_out_examples_follow_per_domain_limits():
    from evals.metbench_run import held_out_fingerprints
    from train.data import TaskPool

    cfg = from_dict(
        TrainConfig,
        {
            "data": {"tasks": [{"domain": "shell", "options": {"actions": 6}}], "records": 3000},
            "eval": {"domains": ["shell"], "actions": [6], "limit": 500, "limits": {"shell": 800}},
        },
    )
    from evals.metbench_run import plan

    (selection,) = plan(cfg.eval.metbench_options())
    scored = {e["fingerprint"] for e in selection.examples}
    assert len(scored) == 800
    exclude = held_out_fingerprints(cfg.eval.metbench_options())
    assert scored <= exclude
    import random

    from data_gen.domain import get_domain
    from data_gen.tasks import ActionCounts

    pool = TaskPool(cfg.data, 6, exclude)
    rng, shell = random.Random(0), get_domain("shell")
    drawn = {shell.fingerprint(pool.task(rng, ActionCounts((6,))), 6) for _ in range(3000)}
    assert len(drawn) > 800 and not drawn & scored


@pytest.mark.parametrize(
    "section",
    [
        {"grpo": {"actions": 3.0}},
        {"warm_start": {"actions": 2.5}},
        {"curriculum": {"levels": [1.5]}},
    ],
)
def test_float_action_counts_are_one_line_errors(section):
    with pytest.raises(ConfigError, match="action counts"):
        from_dict(TrainConfig, section)


def test_seed_override_moves_every_training_seed_and_keeps_the_held_out_examples():
    from train.main import override

    cfg = override(load_config(ROOT / "configs" / "quickstart.yaml"), None, None, 1)
    assert cfg.data.seed == cfg.model.embedded.seed == cfg.grpo.options["seed"] == 1
    assert cfg.eval.seed == 0
    with pytest.raises(ConfigError, match="--max-steps"):
        override(cfg, None, 0, None)


def test_rewards_may_name_only_trained_domains():
    with pytest.raises(ConfigError, match=r"rewards\[correctness\]\.domains: 'chess'"):
        TrainConfig(rewards=[RewardSpec("correctness", 1.0, ["chess"])]).validate()


def test_catbench_questions_resolve_before_anything_trains(tmp_path, monkeypatch, capsys):
    """A named file that is missing is an error; `auto` with nothing to read skips CaT-Bench
    with one line saying how to enable it."""
    from evals.catbench_run import CatbenchOptions
    from train.main import catbench_source

    cfg = TrainConfig()
    assert catbench_source(cfg, True) is None and capsys.readouterr().err == ""
    cfg.eval.catbench = CatbenchOptions(questions=str(tmp_path / "missing.jsonl"))
    with pytest.raises(
        ConfigError, match=r"eval\.catbench\.questions: .*missing\.jsonl is not a file"
    ):
        catbench_source(cfg, True)
    monkeypatch.delenv("STATETRACK_CATBENCH", raising=False)
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    cfg.eval.catbench = CatbenchOptions(setting="A", subset=8)
    assert catbench_source(cfg, True) is None
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("CaT-Bench skipped: STATETRACK_CATBENCH is not set")
    assert "eval.catbench.questions" in line and "shared" not in line
    questions = tmp_path / "q.jsonl"
    questions.write_text("{}\n")
    monkeypatch.setenv("STATETRACK_CATBENCH", str(questions))
    resolved = catbench_source(cfg, True)
    assert resolved.questions == str(questions) and resolved.subset == 8
    assert cfg.eval.catbench.questions == "auto"  # the config itself is left as written


def test_a_named_missing_catbench_file_stops_the_run_in_one_line_writing_nothing(tmp_path):
    from conftest import run_main

    config = tmp_path / "c.yaml"
    config.write_text(
        yaml.safe_dump({"eval": {"catbench": {"questions": str(tmp_path / "gone.jsonl")}}})
    )
    out = tmp_path / "run"
    proc = run_main(main, "--config", str(config), "--output-dir", str(out))
    assert proc.returncode == 2
    (line,) = proc.stderr.strip().splitlines()
    assert (
        line.startswith("error: eval.catbench.questions: ") and "gone.jsonl is not a file" in line
    )
    assert not out.exists()


def test_stop_levels_per_domain_wait_for_every_named_domain():
    from train.stages import levels_reached

    right = {"shell": [True, False, False, False], "procedure": [True, True, True, False]}
    assert levels_reached({"": 0.5}, 0.5, right)  # a number: the mean over every check task
    assert not levels_reached({"shell": 0.5, "procedure": 0.5}, 0.5, right)  # shell is at 0.25
    assert levels_reached({"shell": 0.25, "procedure": 0.75}, 0.5, right)
    assert not levels_reached({"boxes": 0.1}, 0.5, right)  # no check task of boxes: not reached


def test_a_trace_stop_counts_a_check_task_only_when_its_trace_is_written_in_full():
    import random

    from data_gen.domain import get_domain
    from data_gen.tasks import ActionCounts
    from rewards.functions import rows_from_columns
    from train.config import DataSection, TaskSource
    from train.data import TaskPool
    from train.stages import check_right

    pool = TaskPool(DataSection(tasks=[TaskSource(domain="shell")], records=20), 3, set())
    task = pool.task(random.Random(0), ActionCounts.parse("3"))
    row = rows_from_columns(1, {k: [v] for k, v in pool.grpo_row(task).items()})[0]  # as the check
    oracle = get_domain("shell").write_trace(task)
    bare = oracle.splitlines()[-1]  # the right FINAL ANSWER line, no trace
    wrong_line = oracle.replace(oracle.splitlines()[0], "1. nothing here")
    wrong_answer = oracle.rsplit(":", 1)[0] + f": {int(task['target']) % 3 + 1}"
    assert [check_right(t, row, "answer") for t in (oracle, bare, wrong_line, wrong_answer)] == [
        True,
        True,
        True,
        False,
    ]
    assert [check_right(t, row, "trace") for t in (oracle, bare, wrong_line, wrong_answer)] == [
        True,
        False,
        False,
        False,
    ]


def test_warm_start_rows_keep_their_order_for_each_option_that_needs_it():
    from train.config import TaskSource

    cfg = TrainConfig()
    assert cfg.warm_start_order() is None
    cfg.data.tasks.append(TaskSource(domain="boxes", from_step=5))
    assert cfg.warm_start_order() == "data.tasks[].from_step"
    cfg.warm_start.one_domain_batches = True
    assert cfg.warm_start_order() == "warm_start.one_domain_batches"
    cfg.warm_start.first_steps = 10
    assert cfg.warm_start_order() == "warm_start.first_steps"


def _write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_config_extends_its_base_with_only_what_differs(tmp_path):
    """Mappings merge key by key, lists and values replace, a base may have a base (relative
    to the file that names it), and `shell-only.yaml` is the quickstart with its differences."""
    (tmp_path / "sub").mkdir()
    _write(
        tmp_path / "root.yaml",
        {"grpo": {"steps": 7, "learning_rate": 0.01}, "data": {"tasks": [{"domain": "chess"}]}},
    )
    _write(tmp_path / "sub" / "mid.yaml", {"base": "../root.yaml", "grpo": {"steps": 9}})
    leaf = _write(
        tmp_path / "sub" / "leaf.yaml",
        {"base": "mid.yaml", "data": {"tasks": [{"domain": "shell"}]}, "eval": {"limit": 3}},
    )
    cfg = load_config(leaf)
    assert (cfg.grpo.steps, cfg.grpo.options["learning_rate"]) == (9, 0.01)
    assert [t.domain for t in cfg.data.tasks] == ["shell"] and cfg.eval.limit == 3
    quick, alone = (
        load_config(ROOT / "configs" / f"{n}.yaml") for n in ("quickstart", "shell-only")
    )
    assert alone.warm_start == quick.warm_start and alone.grpo == quick.grpo
    assert alone.eval.sweep == [] and alone.eval.catbench is None and quick.eval.sweep == [5, 20]


@pytest.mark.parametrize(
    ("base", "message"),
    [
        ("gone.yaml", "config file not found: .*gone.yaml"),
        (3, "base must be the path of another YAML config"),
        ("leaf.yaml", r"base configs form a cycle \(leaf.yaml -> leaf.yaml\)"),
    ],
)
def test_a_bad_base_is_one_line(tmp_path, capsys, base, message):
    leaf = _write(tmp_path / "leaf.yaml", {"base": base})
    with pytest.raises(ConfigError, match=message):
        load_config(leaf)
    assert main(["--config", str(leaf)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("error: ")


def test_set_overrides_a_key_with_the_files_checks(tmp_path, capsys):
    path = ROOT / "configs" / "quickstart.yaml"
    cfg = load_config(
        path,
        [
            "grpo.steps=5",
            "grpo.loss_type=grpo",
            "data.tasks=[{domain: boxes}]",
            "eval.catbench=null",
        ],
    )
    assert cfg.grpo.steps == 5 and cfg.grpo.options["loss_type"] == "grpo"
    assert [t.domain for t in cfg.data.tasks] == ["boxes"] and cfg.eval.catbench is None
    assert load_config(path).grpo.steps == 60  # the file itself is unchanged
    bad = [
        ("grpo.los_type=dapo", "unknown key 'los_type' (did you mean 'loss_type'?)"),
        ("grop.steps=3", "unknown key 'grop' (did you mean 'grpo'?)"),
        ("grpo.steps=ten", "grpo.steps must be an integer, got 'ten'"),
        ("grpo.steps", "expected KEY=VALUE"),
        ("model.name.x=1", "model.name is not a section"),
        ("grpo.steps=[1", "is not a YAML value"),
    ]
    for item, message in bad:
        assert main(["--config", str(path), "--set", item]) == 2, item
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert message in line, (item, line)


@pytest.mark.parametrize(
    ("sets", "message"),
    [
        (["warm_start.phases=[{steps: 2000, actions: '1..10'}]"], "more than steps 1400"),
        (["warm_start.phases=[{steps: 0, actions: '1..10'}]"], r"phases\[\]\.steps"),
        (["warm_start.phases=[{steps: 10, actions: 'ten'}]"], "action counts 'ten'"),
        (["warm_start.phases=[{steps: 10}]"], "actions is required"),
    ],
)
def test_a_bad_warm_start_phase_is_a_one_line_config_error(sets, message):
    with pytest.raises(ConfigError, match=message):
        load_config(ROOT / "configs" / "quickstart.yaml", sets)


def test_an_option_added_since_a_run_was_stored_is_no_change_at_its_default():
    from dataclasses import asdict

    from common.config import config_changes

    defaults = asdict(TrainConfig())
    current = asdict(load_config(ROOT / "configs" / "quickstart.yaml"))
    stored = json.loads(json.dumps(current))
    del stored["model"]["embedded"]["rotary_fraction"]  # a run stored before the option existed
    assert config_changes(stored, current) == ["model"]
    assert config_changes(stored, current, defaults=defaults) == []
    current["model"]["embedded"]["rotary_fraction"] = 0.5
    assert config_changes(stored, current, defaults=defaults) == ["model"]
