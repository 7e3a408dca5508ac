"""`accelerate launch -m train --config configs/quickstart.yaml`: the main job.

parse config -> base model -> held-out selection -> base eval -> warm start (SFT) -> GRPO with
LoRA, evaluating every checkpoint -> final adapter, eval and report. `--resume` continues a
killed run from its last checkpoint (optimizer, curriculum and finished evals included).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import sys
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

from common.checkpoints import checkpoint_step, checkpoints
from common.cli import OneLineParser
from common.config import Seed, check_range, coerce, config_changes, seed_option
from common.errors import ConfigError, DataError
from common.files import (
    COMPLETE,
    atomic_path,
    check_owned,
    own_folder,
    read_json_object,
    write_json,
)
from evals.catbench_run import CatbenchOptions
from evals.rundir import CONTROL_DIR
from evals.summaries import load_summary
from train.config import BASE_DIR, EMBEDDED, MAX_STEPS, TrainConfig, load_config


def _eval_done(out: Path, name: str) -> bool:
    """Every task of the eval was scored (its `.complete` marker) and none is incomplete."""
    path = out / "evals" / name / "summary.json"
    if not path.exists() or not (path.parent / COMPLETE).exists():
        return False
    return all(s.get("status") == "complete" for s in load_summary(path).values())


def check_run_dir(out: Path, cfg: TrainConfig, resume: bool, control: str | None = None) -> None:
    check_owned(out)  # a folder of the user's is never written into
    stored = out / "config.json"
    if control is not None and (out / CONTROL_DIR / "config.json").exists() and not resume:
        raise ConfigError(f"{out} already holds the {control} control; use --resume")
    if stored.exists():
        if not resume and control is None:
            raise ConfigError(f"{out} already holds a run; use --resume or another --output-dir")
        # where the folder is is not part of the run: a copied or moved run folder resumes
        may_change = ["grpo.steps", "output_dir"]
        changed = config_changes(
            read_json_object(stored), asdict(cfg), may_change, asdict(TrainConfig())
        )
        if changed:
            raise ConfigError(
                f"--resume with a changed config ({', '.join(changed)}); only "
                "grpo.steps (--max-steps) may change"
            )
    elif resume and control is None:
        raise ConfigError(f"no run to resume in {out}")
    saved = checkpoints(out / CONTROL_DIR if control else out)
    last = checkpoint_step(saved[-1]) if resume and saved else 0
    if last > cfg.grpo.steps:
        raise ConfigError(
            f"grpo.steps (--max-steps) {cfg.grpo.steps} is below the last saved step, "
            f"{saved[-1]}; resume with --max-steps {last} or more"
        )


def catbench_source(cfg: TrainConfig, is_main: bool) -> CatbenchOptions | None:
    """The CaT-Bench part of every eval with its question source resolved (a named file that
    is missing is an error, before anything trains), or None: not configured, or `auto`
    found no questions, which one line says."""
    from evals.catbench_run import NOT_FOUND, how_to_enable, resolve_questions

    options = cfg.eval.catbench
    if options is None:
        return None
    source = resolve_questions(options.questions, "eval.catbench.questions")
    if source is None:
        if is_main:
            print(
                f"CaT-Bench skipped: {NOT_FOUND}; to score it, "
                f"{how_to_enable('eval.catbench.questions')}",
                file=sys.stderr,
                flush=True,
            )
        return None
    return dataclasses.replace(options, questions=source)


def check_writable(out: Path) -> None:
    """The output folder (or its nearest existing parent) must be writable."""
    folder = out
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"output folder {out} is not writable ({folder})")


def prepare_base_model(cfg: TrainConfig, out: Path, is_main: bool) -> str:
    """The embedded default is built into DIR/base-model (its skills base from the store,
    see train.base_store); any other name must resolve (GGUF names to their cached
    conversion, see evals.models)."""
    from transformers import AutoConfig

    from evals.models import is_vision_config, resolve_model

    if cfg.model.name == EMBEDDED:
        path = out / BASE_DIR
        if is_main and not (path / COMPLETE).exists():
            from train.base_store import base_domains, build_base

            shutil.rmtree(path, ignore_errors=True)  # a build older runs left unfinished
            with atomic_path(path, directory=True) as tmp:
                build_base(cfg.model.embedded, base_domains(cfg), tmp)
                (tmp / COMPLETE).touch()
        return str(path)
    name = resolve_model(cfg.model.name)
    try:
        config = AutoConfig.from_pretrained(name, revision=cfg.model.revision)
    except (OSError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"model {cfg.model.name!r} not found: {first}") from None
    if not is_vision_config(config):
        for where in ("data", "eval"):
            if "image" in getattr(cfg, where).modalities:
                raise ConfigError(
                    f"{where}.modalities: {cfg.model.name} is a text model; image actions need "
                    "a vision-language model"
                )
    return name


def check_lora_targets(cfg: TrainConfig, model_path: str) -> None:
    """LoRA target modules must exist in the model (checked on a meta-device copy)."""
    targets = cfg.lora.options["target_modules"]
    if targets == "all-linear":
        return
    import torch
    from transformers import AutoConfig, AutoModelForCausalLM, AutoModelForImageTextToText

    from evals.models import is_vision_config

    config = AutoConfig.from_pretrained(model_path)
    auto = AutoModelForImageTextToText if is_vision_config(config) else AutoModelForCausalLM
    with torch.device("meta"):
        model = auto.from_config(config)
    linear = {n.split(".")[-1] for n, m in model.named_modules() if isinstance(m, torch.nn.Linear)}
    missing = [t for t in targets if t not in linear]
    if missing:
        raise ConfigError(
            f"lora.target_modules {missing} not in the model (its linear layers: "
            f"{', '.join(sorted(linear))})"
        )


def _evaluate_pending(cfg: TrainConfig, folder: Path, policy: str, device: str) -> None:
    """Evaluate the checkpoints in `folder` that a killed run saved but did not evaluate."""
    from train.hooks import evaluate

    for ckpt in checkpoints(folder):
        if (ckpt / "adapter_config.json").exists() and not _eval_done(folder, ckpt.name):
            evaluate(cfg, folder, ckpt.name, policy, str(ckpt), device)


def _finish(cfg: TrainConfig, folder: Path, last_step: int, policy: str, device: str) -> None:
    """evals/final: the last checkpoint's eval when it is the final adapter, else its own."""
    from train.hooks import evaluate

    saved = folder / f"checkpoint-{last_step}"
    if _eval_done(folder, saved.name):
        final = folder / "evals" / "final"
        shutil.rmtree(final, ignore_errors=True)  # copied before: the copy is made again
        with atomic_path(final, directory=True) as tmp:
            shutil.copytree(folder / "evals" / saved.name, tmp, dirs_exist_ok=True)
    elif not _eval_done(folder, "final"):
        evaluate(cfg, folder, "final", policy, str(folder / "final"), device)


