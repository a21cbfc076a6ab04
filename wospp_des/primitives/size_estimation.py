"""Estimating the number of swarm members (paper section 5.5, Algorithm 6).

Each agent counts the pings it relays. When its timer fires it stores the count as one
cycle's estimate, resets the count and draws a new random timer. Its opinion ``N_est``
is the mean of its stored counts. Waves that collide are missed, so the estimate is
below the true N (the paper reports N_est ≈ 34 for N = 50).

Metrics: ``n_est_mean`` and ``n_est_std`` over agents, sampled; an agent with no
stored count yet contributes 0, as in the paper's figure 8. Summary: ``n_est_mean``,
``n_est_std``, ``n_true``, ``n_est_dev`` (``(n_est_mean - n_true) / n_true``) and
``n_err_pct`` (the paper's percentage deviation, ``100 * (n_true - n_est_mean) /
n_true``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from wospp_des.primitives.base import Primitive

__all__ = ["SizeEstimation", "SizeState"]


class SizeState:
    """Per-agent memory: the running count and the stored cycle counts (as sum, n)."""

    __slots__ = ("count", "n_cycles", "started", "total")

    def __init__(self) -> None:
        self.started = False
        self.count = 0
        self.total = 0
        self.n_cycles = 0

    @property
    def n_est(self) -> float:
        """The agent's estimate: the mean of its stored counts (0 before the first)."""
        return self.total / self.n_cycles if self.n_cycles else 0.0


class SizeEstimation(Primitive):
    """Algorithm 6: count relays per own cycle; the estimate is their mean.

    Options
    -------
    skip_first
        If true, the first (partial) cycle's count is not stored. The paper stores
        every cycle (default false).
    """

    name = "size_estimation"
    options = {"skip_first": False}

    def setup(self, agent) -> None:
        agent.mem = SizeState()
        agent.random_timer()

    def initiate(self, agent) -> None:
        m = agent.mem
        if m.started or not self.opts["skip_first"]:
            m.total += m.count
            m.n_cycles += 1
        m.started = True
        m.count = 0
        agent.random_timer()

    def relay(self, agent, pings) -> None:
        agent.mem.count += 1

    def _estimates(self, sim) -> np.ndarray:
        return np.array([a.mem.n_est for a in sim.agents if a.alive], dtype=float)

    def sample(self, sim) -> dict[str, float]:
        est = self._estimates(sim)
        return {"n_est_mean": float(est.mean()), "n_est_std": float(est.std())}

    def summarize(self, sim, metrics) -> dict[str, Any]:
        est = self._estimates(sim)
        n = int(sum(1 for a in sim.agents if a.alive))
        mean = float(est.mean())
        return {
            "n_est_mean": mean,
            "n_est_std": float(est.std()),
            "n_true": n,
            "n_est_dev": (mean - n) / n,
            "n_err_pct": 100.0 * (n - mean) / n,
        }

    def agent_table(self, sim) -> dict[str, list]:
        return {
            "n_est": [a.mem.n_est for a in sim.agents],
            "cycles": [a.mem.n_cycles for a in sim.agents],
        }
