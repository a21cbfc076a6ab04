"""Aggregation (paper section 5.7, Algorithm 8), also at an object.

Every agent starts with a random timer. Initiate draws a new random timer. Relay resets
the timer to ``tp_max`` and moves the agent one step ``d`` towards the mean direction
of the pings it heard. Waves pull everyone towards their initiator, so the swarm
gathers; an agent that keeps initiating "hijacks" the swarm because every relay pushes
the others' timers back to ``tp_max``.

*At an object* (figure 13): only *stimulated* agents -- those within ``sense_range``
of the object -- may initiate. The others never start a wave: their timer is
deactivated, and re-armed (to ``tp_max``) only if a move brings them within sensing
range. The object is a point ``[x, y]`` or ``"edge"``: at the initial swarm's
easternmost agent, level with the centroid (the paper puts it at the swarm's edge).

Metrics (sampled): ``r_rms`` (the paper's R_rms, figure 12: root-mean-square distance
of the agents to their current centroid), ``centroid_x``, ``centroid_y`` and
``components`` (connected components of the unit-disc graph at range ``r``); with an
object also ``dist_to_object`` (mean agent distance to it), ``centroid_to_object`` and
``perceive_fraction`` (share of agents within sensing range).

Summary: ``r_rms_initial``, ``r_rms_final``, ``r_rms_ratio`` (final / initial),
``time_to_aggregate`` (first sample time from which ``r_rms`` stays at or below
``aggregate_fraction`` times its initial value; NaN if never), ``components_final``,
``connected_final``; with an object ``object_x``, ``object_y``,
``dist_to_object_initial``, ``dist_to_object_final``, ``centroid_to_object_final``,
``perceive_fraction_final`` and ``time_to_object`` (first sample time from which the
mean distance stays within ``sense_range``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import pandas as pd

from wospp_des.engine.mobility import disc_components
from wospp_des.engine.primitive import Metric, Option
from wospp_des.errors import ConfigError
from wospp_des.metrics import first_time_stays
from wospp_des.primitives.locomotion import (
    AGGREGATE_METRICS,
    Locomotion,
    positions,
    positive_or_none,
)

if TYPE_CHECKING:
    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import SwarmAPI
    from wospp_des.engine.channel import Ping

__all__ = ["Aggregation", "AggregationObject", "geometry_summary", "series"]


def series(metrics: pd.DataFrame, name: str) -> pd.DataFrame:
    """The samples of one metric: a frame with columns ``time`` and ``value``."""
    return metrics.loc[metrics["metric"] == name, ["time", "value"]]


def geometry_summary(
    metrics: pd.DataFrame, fraction: float | None = 0.3, *, shape: bool = False
) -> dict[str, Any]:
    """R_rms and connectivity summary of a locomotion run from its sampled metrics.

    Parameters
    ----------
    metrics
        Long table ``time, metric, value`` with ``r_rms`` and ``components`` samples
        (and ``centroid_x``, ``centroid_y``, ``area`` with ``shape``).
    fraction
        ``time_to_aggregate`` is the first sample time from which ``r_rms`` stays at or
        below ``fraction`` times its first sample; ``None`` leaves it out.
    shape
        Also ``centroid_shift`` (distance between the first and last centroid) and
        ``area_final`` (last convex-hull area), as the compositions report them.

    Returns
    -------
    dict
        ``r_rms_initial``, ``r_rms_final``, ``r_rms_ratio``, ``time_to_aggregate``,
        ``components_final``, ``connected_final``; each only if its metric was sampled.
    """
    s = series(metrics, "r_rms")
    out: dict[str, Any] = {}
    if len(s):
        if shape:
            cx, cy = series(metrics, "centroid_x")["value"], series(metrics, "centroid_y")["value"]
            out["centroid_shift"] = math.hypot(cx.iloc[-1] - cx.iloc[0], cy.iloc[-1] - cy.iloc[0])
        r0 = float(s["value"].iloc[0])
        r1 = float(s["value"].iloc[-1])
        out.update(r_rms_initial=r0, r_rms_final=r1, r_rms_ratio=r1 / r0 if r0 > 0 else math.nan)
        if fraction is not None:
            out["time_to_aggregate"] = first_time_stays(s["time"], s["value"] <= fraction * r0)
        if shape:
            out["area_final"] = float(series(metrics, "area")["value"].iloc[-1])
    c = series(metrics, "components")
    if len(c):
        k = int(c["value"].iloc[-1])
        out.update(components_final=k, connected_final=k == 1)
    return out


class Aggregation(Locomotion):
    """Algorithm 8: relay resets the timer to ``tp_max`` and steps towards the pings.

    Options
    -------
    step, perception_range
        See :class:`~wospp_des.primitives.locomotion.Locomotion`.
    object
        ``None`` (every agent may initiate), a point ``[x, y]`` or ``"edge"``: only
        agents within ``sense_range`` of it initiate.
    sense_range
        Distance up to which an agent perceives the object; ``None`` means ``r``.
    aggregate_fraction
        ``time_to_aggregate`` threshold, as a fraction of the initial ``r_rms``.
    step_scale
        Factor on the step ``d`` (default 1: Algorithm 8 as written, one step ``d`` per
        wave). ``3`` is the *paper-pace reading* of figure 12: Algorithm 8 as written
        aggregates about 3 times slower than the paper's figure, and a step three
        times as large gets R_rms below 30 % of its start within about 2 tp_max
        (``experiments/fig12_paper_pace.toml``). A reading, not the algorithm as
        written: the paper does not give the step length.
    """

    name = "aggregation"
    about = "Paper 5.7, Algorithm 8: relays step towards the pings, so the swarm gathers."
    option_specs: ClassVar[tuple[Option, ...]] = (
        *Locomotion.option_specs,
        Option(
            "object",
            '[x, y], "edge", or absent',
            "Only agents within sense_range of this "
            "point initiate; edge: at the initial swarm's easternmost agent, level with the "
            "centroid; absent: every agent may initiate.",
            "r",
        ),
        Option(
            "sense_range",
            "number > 0, or absent",
            "Distance up to which an agent perceives the object; absent: r.",
            "r",
        ),
        Option(
            "aggregate_fraction",
            "number in (0, 1]",
            "time_to_aggregate threshold, as a fraction of the initial R_rms.",
            "fraction",
        ),
        Option(
            "step_scale",
            "number > 0",
            "Factor on the step d. 1: Algorithm 8 as written; 3: the paper-pace reading "
            "of figure 12 (a reading: the paper does not give the step length).",
            "factor",
        ),
    )
    _obj = "with an object"
    metric_specs: ClassVar[tuple[Metric, ...]] = (
        *Locomotion.metric_specs,
        *AGGREGATE_METRICS,
        Metric(
            "time_to_aggregate",
            "summary",
            "First sample time from which R_rms stays at or "
            "below aggregate_fraction times its first sample.",
            "steps",
            nan="never",
        ),
        Metric(
            "dist_to_object",
            "series",
            "Mean distance of the alive agents to the object.",
            "r",
            when=_obj,
        ),
        Metric(
            "centroid_to_object",
            "series",
            "Distance of the centroid to the object.",
            "r",
            when=_obj,
        ),
        Metric(
            "perceive_fraction",
            "series",
            "Fraction of alive agents within sense_range of the object.",
            "fraction",
            when=_obj,
        ),
        Metric("object_x", "summary", "Object position, x.", "r", when=_obj),
        Metric("object_y", "summary", "Object position, y.", "r", when=_obj),
        Metric(
            "dist_to_object_initial",
            "summary",
            "dist_to_object at the first sample.",
            "r",
            nan="no sample",
            when=_obj,
        ),
        Metric(
            "dist_to_object_final",
            "summary",
            "dist_to_object at the last sample.",
            "r",
            nan="no sample",
            when=_obj,
        ),
        Metric(
            "centroid_to_object_final",
            "summary",
            "centroid_to_object at the last sample.",
            "r",
            nan="no sample",
            when=_obj,
        ),
        Metric(
            "perceive_fraction_final",
            "summary",
            "perceive_fraction at the last sample.",
            "fraction",
            nan="no sample",
            when=_obj,
        ),
        Metric(
            "time_to_object",
            "summary",
            "First sample time from which dist_to_object stays within sense_range.",
            "steps",
            nan="never",
            when=_obj,
        ),
    )
    del _obj
    options: ClassVar[dict[str, Any]] = {
        **Locomotion.options,
        "object": None,
        "sense_range": None,
        "aggregate_fraction": 0.3,
        "step_scale": 1.0,
    }

    def validate(self) -> None:
        """Check ``object``: absent, ``"edge"`` or a finite ``[x, y]``."""
        super().validate()
        obj = self.opts["object"]
        ok = obj is None or obj == "edge"
        if not ok and isinstance(obj, list | tuple) and len(obj) == 2:
            ok = all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in obj
            )
        if not ok:
            raise ConfigError(
                f"primitive.object must be [x, y] or 'edge', got {obj!r}", key="params.object"
            )
        positive_or_none("sense_range", self.opts["sense_range"])
        f = self.opts["aggregate_fraction"]
        if isinstance(f, bool) or not isinstance(f, int | float) or not 0 < f <= 1:
            raise ConfigError(
                f"primitive.aggregate_fraction must be in (0, 1], got {f!r}",
                key="params.aggregate_fraction",
            )
        positive_or_none("step_scale", self.opts["step_scale"])
        if self.opts["step_scale"] is None:
            raise ConfigError(
                "primitive.step_scale must be a finite number > 0, got None",
                key="params.step_scale",
            )

    def begin(self, sim: SwarmAPI) -> None:
        """Fix the sensing range and place the object (``"edge"``: just outside the swarm)."""
        super().begin(sim)
        # A factor of 1.0 leaves the step bit for bit as it was.
        self.step *= float(self.opts["step_scale"])
        sr = self.opts["sense_range"]
        self.sense = float(sr) if sr is not None else self.r
        obj = self.opts["object"]
        if obj == "edge":
            x, y = positions(sim)
            self.obj: tuple[float, float] | None = (float(x.max()), float(y.mean()))
        elif obj is not None:
            self.obj = (float(obj[0]), float(obj[1]))
        else:
            self.obj = None

    def stimulated(self, agent) -> bool:
        """True if ``agent`` may initiate: no object, or the object is within sensing range."""
        if self.obj is None:
            return True
        x, y = agent.pos
        return math.hypot(x - self.obj[0], y - self.obj[1]) <= self.sense

    def setup(self, agent: Agent) -> None:
        """Stimulated agents start a random timer; the others wait silently."""
        if self.stimulated(agent):
            agent.random_timer()
        else:
            agent.deactivate_timer()

    def initiate(self, agent: Agent) -> None:
        """After a broadcast, stay in the signalling cycle only while stimulated."""
        if self.stimulated(agent):
            agent.random_timer()
        else:
            agent.deactivate_timer()

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """Step towards the pings' senders; stimulated agents then wait ``tp_max``, the others go
        quiet.
        """
        self.towards(agent, pings)
        if self.stimulated(agent):
            agent.set_timer(agent.params.tp_max)
        else:
            agent.deactivate_timer()

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """Geometry, number of disc components and, with an object, the distances to it."""
        out = self.geometry(sim)
        x, y = positions(sim)
        out["components"] = float(disc_components(x, y, self.r).max() + 1) if len(x) else 0.0
        if self.obj is not None:
            d = np.hypot(x - self.obj[0], y - self.obj[1])
            out["dist_to_object"] = float(d.mean())
            out["centroid_to_object"] = math.hypot(
                out["centroid_x"] - self.obj[0], out["centroid_y"] - self.obj[1]
            )
            out["perceive_fraction"] = float(np.mean(d <= self.sense))
        return out

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """Aggregation summary (time to aggregate, final shape) and, with an object, how close the
        swarm got.
        """
        out = geometry_summary(metrics, self.opts["aggregate_fraction"])
        if self.obj is not None:
            d = series(metrics, "dist_to_object")
            c = series(metrics, "centroid_to_object")
            p = series(metrics, "perceive_fraction")
            out.update(
                object_x=self.obj[0],
                object_y=self.obj[1],
                dist_to_object_initial=float(d["value"].iloc[0]) if len(d) else math.nan,
                dist_to_object_final=float(d["value"].iloc[-1]) if len(d) else math.nan,
                centroid_to_object_final=float(c["value"].iloc[-1]) if len(c) else math.nan,
                perceive_fraction_final=float(p["value"].iloc[-1]) if len(p) else math.nan,
                time_to_object=first_time_stays(d["time"], d["value"] <= self.sense),
            )
        return out

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """Final positions."""
        xs, ys = sim.channel.positions()
        return {"x": [xs[a.index] for a in sim.agents], "y": [ys[a.index] for a in sim.agents]}


class AggregationObject(Aggregation):
    """Aggregation at an object (figure 13): :class:`Aggregation` with ``object="edge"``."""

    name = "aggregation_object"
    about = "Paper 5.7, figure 13: aggregation where only agents near an object initiate."
    options: ClassVar[dict[str, Any]] = {**Aggregation.options, "object": "edge"}

    def validate(self) -> None:
        """As :class:`Aggregation`, but an object is required."""
        super().validate()
        if self.opts["object"] is None:
            raise ConfigError(
                "primitive.object must be [x, y] or 'edge' for aggregation_object",
                key="params.object",
            )