def run(cfg: TrainConfig, resume: bool = False, control: str | None = None) -> int:
    import torch
    from accelerate import PartialState
    from transformers import AutoConfig

    from evals.precision import choose, hidden_size
    from train import stages
    from train.compute import ledger
    from train.hooks import evaluate

    state = PartialState()
    out = Path(cfg.output_dir)
    check_run_dir(out, cfg, resume, control)
    check_writable(out)
    from data_gen.domain import reward_table, scorer_for
    from rewards.functions import build_rewards

    # unknown names and all-zero weights fail here
    build_rewards(cfg.rewards, scorer_for, reward_table())
    catbench = catbench_source(cfg, state.is_main_process)
    if state.is_main_process:
        own_folder(out)
    base = prepare_base_model(cfg, out, state.is_main_process)
    state.wait_for_everyone()
    check_lora_targets(cfg, base)
    if state.is_main_process and not (out / "config.json").exists():
        write_json(out / "config.json", asdict(cfg))
    # the run's config keeps the sources as written (`auto`); the stages read what they mean
    cfg.eval.catbench = catbench
    device = "cuda" if torch.cuda.is_available() else "cpu"
    width = hidden_size(AutoConfig.from_pretrained(base, revision=cfg.model.revision))
    precision = choose(cfg.model.dtype, device, width)
    cfg.model.dtype = precision.dtype
    if state.is_main_process:
        print(f"precision: {precision.dtype} ({precision.why})", flush=True)
    pool = stages.task_pool(cfg, stages.has_chat_template(base))

    if cfg.eval.on_start and state.is_main_process and not _eval_done(out, "base"):
        evaluate(cfg, out, "base", base, device=device)
    state.wait_for_everyone()

    ledger(out)  # training seconds count from here (evals and checks are left out)
    policy = base
    if cfg.warm_start.enabled:
        policy = stages.warm_start(cfg, base, pool, out, resume)
        if state.is_main_process and not _eval_done(out, "warm-start"):
            evaluate(cfg, out, "warm-start", policy, device=device)
        state.wait_for_everyone()

    folder = out / CONTROL_DIR if control else out
    if state.is_main_process:  # evals a killed run did not finish
        _evaluate_pending(cfg, folder, policy, device)
    state.wait_for_everyone()

    if control:
        if state.is_main_process:
            own_folder(folder)
            write_json(folder / "config.json", {"control": control})
        ledger(folder)  # the control's seconds, from the run's warm-start point
        last_step = stages.sft_control(cfg, policy, pool, out, resume, device)
    else:
        last_step = stages.grpo(cfg, policy, pool, out, resume, device)
    if state.is_main_process:
        if control:  # the control saves no final adapter: its last checkpoint stands for it
            _evaluate_pending(cfg, folder, policy, device)
        _finish(cfg, folder, last_step, policy, device)
        from evals.model_card import write_model_card
        from evals.report import write_report

        report = write_report([str(out)])
        write_model_card(out, cfg.model.name, base, report)
        print(f"report: {report}", flush=True)
    state.wait_for_everyone()
    return 0


