"""Timer draws: uniform on 1..tp_max, independent across agents and across draws.

The paper's fresh timer is a uniform integer in ``1..tp_max``. Both engines draw it
from the agent's keyed stream (``Agent.randint``, ``VectorSimulation.randint``); here
many draws of many agents are tallied directly. A draw in ``0..tp_max - 1`` or
``1..tp_max - 1``, one shared by every agent at the same draw index, or the same
number drawn again fails. Tolerances are 4 standard errors (multinomial counts,
correlations of independent samples: 1 / sqrt(n)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.primitives import get
from wospp_des.topology.generators import line

AGENTS, DRAWS, TP_MAX = 200, 100, 10


def draws(engine: str) -> np.ndarray:
    """``(AGENTS, DRAWS)`` timer draws, each agent's in the order it makes them."""
    sim = Simulation(
        line(AGENTS),
        get("synchronization"),
        params=Params(t_ref=1, tp_max=TP_MAX),
        seed=4,
        engine=engine,
    )
    sim.run(0)
    if engine == "simpy":
        return np.array([[a.randint(1, TP_MAX) for _ in range(DRAWS)] for a in sim.agents])
    every = np.arange(AGENTS)
    return np.stack([sim.randint(every, 1, TP_MAX) for _ in range(DRAWS)], axis=1)


@pytest.mark.parametrize("engine", ["simpy", "vector"])
def test_timer_draws_are_uniform_on_one_to_tp_max(engine):
    x = draws(engine)
    values, counts = np.unique(x, return_counts=True)
    assert values.tolist() == list(range(1, TP_MAX + 1))
    p = 1.0 / TP_MAX
    se = math.sqrt(p * (1 - p) / x.size)
    assert np.all(np.abs(counts / x.size - p) < 4 * se), counts
    assert abs(x.mean() - (TP_MAX + 1) / 2) < 4 * math.sqrt((TP_MAX**2 - 1) / 12 / x.size)


@pytest.mark.parametrize("engine", ["simpy", "vector"])
def test_timer_draws_are_independent_across_agents_and_draws(engine):
    x = draws(engine).astype(float)
    across = np.corrcoef(x[:-1].ravel(), x[1:].ravel())[0, 1]  # neighbouring agents, same draw
    successive = np.corrcoef(x[:, :-1].ravel(), x[:, 1:].ravel())[0, 1]  # one agent's next draw
    for r, n in ((across, x[:-1].size), (successive, x[:, 1:].size)):
        assert abs(r) < 4 / math.sqrt(n), (across, successive)
    # no agent repeats another's sequence
    assert len({tuple(row) for row in x.tolist()}) == AGENTS
