"""Gradient taxis: aggregation driven by a sensed scalar field (paper section 5.7).

Every agent senses a field value ``f`` in [0, 1] at its position (1 at the field's
optimum, e.g. the brightest spot) and sets its timer in proportion to how far it is
from the best value: ``T = max(1, ceil(tp_max * (1 - f)))`` steps (optionally shortened
by a random fraction up to ``jitter``). The agents nearest the optimum therefore ping
first, their waves pull the swarm towards them (aggregation's Relay block: one step
``d`` towards the pings), and an agent that overshoots towards the optimum becomes the
next one to ping. Repeated, the swarm climbs the gradient.

What a relay does to the timer (option ``relay_timer``):

``"field"`` (default)
    the relaying agent restarts its field-proportional timer, so that after every wave
    the agent now best placed pings next;
``"tp_max"``
    the relaying agent resets its timer to ``tp_max`` (aggregation's Relay block). The
    agent that pinged first then keeps re-initiating before anyone else and the swarm
    aggregates at it, which may be short of the optimum.

How close the swarm gets: an agent cannot ping again before its refractory period is
over, so once the best-placed agent's timer is down to ``t_activate + t_ref`` it wins
every round and the swarm stops at it. That happens where
``f = 1 - (t_activate + t_ref) / tp_max``; a larger ``tp_max / t_ref`` gets closer.
For the Gaussian field of width 3 with ``t_ref = 10``, ``tp_max = 500`` this is 0.63 r
from the optimum (measured: the centroid settles 0.55-0.61 r away).

Fields (option ``field``): ``"gaussian"``, ``f = exp(-dist**2 / (2 width**2))``, and
``"linear"``, ``f = max(0, 1 - dist / width)``, with ``dist`` the distance to
``optimum``.

Metrics (sampled): ``r_rms``, ``centroid_x``, ``centroid_y``, ``components``,
``dist_to_optimum`` (mean agent distance to the optimum) and ``centroid_to_optimum``.
Summary: the aggregation summary (:func:`~wospp_des.primitives.aggregation.geometry_summary`)
plus ``dist_to_optimum_initial``, ``dist_to_optimum_final``,
``centroid_to_optimum_final`` and ``time_to_optimum`` (first sample time from which the
centroid stays within ``reach`` of the optimum; NaN if never).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from wospp_des.engine.mobility import disc_components
from wospp_des.engine.primitive import Metric, Option
from wospp_des.errors import ConfigError
from wospp_des.metrics import first_time_stays
from wospp_des.primitives.aggregation import geometry_summary, series
from wospp_des.primitives.locomotion import (
    AGGREGATE_METRICS,
    Locomotion,
    positions,
    positive_or_none,
)

if TYPE_CHECKING:
    import pandas as pd

    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import SwarmAPI
    from wospp_des.engine.channel import Ping

__all__ = ["FIELDS", "GradientTaxis", "field_value"]

FIELDS = ("gaussian", "linear")


def field_value(kind: str, dist: float, width: float) -> float:
    """The field in [0, 1] at distance ``dist`` from the optimum (1 at the optimum)."""
    if kind == "gaussian":
        return math.exp(-(dist * dist) / (2.0 * width * width))
    return max(0.0, 1.0 - dist / width)


class GradientTaxis(Locomotion):
    """Aggregation whose timers follow a sensed field, so the swarm climbs the gradient.

    Options
    -------
    step, perception_range, move_at
        See :class:`~wospp_des.primitives.locomotion.Locomotion`.
    field
        ``"gaussian"`` or ``"linear"``.
    optimum
        ``[x, y]`` of the field's maximum.
    width
        Gaussian standard deviation, or the distance at which the linear field reaches 0.
    relay_timer
        ``"field"`` or ``"tp_max"`` (see the module docstring).
    jitter
        In [0, 1): each timer is ``T`` shortened by a uniform fraction up to ``jitter``.
    reach
        Distance of the centroid to the optimum counted as arrived (``time_to_optimum``).
    """

    name = "gradient_taxis"
    about = "Paper 5.7: aggregation whose timers follow a sensed field; the swarm climbs it."
    option_specs: ClassVar[tuple[Option, ...]] = (
        *Locomotion.option_specs,
        Option(
            "field",
            '"gaussian" or "linear"',
            "The field: exp(-dist^2 / (2 width^2)), or "
            "max(0, 1 - dist / width), dist the distance to optimum.",
        ),
        Option("optimum", "[x, y]", "Position of the field's maximum.", "r"),
        Option(
            "width",
            "number > 0",
            "Gaussian standard deviation, or the distance at which the linear field reaches 0.",
            "r",
        ),
        Option(
            "relay_timer",
            '"field" or "tp_max"',
            "What a relay does to the timer: restart "
            "the field-proportional timer, or reset it to tp_max (aggregation's Relay).",
        ),
        Option(
            "jitter",
            "number in [0, 1)",
            "Each timer is shortened by a uniform random fraction up to jitter.",
            "fraction",
        ),
        Option(
            "reach",
            "number > 0",
            "Distance of the centroid to the optimum counted as arrived (time_to_optimum).",
            "r",
        ),
    )
    metric_specs: ClassVar[tuple[Metric, ...]] = (
        *Locomotion.metric_specs,
        *AGGREGATE_METRICS,
        Metric(
            "time_to_aggregate",
            "summary",
            "First sample time from which R_rms stays at or below 0.3 times its first sample.",
            "steps",
            nan="never",
        ),
        Metric(
            "dist_to_optimum", "series", "Mean distance of the alive agents to the optimum.", "r"
        ),
        Metric("centroid_to_optimum", "series", "Distance of the centroid to the optimum.", "r"),
        Metric("dist_to_optimum_initial", "summary", "dist_to_optimum at the first sample.", "r"),
        Metric("dist_to_optimum_final", "summary", "dist_to_optimum at the last sample.", "r"),
        Metric(
            "centroid_to_optimum_final", "summary", "centroid_to_optimum at the last sample.", "r"
        ),
        Metric(
            "time_to_optimum",
            "summary",
            "First sample time from which the centroid stays within reach of the optimum.",
            "steps",
            nan="never",
        ),
    )
    options: ClassVar[dict[str, Any]] = {
        **Locomotion.options,
        "field": "gaussian",
        "optimum": [5.0, 0.0],
        "width": 3.0,
        "relay_timer": "field",
        "jitter": 0.0,
        "reach": 1.0,
    }

    def validate(self) -> None:
        """Check the field kind."""
        super().validate()
        if self.opts["field"] not in FIELDS:
            raise ConfigError(
                f"primitive.field must be one of {', '.join(FIELDS)}, got {self.opts['field']!r}",
                key="params.field",
            )
        opt = self.opts["optimum"]
        if not (
            isinstance(opt, list | tuple)
            and len(opt) == 2
            and all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in opt
            )
        ):
            raise ConfigError(
                f"primitive.optimum must be [x, y], got {opt!r}", key="params.optimum"
            )
        positive_or_none("width", self.opts["width"])
        positive_or_none("reach", self.opts["reach"])
        if self.opts["width"] is None or self.opts["reach"] is None:
            raise ConfigError(
                "primitive.width and primitive.reach must be numbers > 0", key="params.width"
            )
        if self.opts["relay_timer"] not in ("field", "tp_max"):
            raise ConfigError(
                "primitive.relay_timer must be 'field' or 'tp_max', "
                f"got {self.opts['relay_timer']!r}",
                key="params.relay_timer",
            )
        j = self.opts["jitter"]
        if isinstance(j, bool) or not isinstance(j, int | float) or not 0 <= j < 1:
            raise ConfigError(f"primitive.jitter must be in [0, 1), got {j!r}", key="params.jitter")

    def begin(self, sim: SwarmAPI) -> None:
        """Fix the optimum, the field kind, width and timer jitter."""
        super().begin(sim)
        self.opt = (float(self.opts["optimum"][0]), float(self.opts["optimum"][1]))
        self.kind = self.opts["field"]
        self.width = float(self.opts["width"])
        self.jitter = float(self.opts["jitter"])

    def sense(self, x: float, y: float) -> float:
        """The field value at ``(x, y)``."""
        return field_value(self.kind, math.hypot(x - self.opt[0], y - self.opt[1]), self.width)

    def field_timer(self, agent, x: float, y: float) -> None:
        """Set ``agent``'s timer in proportion to ``1 - f(x, y)`` (at least one step)."""
        t = agent.params.tp_max * (1.0 - self.sense(x, y))
        if self.jitter > 0:
            t *= 1.0 - self.jitter * agent.uniform()
        agent.set_timer(max(1, math.ceil(t)))

    def setup(self, agent: Agent) -> None:
        """Start a timer set by the field at the agent's position (better places signal sooner)."""
        self.field_timer(agent, *self.position(agent))

    def initiate(self, agent: Agent) -> None:
        """Draw the next timer from the field at the agent's position."""
        self.field_timer(agent, *self.position(agent))

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """Step towards the pings' senders, then reset the timer (``tp_max`` or from the field)."""
        self.towards(agent, pings)
        if self.opts["relay_timer"] == "tp_max":
            agent.set_timer(agent.params.tp_max)
            return
        # With move_at="broadcast" the step is still pending: sense where the agent
        # will be after it.
        x, y = self.position(agent)
        b = self.heading(pings)
        if b is not None and self._late:
            x += self.step * math.cos(b)
            y += self.step * math.sin(b)
        self.field_timer(agent, x, y)

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """Geometry, components and the distances to the optimum."""
        out = self.geometry(sim)
        x, y = positions(sim)
        out["components"] = float(disc_components(x, y, self.r).max() + 1) if len(x) else 0.0
        out["dist_to_optimum"] = float(np.mean(np.hypot(x - self.opt[0], y - self.opt[1])))
        out["centroid_to_optimum"] = math.hypot(
            out["centroid_x"] - self.opt[0], out["centroid_y"] - self.opt[1]
        )
        return out

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """Geometry summary and how the distance to the optimum changed."""
        out = geometry_summary(metrics)
        d = series(metrics, "dist_to_optimum")
        c = series(metrics, "centroid_to_optimum")
        if len(d):
            out.update(
                dist_to_optimum_initial=float(d["value"].iloc[0]),
                dist_to_optimum_final=float(d["value"].iloc[-1]),
                centroid_to_optimum_final=float(c["value"].iloc[-1]),
                time_to_optimum=first_time_stays(c["time"], c["value"] <= self.opts["reach"]),
            )
        return out

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """Final positions."""
        xs, ys = sim.channel.positions()
        return {"x": [xs[a.index] for a in sim.agents], "y": [ys[a.index] for a in sim.agents]}
