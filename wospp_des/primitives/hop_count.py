"""Beyond one bit: waves that carry a hop count (paper section 7).

Every ping carries an integer payload: the hop distance of its sender from the wave's
initiator (the initiator sends 0). A receiver's hop count is the smallest payload it
hears plus one. With ``limit = L`` an agent whose hop count reaches L hears the wave
but does not relay it (it goes back to inactive without a ping), so a wave reaches
exactly the agents within L hops of its initiator. This is the amorphous-computing
gradient; the 1-bit primitives are untouched (their payload stays ``None``).

An agent at the limit ignores further pings for ``t_activate + t_ref`` steps (what
refractoriness would do had it relayed), so a wave arriving over several links with
different delays is counted once.

Like Algorithm 6, each agent counts the waves it hears during one own cycle and, at
each initiation, stores the count; its estimate ``local_est`` is the mean of the
stored counts: the number of *other* agents within L hops (the whole swarm without a
limit). With ``source`` set, only that agent (a node id) initiates and every other
agent's ``hops`` is its hop distance from the source.

Metrics (sampled). Without a source: ``local_est_mean`` over alive agents and
``local_true_mean`` (mean number of other alive agents within L hops on the alive
subgraph). With a source: ``reached_frac`` (other alive agents that have heard a wave)
and ``hops_exact_frac`` (of those, the fraction whose hop count equals their hop
distance from the source). Summary: the last sample of each, ``hop_limit`` and,
without a source, ``local_est_dev`` (``(local_est_mean - local_true_mean) /
local_true_mean``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import networkx as nx
import numpy as np
import pandas as pd

from wospp_des.engine.primitive import Metric, Option, Primitive
from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import AgentAPI, SwarmAPI
    from wospp_des.engine.channel import Ping

__all__ = ["HopCount", "HopState", "ball_sizes"]


def ball_sizes(graph: nx.Graph, nodes: list, limit: int | None) -> dict:
    """Number of other ``nodes`` within ``limit`` hops of each node, on their subgraph.

    ``limit = None`` means unlimited (the size of the node's component minus one).
    """
    sub = graph.subgraph(nodes)
    return {v: len(nx.single_source_shortest_path_length(sub, v, cutoff=limit)) - 1 for v in nodes}


class HopState:
    """Per-agent memory: hop count, wave counts per cycle and their running total."""

    __slots__ = ("count", "deaf_until", "hops", "n_cycles", "total")

    def __init__(self) -> None:
        self.hops: int | None = None
        self.count = 0
        self.total = 0
        self.n_cycles = 0
        self.deaf_until = -math.inf

    @property
    def local_est(self) -> float:
        """Mean of the stored per-cycle counts (0 before the first)."""
        return self.total / self.n_cycles if self.n_cycles else 0.0


class HopCount(Primitive):
    """Waves with a hop-count payload, optionally range-limited.

    Options
    -------
    limit
        Largest hop count that is heard (an integer >= 1), or ``None`` for no limit.
    source
        Node id of the only initiator, or ``None`` (every agent initiates, with random
        timers as in size estimation).
    """

    name = "hop_count"
    carries_payloads = True  # every ping carries its sender's hop count
    options = {"limit": None, "source": None}
    about = "Waves carrying a hop count (paper 7): range-limited waves, local counts, hops."
    option_specs = (
        Option(
            "limit",
            "integer >= 1, or absent",
            "Largest hop count that is heard (a wave "
            "reaches the agents within limit hops of its initiator); absent: no limit.",
            "hops",
        ),
        Option(
            "source",
            "node id, or absent",
            "The only initiator; absent: every agent initiates with random timers.",
        ),
    )
    _src = "with a source"
    _nosrc = "without a source"
    metric_specs = (
        Metric(
            "local_est_mean",
            "both",
            "Mean estimate over alive agents of the number of other agents within limit hops.",
            "agents",
            when=_nosrc,
        ),
        Metric(
            "local_true_mean",
            "both",
            "Mean true number of other alive agents within limit hops (on the alive subgraph).",
            "agents",
            when=_nosrc,
        ),
        Metric(
            "local_est_dev",
            "summary",
            "(local_est_mean - local_true_mean) / local_true_mean.",
            "fraction",
            nan="local_true_mean is 0",
            when=_nosrc,
        ),
        Metric(
            "reached_frac",
            "both",
            "Fraction of the other alive agents that have heard a wave.",
            "fraction",
            nan="no other alive agent",
            when=_src,
        ),
        Metric(
            "hops_exact_frac",
            "both",
            "Of those, the fraction whose hop count equals their hop distance from the source.",
            "fraction",
            nan="no agent reached",
            when=_src,
        ),
        Metric(
            "hop_limit", "summary", "The option limit.", "hops", "int", nan="no limit (missing)"
        ),
    )
    del _src, _nosrc

    def validate(self) -> None:
        """Check ``limit``: an integer >= 1 or absent."""
        lim = self.opts["limit"]
        if lim is not None and (not isinstance(lim, int) or isinstance(lim, bool) or lim < 1):
            raise ConfigError(
                f"primitive.limit must be an integer >= 1 or absent, got {lim!r}",
                key="params.limit",
            )

    def begin(self, sim: SwarmAPI) -> None:
        """Resolve ``source`` to an agent index (``None``: every agent counts its own
        neighbourhood).
        """
        src = self.opts["source"]
        self._source: int | None = None
        if src is not None:
            labels = list(sim.graph.nodes)
            if src not in labels:
                raise ConfigError(
                    f"primitive.source: {src!r} is not a node of the topology", key="params.source"
                )
            self._source = labels.index(src)
        self._truth_key: tuple | None = None
        self._truth: dict = {}
        self._dist_key: tuple | None = None
        self._dist: dict = {}

    def setup(self, agent: Agent) -> None:
        """Fresh hop state; the source (or, without one, every agent) starts a timer."""
        agent.mem = HopState()
        if self._source is None or agent.index == self._source:
            agent.random_timer()
        else:
            agent.deactivate_timer()
        if agent.index == self._source:
            agent.mem.hops = 0

    def initiate(self, agent: Agent) -> None:
        """Close the counting cycle and broadcast hop count 0."""
        m = agent.mem
        m.total += m.count
        m.n_cycles += 1
        m.count = 0
        agent.payload = 0
        agent.random_timer()

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """Take one more than the smallest hop count heard, pass it on, and count the ping."""
        m = agent.mem
        now = agent.now
        if now < m.deaf_until:
            agent.go_silent()
            return
        hops = 1 + min(p.payload if p.payload is not None else 0 for p in pings)
        m.hops = hops if agent.index != self._source else 0
        m.count += 1
        limit = self.opts["limit"]
        if limit is not None and hops >= limit:
            m.deaf_until = now + agent.params.t_activate + agent.params.t_ref
            agent.go_silent()
        else:
            agent.payload = hops

    # -- measurement ------------------------------------------------------------
    def _alive(self, sim: SwarmAPI) -> list[AgentAPI]:
        return [a for a in sim.agents if a.alive]

    def local_truth(self, sim: SwarmAPI) -> dict:
        """Other alive agents within ``limit`` hops, per alive node id (cached)."""
        alive = tuple(a.label for a in self._alive(sim))
        if alive != self._truth_key:
            self._truth = ball_sizes(sim.graph, list(alive), self.opts["limit"])
            self._truth_key = alive
        return self._truth

    def _hop_distance(self, sim: SwarmAPI, source: int) -> dict:
        alive = tuple(a.label for a in self._alive(sim))
        if alive != self._dist_key:
            src = sim.agents[source].label
            sub = sim.graph.subgraph(alive)
            self._dist = (
                nx.single_source_shortest_path_length(sub, src, cutoff=self.opts["limit"])
                if src in sub
                else {}
            )
            self._dist_key = alive
        return self._dist

    def _measure(self, sim: SwarmAPI) -> dict[str, float]:
        alive = self._alive(sim)
        if not alive:
            return {}
        if self._source is None:
            truth = self.local_truth(sim)
            return {
                "local_est_mean": float(np.mean([a.mem.local_est for a in alive])),
                "local_true_mean": float(np.mean([truth[a.label] for a in alive])),
            }
        dist = self._hop_distance(sim, self._source)
        others = [a for a in alive if a.index != self._source]
        reached = [a for a in others if a.mem.hops is not None]
        exact = [a for a in reached if dist.get(a.label) == a.mem.hops]
        return {
            "reached_frac": len(reached) / len(others) if others else math.nan,
            "hops_exact_frac": len(exact) / len(reached) if reached else math.nan,
        }

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """Mean estimates against the true hop distances or neighbourhood sizes."""
        return self._measure(sim)

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """The sample's measures plus the relative deviations from the truth."""
        out: dict[str, Any] = self._measure(sim)
        if "local_true_mean" in out:
            t = out["local_true_mean"]
            out["local_est_dev"] = (out["local_est_mean"] - t) / t if t else math.nan
        out["hop_limit"] = self.opts["limit"]
        return out

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """Each agent's hop count and local estimate."""
        return {
            "hops": [a.mem.hops for a in sim.agents],
            "local_est": [a.mem.local_est for a in sim.agents],
        }
