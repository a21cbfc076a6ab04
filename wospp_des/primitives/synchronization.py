"""Synchronisation (paper section 5.2, Algorithm 3).

Every agent starts with a random timer; both code blocks reset the timer to
``tp_max``. The first wave resets every agent it reaches, so afterwards the swarm pings
within the time a wave needs to cross it.

Metrics: ``dphi_max`` (the order parameter Δφ_max, radians) sampled over time;
summary ``dphi_max_final`` (last sample), ``synced`` (Δφ_max at or below
``threshold`` from some sample time to the last sample), ``time_to_sync`` (first sample
time from which Δφ_max stays at or below ``threshold``; NaN when not ``synced``) and
``sync_threshold``. The default
threshold is the phase a wave needs to cross the swarm, ``2*pi*(D + 1)/tp_max`` with D
the hop diameter.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from wospp_des.engine.primitive import Metric, Option, Primitive
from wospp_des.errors import ConfigError
from wospp_des.metrics import dphi_max, first_time_stays, hop_diameter

if TYPE_CHECKING:
    import pandas as pd

    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import SwarmAPI
    from wospp_des.engine.channel import Ping

__all__ = ["Synchronization"]


class Synchronization(Primitive):
    """Algorithm 3: reset the timer to ``tp_max`` in both code blocks.

    Options
    -------
    threshold
        Δφ_max (radians) counted as synchronised; ``None`` means
        ``2*pi*(hop diameter + 1)/tp_max``.
    """

    name = "synchronization"
    options = {"threshold": None}
    about = "Paper 5.2, Algorithm 3: both code blocks reset the timer, so the swarm pings in step."
    option_specs = (
        Option(
            "threshold",
            "number in (0, 2 pi], or absent",
            "Δφ_max counted as synchronised; absent: 2 pi (D + 1) / tp_max, the phase a wave "
            "needs to cross the swarm (D its hop diameter).",
            "rad",
        ),
    )
    metric_specs = (
        Metric(
            "dphi_max",
            "series",
            "Order parameter Δφ_max: the largest phase difference between the alive agents' "
            "timers (phase = 2 pi timer / tp_max).",
            "rad",
        ),
        Metric(
            "dphi_max_final",
            "summary",
            "Δφ_max at the last sample.",
            "rad",
            nan="no sample was taken",
        ),
        Metric(
            "synced",
            "summary",
            "Δφ_max stays at or below the threshold from some sample to the last.",
            type="bool",
        ),
        Metric(
            "time_to_sync",
            "summary",
            "First sample time from which Δφ_max stays at or below the threshold.",
            "steps",
            nan="not synced",
        ),
        Metric(
            "sync_threshold",
            "summary",
            "The threshold used: option threshold, or its default for this run's graph and tp_max.",
            "rad",
        ),
    )

    def validate(self) -> None:
        """Check ``threshold``: in (0, 2 pi] or absent."""
        th = self.opts["threshold"]
        if th is not None and not (isinstance(th, int | float) and 0 < th <= 2 * math.pi):
            raise ConfigError(
                f"primitive.threshold must be in (0, 2*pi], got {th!r}", key="params.threshold"
            )

    def begin(self, sim: SwarmAPI) -> None:
        """Default threshold: 2 pi (hop diameter + 1) / tp_max."""
        th = self.opts["threshold"]
        if th is None:
            th = 2.0 * math.pi * (hop_diameter(sim.graph) + 1) / sim.params.tp_max
        self.threshold = float(th)

    def initiate(self, agent: Agent) -> None:
        """Broadcast and wait a full period ``tp_max``."""
        agent.set_timer(agent.params.tp_max)

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """Reset the timer to ``tp_max``: the agent joins the wave's phase."""
        agent.set_timer(agent.params.tp_max)

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """The largest phase difference between agents' timers."""
        timers = [a.timer_at - sim.now for a in sim.agents if a.alive and a.timer_at is not None]
        return {"dphi_max": dphi_max(timers, sim.params.tp_max)}

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """Final phase difference and time to synchronise."""
        s = metrics[metrics["metric"] == "dphi_max"]
        final = float(s["value"].iloc[-1]) if len(s) else math.nan
        t_sync = first_time_stays(s["time"], s["value"] <= self.threshold + 1e-12)
        return {
            "dphi_max_final": final,
            "synced": not math.isnan(t_sync),
            "time_to_sync": t_sync,
            "sync_threshold": self.threshold,
        }

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """Each agent's remaining timer."""
        return {"timer": [a.timer_remaining for a in sim.agents]}

    # -- vector form (wospp_des.engine.vector): the same blocks on arrays of agents ----
    #: Its vector forms keep run state in per-agent arrays: runs batch (vector.batch).
    vector_batch = True
    #: tp_max is read through vs.random_timer and vs.tp_max_of only: it may vary in a batch.
    vector_batch_tp_max = True
    #: Run-level state that differs between the runs of a batch (read by summarize only).
    vector_run_state = ("threshold",)

    def vector_setup(self, vs) -> None:
        """Vector form of :meth:`setup`."""
        vs.random_timer(np.arange(vs.n))

    def vector_initiate(self, vs, agents) -> None:
        """Vector form of :meth:`initiate`."""
        vs.set_timer(agents, vs.tp_max_of(agents))

    def vector_relay(self, vs, agents, pings) -> None:
        """Vector form of :meth:`relay`."""
        vs.set_timer(agents, vs.tp_max_of(agents))

    def vector_sample(self, vs) -> dict[str, float]:
        """Vector form of :meth:`sample`."""
        t = vs.timer_at[vs.alive & (vs.timer_at >= 0)]
        return {"dphi_max": dphi_max(t - vs.now, vs.params.tp_max)}

    vector_summarize = summarize

    def vector_agent_table(self, vs) -> dict[str, list]:
        """Vector form of :meth:`agent_table`."""
        now = vs.now
        return {"timer": [None if t < 0 else t - now for t in vs.timer_at.tolist()]}
