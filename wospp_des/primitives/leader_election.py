"""Leader election (paper section 5.1, Algorithm 2).

All agents start as candidates with random timers. An agent that hears a ping stops
being a candidate and deactivates its timer; a candidate that initiates draws a new
random timer. After a few rounds one candidate is left: the leader.

Metrics: ``candidates`` over time; summary ``candidates_final``, ``leader_found``
(exactly one candidate at the horizon), ``time_to_one_leader`` (the exact time from
which exactly one candidate is left until the horizon; NaN when there is not exactly
one at the horizon, e.g. when a wave that came back retired the last one, see
``docs/waves.md``) and ``leader`` (the node id, when exactly one is left).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from wospp_des.engine.primitive import Metric, Primitive

if TYPE_CHECKING:
    import pandas as pd

    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import SwarmAPI
    from wospp_des.engine.channel import Ping

__all__ = ["LeaderElection"]


class LeaderElection(Primitive):
    """Algorithm 2: relaying ends candidacy; candidates keep initiating."""

    #: Time the candidate count first fell to one (set by the vectorised engine's relay).
    time_to_one: float

    name = "leader_election"
    about = "Paper 5.1, Algorithm 2: relaying a wave ends candidacy; the last candidate leads."
    metric_specs = (
        Metric("candidates", "series", "Alive agents that are still candidates.", "agents"),
        Metric("candidates_final", "summary", "Candidates left at the horizon.", "agents", "int"),
        Metric(
            "leader_found", "summary", "Exactly one candidate is left at the horizon.", type="bool"
        ),
        Metric(
            "time_to_one_leader",
            "summary",
            "Time from which exactly one candidate is left until the horizon (exact, not sampled).",
            "steps",
            nan="not exactly one candidate at the horizon",
        ),
        Metric(
            "leader",
            "summary",
            "Node id of the one candidate left.",
            type="node id",
            nan="not exactly one candidate at the horizon (missing)",
        ),
    )

    def begin(self, sim: SwarmAPI) -> None:
        """No candidates counted yet."""
        self.candidates = 0
        #: Time from which exactly one candidate has been left (NaN while not one).
        self.one_since = math.nan

    def _count(self, change: int, now: float) -> None:
        self.candidates += change
        # a float whatever the clock's type (integer times with integer delays)
        self.one_since = float(now) if self.candidates == 1 else math.nan

    def setup(self, agent: Agent) -> None:
        """Every agent starts as a candidate with a random timer."""
        if agent.mem is not True:
            self._count(+1, agent.now)
        agent.mem = True  # candidate
        agent.random_timer()

    def initiate(self, agent: Agent) -> None:
        """A candidate broadcasts and draws its next timer."""
        agent.random_timer()

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """Relaying a wave ends candidacy."""
        agent.deactivate_timer()
        self.leave(agent)

    def leave(self, agent: Agent) -> None:
        """The agent is no longer a candidate (it relayed, or it failed)."""
        if agent.mem:
            agent.mem = False
            self._count(-1, agent.now)

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """The number of candidates left."""
        return {"candidates": float(sum(1 for a in sim.agents if a.alive and a.mem))}

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """Candidates left, the leader if one, and when one candidate was left."""
        left = [a.label for a in sim.agents if a.alive and a.mem]
        found = len(left) == 1
        return {
            "candidates_final": len(left),
            "leader_found": found,
            "time_to_one_leader": self.one_since if found else math.nan,
            "leader": left[0] if found else None,
        }

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """Candidate flag per agent."""
        return {"candidate": [bool(a.mem) for a in sim.agents]}

    # -- vector form (wospp_des.engine.vector): the same blocks on arrays of agents ----
    def vector_setup(self, vs) -> None:
        """Vector form of :meth:`setup`."""
        self.candidate = np.ones(vs.n, dtype=bool)
        self._count(vs.n, vs.now)
        vs.random_timer(np.arange(vs.n))

    def vector_initiate(self, vs, agents) -> None:
        """Vector form of :meth:`initiate`."""
        vs.random_timer(agents)

    def vector_relay(self, vs, agents, pings) -> None:
        """Vector form of :meth:`relay`; notes when the count first reaches one."""
        vs.deactivate_timer(agents)
        leaving = agents[self.candidate[agents]]
        self.candidate[leaving] = False
        if leaving.size:
            # one at a time, as the SimPy engine counts: the last change decides
            self._count(-leaving.size, vs.now)

    def vector_sample(self, vs) -> dict[str, float]:
        """Vector form of :meth:`sample`."""
        return {"candidates": float(np.count_nonzero(vs.alive & self.candidate))}

    def vector_summarize(self, vs, metrics) -> dict[str, Any]:
        """Vector form of :meth:`summarize`."""
        left = [vs.labels[i] for i in np.flatnonzero(vs.alive & self.candidate).tolist()]
        found = len(left) == 1
        return {
            "candidates_final": len(left),
            "leader_found": found,
            "time_to_one_leader": self.one_since if found else math.nan,
            "leader": left[0] if found else None,
        }

    def vector_agent_table(self, vs) -> dict[str, list]:
        """Vector form of :meth:`agent_table`."""
        return {"candidate": self.candidate.tolist()}
