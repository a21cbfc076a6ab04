"""Interval estimators cover the truth as often as their level says, and no more.

Each interval is computed for many samples with a known mean and counted as covering
it or not. With R samples the coverage's standard error is sqrt(c (1 - c) / R); the
tests allow 3 of them around the expected coverage:

* the Student t interval of :func:`summarize` is exact for normal samples: 0.95 and 0.90;
* the percentile bootstrap (``interval="bootstrap"``) of the mean of n normal values
  covers about P(|t_{n-1}| < z sqrt((n - 1) / n)) (it uses the plug-in standard
  deviation and normal quantiles): 0.940 at 95 %, 0.888 at 90 % for n = 40;
* the Welch interval of :func:`compare` (unequal sizes and variances) about its level.

Tuned on sample seeds 1 and 2 (t 0.9575 / 0.9455 at 95 %, bootstrap 0.9475 / 0.936,
Welch 0.957 / 0.956); the tests run on fresh seeds. A bootstrap taking the 5 % and
95 % percentiles at a stated 95 % (coverage 0.888), a t quantile of the wrong level or
of n degrees of freedom, a Welch interval at another level all fail here. The Wilson
interval's coverage is computed exactly from the binomial distribution.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from wospp_des.analysis.outcomes import bootstrap_mean_interval, wilson_interval
from wospp_des.analysis.significance import compare
from wospp_des.analysis.summaries import summarize

N = 40


def _samples(seed: int, reps: int, n: int = N, mu: float = 0.0, sd: float = 1.0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    return pd.DataFrame(
        {"rep": np.repeat(np.arange(reps), n), "x": rng.normal(mu, sd, reps * n), "status": "ok"}
    )


def _bootstrap_expected(level: float, n: int = N) -> float:
    z = stats.norm.ppf(0.5 + level / 2.0)
    return float(2.0 * stats.t.cdf(z * math.sqrt((n - 1) / n), n - 1) - 1.0)


def _within_three_se(coverage: float, expected: float, reps: int) -> bool:
    return abs(coverage - expected) <= 3.0 * math.sqrt(expected * (1.0 - expected) / reps)


@pytest.mark.parametrize(
    ("method", "expected"),
    [
        ("t", {0.95: 0.95, 0.9: 0.9}),
        ("bootstrap", {level: _bootstrap_expected(level) for level in (0.95, 0.9)}),
    ],
)
def test_summarize_interval_covers_the_mean_at_its_level(method, expected):
    reps = 2000
    runs = _samples(11, reps)
    out = {}
    for level in (0.95, 0.9):
        s = summarize(runs, "x", by="rep", level=level, interval=method)
        assert len(s) == reps
        coverage = float(((s["ci_low"] <= 0.0) & (s["ci_high"] >= 0.0)).mean())
        assert _within_three_se(coverage, expected[level], reps), (method, level, coverage)
        out[level] = s
    # the same samples: a 90 % interval lies inside the 95 % one and covers less often
    narrow, wide = out[0.9], out[0.95]
    assert (narrow["ci_high"] - narrow["ci_low"] < wide["ci_high"] - wide["ci_low"]).all()
    assert (narrow["ci_low"] >= wide["ci_low"]).all() and (
        narrow["ci_high"] <= wide["ci_high"]
    ).all()


def test_welch_interval_covers_the_difference_at_its_level():
    reps = 1000
    a = _samples(12, reps, n=12, sd=1.0)
    b = _samples(13, reps, n=30, mu=0.5, sd=3.0)
    widths = {}
    for level in (0.95, 0.9):
        c = compare(a, b, "x", by="rep", level=level)
        coverage = float(((c["ci_low"] <= -0.5) & (c["ci_high"] >= -0.5)).mean())
        assert _within_three_se(coverage, level, reps), (level, coverage)
        widths[level] = (c["ci_high"] - c["ci_low"]).to_numpy()
    assert (widths[0.9] < widths[0.95]).all()


def test_bootstrap_interval_stays_within_the_values_and_is_deterministic():
    values = np.array([0.0, 0.0, 0.0, 1.0, 5.0])
    low, high = bootstrap_mean_interval(values, 0.95)
    assert 0.0 <= low < values.mean() < high <= 5.0
    assert bootstrap_mean_interval(values, 0.95) == (low, high)
    assert all(math.isnan(v) for v in bootstrap_mean_interval(values[:1], 0.95))


@pytest.mark.parametrize("n", [20, 50])
@pytest.mark.parametrize("level", [0.95, 0.9])
def test_wilson_interval_exact_coverage_is_its_level(n, level):
    """Exact coverage over p in [0.05, 0.95]: mean within 0.01 of the level (0.9536,
    0.9051 at n = 20; 0.9518, 0.9020 at n = 50), nowhere below it by more than 0.07."""
    intervals = [wilson_interval(k, n, level) for k in range(n + 1)]
    ps = np.linspace(0.05, 0.95, 181)
    pmf = stats.binom.pmf(np.arange(n + 1)[:, None], n, ps[None, :])
    covers = np.array([[lo <= p <= hi for p in ps] for lo, hi in intervals])
    coverage = (pmf * covers).sum(axis=0)
    assert abs(coverage.mean() - level) < 0.01, coverage.mean()
    assert coverage.min() > level - 0.07, coverage.min()


def test_wilson_interval_at_the_ends_and_narrower_at_lower_level():
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    assert wilson_interval(10, 10)[0] == pytest.approx(
        0.7225, abs=1e-3
    )  # 10 / (10 + z^2), z = 1.96
    for k in range(11):
        lo95, hi95 = wilson_interval(k, 10, 0.95)
        lo90, hi90 = wilson_interval(k, 10, 0.9)
        assert lo95 <= lo90 <= k / 10 <= hi90 <= hi95
