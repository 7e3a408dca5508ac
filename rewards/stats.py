"""95% intervals exactly as the official MET-Bench scorer computes them."""

from __future__ import annotations

import math
from collections.abc import Iterable

Z_CLUSTERED = 1.959963984540054  # the constant in MET-Bench's clustered interval
Z_WILSON = 1.9599639845400545  # scipy.stats.norm.isf(0.025), as statsmodels uses


def wilson_interval(successes: float, total: float) -> tuple[float, float]:
    """Wilson score interval, operation for operation as statsmodels' `proportion_confint`
    (clipped to [0, 1]); (0, 0) when there are no trials."""
    if total == 0:
        return 0.0, 0.0
    q = successes / total
    crit2 = Z_WILSON**2
    denom = 1 + crit2 / total
    center = (q + crit2 / (2 * total)) / denom
    dist = Z_WILSON * math.sqrt(q * (1.0 - q) / total + crit2 / (4.0 * total**2))
    dist /= denom
    return min(max(center - dist, 0.0), 1.0), min(max(center + dist, 0.0), 1.0)


def wilson_half_width(successes: float, total: float) -> float:
    if total == 0:
        return 0.0
    low, high = wilson_interval(successes, total)
    return (high - low) / 2


def clustered_interval(counts: Iterable[tuple[float, float]]) -> tuple[float | None, float | None]:
    """Normal 95% interval for a ratio with examples as clusters (MET-Bench chess):
    mean board score +- 1.96 SE, SE from the cluster delta method; None with < 2 examples."""
    pairs = [(c, t) for c, t in counts if t > 0]
    n = len(pairs)
    if n < 2:
        return None, None
    total = sum(t for _, t in pairs)
    accuracy = sum(c for c, _ in pairs) / total
    rss = sum((c - accuracy * t) ** 2 for c, t in pairs)
    stderr = math.sqrt(n * rss / (n - 1)) / total
    margin = Z_CLUSTERED * stderr
    return max(0.0, accuracy - margin), min(1.0, accuracy + margin)