def override(
    cfg: TrainConfig,
    output_dir: str | None,
    max_steps: int | None,
    seed: int | None,
    modalities: list[str] | None = None,
) -> TrainConfig:
    """The command-line overrides of a loaded config."""
    if output_dir:
        cfg.output_dir = output_dir
    if max_steps is not None:
        check_range("--max-steps", max_steps, 1, MAX_STEPS)
        cfg.grpo.steps = max_steps
    if seed is not None:  # every training seed; the held-out examples (eval.seed) stay
        coerce(seed, Seed, "--seed")
        cfg.data.seed = cfg.model.embedded.seed = seed
        cfg.grpo.trl["seed"] = seed
    if modalities is not None:
        cfg.data.modalities = list(modalities)
        cfg.data.validate()
        cfg.validate()
    return cfg


def main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m train", description=__doc__)
    parser.add_argument("--config", required=True, help="a YAML file under configs/")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one config key (dotted, e.g. grpo.steps=20; the value is YAML); "
        "repeatable, checked like the file",
    )
    parser.add_argument("--output-dir", default=None, help="overrides output_dir")
    parser.add_argument("--max-steps", type=int, default=None, help="overrides grpo.steps")
    parser.add_argument(
        "--seed",
        type=seed_option,
        default=None,
        help="overrides the training seeds (data.seed, grpo.seed, model.embedded.seed); the "
        "held-out examples (eval.seed) stay the same",
    )
    parser.add_argument(
        "--modalities",
        nargs="+",
        choices=["text", "image"],
        default=None,
        help="overrides data.modalities: the same recipe trained on text, images or both "
        "(the transfer matrix)",
    )
    parser.add_argument("--resume", action="store_true", help="continue a killed run")
    parser.add_argument(
        "--control",
        choices=["sft"],
        default=None,
        help="instead of GRPO, the compute-matched SFT control from the same warm start "
        "(into DIR/sft-control)",
    )
    args = parser.parse_args(argv)
    try:
        cfg = override(
            load_config(args.config, args.set),
            args.output_dir,
            args.max_steps,
            args.seed,
            args.modalities,
        )
        return run(cfg, args.resume, args.control)
    except (ConfigError, DataError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            "interrupted: rerun with --resume to continue from the last checkpoint", file=sys.stderr
        )
        return 130
