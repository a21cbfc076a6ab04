"""Shared base of the locomotion primitives (paper sections 5.7-5.9).

Locomotion primitives move agents in their code blocks, so they run on a
:class:`~wospp_des.engine.mobility.MobileChannel` (``mobile = True``) and use the direction of
arrival of pings (``needs_direction = True``). This base class supplies the options
every one of them has -- the step length ``d`` and the perception range -- the mean
direction of the pings heard at one instant, and the swarm-geometry sample
(``r_rms``, centroid) that all of them report.

When a relaying agent takes its step (option ``move_at``):

``"broadcast"`` (default)
    the step is taken when the agent's relayed ping goes out (``t_activate`` after
    it heard), so the ping leaves from where the agent heard the wave. The wave then
    crosses every link that existed when it arrived.
``"relay"``
    the step is taken inside the Relay block, before the broadcast (Algorithm 8 read
    literally). A relayed ping then leaves from the moved position, and a wave can
    cut its own weak links: an agent stepping towards the wave's source may leave
    the range of a neighbour further downstream. On the figure-14 swarm (N=80,
    R_s=3.34, t_ref=5, tp_max=50, 20 seeds) this strands most of the swarm in 4 of
    20 seeds (mean ``follow_fraction`` 0.83), against none with ``"broadcast"``
    (final value 1.00 in every seed).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from wospp_des.engine.kernel import Phase
from wospp_des.engine.mobility import MobileChannel, centroid, mean_bearing, r_rms
from wospp_des.engine.primitive import Metric, Option, Primitive
from wospp_des.engine.simulation import simpy_simulation
from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import SwarmAPI
    from wospp_des.engine.channel import Ping

__all__ = ["AGGREGATE_METRICS", "GEOMETRY_METRICS", "Locomotion", "positions", "positive_or_none"]


def positive_or_none(name: str, value: Any) -> None:
    """Raise :class:`ConfigError` unless ``value`` is ``None`` or a finite number > 0."""
    if value is None:
        return
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not (value > 0 and math.isfinite(value))
    ):
        raise ConfigError(
            f"primitive.{name} must be a finite number > 0, got {value!r}", key=f"params.{name}"
        )


def positions(sim: SwarmAPI, alive_only: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Current ``x`` and ``y`` arrays of the (alive) agents of ``sim``.

    Before the agents exist (in :meth:`Primitive.begin` of a new run) these are the
    positions of all the topology's nodes.
    """
    ch = sim.channel
    if sim.agents:
        idx = [a.index for a in sim.agents if a.alive or not alive_only]
    else:
        idx = list(range(sim.graph.number_of_nodes()))
    xs, ys = ch.positions()
    x = np.fromiter((xs[i] for i in idx), dtype=float, count=len(idx))
    y = np.fromiter((ys[i] for i in idx), dtype=float, count=len(idx))
    return x, y


#: The swarm geometry every moving primitive samples (:meth:`Locomotion.geometry`).
GEOMETRY_METRICS: tuple[Metric, ...] = (
    Metric(
        "r_rms",
        "series",
        "R_rms: root-mean-square distance of the alive agents to their "
        "centroid (the paper's figure 12).",
        "r",
    ),
    Metric("centroid_x", "series", "Centroid of the alive agents, x.", "r"),
    Metric("centroid_y", "series", "Centroid of the alive agents, y.", "r"),
)

#: The summary of :func:`~wospp_des.primitives.aggregation.geometry_summary` and the
#: ``components`` series it reads.
AGGREGATE_METRICS: tuple[Metric, ...] = (
    Metric(
        "components",
        "series",
        "Connected components of the unit-disc graph of the alive "
        "agents at the topology's range r.",
        "components",
    ),
    Metric("r_rms_initial", "summary", "R_rms at the first sample.", "r"),
    Metric("r_rms_final", "summary", "R_rms at the last sample.", "r"),
    Metric(
        "r_rms_ratio",
        "summary",
        "r_rms_final / r_rms_initial.",
        "fraction",
        nan="r_rms_initial is 0",
    ),
    Metric("components_final", "summary", "Components at the last sample.", "components", "int"),
    Metric("connected_final", "summary", "One component at the last sample.", type="bool"),
)


