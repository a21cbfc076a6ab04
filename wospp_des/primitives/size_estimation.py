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

Option ``window``: the estimate is the mean of the last ``window`` stored counts
instead of all of them, so it follows a swarm that loses or gains members within about
``window`` cycles (the paper's full mean, the default ``None``, adapts ever more
slowly as counts accumulate).
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from wospp_des.errors import ConfigError
from wospp_des.primitives.base import Primitive

__all__ = ["SizeEstimation", "SizeState"]


class SizeState:
    """Per-agent memory: the running count and the stored cycle counts (as sum, n)."""

    __slots__ = ("count", "n_cycles", "recent", "started", "total")

    def __init__(self, window: int | None = None) -> None:
        self.started = False
        self.count = 0
        self.total = 0
        self.n_cycles = 0
        self.recent: deque[int] | None = deque(maxlen=window) if window else None

    def store(self, count: int) -> None:
        """Store one cycle's count."""
        self.total += count
        self.n_cycles += 1
        if self.recent is not None:
            self.recent.append(count)

    @property
    def n_est(self) -> float:
        """The agent's estimate: the mean of its stored counts (0 before the first).

        With a window, the mean of the last ``window`` stored counts.
        """
        if self.recent is not None:
            return sum(self.recent) / len(self.recent) if self.recent else 0.0
        return self.total / self.n_cycles if self.n_cycles else 0.0


class SizeEstimation(Primitive):
    """Algorithm 6: count relays per own cycle; the estimate is their mean.

    Options
    -------
    skip_first
        If true, the first (partial) cycle's count is not stored. The paper stores
        every cycle (default false).
    window
        If set (an integer >= 1), the estimate is the mean of the last ``window``
        stored counts; ``None`` (default) is the paper's mean of all of them.
    """

    name = "size_estimation"
    options = {"skip_first": False, "window": None}

    def validate(self) -> None:
        w = self.opts["window"]
        if w is not None and (not isinstance(w, int) or isinstance(w, bool) or w < 1):
            raise ConfigError(f"primitive.window must be an integer >= 1 or absent, got {w!r}")

    def setup(self, agent) -> None:
        agent.mem = SizeState(self.opts["window"])
        agent.random_timer()

    def initiate(self, agent) -> None:
        m = agent.mem
        if m.started or not self.opts["skip_first"]:
            m.store(m.count)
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
