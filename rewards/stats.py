"""95% intervals exactly as the official MET-Bench scorer computes them, and the paired tests
that compare two models scored on the same examples."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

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


# --- paired comparisons: two models scored on the same examples -------------------------------

BOOTSTRAP_RESAMPLES = 10_000


def binomial_two_sided(wins: int, losses: int) -> float:
    """Exact two-sided p-value of `wins` against `losses` under a fair coin: McNemar's exact
    test on the discordant pairs of two binary scores, the sign test on any paired scores
    (as statsmodels' `mcnemar(exact=True)` and `sign_test`); 1.0 with no discordant pair."""
    n = wins + losses
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, k) for k in range(min(wins, losses) + 1))
    return min(1.0, 2 * tail / 2**n)


@dataclass(frozen=True)
class Paired:
    """Model a against model b on the same examples: the mean score difference a - b with its
    95% paired-bootstrap interval, the examples a scored higher (wins) and lower (losses) on,
    and the exact test's p-value (McNemar for right/wrong scores, the sign test otherwise)."""

    n: int
    difference: float
    ci_lower: float
    ci_upper: float
    wins: int
    losses: int
    p_value: float
    test: str

    def verdict(self, alpha: float = 0.05) -> str:
        """'better' or 'worse' when the paired test rejects equality at `alpha`, else 'same'."""
        if self.p_value >= alpha or self.difference == 0:
            return "same"
        return "better" if self.difference > 0 else "worse"

    def text(self) -> str:
        return (
            f"{self.difference:+.3f} [{self.ci_lower:+.3f}, {self.ci_upper:+.3f}], "
            f"p={self.p_value:.3g}"
        )


def paired(a: Sequence[float], b: Sequence[float], seed: int = 0) -> Paired:
    """Compare per-example scores `a[i]` and `b[i]` (each in [0, 1]) of the same examples."""
    import numpy as np

    if len(a) != len(b) or not a:
        raise ValueError("paired scores need the same examples on both sides, at least one")
    diff = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    n = len(diff)
    rng = np.random.default_rng(seed)
    means = np.empty(BOOTSTRAP_RESAMPLES)
    chunk = max(1, 2_000_000 // n)
    for start in range(0, BOOTSTRAP_RESAMPLES, chunk):
        stop = min(BOOTSTRAP_RESAMPLES, start + chunk)
        means[start:stop] = diff[rng.integers(0, n, size=(stop - start, n))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    wins, losses = int((diff > 0).sum()), int((diff < 0).sum())
    binary = all(x in (0.0, 1.0) for x in (*a, *b))
    return Paired(
        n=n,
        difference=float(diff.mean()),
        ci_lower=float(low),
        ci_upper=float(high),
        wins=wins,
        losses=losses,
        p_value=binomial_two_sided(wins, losses),
        test="mcnemar-exact" if binary else "sign-exact",
    )
