"""The training-run part of the report: held-out accuracy per domain against the training step
for GRPO and the compute-matched SFT control (95% bands), mean reward against the step, the
verdicts (does GRPO's last checkpoint beat the warm start, the control and the no-tracking
answer, by a paired test on the same examples), and sample completions at the first and last
checkpoint."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

from common.checkpoints import checkpoints
from common.errors import DataError
from common.files import read_json_object
from evals.paired import (
    cell,
    compare,
    compare_baseline,
    compare_evals,
    example_scores,
    rows_file,
)
from evals.rundir import CONTROL_DIR, RunDir, compute_points
from evals.summaries import KEY, bounds, collect, fmt_ci, markdown_table

_STEP = re.compile(r"checkpoint-(\d+)")


def eval_folders(folder: Path) -> list[tuple[int, Path]]:
    """(step, eval folder) of every scored eval: the warm start (or base) at step 0, then
    every checkpoint."""
    evals = folder / "evals"
    if not evals.is_dir():
        return []
    scored = [p for p in evals.iterdir() if (p / "summary.json").exists()]
    named = {p.name: p for p in scored}
    start = named.get("warm-start") or named.get("base")
    steps = {int(m[1]): p for p in scored if (m := _STEP.fullmatch(p.name))}
    return ([(0, start)] if start else []) + sorted(steps.items())


def summaries(folder: Path) -> dict:
    """The summaries of one eval folder (one-line errors for unreadable files)."""
    return dict(collect([folder]))[folder.name]


def curve(folder: Path) -> list[tuple[int, dict]]:
    """(step, summaries): the warm start (or base) at step 0, then every checkpoint."""
    return [(step, summaries(path)) for step, path in eval_folders(folder)]


def _series(points: list[tuple[int, dict]], key: str) -> list[tuple[int, float, float, float]]:
    return [
        (step, *bounds(s[key])) for step, s in points if s.get(key, {}).get("accuracy") is not None
    ]


def plot_curves(out: Path, keys: list[str], path: Path) -> bool:
    """One panel per key: GRPO and the control against the step; the base as a dotted line."""
    import matplotlib.pyplot as plt

    grpo, control = curve(out), curve(out / CONTROL_DIR)
    if control and grpo and grpo[0][0] == 0:
        control = [grpo[0], *control]  # both start from the same warm start
    base = dict(collect([out])).get("base", {})
    keys = [k for k in keys if _series(grpo, k)]
    if not keys or len(grpo) < 2:
        return False
    cols = min(3, len(keys))
    rows = -(-len(keys) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.6 * rows), squeeze=False)
    for ax, key in zip(axes.flat, keys, strict=False):
        for label, points in (("GRPO", grpo), ("SFT control", control)):
            series = _series(points, key)
            if not series:
                continue
            x, y, low, high = zip(*series, strict=True)
            ax.plot(x, y, marker="o", label=label)
            ax.fill_between(x, low, high, alpha=0.2)
        if base.get(key, {}).get("accuracy") is not None:
            ax.axhline(base[key]["accuracy"], linestyle=":", color="grey", label="base")
        copy = (grpo[-1][1].get(key) or {}).get("baseline")
        if copy and copy.get("accuracy") is not None:
            ax.axhline(copy["accuracy"], linestyle="--", color="black", label="no tracking")
        ax.set_title(key)
        ax.set_xlabel("training step (0 = warm start)")
        ax.set_ylabel("held-out accuracy")
        ax.set_ylim(0, 1.05)
        ax.legend(fontsize="small")
    for ax in list(axes.flat)[len(keys) :]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _log_history(folder: Path) -> list[dict]:
    """The trainer's log history: the final state, else the latest checkpoint's."""
    candidates = [folder / "final" / "trainer_state.json", folder / "trainer_state.json"]
    ckpts = [p / "trainer_state.json" for p in checkpoints(folder)]
    for path in [*candidates, *reversed(ckpts)]:
        if path.exists():
            history = read_json_object(path).get("log_history", [])
            if not isinstance(history, list) or not all(isinstance(h, dict) for h in history):
                raise DataError(f"{path}: log_history must be a list of objects")
            return history
    return []


def plot_rewards(out: Path, path: Path) -> bool:
    """GRPO's mean reward (and each reward's mean) and the control's loss against the step."""
    import matplotlib.pyplot as plt

    history = [h for h in _log_history(out) if "reward" in h]
    if not history:
        return False
    control = [h for h in _log_history(out / CONTROL_DIR) if "loss" in h]
    fig, axes = plt.subplots(1, 2 if control else 1, figsize=(11 if control else 6, 3.8))
    ax = axes[0] if control else axes
    steps = [h["step"] for h in history]
    ax.plot(steps, [h["reward"] for h in history], label="total reward", linewidth=2)
    names = sorted({k for h in history for k in h if re.fullmatch(r"rewards/[^/]+/mean", k)})
    for name in names:
        ax.plot(steps, [h.get(name, float("nan")) for h in history], label=name.split("/")[1])
    ax.set_xlabel("GRPO step")
    ax.set_ylabel("mean reward (sampled completions)")
    ax.legend(fontsize="small")
    if control:
        axes[1].plot([h["step"] for h in control], [h["loss"] for h in control])
        axes[1].set_xlabel("control step")
        axes[1].set_ylabel("SFT loss")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def verdict_lines(out: Path, keys: list[str]) -> list[str]:
    """GRPO's last checkpoint against the warm start, the control's last checkpoint and the
    no-tracking answer, by the paired test on the same held-out examples."""
    grpo, control = eval_folders(out), eval_folders(out / CONTROL_DIR)
    if len(grpo) < 2:
        return []
    (_, start_dir), (_, last_dir) = grpo[0], grpo[-1]
    start, last = summaries(start_dir), summaries(last_dir)
    # the control's folder holds checkpoints only: its step 0 is the run's warm start
    control_dir = control[-1][1] if control else None
    control_last = summaries(control_dir) if control_dir else None
    lines = [
        "## Did GRPO help?",
        "",
        f"GRPO's last checkpoint (step {grpo[-1][0]}) against the warm start, against the "
        "compute-matched SFT control's last checkpoint"
        + (f" (step {control[-1][0]})" if control_last else " (not run: `--control sft`)")
        + " and against the no-tracking answer, on the same held-out examples, at every scored "
        "length (a model that tracks state does no worse on fewer actions). Each comparison "
        "is paired: the mean per-example difference (GRPO minus the other) with its 95% paired "
        "bootstrap interval and the exact test's p-value (McNemar for right/wrong scores, the "
        "sign test for partial scores such as chess squares); `better` or `worse` only at "
        "p < 0.05, else `same`. The accuracies keep their unpaired 95% intervals.",
        "",
    ]
    header = ["task", "warm start", "GRPO", "GRPO vs warm start", "SFT control"]
    header += ["GRPO vs control", "no tracking", "GRPO vs no tracking"]
    rows = []
    for key in keys:
        c = control_last.get(key) if control_last else None
        copy = (last.get(key) or {}).get("baseline")  # e.g. chess: copy the start board
        cells = [
            fmt_ci(start[key]) if key in start else "",
            fmt_ci(last[key]) if key in last else "",
            cell(compare_evals(last_dir, start_dir, key)),
            fmt_ci(c) if c else "",
            cell(compare_evals(last_dir, control_dir, key)) if c else "n/a",
            fmt_ci(copy) if copy else "",
            cell(compare_baseline(last_dir, key)) if copy else "n/a",
        ]
        rows.append([key, *cells])
    return [
        *lines,
        *markdown_table(header, rows),
        "",
        *length_lines(start_dir, keys, "the warm start"),
        *length_lines(last_dir, keys, f"GRPO's step {grpo[-1][0]}"),
        *_compute_lines(out),
        "",
    ]


