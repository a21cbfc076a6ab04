"""Gas expansion (paper section 5.9, Algorithm 10).

Aggregation with the opposite step: Initiate draws a random timer; Relay resets the
timer to ``tp_max`` and moves the agent one step ``d`` *away* from the mean direction of
the pings it heard. An agent that hears nothing stops. The swarm spreads until no agent
has another within perception range.

Perception range: with the full range ``r`` the swarm ends disconnected at ``r`` (every
agent has moved until it hears no one). The paper's remedy is to perceive less while
expanding, so that the expanded swarm is connected again at the full range: option
``perception_range`` (for instance 0.67 r). Connectivity is measured at the topology's
range ``r``.

Metrics (sampled): ``r_rms``, ``centroid_x``, ``centroid_y``, ``area`` (convex hull of
the agents, :func:`scipy.spatial.ConvexHull`), ``components`` and ``connected`` (1 if the
unit-disc graph at range ``r`` is connected) and ``nn_dist`` (mean nearest-neighbour
distance).

Summary: ``area_initial``, ``area_final``, ``area_ratio`` (final / initial area),
``connected_final``, ``components_final``, ``components_max``, ``connected_fraction``
(share of samples in which the swarm was connected), ``nn_dist_final``,
``r_rms_initial``, ``r_rms_final``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar

from wospp_des.engine.mobility import disc_components, hull_area, nearest_neighbour_mean
from wospp_des.engine.primitive import Metric
from wospp_des.primitives.aggregation import series
from wospp_des.primitives.locomotion import Locomotion, positions

if TYPE_CHECKING:
    import pandas as pd

    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import SwarmAPI
    from wospp_des.engine.channel import Ping

__all__ = ["GasExpansion"]


class GasExpansion(Locomotion):
    """Algorithm 10: relay resets the timer to ``tp_max`` and steps away from the pings.

    Options
    -------
    step
        Locomotion step ``d``; ``None`` means ``r / 6``.
    perception_range
        Range at which agents hear pings while expanding; ``None`` means ``r``.
    """

    name = "gas_expansion"
    options: ClassVar[dict[str, Any]] = dict(Locomotion.options)
    about = "Paper 5.9, Algorithm 10: relays step away from the pings, so the swarm spreads."
    metric_specs: ClassVar[tuple[Metric, ...]] = (
        *Locomotion.metric_specs,
        Metric("area", "series", "Area of the alive agents' convex hull.", "r^2"),
        Metric(
            "components",
            "series",
            "Connected components of the unit-disc graph at the topology's range r.",
            "components",
        ),
        Metric("connected", "series", "1 if that graph is connected, else 0.", "flag"),
        Metric("nn_dist", "series", "Mean nearest-neighbour distance.", "r"),
        Metric("area_initial", "summary", "Hull area at the first sample.", "r^2"),
        Metric("area_final", "summary", "Hull area at the last sample.", "r^2"),
        Metric(
            "area_ratio",
            "summary",
            "area_final / area_initial.",
            "fraction",
            nan="area_initial is 0",
        ),
        Metric("connected_final", "summary", "Connected at the last sample.", type="bool"),
        Metric(
            "components_final", "summary", "Components at the last sample.", "components", "int"
        ),
        Metric("components_max", "summary", "Most components at any sample.", "components", "int"),
        Metric(
            "connected_fraction",
            "summary",
            "Fraction of samples in which the swarm was connected.",
            "fraction",
        ),
        Metric("nn_dist_final", "summary", "nn_dist at the last sample.", "r"),
        Metric("r_rms_initial", "summary", "R_rms at the first sample.", "r"),
        Metric("r_rms_final", "summary", "R_rms at the last sample.", "r"),
    )

    def setup(self, agent: Agent) -> None:
        """Every agent starts a random timer."""
        agent.random_timer()

    def initiate(self, agent: Agent) -> None:
        """Broadcast, then draw the next timer."""
        agent.random_timer()

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """Wait ``tp_max`` and step away from the pings' senders (the swarm spreads)."""
        agent.set_timer(agent.params.tp_max)
        self.towards(agent, pings, sign=-1.0)

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """Geometry, hull area, components, connectivity and nearest-neighbour distance."""
        out = self.geometry(sim)
        x, y = positions(sim)
        k = int(disc_components(x, y, self.r).max() + 1) if len(x) else 0
        out.update(
            area=hull_area(x, y),
            components=float(k),
            connected=float(k == 1),
            nn_dist=nearest_neighbour_mean(x, y),
        )
        return out

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """Initial and final area, spread and connectivity of the expanding swarm."""
        area = series(metrics, "area")["value"]
        comp = series(metrics, "components")["value"]
        conn = series(metrics, "connected")["value"]
        nn = series(metrics, "nn_dist")["value"]
        rr = series(metrics, "r_rms")["value"]
        if not len(area):
            return {}
        a0 = float(area.iloc[0])
        a1 = float(area.iloc[-1])
        return {
            "area_initial": a0,
            "area_final": a1,
            "area_ratio": a1 / a0 if a0 > 0 else math.nan,
            "connected_final": bool(conn.iloc[-1] == 1.0),
            "components_final": int(comp.iloc[-1]),
            "components_max": int(comp.max()),
            "connected_fraction": float(conn.mean()),
            "nn_dist_final": float(nn.iloc[-1]),
            "r_rms_initial": float(rr.iloc[0]),
            "r_rms_final": float(rr.iloc[-1]),
        }

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """Final positions."""
        xs, ys = sim.channel.positions()
        return {"x": [xs[a.index] for a in sim.agents], "y": [ys[a.index] for a in sim.agents]}
