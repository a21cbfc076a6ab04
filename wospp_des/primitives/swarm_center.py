"""Localising the swarm centre (paper section 5.4, Algorithm 5).

Every agent keeps a random timer. When it relays a ping it records the direction the
ping came from; its estimate is the average of all recorded directions (the mean of
their unit vectors), the *average origin of pings* (AOP). For a roughly circular,
homogeneous swarm the AOP points to the swarm's centre, most accurately for agents
near the edge. Before it has heard anything an agent's estimate is a random direction
(the paper's figure 7a).

Algorithm 5's Initiate block reads "centre estimate <- mean of previous estimates".
By default the estimate is the running mean over all recorded directions, updated at
every relay (the Relay block's "current estimate"). Option ``per_cycle = true`` reads
the Initiate line literally: the directions heard during one own cycle (from one
initiation to the next) are averaged into that cycle's estimate, and at each
initiation the centre estimate becomes the circular mean of the cycle estimates so
far.

Metrics (sampled): ``center_err_median_deg`` and ``center_err_mean_deg``, the angular
error of the estimates of the *outer* agents against the true bearing to the centroid
of the alive agents. Outer agents are those farther from the centroid than half the
largest distance (:func:`~wospp_des.primitives.spatial.outer_mask`; the centre
direction is ill-defined near the centre). ``informed_frac``: fraction of alive agents
that have recorded at least one direction. Summary: the last sample of each, plus
``n_outer``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from wospp_des.engine import rng as keyed
from wospp_des.engine.primitive import Metric, Option, Primitive
from wospp_des.errors import ConfigError
from wospp_des.primitives.spatial import angle_error, bearings_to, outer_mask

if TYPE_CHECKING:
    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import SwarmAPI
    from wospp_des.engine.channel import Ping

__all__ = ["DirectionPrimitive", "DirectionState", "SwarmCenter"]


class DirectionState:
    """Per-agent memory of a direction-averaging primitive.

    Attributes
    ----------
    sx, sy
        Sums of the unit vectors of all recorded directions.
    n_pings
        Number of recorded directions.
    estimate
        The published estimate (radians); a random direction until the first ping.
    cx, cy
        ``per_cycle``: sums of the current cycle's unit vectors.
    mx, my
        ``per_cycle``: sums of the unit vectors of the finished cycles' estimates.
    """

    __slots__ = ("cx", "cy", "estimate", "mx", "my", "n_pings", "sx", "sy")

    def __init__(self, estimate: float) -> None:
        self.sx = 0.0
        self.sy = 0.0
        self.n_pings = 0
        self.estimate = estimate
        self.cx = 0.0
        self.cy = 0.0
        self.mx = 0.0
        self.my = 0.0

    def record(self, bearing: float | None) -> None:
        """Add one direction of arrival to the running sums.

        A ping without a bearing (superposed by the radio, see
        :mod:`wospp_des.engine.radio`) is counted in ``n_pings`` (it was detected) and
        adds nothing to the direction (it is not known).
        """
        self.n_pings += 1
        if bearing is None:
            return
        c, s = math.cos(bearing), math.sin(bearing)
        self.sx += c
        self.sy += s
        self.cx += c
        self.cy += s

    @property
    def running(self) -> float:
        """Direction of the mean of all recorded unit vectors (the current estimate)."""
        return math.atan2(self.sy, self.sx)


class DirectionPrimitive(Primitive):
    """Shared machinery of primitives whose agents average directions of arrival.

    Subclasses decide who initiates and which directions are recorded; this class
    gives each agent a :class:`DirectionState` with a random initial estimate, records
    per-agent estimates at every sample (for pictures: :meth:`agent_history`) and
    provides the ``estimate`` column of the agent table.
    """

    needs_direction = True

    def begin(self, sim: SwarmAPI) -> None:
        """Keys and the estimate frames."""
        self._key = sim.keys.primitive
        self._frames: list[tuple[float, np.ndarray]] = []

    def fresh_state(self, agent: Agent) -> DirectionState:
        """A new state whose initial estimate is a keyed random direction."""
        u = keyed.uniform(self._key, agent.index, 0)
        return DirectionState(2.0 * math.pi * u - math.pi)

    def record_pings(self, agent: Agent, pings: list[Ping]) -> None:
        """Record every ping's direction and update the running estimate."""
        m = agent.mem
        known = False
        for p in pings:
            m.record(p.bearing)
            known = known or p.bearing is not None
        if known:  # pings without a bearing leave the estimate as it was
            m.estimate = m.running

    def estimates(self, sim: SwarmAPI) -> np.ndarray:
        """Current estimate of every agent (radians; NaN for failed agents)."""
        return np.array([a.mem.estimate if a.alive else math.nan for a in sim.agents], dtype=float)

    def alive_positions(self, sim: SwarmAPI) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Indices, x and y of the alive agents."""
        idx = np.array([a.index for a in sim.agents if a.alive], dtype=int)
        x = np.asarray(sim.channel.x, dtype=float)[idx]
        y = np.asarray(sim.channel.y, dtype=float)[idx]
        return idx, x, y

    def remember(self, sim: SwarmAPI) -> None:
        """Store the per-agent estimates of this instant (called from ``sample``)."""
        self._frames.append((sim.now, self.estimates(sim)))

    def agent_history(self, sim: SwarmAPI) -> pd.DataFrame:
        """Per-agent estimates at every sample time: ``time, agent, estimate``."""
        labels = [a.label for a in sim.agents]
        n = len(labels)
        if not self._frames:
            return pd.DataFrame({"time": [], "agent": [], "estimate": []})
        return pd.DataFrame(
            {
                "time": np.repeat([t for t, _ in self._frames], n),
                "agent": labels * len(self._frames),
                "estimate": np.concatenate([e for _, e in self._frames]),
            }
        )

    def informed_frac(self, sim: SwarmAPI) -> float:
        """Fraction of alive agents that have recorded at least one direction."""
        alive = [a for a in sim.agents if a.alive]
        return sum(1 for a in alive if a.mem.n_pings) / len(alive) if alive else math.nan

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """Each agent's direction estimate and number of pings heard."""
        return {
            "estimate": [a.mem.estimate for a in sim.agents],
            "n_pings": [a.mem.n_pings for a in sim.agents],
        }


