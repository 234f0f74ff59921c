"""Summary statistics for evaluation results over seeds or episodes.

Small, dependency-light helpers: Student-t confidence intervals, paired
comparisons of two controllers on the same seeds/tracks, and the interquartile
mean recommended by rliable (Agarwal et al., 2021) as a robust aggregate.
NaN values are not dropped: a NaN in the input gives a NaN result, so a failed
episode is never hidden.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.stats

__all__ = ["mean_ci", "PairedDifference", "paired_difference", "interquartile_mean"]


def _as_1d(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).reshape(-1)


def _check_confidence(confidence: float) -> None:
    if not (0.0 < confidence < 1.0):
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")


def mean_ci(values, confidence: float = 0.95) -> tuple[float, float]:
    """Sample mean and the half width of its two-sided Student-t confidence interval.

    ``half_width = t_{(1+c)/2, n-1} · s / √n`` with s the sample standard
    deviation (ddof = 1), so the interval is ``mean ± half_width``.

    Parameters
    ----------
    values : array_like, shape (n,)
        Independent samples (flattened).
    confidence : float
        Two-sided confidence level in (0, 1).

    Returns
    -------
    (mean, half_width) : (float, float)
        ``half_width`` is NaN for n = 1 (no spread estimate); both are NaN for n = 0.
    """
    _check_confidence(confidence)
    x = _as_1d(values)
    n = x.size
    if n == 0:
        return math.nan, math.nan
    mean = float(np.mean(x))
    if n == 1:
        return mean, math.nan
    sem = float(np.std(x, ddof=1)) / math.sqrt(n)
    t = float(scipy.stats.t.ppf(0.5 + confidence / 2.0, df=n - 1))
    return mean, t * sem


@dataclass(frozen=True)
class PairedDifference:
    """Paired comparison of ``a`` against the reference ``b`` (same seeds/tracks).

    Attributes
    ----------
    mean_difference : float
        mean(a - b), in the units of the inputs.
    half_width : float
        Student-t half width of the CI of the mean difference (NaN for n = 1).
    ci_low, ci_high : float
        ``mean_difference ∓ half_width``.
    relative_difference : float
        ``mean(a - b) / |mean(b)|``, e.g. -0.3 = a is 30 % lower than b; NaN
        when mean(b) is 0.
    confidence : float
    n : int
        Number of pairs.
    """

    mean_difference: float
    half_width: float
    ci_low: float
    ci_high: float
    relative_difference: float
    confidence: float
    n: int

    @property
    def significant(self) -> bool:
        """True when the CI excludes zero (False when it cannot be computed)."""
        return bool(self.ci_low > 0 or self.ci_high < 0)


def paired_difference(a, b, confidence: float = 0.95) -> PairedDifference:
    """Mean of the paired differences ``a_i - b_i`` with a Student-t CI.

    Pairing (the same seed or track for both controllers) removes the
    episode-to-episode variation the two share, so the interval is much
    tighter than comparing two independent means.

    Parameters
    ----------
    a, b : array_like, shape (n,)
        Paired samples; ``b`` is the reference (for example the passive
        suspension) used for the relative difference.
    confidence : float
        Two-sided confidence level in (0, 1).
    """
    x, y = _as_1d(a), _as_1d(b)
    if x.shape != y.shape:
        raise ValueError(f"paired_difference: a and b must have the same length, got {x.size} and {y.size}")
    mean_d, half = mean_ci(x - y, confidence)
    mean_b = float(np.mean(y)) if y.size else math.nan
    rel = mean_d / abs(mean_b) if mean_b != 0 else math.nan
    return PairedDifference(mean_d, half, mean_d - half, mean_d + half, rel, confidence, int(x.size))


def interquartile_mean(values) -> float:
    """Interquartile mean: the mean of the middle 50 % of the values (rliable's IQM).

    ``scipy.stats.trim_mean(x, 0.25)`` on the flattened values: 25 % is cut
    from each end (rounded down to whole samples, as scipy does).
    """
    x = _as_1d(values)
    if x.size == 0:
        return math.nan
    return float(scipy.stats.trim_mean(x, 0.25, axis=None))
