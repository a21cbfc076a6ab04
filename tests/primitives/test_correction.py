"""The collision-corrected size estimate: pure functions and the primitive option.

The held-out test runs the corrected estimator on figure-9 grid points (R_s = 1 r,
t_ref = 5, 25 tp_max) that the calibration of the quiet margin did not use: the
calibration (``analysis/calibrate_size_correction.py``) uses the grid cells whose row
and column indices sum to an even number; the points below have an odd sum.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import wospp_des as w
from wospp_des.errors import ConfigError
from wospp_des.primitives.size_correction import (
    DEFAULT_MARGIN,
    dead_time_rate,
    dead_time_size,
    model_initiation_rate,
    quiet_rate,
    quiet_size,
    quiet_size_se,
    quiet_threshold,
    residual_hazard,
    residual_hazard_one,
)

GRID_N = [10, 20, 30, 40, 50, 60, 70, 80, 90, 100]
GRID_TP = [100, 200, 300, 400, 500, 600, 700, 800, 900, 1000, 1100, 1200, 1300, 1400, 1500]


def held_out(n: int, tp_max: int) -> bool:
    """True for grid points the calibration did not see (odd index sum)."""
    return (GRID_N.index(n) + GRID_TP.index(tp_max)) % 2 == 1


# --- pure functions ----------------------------------------------------------------


def test_model_rate_is_two_n_over_tp_max_plus_one() -> None:
    assert model_initiation_rate(50, 999) == pytest.approx(0.1)
    np.testing.assert_allclose(model_initiation_rate([10, 20], 99), [0.2, 0.4])


def test_quiet_threshold_adds_the_busy_period_and_the_margin() -> None:
    assert quiet_threshold(5, 1, 4) == 10.0
    assert quiet_threshold(5) == 6.0 + DEFAULT_MARGIN
    for bad in ((-1, 1, 0), (5, 0, 0), (5, 1, -1)):
        with pytest.raises(ValueError):
            quiet_threshold(*bad)


@pytest.mark.parametrize("rate", [0.01, 0.1, 0.5, 1.5])
def test_quiet_rate_recovers_a_geometric_rate(rate: float) -> None:
    rng = np.random.default_rng(1)
    excess = rng.geometric(1.0 - math.exp(-rate), size=20_000)  # support 1, 2, ...
    estimate = quiet_rate(excess.sum(), excess.size)
    assert float(estimate) == pytest.approx(rate, rel=0.03)


def test_quiet_rate_recovers_an_exponential_rate() -> None:
    rng = np.random.default_rng(2)
    excess = rng.exponential(1 / 0.2, size=20_000)
    assert float(quiet_rate(excess.sum(), excess.size, discrete=False)) == pytest.approx(
        0.2, rel=0.03
    )


def test_quiet_rate_abstains_when_it_cannot_tell() -> None:
    # too few quiet gaps; every excess one step (saturated); nothing at all
    rates = quiet_rate([30.0, 40.0, 0.0], [5, 40, 0], min_quiet=10)
    assert np.isnan(rates).all()
    assert float(quiet_rate(30.0, 5, min_quiet=5)) == pytest.approx(-math.log(1 - 5 / 30))


def test_residual_hazard_is_about_two_x_over_tp_max_and_matches_the_scalar_version() -> None:
    excess = np.array([1.0, 5.0, 50.0, 400.0, 10_000.0])
    h = residual_hazard(excess, tp_max=1000, threshold=10)
    assert h[0] == pytest.approx(2 * 0.5 / 1000, rel=0.01)
    assert np.all(np.diff(h) > 0) and np.isfinite(h).all()  # clipped, not infinite
    for e, value in zip(excess, h, strict=True):
        assert residual_hazard_one(float(e), 990.0) == pytest.approx(value)
    with pytest.raises(ValueError):
        residual_hazard(1.0, tp_max=10, threshold=9.5)


def test_quiet_size_recovers_n_uniform_timers() -> None:
    """N independent stationary renewal processes of uniform 1..tp_max intervals, watched
    from random quiet instants: the estimate finds N (less the 1/2 it adds for the
    fresh timer of a last initiator, which these instants do not have)."""
    rng = np.random.default_rng(5)
    n, tp_max, g0 = 12, 200, 10
    # residual lives of stationary uniform renewals: P(R > r) = (M-r)(M-r+1)/(M(M+1))
    r = np.arange(1, tp_max + 1)
    pmf = (tp_max - r + 1) / (tp_max * (tp_max + 1) / 2)
    residual = rng.choice(r, p=pmf, size=(60_000, n))
    wait = residual.min(axis=1)
    excess = wait[wait > g0] - g0
    h = residual_hazard(excess, tp_max, g0)
    assert float(quiet_size(excess.size, h.sum())) - 0.5 == pytest.approx(n, rel=0.03)
    # the standard error it reports is the spread of estimates from 200 gaps each
    chunks = excess[: excess.size // 200 * 200].reshape(-1, 200)
    assert chunks.shape[0] >= 50
    sizes = quiet_size(200, residual_hazard(chunks, tp_max, g0).sum(axis=1))
    se = quiet_size_se(200, residual_hazard(chunks, tp_max, g0).sum(axis=1))
    assert sizes.std() == pytest.approx(se.mean(), rel=0.25)


def test_quiet_size_abstains_and_is_vectorised() -> None:
    sizes = quiet_size([40, 5, 40], [4.0, 0.5, 0.0], min_quiet=10)
    assert sizes[0] == pytest.approx(10.5)
    assert np.isnan(sizes[1:]).all()


def test_dead_time_inverts_a_non_paralysable_counter() -> None:
    lam, tau = np.array([0.01, 0.1, 0.3]), 6.0
    observed = lam / (1 + lam * tau)
    np.testing.assert_allclose(dead_time_rate(observed, tau), lam)
    assert np.isnan(dead_time_rate(1 / tau, tau))
    with pytest.raises(ValueError):
        dead_time_rate(0.1, -1)
    # an agent that counted 29 per 500-step cycle took part in 30 waves per cycle
    assert float(dead_time_size(29, 500, 0.0)) == pytest.approx(30)


def test_quiet_gaps_ignore_merged_waves() -> None:
    """A counter blind for 6 steps after each event, which also merges every initiation
    within 3 steps of the previous one: the raw rate undercounts, the quiet gaps do not."""
    rng = np.random.default_rng(3)
    rate, busy, merge = 0.15, 6, 3
    times = np.cumsum(rng.exponential(1 / rate, size=50_000))
    seen, last = [], -np.inf
    for t in times:
        if t - last >= busy + merge:
            seen.append(t)
            last = t
    gaps = np.diff(seen)
    g0 = busy + merge + 1.0
    quiet = gaps[gaps > g0] - g0
    assert len(seen) / times[-1] < 0.6 * rate
    assert float(quiet_rate(quiet.sum(), quiet.size, discrete=False)) == pytest.approx(
        rate, rel=0.03
    )


# --- the primitive option ------------------------------------------------------------

SWARM = {"n": 20, "radius": 1.0, "t_ref": 5, "tp_max": 300, "horizon": "25 tp_max"}


def test_default_behaviour_is_unchanged() -> None:
    plain = w.simulate("size_estimation", seed=4, **SWARM)
    corrected = w.simulate("size_estimation", seed=4, correct=True, **SWARM)
    assert "n_est_corr_mean" not in plain.summary
    assert "n_est_corr" not in plain.agents.columns
    for key in ("n_est_mean", "n_est_std", "relays", "initiations"):
        assert corrected.summary[key] == plain.summary[key]
    assert corrected.summary["n_est_corr_valid"] == 1.0
    assert corrected.agents["n_est_corr"].notna().all()
    assert (corrected.agents["quiet_gaps"] >= 100).all()
    assert corrected.summary["quiet_gaps_mean"] == corrected.agents["quiet_gaps"].mean()
    se = corrected.agents["n_est_corr_se"] / corrected.agents["n_est_corr"]
    assert ((se > 0.03) & (se < 0.1)).all()
    assert corrected.summary["n_est_corr_mean"] == pytest.approx(
        corrected.agents["n_est_corr"].mean()
    )


@pytest.mark.parametrize(
    "option",
    [{"correct": 1}, {"quiet_margin": -1}, {"quiet_margin": "4"}, {"min_quiet": 0}],
)
def test_options_are_validated(option: dict) -> None:
    with pytest.raises(ConfigError):
        w.simulate("size_estimation", seed=0, **{**SWARM, "horizon": 10}, **option)


def test_saturated_swarm_has_no_corrected_estimate() -> None:
    res = w.simulate(
        "size_estimation",
        n=60,
        radius=1.0,
        t_ref=5,
        tp_max=100,
        seed=0,
        horizon="10 tp_max",
        correct=True,
    )
    assert res.summary["n_est_corr_valid"] < 0.5
    assert res.summary["n_est_mean"] < 10  # the raw count saturates


HELD_OUT_POINTS = [(10, 200), (20, 300), (30, 400), (20, 700)]


@pytest.mark.parametrize(("n", "tp_max"), HELD_OUT_POINTS)
def test_corrected_estimate_is_unbiased_on_held_out_points(n: int, tp_max: int) -> None:
    """Mean over 3 seeds within 8 % of N on points the calibration did not use, where
    the raw Algorithm-6 estimate is off by more than 8 %."""
    assert held_out(n, tp_max)
    raw, corrected = [], []
    for seed in range(3):
        res = w.simulate(
            "size_estimation",
            n=n,
            radius=1.0,
            t_ref=5,
            tp_max=tp_max,
            seed=100 + seed,
            horizon="25 tp_max",
            correct=True,
        )
        raw.append(res.summary["n_est_mean"])
        corrected.append(res.summary["n_est_corr_mean"])
    assert abs(np.mean(raw) - n) / n > 0.08
    assert abs(np.mean(corrected) - n) / n < 0.08
