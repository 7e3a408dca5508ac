"""`python -m evals report DIR [DIR ...]`: a Markdown report with PNG plots.

A DIR is a benchmark run folder (it holds `summary.json`) or a training run folder whose
`evals/<name>/summary.json` files (base, warm-start, checkpoint-N, final) are compared side by
side. Plots: MET-Bench accuracy with 95% intervals per task and run, accuracy against the number
of actions, and CaT-Bench P/R/F1 and temporal consistency per run.
"""

from __future__ import annotations

from pathlib import Path

from common.files import atomic_path, own_folder, read_json_object
from data_gen.domain import Domain
from evals import training_report as tr
from evals.plots import error_bars, save_accuracy_plot
from evals.summaries import (
    KEY,
    bounds,
    collect,
    fmt_ci,
    key_domain,
    main_keys,
    markdown_table,
    metbench_keys,
)
from evals.transfer import transfer_lines
from rewards.perception import TASK as PERCEPTION

# the number of actions of MET-Bench's published accuracies (`Domain.reference_accuracy`); no
# accuracy-vs-actions curve is published
REFERENCE_ACTIONS = 10


def _plot_accuracy(runs, keys, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(6, 1.2 * len(keys) * max(1, len(runs)) / 2), 4))
    width = 0.8 / len(runs)
    for r, (label, summaries) in enumerate(runs):
        shown = [
            (i, summaries[key])
            for i, key in enumerate(keys)
            if summaries.get(key, {}).get("accuracy") is not None
        ]
        xs = [i + r * width for i, _ in shown]
        cells = [s for _, s in shown]
        ys = [s["accuracy"] for s in cells]
        ax.bar(xs, ys, width, yerr=error_bars(cells), capsize=3, label=label)
    ax.set_xticks(
        [i + width * (len(runs) - 1) / 2 for i in range(len(keys))], keys, rotation=30, ha="right"
    )
    save_accuracy_plot(fig, ax, "MET-Bench accuracy", path)


