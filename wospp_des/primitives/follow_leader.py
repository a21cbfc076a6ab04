"""Moving collectively: follow a leader (paper section 5.8, Algorithm 9).

A leader initiates pings (fresh random timers) and moves along a trajectory; every
other agent deactivates its timer when it relays, stops being a leader, and steps ``d``
towards the mean direction of the pings it heard. The swarm first aggregates towards
the leader, then trails behind it in a line.

Choosing the leader (option ``leader``):

``"farthest"`` (default)
    the agent farthest along the heading (largest projection of its position on the
    heading), as in figure 14 where the leader starts at the swarm's front;
a node id
    that agent;
``"elect"``
    leader election first. If agents come out of a ``leader_election`` phase of a
    sequential composition, its remaining candidates are the leaders; otherwise every
    agent starts as a candidate and Algorithm 9 runs verbatim -- candidates initiate,
    relaying ends candidacy, so the election happens while the swarm gathers.

Trajectory: every agent that is a leader moves ``speed`` along ``heading`` at the end
of every step from ``start`` steps after the primitive began (a straight line). The
default speed, ``d / tp_max``, is about half the mean speed of a follower (one step
``d`` per wave, one wave per ``tp_max / 2`` on average), so followers can keep up.

Metrics (sampled): ``r_rms``, ``centroid_x``, ``centroid_y``; ``leaders`` (agents that
are leaders), ``leader_dist`` (mean distance of the followers to the nearest leader),
``leader_x``, ``leader_y`` (position of the lowest-index leader) and
``follow_fraction``: the share of followers in a connected component of the unit-disc
graph at range ``follow_range`` (default: the perception range) that contains a leader
-- the followers a leader's waves can reach, hence those still following.

Summary: ``leader`` (node id of the lowest-index leader at the end), ``leaders_final``,
``leader_dist_mean`` (mean of ``leader_dist`` over samples from ``start`` on),
``leader_dist_max``, ``leader_dist_final``, ``follow_fraction`` (final),
``follow_fraction_min`` (over samples from ``start`` on), ``leader_travel`` (distance
the final leader moved) and ``centroid_travel`` (displacement of the centroid along
the heading).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from wospp_des.engine import rng as keyed
from wospp_des.engine.kernel import Phase
from wospp_des.engine.mobility import disc_components
from wospp_des.engine.primitive import Metric, Option
from wospp_des.engine.simulation import simpy_simulation
from wospp_des.errors import ConfigError
from wospp_des.primitives.aggregation import series
from wospp_des.primitives.locomotion import Locomotion, positions, positive_or_none

if TYPE_CHECKING:
    import pandas as pd

    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import SwarmAPI
    from wospp_des.engine.channel import Ping

__all__ = ["FollowLeader", "FollowState"]

#: Integer key of the heading draw (kept away from agent indices).
_HEADING_KEY = 1 << 40


class FollowState:
    """Per-agent memory: whether the agent considers itself a leader."""

    __slots__ = ("leader",)

    def __init__(self, leader: bool) -> None:
        self.leader = leader

    def __repr__(self) -> str:
        return f"FollowState(leader={self.leader})"


class FollowLeader(Locomotion):
    """Algorithm 9: leaders initiate and move along a line; followers move towards pings.

    Options
    -------
    step, perception_range
        See :class:`~wospp_des.primitives.locomotion.Locomotion`.
    leader
        ``"farthest"``, ``"elect"`` or a node id (see the module docstring).
    heading
        Direction of the trajectory in radians (0 = +x), or ``"random"``: uniform,
        drawn from the run's keyed stream when the primitive begins.
    speed
        Leader speed (``r`` per step); ``None`` means ``step / tp_max``.
    start
        Steps after the primitive began at which leaders start moving.
    follow_range
        Range of the unit-disc graph used for ``follow_fraction``; ``None`` means the
        perception range.
    """

    name = "follow_leader"
    about = "Paper 5.8, Algorithm 9: a leader pings and moves; the others follow its waves."
    option_specs: ClassVar[tuple[Option, ...]] = (
        *Locomotion.option_specs,
        Option(
            "leader",
            '"farthest", "elect", or a node id',
            "The leader: the agent farthest "
            "along the heading; the candidates left by leader election (a preceding "
            "leader_election phase, or Algorithm 9 verbatim); or that agent.",
        ),
        Option(
            "heading",
            'number, or "random"',
            "Direction of the leaders' straight "
            "trajectory (0 = +x); random: uniform, a keyed draw when the primitive begins.",
            "rad",
        ),
        Option(
            "speed",
            "number >= 0, or absent",
            "Leader speed; absent: step / tp_max (about half a follower's mean speed).",
            "r/step",
        ),
        Option(
            "start",
            "number >= 0",
            "Steps after the primitive began at which the leaders start moving.",
            "steps",
        ),
        Option(
            "follow_range",
            "number > 0, or absent",
            "Range of the unit-disc graph used for follow_fraction; absent: the perception range.",
            "r",
        ),
    )
    _lead = "no leader left"
    metric_specs: ClassVar[tuple[Metric, ...]] = (
        *Locomotion.metric_specs,
        Metric("leaders", "series", "Alive agents that are leaders.", "agents"),
        Metric(
            "leader_dist",
            "series",
            "Mean distance of the followers to their nearest leader.",
            "r",
            nan=_lead,
        ),
        Metric("leader_x", "series", "Position of the lowest-index leader, x.", "r", nan=_lead),
        Metric("leader_y", "series", "Position of the lowest-index leader, y.", "r", nan=_lead),
        Metric(
            "follow_fraction",
            "both",
            "Share of followers in a component (unit-disc graph at "
            "follow_range) that holds a leader: those still following (0 without a "
            "leader).",
            "fraction",
            nan="no sample",
        ),
        Metric(
            "leader",
            "summary",
            "Node id of the lowest-index leader at the end.",
            type="node id",
            nan=_lead + " (missing)",
        ),
        Metric("leaders_final", "summary", "Leaders at the end.", "agents", "int"),
        Metric(
            "leader_dist_mean",
            "summary",
            "Mean of leader_dist over the samples from start on.",
            "r",
            nan="no sample from start on, or " + _lead,
        ),
        Metric(
            "leader_dist_max",
            "summary",
            "Largest leader_dist from start on.",
            "r",
            nan="no sample from start on, or " + _lead,
        ),
        Metric(
            "leader_dist_final",
            "summary",
            "leader_dist at the last sample.",
            "r",
            nan="no sample, or " + _lead,
        ),
        Metric(
            "follow_fraction_min",
            "summary",
            "Smallest follow_fraction from start on.",
            "fraction",
            nan="no sample from start on",
        ),
        Metric("heading", "summary", "The leaders' heading used (the draw, for random).", "rad"),
        Metric("leader_travel", "summary", "Distance the final leader moved.", "r", nan=_lead),
        Metric(
            "centroid_travel", "summary", "Displacement of the centroid along the heading.", "r"
        ),
    )
    del _lead
    options: ClassVar[dict[str, Any]] = {
        **Locomotion.options,
        "leader": "farthest",
        "heading": 0.0,
        "speed": None,
        "start": 0,
        "follow_range": None,
    }

    def validate(self) -> None:
        """Check ``heading``: ``"random"`` or a finite angle in radians."""
        super().validate()
        h = self.opts["heading"]
        if h != "random" and (
            isinstance(h, bool) or not isinstance(h, int | float) or not math.isfinite(h)
        ):
            raise ConfigError(
                f"primitive.heading must be radians or 'random', got {h!r}", key="params.heading"
            )
        sp = self.opts["speed"]
        if sp is not None and (
            isinstance(sp, bool) or not isinstance(sp, int | float) or not 0 <= sp < math.inf
        ):
            raise ConfigError(
                f"primitive.speed must be a finite number >= 0, got {sp!r}", key="params.speed"
            )
        st = self.opts["start"]
        if isinstance(st, bool) or not isinstance(st, int | float) or not 0 <= st < math.inf:
            raise ConfigError(
                f"primitive.start must be a number of steps >= 0, got {st!r}", key="params.start"
            )
        positive_or_none("follow_range", self.opts["follow_range"])

    def begin(self, sim: SwarmAPI) -> None:
        """Fix the start time and the leaders' heading (a keyed draw for ``"random"``)."""
        super().begin(sim)
        self.t0 = sim.now
        h = self.opts["heading"]
        if h == "random":
            u = keyed.uniform(sim.keys.primitive, _HEADING_KEY, keyed.time_key(sim.now))
            h = 2.0 * math.pi * u
        self.theta = float(h)
        self.ux = math.cos(self.theta)
        self.uy = math.sin(self.theta)
        sp = self.opts["speed"]
        self.speed = float(sp) if sp is not None else self.step / sim.params.tp_max
        fr = self.opts["follow_range"]
        self.follow_range = float(fr) if fr is not None else self.channel.range
        labels = list(sim.graph.nodes)
        choice = self.opts["leader"]
        if choice == "farthest":
            x, y = positions(sim, alive_only=False)
            self.fixed: int | None = int(np.argmax(x * self.ux + y * self.uy))
        elif choice == "elect":
            self.fixed = None
        else:
            if choice not in labels:
                raise ConfigError(
                    f"primitive.leader: no agent {choice!r} in the topology", key="params.leader"
                )
            self.fixed = labels.index(choice)
        self.leaders: set[int] = set()
        self.inherited = choice == "elect" and any(
            a.mem is True for a in sim.agents
        )  # candidates of a preceding leader_election phase
        self.start_pos: dict[int, tuple[float, float]] = {}
        self.sim = simpy_simulation(sim, f"primitive {self.name!r} (moving agents)")
        self.sim.call_at(sim.now + 1, self._tick, Phase.TIMER)

    def _is_leader_at_start(self, agent) -> bool:
        if self.fixed is not None:
            return agent.index == self.fixed
        if self.inherited:
            return agent.mem is True
        return True

    def setup(self, agent: Agent) -> None:
        """Make the chosen agents leaders (they signal) and the rest followers."""
        lead = self._is_leader_at_start(agent)
        agent.mem = FollowState(lead)
        if lead:
            self.leaders.add(agent.index)
            self.start_pos[agent.index] = self.position(agent)
            agent.random_timer()
        else:
            self.leaders.discard(agent.index)
            agent.deactivate_timer()

    def initiate(self, agent: Agent) -> None:
        """A broadcasting agent is a leader."""
        agent.mem.leader = True
        self.leaders.add(agent.index)
        agent.random_timer()

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """Relaying ends leadership; followers step towards the pings' senders."""
        agent.deactivate_timer()
        if agent.mem.leader:
            agent.mem.leader = False
            self.leaders.discard(agent.index)
        self.towards(agent, pings)

    def _tick(self) -> None:
        """End of a step: every leader moves ``speed`` along the heading."""
        if self.ended:
            return
        sim = self.sim
        if sim.now - self.t0 > self.opts["start"] and self.speed > 0:
            dx = self.speed * self.ux
            dy = self.speed * self.uy
            for i in sorted(self.leaders):
                agent = sim.agents[i]
                if agent.alive:
                    agent.move(dx, dy)
        sim.call_at(sim.now + 1, self._tick, Phase.TIMER)

    # -- measurement -----------------------------------------------------------------------
    def _leader_indices(self, sim) -> list[int]:
        return sorted(i for i in self.leaders if sim.agents[i].alive)

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """Geometry, number of leaders, leader position and the followers' distance to it."""
        out = self.geometry(sim)
        lead = self._leader_indices(sim)
        out["leaders"] = float(len(lead))
        xs, ys = sim.channel.positions()
        foll = [a.index for a in sim.agents if a.alive and a.index not in self.leaders]
        if not lead:
            out.update(leader_dist=math.nan, follow_fraction=0.0)
            out.update(leader_x=math.nan, leader_y=math.nan)
            return out
        out["leader_x"] = xs[lead[0]]
        out["leader_y"] = ys[lead[0]]
        if not foll:
            out.update(leader_dist=0.0, follow_fraction=1.0)
            return out
        lx = np.array([xs[i] for i in lead])
        ly = np.array([ys[i] for i in lead])
        fx = np.array([xs[i] for i in foll])
        fy = np.array([ys[i] for i in foll])
        d = np.hypot(fx[:, None] - lx[None, :], fy[:, None] - ly[None, :]).min(axis=1)
        out["leader_dist"] = float(d.mean())
        labels = disc_components(
            np.concatenate([lx, fx]), np.concatenate([ly, fy]), self.follow_range
        )
        with_leader = set(labels[: len(lead)].tolist())
        out["follow_fraction"] = float(np.mean([lab in with_leader for lab in labels[len(lead) :]]))
        return out

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """How far the leader travelled and how well the swarm followed after ``start``."""
        lead = self._leader_indices(sim)
        dist = series(metrics, "leader_dist")
        ff = series(metrics, "follow_fraction")
        after = dist["time"] >= self.t0 + self.opts["start"]
        d_after = dist.loc[after, "value"]
        f_after = ff.loc[ff["time"] >= self.t0 + self.opts["start"], "value"]
        cx = series(metrics, "centroid_x")["value"]
        cy = series(metrics, "centroid_y")["value"]
        out: dict[str, Any] = {
            "leader": sim.agents[lead[0]].label if lead else None,
            "leaders_final": len(lead),
            "leader_dist_mean": float(d_after.mean()) if len(d_after) else math.nan,
            "leader_dist_max": float(d_after.max()) if len(d_after) else math.nan,
            "leader_dist_final": float(dist["value"].iloc[-1]) if len(dist) else math.nan,
            "follow_fraction": float(ff["value"].iloc[-1]) if len(ff) else math.nan,
            "follow_fraction_min": float(f_after.min()) if len(f_after) else math.nan,
            "heading": self.theta,
        }
        if lead and lead[0] in self.start_pos:
            x0, y0 = self.start_pos[lead[0]]
            xs, ys = sim.channel.positions()
            out["leader_travel"] = math.hypot(xs[lead[0]] - x0, ys[lead[0]] - y0)
        else:
            out["leader_travel"] = math.nan
        if len(cx):
            out["centroid_travel"] = float(
                (cx.iloc[-1] - cx.iloc[0]) * self.ux + (cy.iloc[-1] - cy.iloc[0]) * self.uy
            )
        return out

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """Leader flag and final positions."""
        xs, ys = sim.channel.positions()
        return {
            "leader": [bool(a.mem.leader) for a in sim.agents],
            "x": [xs[a.index] for a in sim.agents],
            "y": [ys[a.index] for a in sim.agents],
        }