class Locomotion(Primitive):
    """Base of primitives whose agents move; not registered itself.

    Options
    -------
    step
        Locomotion step ``d`` per move, in units of ``r``; ``None`` means ``r / 6``
        (the paper's value), ``r`` being the topology's range.
    perception_range
        Range up to which agents hear pings while this primitive runs; ``None`` means
        the topology's range ``r``.
    move_at
        ``"broadcast"`` or ``"relay"``: when a relaying agent takes its step (see the
        module docstring).
    """

    needs_direction = True
    mobile = True
    options: ClassVar[dict[str, Any]] = {
        "step": None,
        "perception_range": None,
        "move_at": "broadcast",
    }
    option_specs: ClassVar[tuple[Option, ...]] = (
        Option(
            "step",
            "number > 0, or absent",
            "Locomotion step d per move; absent: r / 6 (the paper's), r the topology's range.",
            "r",
        ),
        Option(
            "perception_range",
            "number > 0, or absent",
            "Range up to which agents hear "
            "pings while this primitive runs; absent: the topology's range r.",
            "r",
        ),
        Option(
            "move_at",
            '"broadcast" or "relay"',
            "When a relaying agent steps: as its relayed "
            "ping goes out (the ping leaves from where it heard the wave), or inside Relay "
            "before the broadcast (Algorithm 8 read literally).",
        ),
    )
    metric_specs: ClassVar[tuple[Metric, ...]] = GEOMETRY_METRICS

    def validate(self) -> None:
        """Check ``step``, ``perception_range`` and ``move_at``."""
        positive_or_none("step", self.opts["step"])
        positive_or_none("perception_range", self.opts["perception_range"])
        if self.opts["move_at"] not in ("broadcast", "relay"):
            raise ConfigError(
                f"primitive.move_at must be 'broadcast' or 'relay', got {self.opts['move_at']!r}",
                key="params.move_at",
            )

    def begin(self, sim: SwarmAPI) -> None:
        """Require a mobile channel and fix the unit of distance and the step length."""
        ch = sim.channel
        if not isinstance(ch, MobileChannel):
            raise ConfigError(f"primitive {self.name!r} moves agents and needs a mobile channel")
        #: The run's mobile channel.
        self.channel = ch
        #: The unit of distance: the topology's perception range.
        self.r = ch.base_range
        self.step = float(self.opts["step"]) if self.opts["step"] is not None else self.r / 6.0
        pr = self.opts["perception_range"]
        ch.set_range(float(pr) if pr is not None else self.r)
        self.ended = False
        self.sim = simpy_simulation(sim, f"primitive {self.name!r} (moving agents)")
        self._late = self.opts["move_at"] == "broadcast"
        self._moves: dict[float, list[tuple[Agent, float, float]]] = {}

    def end(self, sim: SwarmAPI) -> None:
        """This primitive stops running (a sequential composition moves to its next phase)."""
        self.ended = True

    # -- helpers for code blocks --------------------------------------------------------
    @staticmethod
    def heading(pings: list[Ping]) -> float | None:
        """Mean direction of arrival of ``pings`` (``None`` if they cancel out)."""
        if len(pings) == 1:
            return pings[0].bearing
        return mean_bearing([p.bearing for p in pings])

    @staticmethod
    def position(agent: Agent) -> tuple[float, float]:
        """The agent's position (moving agents always have one)."""
        pos = agent.pos
        if pos is None:
            raise ConfigError("moving agents need a topology with node positions ('pos')")
        return pos

    def towards(self, agent: Agent, pings: list[Ping], sign: float = 1.0) -> None:
        """Step towards (``sign`` 1) or away from (``sign`` -1) the pings heard.

        With ``move_at="broadcast"`` the step is taken at the agent's broadcast.
        """
        b = self.heading(pings)
        if b is None:
            return
        step = sign * self.step
        if not self._late:
            agent.move_towards(b, step)
            return
        t = agent.now + agent.params.t_activate
        lst = self._moves.get(t)
        if lst is None:
            lst = self._moves[t] = []
            # After the deliver phase of that instant, i.e. after the broadcast.
            self.sim.call_at(t, self._apply_moves, Phase.TIMER)
        lst.append((agent, step * math.cos(b), step * math.sin(b)))

    def _apply_moves(self) -> None:
        for agent, dx, dy in self._moves.pop(self.sim.now):
            if agent.alive:
                agent.move(dx, dy)

    # -- measurement ---------------------------------------------------------------------
    def geometry(self, sim: SwarmAPI) -> dict[str, float]:
        """``r_rms`` and the centroid (``centroid_x``, ``centroid_y``) of the alive agents."""
        x, y = positions(sim)
        cx, cy = centroid(x, y)
        return {"r_rms": r_rms(x, y), "centroid_x": cx, "centroid_y": cy}

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """The swarm's geometry."""
        return self.geometry(sim)
