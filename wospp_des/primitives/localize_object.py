"""Localising an object (paper section 5.3, Algorithm 4).

Only agents that sense the object initiate waves. Every agent keeps a random timer;
when it fires the agent draws a new one and, if it senses no object, goes back to
inactive without a ping (``agent.go_silent()``: Algorithm 4's "state <- inactive").
Agents that relay a ping record its direction; the estimate is the running average of
the recorded directions (mean of unit vectors). Waves start at the object, so relayed
pings arrive from the side of the object and the estimates point to it. Before the
first ping an agent's estimate is a random direction (the paper's figure 6a).

The object sits at ``object`` (``[x, y]``) or, by default, ``object_offset`` beyond
the agent farthest from the centroid, on the ray from the centroid through it: at the
swarm's edge (:func:`~wospp_des.primitives.spatial.farthest_point_object`). An agent
senses it when their distance is at most ``sense_radius`` (default r = 1).

Metrics (sampled) over the alive agents that do not sense the object (the sensing
agents know where it is): ``angle_err_median_deg`` and ``angle_err_mean_deg``, the
angular error of the estimate against the true bearing to the object, and
``informed_frac`` (fraction that has recorded a direction). Summary: the last sample
of each, ``n_sensing`` and the object's position ``object_x``, ``object_y``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from wospp_des.engine.primitive import Metric, Option
from wospp_des.errors import ConfigError
from wospp_des.primitives.spatial import angle_error, bearings_to, farthest_point_object
from wospp_des.primitives.swarm_center import DirectionPrimitive

if TYPE_CHECKING:
    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import AgentAPI, SwarmAPI
    from wospp_des.engine.channel import Ping

__all__ = ["LocalizeObject", "object_errors"]


def object_errors(
    x: np.ndarray, y: np.ndarray, estimates: np.ndarray, obj: tuple[float, float]
) -> np.ndarray:
    """Angular errors (degrees) of ``estimates`` against the bearings to ``obj``.

    Parameters
    ----------
    x, y
        Agent positions.
    estimates
        Their estimates (radians), same order.
    obj
        Object position.
    """
    truth = bearings_to(x, y, obj[0], obj[1])
    return np.degrees(angle_error(np.asarray(estimates, dtype=float), truth))


class LocalizeObject(DirectionPrimitive):
    """Algorithm 4: only agents near the object initiate; others average directions.

    Options
    -------
    object
        Object position ``[x, y]`` (units of r), or ``None`` for the default at the
        swarm's edge.
    object_offset
        Distance beyond the farthest agent of the default object position (0.5).
    sense_radius
        Agents within this distance of the object sense it (1.0).
    """

    name = "localize_object"
    about = (
        "Paper 5.3, Algorithm 4: agents near an object initiate; the others learn its direction."
    )
    option_specs = (
        Option(
            "object",
            "[x, y], or absent",
            "Object position; absent: object_offset beyond the "
            "agent farthest from the centroid, on the ray through it (the swarm's edge).",
            "r",
        ),
        Option(
            "object_offset",
            "number >= 0",
            "Distance beyond the farthest agent of the default object position.",
            "r",
        ),
        Option(
            "sense_radius",
            "number >= 0",
            "Agents within this distance of the object sense it (and initiate).",
            "r",
        ),
    )
    metric_specs = (
        Metric(
            "angle_err_median_deg",
            "both",
            "Median angular error of the estimates of the "
            "alive agents that do not sense the object, against their bearing to it.",
            "deg",
            nan="every alive agent senses the object",
        ),
        Metric(
            "angle_err_mean_deg",
            "both",
            "Mean of the same angular errors.",
            "deg",
            nan="every alive agent senses the object",
        ),
        Metric(
            "informed_frac",
            "both",
            "Fraction of the alive agents that do not sense the "
            "object and have recorded a direction.",
            "fraction",
            nan="every alive agent senses the object",
        ),
        Metric("n_sensing", "summary", "Alive agents that sense the object.", "agents", "int"),
        Metric("object_x", "summary", "Object position, x.", "r"),
        Metric("object_y", "summary", "Object position, y.", "r"),
    )
    #: Vector form (wospp_des.engine.vector): these code blocks run agent by agent on
    #: the vector engine's agent views, so directions and their sums are the same code.
    vector_agents = True
    options = {"object": None, "object_offset": 0.5, "sense_radius": 1.0}

    def validate(self) -> None:
        """Check ``object`` (``[x, y]`` or absent), ``object_offset`` and ``sense_radius``."""
        obj = self.opts["object"]
        if obj is not None:
            ok = (
                isinstance(obj, list | tuple)
                and len(obj) == 2
                and all(isinstance(v, int | float) and not isinstance(v, bool) for v in obj)
            )
            if not ok:
                raise ConfigError(
                    f"primitive.object must be [x, y] numbers, got {obj!r}", key="params.object"
                )
        for key in ("object_offset", "sense_radius"):
            v = self.opts[key]
            if not isinstance(v, int | float) or isinstance(v, bool) or not v >= 0:
                raise ConfigError(
                    f"primitive.{key} must be a number >= 0, got {v!r}", key=f"params.{key}"
                )

    def begin(self, sim: SwarmAPI) -> None:
        """Place the object: the configured point, or just beyond the swarm's farthest agent."""
        super().begin(sim)
        obj = self.opts["object"]
        if obj is None:
            obj = farthest_point_object(*sim.channel.positions(), self.opts["object_offset"])
        self.object = (float(obj[0]), float(obj[1]))

    def senses(self, agent: AgentAPI) -> bool:
        """True if the agent is within ``sense_radius`` of the object."""
        pos = agent.pos
        if pos is None:  # no position, nothing to be near
            return False
        x, y = pos
        return math.hypot(x - self.object[0], y - self.object[1]) <= self.opts["sense_radius"]

    def setup(self, agent: Agent) -> None:
        """Fresh direction state and a random timer."""
        agent.mem = self.fresh_state(agent)
        agent.random_timer()

    def initiate(self, agent: Agent) -> None:
        """Only agents that sense the object broadcast; the others stay silent."""
        agent.random_timer()
        if not self.senses(agent):
            agent.go_silent()

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """Record the pings' bearings: they point back towards the object."""
        self.record_pings(agent, pings)

    def _errors(self, sim: SwarmAPI) -> np.ndarray:
        idx, x, y = self.alive_positions(sim)
        r = self.opts["sense_radius"]
        far = np.hypot(x - self.object[0], y - self.object[1]) > r
        return object_errors(x[far], y[far], self.estimates(sim)[idx[far]], self.object)

    def _informed(self, sim: SwarmAPI) -> float:
        pool = [a for a in sim.agents if a.alive and not self.senses(a)]
        return sum(1 for a in pool if a.mem.n_pings) / len(pool) if pool else math.nan

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """Angle errors of the direction estimates and the informed fraction."""
        self.remember(sim)
        err = self._errors(sim)
        return {
            "angle_err_median_deg": float(np.median(err)) if err.size else math.nan,
            "angle_err_mean_deg": float(err.mean()) if err.size else math.nan,
            "informed_frac": self._informed(sim),
        }

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """The final angle errors and informed fraction."""
        err = self._errors(sim)
        return {
            "angle_err_median_deg": float(np.median(err)) if err.size else math.nan,
            "angle_err_mean_deg": float(err.mean()) if err.size else math.nan,
            "informed_frac": self._informed(sim),
            "n_sensing": sum(1 for a in sim.agents if a.alive and self.senses(a)),
            "object_x": self.object[0],
            "object_y": self.object[1],
        }

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """Direction state plus whether each agent senses the object."""
        return {
            **super().agent_table(sim),
            "senses": [self.senses(a) for a in sim.agents],
        }
