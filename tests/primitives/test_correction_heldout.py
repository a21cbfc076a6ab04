"""The size correction off the grid it was calibrated on.

The quiet margin of the collision-corrected size estimate (option ``correct`` of
``size_estimation``) was chosen on half of the figure-9 grid (R_s = 1 r, t_ref = 5,
no loss) and checked on the other half, interleaved with it: that check is an
interpolation. Here the estimator meets conditions the grid does not contain: another
``t_ref``, another radius, signal loss, and the sparse figure-8 swarm under loss,
where it fails.

Each condition's deviation ``100 (n_est_corr_mean - N) / N`` was measured over
``w.simulate`` seeds 0-19 (mean and sd in :data:`MEASURED`); the tests rerun it on
fresh seeds 100-105 and require the fresh mean within three standard errors of the
difference of the two means, ``3 sd sqrt(1/6 + 1/20)``, plus the statements the docs
make about each condition.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import wospp_des as w

FRESH = range(100, 106)
#: condition -> (simulate keywords, measured mean deviation %, its sd %, over seeds 0-19)
MEASURED = {
    "t_ref 10": (
        {"n": 40, "radius": 1.0, "t_ref": 10, "tp_max": 800, "horizon": "10 tp_max"},
        -1.4,
        10.2,
    ),
    "radius 2": (
        {"n": 40, "radius": 2.0, "t_ref": 5, "tp_max": 800, "horizon": "10 tp_max"},
        8.6,
        5.2,
    ),
    "loss 0.2": (
        {"n": 40, "radius": 1.0, "t_ref": 5, "tp_max": 800, "p_loss": 0.2, "horizon": "10 tp_max"},
        -2.4,
        4.2,
    ),
    "t_ref 10, radius 2, loss 0.1": (
        {"n": 40, "radius": 2.0, "t_ref": 10, "tp_max": 800, "p_loss": 0.1, "horizon": "10 tp_max"},
        21.6,
        10.5,
    ),
    "figure 8, loss 0.3": (
        {
            "n": 50,
            "radius": 3.34,
            "t_ref": 5,
            "tp_max": 1000,
            "p_loss": 0.3,
            "horizon": "20 tp_max",
        },
        -45.1,
        14.6,
    ),
}


def _deviations(kw: dict) -> tuple[np.ndarray, np.ndarray]:
    corr, raw = [], []
    for s in FRESH:
        out = w.simulate("size_estimation", seed=s, correct=True, **kw).summary
        corr.append(100 * (out["n_est_corr_mean"] - kw["n"]) / kw["n"])
        raw.append(100 * (out["n_est_mean"] - kw["n"]) / kw["n"])
    return np.array(corr, dtype=float), np.array(raw, dtype=float)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(MEASURED))
def test_corrected_estimate_off_the_calibration_grid(name: str) -> None:
    """Measured deviation (mean ± sd over seeds 0-19; SE = sd / sqrt(20)).

    * t_ref 10 (N = 40, R_s = 1 r, tp_max = 800): -1.4 ± 10.2 % (SE 2.3): works.
    * radius 2 (t_ref 5): +8.6 ± 5.2 % (SE 1.2): overestimates; the margin calibrated
      at R_s = 1 r is too short for a wider swarm.
    * loss 0.2 (R_s = 1 r, t_ref 5): -2.4 ± 4.2 % (SE 0.9): works.
    * t_ref 10, radius 2, loss 0.1: +21.6 ± 10.5 % (SE 2.4): fails.
    * figure 8 (N = 50, R_s = 3.34 r, tp_max = 1000, 20 tp_max), loss 0.3:
      -45.1 ± 14.6 % (SE 3.3): fails (probably: lost pings cut waves short, so the agent hears
      fewer waves and long quiet gaps that are not quiet).
    Raw Algorithm 6 is far worse in the first four (-22 to -40 %).
    """
    kw, mean, sd = MEASURED[name]
    corr, raw = _deviations(kw)
    assert not np.isnan(corr).any()
    tol = 3 * sd * math.sqrt(1 / len(FRESH) + 1 / 20)
    assert abs(corr.mean() - mean) < tol, (corr.mean(), mean, tol)
    if name in ("t_ref 10", "loss 0.2"):
        assert abs(corr.mean()) < abs(raw.mean()) / 2
    if name == "figure 8, loss 0.3":
        assert corr.mean() < -25.0