def length_lines(folder: Path, keys: list[str], who: str) -> list[str]:
    """A flag for each task the eval `folder` (of model `who`) scores worse on fewer actions
    than on more, by the paired test on the examples both lengths share (the sweep cuts the
    same test records)."""
    by_task: dict[str, list[tuple[int, str]]] = {}
    for key in keys:
        m = KEY.match(key)
        if m and m["n"]:
            by_task.setdefault(m["task"], []).append((int(m["n"]), key))
    flags = []
    for task, lengths in sorted(by_task.items()):
        lengths.sort()
        for (short, short_key), (long, long_key) in itertools.pairwise(lengths):
            result = compare(example_scores(folder, short_key), example_scores(folder, long_key))
            if result is not None and result.verdict() == "worse":
                flags.append(
                    f"**Not tracking state: {who} is worse on {task} at {short} actions than at "
                    f"{long}** ({result.text()} on the same {result.n} examples): a habit of "
                    "one length, not a tracked state."
                )
    return [" ".join(flags), ""] if flags else []


def sampled_completions(history: list[dict], batch: int) -> tuple[int, int] | None:
    """(completions, completion tokens) GRPO sampled per process, from a trainer log history:
    TRL logs one mean completion length per generation batch of `batch` completions."""
    lengths = [h["completions/mean_length"] for h in history if "completions/mean_length" in h]
    return (len(lengths) * batch, round(sum(lengths) * batch)) if lengths else None


def _compute_lines(out: Path) -> list[str]:
    """What each side consumed: GRPO's sampled completion tokens, the control's trace tokens."""
    config = read_json_object(out / "config.json", default={})
    trl = config.get("grpo", {}).get("trl", {})
    batch = trl.get("per_device_train_batch_size")
    sampled = (
        sampled_completions(_log_history(out), batch * trl.get("gradient_accumulation_steps", 1))
        if batch
        else None
    )
    lines = []
    if sampled:
        lines.append(
            f"Compute: GRPO sampled {sampled[0]:,} completions "
            f"({sampled[1]:,} completion tokens) per process."
        )
    zero = [h["frac_reward_zero_std"] for h in _log_history(out) if "frac_reward_zero_std" in h]
    if zero:
        lines.append(
            f"{sum(zero) / len(zero):.0%} of GRPO's groups had one reward for every completion "
            "(TRL's `frac_reward_zero_std`, mean over steps): no advantage, no gradient."
        )
    budget = out / CONTROL_DIR / "budget.json"
    if budget.exists():
        b = read_budget(budget)
        lines.append(
            f"The control ({b.get('matched', 'sequences')}-matched) trained on "
            f"{b['traces']:,} oracle traces ({b['trace_tokens']:,} tokens), "
            f"{b.get('batch', '?')} per step, each seen {b['passes']} times, as GRPO uses each "
            f"sampled batch {b['passes']} times."
        )
    return [" ".join(lines)] if lines else []


