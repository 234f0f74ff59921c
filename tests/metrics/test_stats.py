"""Tests for hyperloop_env.metrics.stats."""

import math

import numpy as np
import pytest
import scipy.stats

from hyperloop_env.metrics import stats


def test_mean_ci_textbook_example():
    mean, half = stats.mean_ci([1, 2, 3, 4, 5])
    # t_{0.975,4} = 2.7764; s = sqrt(2.5); half = 2.7764 * sqrt(2.5)/sqrt(5)
    assert mean == 3.0
    assert half == pytest.approx(1.963, abs=5e-4)
    assert half == pytest.approx(2.776445 * math.sqrt(2.5) / math.sqrt(5), rel=1e-6)


def test_mean_ci_other_confidence_and_small_samples():
    _, half90 = stats.mean_ci([1, 2, 3, 4, 5], confidence=0.90)
    assert half90 == pytest.approx(2.131847 * math.sqrt(0.5), rel=1e-6)
    mean, half = stats.mean_ci([4.2])
    assert mean == 4.2 and math.isnan(half)
    mean, half = stats.mean_ci([])
    assert math.isnan(mean) and math.isnan(half)
    mean, half = stats.mean_ci([1.0, np.nan, 3.0])  # NaN is propagated, not dropped
    assert math.isnan(mean)
    with pytest.raises(ValueError, match="confidence"):
        stats.mean_ci([1, 2], confidence=95)


def test_paired_difference_matches_paired_t_test():
    rng = np.random.default_rng(0)
    b = rng.normal(10.0, 2.0, 12)
    a = 0.7 * b + rng.normal(0.0, 0.3, 12)
    result = stats.paired_difference(a, b)
    ref = scipy.stats.ttest_rel(a, b).confidence_interval(0.95)
    assert result.mean_difference == pytest.approx(np.mean(a - b))
    assert result.ci_low == pytest.approx(ref.low, rel=1e-9)
    assert result.ci_high == pytest.approx(ref.high, rel=1e-9)
    assert result.relative_difference == pytest.approx(np.mean(a - b) / np.mean(b))
    assert result.n == 12 and result.significant


def test_paired_difference_edge_cases():
    with pytest.raises(ValueError, match="same length"):
        stats.paired_difference([1, 2, 3], [1, 2])
    one = stats.paired_difference([2.0], [1.0])
    assert one.mean_difference == 1.0 and math.isnan(one.half_width) and not one.significant
    zero_ref = stats.paired_difference([1.0, 2.0], [0.0, 0.0])
    assert math.isnan(zero_ref.relative_difference)


def test_interquartile_mean():
    assert stats.interquartile_mean(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    # robust to outliers at both ends
    assert stats.interquartile_mean([-1e6, 1, 2, 3, 4, 5, 6, 1e6]) == pytest.approx(3.5)
    values = np.random.default_rng(1).normal(size=(5, 8))
    assert stats.interquartile_mean(values) == pytest.approx(scipy.stats.trim_mean(values.ravel(), 0.25))
    assert math.isnan(stats.interquartile_mean([]))
