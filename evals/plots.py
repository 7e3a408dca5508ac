"""Plot pieces the report sections share (matplotlib, imported when a plot is drawn)."""

from __future__ import annotations

from pathlib import Path

from evals.summaries import bounds


def error_bars(cells: list[dict]) -> list[list[float]]:
    """matplotlib's `yerr` (distances below and above) of each summary's 95% interval."""
    below, above = [], []
    for s in cells:
        acc, low, high = bounds(s)
        below.append(max(0.0, acc - low))
        above.append(max(0.0, high - acc))
    return [below, above]


def save_accuracy_plot(fig, ax, title: str, path: Path) -> None:
    """Accuracy axes (0 to 1, the 95% CI label), the title and legend; saved and closed."""
    import matplotlib.pyplot as plt

    ax.set_ylim(0, 1.05)
    ax.set_ylabel("accuracy (95% CI)")
    ax.set_title(title)
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