BUDGET_COUNTS = ("traces", "trace_tokens", "passes")  # what the control's budget.json counts


def read_budget(path: Path) -> dict:
    """The control's budget.json, its counts checked (non-negative integers)."""
    budget = read_json_object(path)
    for key in BUDGET_COUNTS:
        value = budget.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise DataError(f"{path}: {key} must be a non-negative integer, got {value!r}")
    return budget


def sample_lines(out: Path, keys: list[str], per_key: int = 1, chars: int = 600) -> list[str]:
    """The first held-out completion of each task at the first and the last checkpoint."""
    names = [label for label, _ in collect([out]) if _STEP.fullmatch(label)]
    if not names:
        return []
    lines = ["## Sample completions", ""]
    for name in dict.fromkeys([names[0], names[-1]]):
        lines += [f"### {name}", ""]
        for key in keys:
            path = out / "evals" / name / rows_file(key)
            if not path.exists():
                continue
            rows = RunDir(path.parent).read_rows(path.name)[:per_key]
            for row in rows:
                text = str(row.get("response", ""))
                text = text if len(text) <= chars else text[:chars] + " ..."
                lines += [
                    f"{key}, `{row.get('example_id')}`, target `{row.get('target')}`:",
                    "",
                    "```",
                    text.replace("```", "'''"),
                    "```",
                    "",
                ]
    return lines


def compute_evals(run: Path) -> list[tuple[str, dict, Path, dict]]:
    """(label, compute point, eval folder, summaries) of every eval of a run (and its
    control) that has a compute point, in the order they were recorded."""
    out = []
    for folder, label in ((run, run.name), (run / CONTROL_DIR, f"{run.name}:control")):
        for point in compute_points(folder):
            path = folder / "evals" / str(point.get("eval"))
            if point.get("eval") and (path / "summary.json").exists():
                out.append((label, point, path, summaries(path)))
    return out


def last_within(evals: list[tuple[str, dict, Path, dict]], label: str, budget: float):
    """The last of `evals` with this label recorded within `budget` CPU-minutes, or None."""
    within = [e for e in evals if e[0] == label and e[1]["cpu_s"] <= budget * 60]
    return within[-1] if within else None


def _score_cell(summary: dict | None) -> str:
    if not summary:
        return ""
    if "macro_f1" in summary:
        return f"F1 {summary['macro_f1']:.3f}, unparsed {summary.get('unparsed', 0):.1%}"
    return fmt_ci(summary)


def compute_table(runs: list[Path], budget: float | None = None) -> list[str]:
    """Held-out scores of every eval against the training CPU- and wall-minutes spent before
    it (`compute.json`), the warm start's check curve, and with `budget` (CPU-minutes) each
    run's last eval within it; empty when no run has compute points."""
    points = [p for run in map(Path, runs) for p in compute_evals(run)]
    if not points:
        return []
    keys = sorted({k for *_, s in points for k in s}, key=lambda k: (k.startswith("cat"), k))
    lines = [
        "| run | eval | CPU-min | wall-min | " + " | ".join(keys) + " |",
        "|---" * (4 + len(keys)) + "|",
    ]
    for label, point, _, scores in points:
        cells = " | ".join(_score_cell(scores.get(k)) for k in keys)
        lines.append(
            f"| {label} | {point['eval']} | {point['cpu_s'] / 60:.1f} | "
            f"{point['wall_s'] / 60:.1f} | {cells} |"
        )
    checks = [(Path(r).name, p) for r in runs for p in compute_points(r) if "check_accuracy" in p]
    if checks:
        lines += ["", "Warm-start checks (greedy accuracy on fixed training tasks):", ""]
        lines += ["| run | step | CPU-min | check accuracy |", "|---|---|---|---|"]
        for name, p in checks:
            each = ", ".join(f"{d} {a:.2f}" for d, a in p["check_accuracy"].items())
            lines.append(f"| {name} | {p['step']} | {p['cpu_s'] / 60:.1f} | {each} |")
    if budget is not None:
        lines += ["", f"At {budget:g} CPU-minutes (each run's last eval within them):", ""]
        lines += ["| run | eval | CPU-min | " + " | ".join(keys) + " |"]
        lines += ["|---" * (3 + len(keys)) + "|"]
        for label in dict.fromkeys(e[0] for e in points):
            found = last_within(points, label, budget)
            if found:
                _, p, _, s = found
                cells = " | ".join(_score_cell(s.get(k)) for k in keys)
                lines.append(f"| {label} | {p['eval']} | {p['cpu_s'] / 60:.1f} | {cells} |")
            else:
                lines.append(f"| {label} | none within the budget | |" + " |" * len(keys))
    return lines