def center_errors(x: np.ndarray, y: np.ndarray, estimates: np.ndarray) -> np.ndarray:
    """Angular errors (degrees) of the outer agents' estimates of the centroid bearing.

    Parameters
    ----------
    x, y
        Positions of the alive agents.
    estimates
        Their estimates (radians), same order.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.size == 0:
        return np.zeros(0)
    outer = outer_mask(x, y, 0.5)
    truth = bearings_to(x[outer], y[outer], float(x.mean()), float(y.mean()))
    return np.degrees(angle_error(np.asarray(estimates, dtype=float)[outer], truth))


class SwarmCenter(DirectionPrimitive):
    """Algorithm 5: average the directions of all relayed pings.

    Options
    -------
    per_cycle
        If true, average per own cycle and publish the mean of the cycle estimates at
        each initiation (the literal Initiate line); default false: the running mean of
        all directions, updated at every relay.
    """

    name = "swarm_center"
    about = "Paper 5.4, Algorithm 5: the average origin of relayed pings points to the centre."
    option_specs = (
        Option(
            "per_cycle",
            "boolean",
            "Average the directions of each own cycle and publish "
            "the mean of the cycle estimates at each initiation (Algorithm 5's Initiate "
            "line read literally); false: the running mean of all directions.",
        ),
    )
    metric_specs = (
        Metric(
            "center_err_median_deg",
            "both",
            "Median angular error of the outer agents' "
            "estimates against the bearing to the centroid of the alive agents (outer: "
            "farther from it than half the largest distance).",
            "deg",
            nan="no alive agent",
        ),
        Metric(
            "center_err_mean_deg",
            "both",
            "Mean of the same angular errors.",
            "deg",
            nan="no alive agent",
        ),
        Metric(
            "informed_frac",
            "both",
            "Fraction of alive agents that have recorded a direction.",
            "fraction",
            nan="no alive agent",
        ),
        Metric("n_outer", "summary", "Outer agents the errors are measured on.", "agents", "int"),
    )
    #: Vector form (wospp_des.engine.vector): these code blocks run agent by agent on
    #: the vector engine's agent views, so directions and their sums are the same code.
    vector_agents = True
    options = {"per_cycle": False}

    def validate(self) -> None:
        """Check ``per_cycle``."""
        if not isinstance(self.opts["per_cycle"], bool):
            raise ConfigError(
                f"primitive.per_cycle must be true or false, got {self.opts['per_cycle']!r}",
                key="params.per_cycle",
            )

    def setup(self, agent: Agent) -> None:
        """Fresh direction state and a random timer."""
        agent.mem = self.fresh_state(agent)
        agent.random_timer()

    def initiate(self, agent: Agent) -> None:
        """With ``per_cycle``, fold the cycle's summed direction (as a unit vector) into the
        estimate.
        """
        m = agent.mem
        if self.opts["per_cycle"] and (m.cx or m.cy):
            r = math.hypot(m.cx, m.cy)
            m.mx += m.cx / r
            m.my += m.cy / r
            m.cx = m.cy = 0.0
            m.estimate = math.atan2(m.my, m.mx)
        agent.random_timer()

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """Record the pings' bearings (per cycle or all together)."""
        if self.opts["per_cycle"]:
            for p in pings:
                agent.mem.record(p.bearing)
        else:
            self.record_pings(agent, pings)

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """Errors of the estimates against the true directions to the centre."""
        self.remember(sim)
        idx, x, y = self.alive_positions(sim)
        err = center_errors(x, y, self.estimates(sim)[idx])
        return {
            "center_err_median_deg": float(np.median(err)) if err.size else math.nan,
            "center_err_mean_deg": float(err.mean()) if err.size else math.nan,
            "informed_frac": self.informed_frac(sim),
        }

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """The final errors against the true directions to the centre."""
        idx, x, y = self.alive_positions(sim)
        err = center_errors(x, y, self.estimates(sim)[idx])
        return {
            "center_err_median_deg": float(np.median(err)) if err.size else math.nan,
            "center_err_mean_deg": float(err.mean()) if err.size else math.nan,
            "n_outer": int(err.size),
            "informed_frac": self.informed_frac(sim),
        }