def _plot_sweep(runs, keys, path: Path) -> bool:
    import matplotlib.pyplot as plt

    tasks: dict[str, list[int]] = {}
    for key in keys:
        m = KEY.match(key)
        if m["n"]:
            tasks.setdefault(m["task"], []).append(int(m["n"]))
    tasks = {t: sorted(set(ns)) for t, ns in tasks.items() if len(set(ns)) > 1}
    if not tasks:
        return False
    fig, axes = plt.subplots(1, len(tasks), figsize=(5 * len(tasks), 4), squeeze=False)
    for ax, (task, ns) in zip(axes[0], tasks.items(), strict=True):
        for label, summaries in runs:
            pts = [
                (n, summaries[f"{task}@{n}"])
                for n in ns
                if summaries.get(f"{task}@{n}", {}).get("accuracy") is not None
            ]
            if not pts:
                continue
            x = [n for n, _ in pts]
            y, low, high = zip(*(bounds(s) for _, s in pts), strict=True)
            ax.plot(x, y, marker="o", label=label)
            ax.fill_between(x, low, high, alpha=0.15)
        last = runs[-1][1]
        copy = [
            (n, last[f"{task}@{n}"]["baseline"])
            for n in ns
            if "baseline" in last.get(f"{task}@{n}", {})
        ]
        if copy:
            ax.plot(
                [n for n, _ in copy],
                [b["accuracy"] for _, b in copy],
                linestyle="--",
                color="black",
                label="no tracking (copy the start)",
            )
        spec = key_domain(task)
        if task.endswith("/text") and spec and REFERENCE_ACTIONS in ns:
            for i, (model, acc) in enumerate(spec.reference_accuracy):
                ax.plot(
                    [REFERENCE_ACTIONS],
                    [acc],
                    marker="*^s"[i % 3],
                    linestyle="none",
                    color="black",
                    label=f"{model} (MET-Bench, CoT)",
                )
        ax.set_title(task)
        ax.set_xlabel("number of actions")
        ax.set_ylabel("accuracy")
        ax.set_ylim(0, 1.05)
        ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _plot_catbench(runs, keys, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, (ax, ax_tc) = plt.subplots(1, 2, figsize=(11, 4))
    metrics = [
        ("dep", "precision"),
        ("dep", "recall"),
        ("dep", "f1"),
        ("nondep", "precision"),
        ("nondep", "recall"),
        ("nondep", "f1"),
    ]
    labels = [f"{c} {m[0].upper()}" for c, m in metrics] + ["macro F1"]
    entries = [
        (f"{label} {key[9:]}", s[key])
        for label, s in runs
        for key in keys
        if key in s and "macro_f1" in s[key]
    ]
    width = 0.8 / max(1, len(entries))
    for e, (label, s) in enumerate(entries):
        values = [s[c][m] for c, m in metrics] + [s["macro_f1"]]
        ax.bar([i + e * width for i in range(len(values))], values, width, label=label)
    ax.set_xticks(
        [i + width * (len(entries) - 1) / 2 for i in range(len(labels))],
        labels,
        rotation=30,
        ha="right",
    )
    ax.set_ylim(0, 1.05)
    ax.set_title("CaT-Bench precision / recall / F1")
    ax.legend(fontsize="small")
    ax_tc.bar(range(len(entries)), [s["tc"] for _, s in entries])
    ax_tc.set_xticks(range(len(entries)), [label for label, _ in entries], rotation=30, ha="right")
    ax_tc.set_ylim(0, 100)
    ax_tc.set_title("temporal consistency (%)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _training_lines(run_dir: Path, runs: list[tuple[str, dict]], out_dir: Path) -> list[str]:
    """Curves over checkpoints, verdicts, rewards and sample completions of a training run."""
    actions = read_json_object(run_dir / "config.json", default={}).get("eval", {}).get("actions")
    keys = main_keys(runs, actions)
    lines: list[str] = []
    if tr.plot_curves(run_dir, keys, out_dir / "curves.png"):
        lines += [
            "## Held-out accuracy over training",
            "",
            "![Accuracy against the training step](curves.png)",
            "",
        ]
    lines += tr.verdict_lines(run_dir, main_keys(runs))  # every scored length, sweep included
    compute = tr.compute_table([run_dir])
    if compute:
        lines += [
            "## Held-out accuracy per training CPU-minute",
            "",
            "Training seconds spent before each eval (evals and warm-start checks left out; CPU "
            "seconds count every thread, `compute.json`).",
            "",
            *compute,
            "",
        ]
    if tr.plot_rewards(run_dir, out_dir / "rewards.png"):
        lines += ["![Mean reward against the step](rewards.png)", ""]
    return lines + tr.sample_lines(run_dir, keys)


def _extras_cell(task: dict, extras: tuple[tuple[str, str], ...]) -> str:
    values = [f"{task.get(field, 0):.3f}" for field, _ in extras]
    return " / ".join([*values, fmt_ci(task["baseline"]) if "baseline" in task else "-"])


def _extras_lines(runs: list[tuple[str, dict]], keys: list[str]) -> list[str]:
    """A table per domain whose scorer reports fields beyond the accuracy (`Scorer.extras`),
    with the no-tracking baseline's accuracy on the same examples."""
    lines: list[str] = []
    by_domain: dict[Domain, list[str]] = {}  # in key order
    for k in keys:
        spec = key_domain(k)
        if spec and spec.scorer.extras:
            by_domain.setdefault(spec, []).append(k)
    for spec, extra_keys in by_domain.items():
        extras = spec.scorer.extras
        rows = [
            [label, *(_extras_cell(s[k], extras) if k in s else "" for k in extra_keys)]
            for label, s in runs
        ]
        labels = " / ".join(label for _, label in extras)
        lines += [
            "",
            f"{spec.name.capitalize()} extras: {labels} / no-tracking accuracy on the same "
            "examples.",
            "",
            *markdown_table(["run", *extra_keys], rows),
        ]
    return lines


def _prf(metrics: dict, cls: str) -> str:
    return "/".join(f"{metrics[cls][x]:.2f}" for x in ("precision", "recall", "f1"))


def _perception_lines(runs: list[tuple[str, dict]], keys: list[str]) -> list[str]:
    """Each perception task's accuracy per field (its column above is the whole action)."""
    perceived = [k for k in keys if any(s.get(k, {}).get("task") == PERCEPTION for _, s in runs)]
    if not perceived:
        return []
    rows = [
        [
            label,
            *(
                "; ".join(f"{name} {fmt_ci(f)}" for name, f in s[k]["fields"].items())
                if "fields" in s.get(k, {})
                else ""
                for k in perceived
            ),
        ]
        for label, s in runs
    ]
    return [
        "",
        "Perception (naming the action one image shows; one row per action image of the "
        "held-out examples): exact match per field with 95% Wilson interval.",
        "",
        *markdown_table(["run", *perceived], rows),
    ]


def _metbench_lines(
    runs: list[tuple[str, dict]], keys: list[str], training: bool, out_dir: Path
) -> list[str]:
    """The MET-Bench section: the accuracy table, the extras, perception and the plots."""
    _plot_accuracy(runs, keys, out_dir / "metbench_accuracy.png")
    lines = [
        "## MET-Bench",
        "",
        "Accuracy with 95% interval (chess: board-square "
        "accuracy, clustered by example; choice tasks: Wilson).",
        "",
        *markdown_table(
            ["run", *keys],
            [[label, *(fmt_ci(s[k]) if k in s else "" for k in keys)] for label, s in runs],
        ),
    ]
    lines += _extras_lines(runs, keys)
    lines += _perception_lines(runs, keys)
    lines += ["", "![MET-Bench accuracy](metbench_accuracy.png)", ""]
    sweep_runs = runs
    if training:  # the sweep of base, warm start and final adapter
        sweep_runs = [r for r in runs if r[0] in ("base", "warm-start", "final")] or runs
    if _plot_sweep(sweep_runs, keys, out_dir / "accuracy_vs_actions.png"):
        lines += ["![Accuracy vs number of actions](accuracy_vs_actions.png)", ""]
    return lines


def _catbench_cells(m: dict) -> list[str]:
    """A CaT-Bench summary's cells: P/R/F1 per class, macro F1, TC, parse and yes rates, n."""
    if "macro_f1" not in m:
        return ["no scored rows", *[""] * 6]
    rates = [
        f"{m['macro_f1']:.3f}",
        f"{m['tc']:.2f}",
        f"{m['unparsed']:.3f}",
        f"{m['yes_rate']:.3f}",
    ]
    return [_prf(m, "dep"), _prf(m, "nondep"), *rates, str(m["n"])]


def _catbench_lines(runs: list[tuple[str, dict]], cat: list[str], out_dir: Path) -> list[str]:
    """The CaT-Bench section: P/R/F1 per class, temporal consistency, parse and yes rates."""
    _plot_catbench(runs, cat, out_dir / "catbench.png")
    header = ["run", "setting", "Dep P/R/F1", "NonDep P/R/F1", "macro F1", "TC %", "unparsed"]
    header += ["yes-rate", "n"]
    rows = [[label, k[9:], *_catbench_cells(s[k])] for label, s in runs for k in cat if k in s]
    return ["## CaT-Bench", "", *markdown_table(header, rows), "", "![CaT-Bench](catbench.png)", ""]


def write_report(dirs: list[str], out: str | None = None) -> Path:
    """`report.md` and its plots for the run folders: training curves and verdicts (one
    training run), MET-Bench, CaT-Bench and the transfer matrix, each section where it has
    data."""
    import matplotlib

    matplotlib.use("Agg")
    runs = collect(dirs)
    out_dir = own_folder(out or dirs[0])  # a run folder, or a new one: never the user's
    lines = ["# Evaluation report", "", "Runs: " + ", ".join(f"`{label}`" for label, _ in runs), ""]
    keys = metbench_keys(runs)
    training = len(dirs) == 1 and (Path(dirs[0]) / "evals").is_dir()
    if training:
        lines += _training_lines(Path(dirs[0]), runs, out_dir)
    if keys:
        lines += _metbench_lines(runs, keys, training, out_dir)
    cat = sorted({k for _, s in runs for k in s if k.startswith("catbench/")})
    if cat:
        lines += _catbench_lines(runs, cat, out_dir)
    lines += transfer_lines(dirs, out_dir)
    path = out_dir / "report.md"
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines))
    return path
