"""The paper-pace reading of figure 12: aggregation's ``step_scale`` option.

Algorithm 8 as written (one step ``d = r/6`` per wave) aggregates the figure-11 swarm
about three times slower than the paper's figure 12; ``step_scale = 3`` is the reading
that matches its pace (``experiments/fig12_paper_pace.toml``). These tests check that
the option does what it says, and that the default stays Algorithm 8 as written.
"""

from __future__ import annotations

import numpy as np
import pytest

import wospp_des as w
from wospp_des.errors import ConfigError
from wospp_des.primitives import REGISTRY

#: Seeds the thresholds below were not measured on (they were measured on 0-19).
FRESH = range(100, 110)
FIG11 = {"n": 80, "radius": 2.0, "t_ref": 10, "tp_max": 500, "horizon": "10 tp_max"}


def _times(step_scale: float) -> np.ndarray:
    return np.array(
        [
            w.simulate(
                "aggregation", seed=s, sample_every=10, step_scale=step_scale, **FIG11
            ).summary["time_to_aggregate"]
            for s in FRESH
        ],
        dtype=float,
    )


def test_step_scale_defaults_to_the_algorithm_as_written_and_is_validated():
    assert REGISTRY["aggregation"].options["step_scale"] == 1.0
    assert REGISTRY["aggregation_object"].options["step_scale"] == 1.0
    for bad in (0, -1.0, float("nan"), "3", True, None):
        with pytest.raises(ConfigError, match="step_scale"):
            w.primitives.get("aggregation", step_scale=bad)


@pytest.mark.slow
def test_step_scale_three_aggregates_at_the_papers_pace():
    """Figure 11's swarm (N = 80, R_s = 2 r, t_ref = 10, tp_max = 500), 10 tp_max.

    ``time_to_aggregate`` (R_rms at or below 30 % of its start from then on), measured
    over seeds 0-19: with ``step_scale = 3``, 920 ± 373 steps (mean ± sd; 1.8 tp_max,
    standard error of a 10-seed mean 118 steps); as written, 3125 ± 619 steps (6.3
    tp_max). Checked on fresh seeds 100-109: the paper-pace mean below 2.5 tp_max
    (2.8 standard errors above the measured mean; as written it is 6.3 tp_max), and
    as written at least twice as slow (measured ratio 3.4, standard error about 0.5).
    """
    pace, written = _times(3.0), _times(1.0)
    assert not np.isnan(pace).any() and not np.isnan(written).any()
    assert pace.mean() < 2.5 * FIG11["tp_max"]
    assert written.mean() / pace.mean() > 2.0
