"""Size estimation where the count can be worked out: a swarm without collisions.

On a complete graph every wave reaches every other agent in one hop, and with the
default expiry rule a timer that expires during a wave waits until the wave is over,
so waves do not collide (unless two timers expire at the same step). An agent then
counts, per own cycle, the initiations of the N - 1 others: they initiate at the rate
it does, so N_est is N - 1 less the rare collisions.
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from wospp_des import Params, Simulation
from wospp_des.primitives import SizeEstimation


def test_size_estimate_without_collisions_is_n_minus_one():
    """N=10 complete graph, t_ref=2, tp_max=1000, 50 tp_max, 10 fresh seeds 1000-1009.

    Measured over tuning seeds 0-19: N_est 8.874 ± 0.0105 (mean ± SE; sd 0.047): N - 1 = 9
    less 1.4 % of collisions. The fresh-seed mean must lie within ± 0.06 of it (about
    3 SE of the difference). An agent that also counted its own waves would report
    about 9.86.
    """
    est = [
        Simulation(
            nx.complete_graph(10), SizeEstimation, params=Params(t_ref=2, tp_max=1000), seed=seed
        )
        .run("50 tp_max")
        .summary["n_est_mean"]
        for seed in range(1000, 1010)
    ]
    assert abs(float(np.mean(est)) - 8.874) < 0.06, est
    assert max(est) < 9.0  # never above N - 1
