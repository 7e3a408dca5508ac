"""The text/image transfer matrix: training runs that saw the actions as text, as images or
both, each judged on held-out examples with the actions as text and as images.

A cell is one run's eval (warm start or final adapter) of one `domain/modality` key at the
run's main number of actions, with its 95% interval, so the diagonal (trained and judged on
the same modality) sits beside the transfer cells (judged on the other).
"""

from __future__ import annotations

from pathlib import Path

from common.files import read_json_object
from evals.plots import error_bars, save_accuracy_plot
from evals.summaries import KEY, fmt_ci, load_summary
from rewards.perception import TASK

STAGES = ("warm-start", "final")


def _summary(run: Path, stage: str, actions: list[int]) -> dict | None:
    """The stage's summaries by `domain/modality`, at the run's main numbers of actions."""
    path = run / "evals" / stage / "summary.json"
    if not path.exists():
        return None
    out = {}
    for key, value in load_summary(path).items():
        match = KEY.match(key)
        main = match is not None and (match["n"] is None or int(match["n"]) in actions)
        if main and not key.startswith("catbench/"):
            out[match["task"]] = value
    return out


def _config(run: Path) -> dict | None:
    path = run / "config.json"
    config = read_json_object(path, default={})
    return config if "data" in config else None


def matrix(dirs: list[str | Path]) -> tuple[list[str], list[tuple[str, str, dict]]]:
    """(columns, rows): columns are the `domain/modality` tasks of domains judged on both
    modalities; rows are (trained on, stage, summaries by task) per run and stage."""
    rows = []
    for run in map(Path, dirs):
        config = _config(run)
        if config is None:
            continue
        label = "+".join(config["data"].get("modalities", ["text"]))
        actions = config.get("eval", {}).get("actions", [10])
        for stage in STAGES:
            summary = _summary(run, stage, actions)
            if summary is not None:
                rows.append((label, stage, summary))
    tasks: dict[str, set[str]] = {}
    for _, _, summary in rows:
        for task in summary:
            domain, _, modality = task.partition("/")
            tasks.setdefault(domain, set()).add(modality)
    columns = [
        f"{domain}/{modality}"
        for domain, modalities in sorted(tasks.items())
        if {"text", "image"} <= modalities
        for modality in ("text", "image", TASK)
        if modality in modalities
    ]
    return columns, rows


def _baselines(columns: list[str], rows: list[tuple[str, str, dict]]) -> dict[str, float]:
    """Each domain's no-tracking accuracy (the same examples in every run and modality)."""
    out = {}
    for key in columns:
        for _, _, summary in rows:
            level = (summary.get(key) or {}).get("baseline", {}).get("accuracy")
            if level is not None:
                out[key.partition("/")[0]] = level
    return out


def _cell(s: dict) -> str:
    unparsed = s.get("invalid_pred_count") or 0
    return fmt_ci(s) + (f" ({unparsed} unparsed)" if unparsed else "")


def _plot(columns: list[str], rows: list[tuple[str, str, dict]], path: Path) -> None:
    import matplotlib.pyplot as plt

    finals = [(label, s) for label, stage, s in rows if stage == "final"] or [
        (label, s) for label, _, s in rows
    ]
    fig, ax = plt.subplots(figsize=(max(5, 1.6 * len(finals) * len(columns) / 2), 3.8))
    width = 0.8 / len(columns)
    for c, key in enumerate(columns):
        shown = [
            (r, s[key])
            for r, (_, s) in enumerate(finals)
            if (s.get(key) or {}).get("accuracy") is not None
        ]
        cells = [cell for _, cell in shown]
        xs = [r + c * width for r, _ in shown]
        ys = [cell["accuracy"] for cell in cells]
        ax.bar(xs, ys, width, yerr=error_bars(cells), capsize=3, label=f"judged on {key}")
    for domain, level in _baselines(columns, rows).items():
        ax.axhline(level, color="grey", linestyle="--", linewidth=1)
        left = ax.get_xlim()[0]
        ax.annotate(f"{domain}: no tracking", (left, level + 0.01), fontsize="small", color="grey")
    ax.set_xticks(
        [r + width * (len(columns) - 1) / 2 for r in range(len(finals))],
        [f"trained on {label}" for label, _ in finals],
    )
    save_accuracy_plot(fig, ax, "Text/image transfer (final adapters)", path)


def transfer_lines(dirs: list[str | Path], out_dir: Path) -> list[str]:
    """The report section: the table, and the plot of the final adapters (`transfer.png`);
    nothing when no run was judged on both modalities."""
    columns, rows = matrix(dirs)
    if not columns or not rows:
        return []
    _plot(columns, rows, out_dir / "transfer.png")
    lines = [
        "## Text/image transfer",
        "",
        "Held-out accuracy with 95% interval; each row is one run's eval, trained on the "
        "modality named, judged with the actions as text and as images (the same examples), "
        "and, in a perception column, on naming each action image's action (the whole "
        "action; one row per action of those examples). "
        "Unparsed answers count as wrong. No tracking (the start state): "
        + ", ".join(f"{d} {v:.3f}" for d, v in _baselines(columns, rows).items())
        + ".",
        "",
        "| trained on | stage | " + " | ".join(f"judged on {c}" for c in columns) + " |",
        "|---" * (len(columns) + 2) + "|",
    ]
    for label, stage, summary in rows:
        cells = [_cell(summary[c]) if c in summary else "" for c in columns]
        lines.append(f"| {label} | {stage} | " + " | ".join(cells) + " |")
    return [*lines, "", "![Text/image transfer](transfer.png)", ""]
