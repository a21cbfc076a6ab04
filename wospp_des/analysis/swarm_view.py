"""What the pictures of a run show: agent states over time, and the view of a run.

:func:`agent_states` reconstructs each agent's state at given times from the trace:
active from ``initiate``/``relay`` to ``broadcast``, refractory from ``broadcast`` to
``inactive``, inactive again after ``silent``; ``fail``/``join`` in between. Without a
trace every alive agent is inactive. :func:`recent_broadcasts` says which agents
broadcast within a window before each time (the wave trail of the pictures).
:class:`SwarmView` gathers what the drawing needs from a run (:func:`view`).
:mod:`wospp_des.analysis.drawing` draws it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    from wospp_des.engine.simulation import Result, Simulation
    from wospp_des.engine.vector.simulation import VectorSimulation

__all__ = [
    "STATE_COLOURS",
    "SwarmView",
    "agent_states",
    "as_view",
    "recent_broadcasts",
    "view",
]

STATE_COLOURS = {
    "inactive": "black",
    "active": "red",
    "refractory": "green",
    "failed": "lightgrey",
}

_STATE_OF_EVENT = {
    "initiate": "active",
    "relay": "active",
    "broadcast": "refractory",
    "inactive": "inactive",
    "silent": "inactive",
    "fail": "failed",
    "join": "inactive",
}


def agent_states(trace: pd.DataFrame | None, agents: Sequence[Any], times: Sequence[float]):
    """Each agent's state at each time, reconstructed from the trace.

    Parameters
    ----------
    trace
        The event trace (:mod:`wospp_des.engine.trace` schema), or ``None``.
    agents
        Agent ids (the columns of the result, in this order).
    times
        Times at which to read the state; the state at ``t`` is the one after every
        event at ``t``.

    Returns
    -------
    pandas.DataFrame
        Index ``times``, one column per agent, values ``"inactive"``, ``"active"``,
        ``"refractory"`` or ``"failed"``. A failed agent stays failed until it joins.
    """
    times = [float(t) for t in times]
    out = pd.DataFrame("inactive", index=pd.Index(times, name="time"), columns=list(agents))
    if trace is None or trace.empty:
        return out
    ev = trace[trace["event"].isin(list(_STATE_OF_EVENT))]
    order = np.argsort(times, kind="stable")
    sorted_times = [times[i] for i in order]
    for agent, rows in ev.groupby("agent", sort=False, observed=True):
        if agent not in out.columns:
            continue
        t_ev = rows["time"].to_numpy(dtype=float)
        kinds = rows["event"].astype(str).to_numpy()
        states = []
        state = "inactive"
        for k in kinds:
            if state == "failed" and k != "join":
                states.append(state)
                continue
            state = _STATE_OF_EVENT[k]
            states.append(state)
        col = []
        for t in sorted_times:
            j = int(np.searchsorted(t_ev, t, side="right")) - 1
            col.append(states[j] if j >= 0 else "inactive")
        values: list[str | None] = [None] * len(times)
        for pos, i in enumerate(order):
            values[i] = col[pos]
        out[agent] = values
    return out


@dataclass
class SwarmView:
    """What the pictures need, gathered from a run.

    Attributes
    ----------
    agents
        Agent ids, in result order.
    positions
        ``time, agent, x, y`` (at least time 0).
    trace
        The event trace or ``None``.
    history
        Per-agent values over time (``time, agent`` plus ``estimate`` and/or
        ``periphery``), or ``None``.
    final
        ``Result.agents`` (final per-agent state).
    horizon
        The run's horizon.
    obj
        Object position or ``None``.
    edges
        Graph edges as pairs of agent ids (drawn for static swarms), or ``None``.
    title
        Figure title prefix.
    """

    agents: list
    positions: pd.DataFrame
    trace: pd.DataFrame | None
    history: pd.DataFrame | None
    final: pd.DataFrame
    horizon: float
    obj: tuple[float, float] | None = None
    edges: list[tuple[Any, Any]] | None = None
    title: str = ""

    @property
    def moving(self) -> bool:
        """True if positions were recorded at more than one time."""
        return self.positions["time"].nunique() > 1

    def positions_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """x and y of every agent at time ``t`` (latest recorded position at or before t)."""
        pos = self.positions[self.positions["time"] <= t]
        if pos.empty:
            pos = self.positions[self.positions["time"] == self.positions["time"].min()]
        last = pos.groupby("agent", sort=False).tail(1).set_index("agent")
        last = last.reindex(self.agents)
        return last["x"].to_numpy(dtype=float), last["y"].to_numpy(dtype=float)

    def column_at(self, name: str, t: float) -> np.ndarray | None:
        """Per-agent ``name`` (``estimate``, ``periphery``) at time ``t``, or ``None``."""
        h = self.history
        if h is not None and name in h.columns and not h.empty:
            past = h[h["time"] <= t]
            if past.empty:
                return None
            tt = past["time"].max()
            return past[past["time"] == tt].set_index("agent")[name].reindex(self.agents).to_numpy()
        if name in self.final.columns and t >= self.horizon:
            return self.final[name].to_numpy()
        return None


def view(
    result: Result, sim: Simulation | VectorSimulation | None = None, *, title: str = ""
) -> SwarmView:
    """A :class:`SwarmView` of a run.

    Parameters
    ----------
    result
        The run's result (needs positions; a trace gives the state colours).
    sim
        The simulation that produced ``result`` (optional): gives per-agent estimates
        over time and the graph's edges.
    title
        Figure title prefix.
    """
    if result.positions is None or result.positions.empty:
        raise ConfigError("pictures need agent positions; the topology has none ('pos')")
    agents = list(result.agents["agent"])
    history = None
    edges = None
    if sim is not None:
        hist = getattr(sim.primitive, "agent_history", None)
        if callable(hist):
            history = hist(sim)
        edges = list(sim.graph.edges())
    s = result.summary
    obj = None
    if "object_x" in s and "object_y" in s:
        obj = (float(s["object_x"]), float(s["object_y"]))
    return SwarmView(
        agents=agents,
        positions=result.positions,
        trace=result.trace,
        history=history,
        final=result.agents,
        horizon=float(s.get("horizon", math.inf)),
        obj=obj,
        edges=edges,
        title=title,
    )


def as_view(data: Any) -> SwarmView:
    """A :class:`SwarmView` of a view, a result, or a pair ``(sim, result)``."""
    if isinstance(data, SwarmView):
        return data
    if isinstance(data, tuple) and len(data) == 2:
        return view(data[1], data[0]) if hasattr(data[0], "primitive") else view(data[0], data[1])
    return view(data)


def recent_broadcasts(
    trace: pd.DataFrame | None, agents: Sequence[Any], times: Sequence[float], window: float
) -> pd.DataFrame:
    """Which agents broadcast in the ``window`` time units up to each time.

    Parameters
    ----------
    trace
        The event trace, or ``None`` (then no agent broadcast).
    agents
        Agent ids (the columns, in this order).
    times
        The times asked about.
    window
        Length of the window: an agent counts at ``t`` if it has a ``broadcast`` event
        in ``(t - window, t]``. ``0`` gives no agent.

    Returns
    -------
    pandas.DataFrame
        Booleans, index ``times``, one column per agent.
    """
    times = [float(t) for t in times]
    out = pd.DataFrame(False, index=pd.Index(times, name="time"), columns=list(agents))
    if trace is None or trace.empty or window <= 0:
        return out
    sent = trace[trace["event"] == "broadcast"]
    t_of = np.asarray(times, dtype=float)
    for agent, rows in sent.groupby("agent", sort=False, observed=True):
        if agent not in out.columns:
            continue
        t_ev = np.sort(rows["time"].to_numpy(dtype=float))
        # broadcasts at or before t, minus those at or before t - window
        upto = np.searchsorted(t_ev, t_of, side="right")
        before = np.searchsorted(t_ev, t_of - window, side="right")
        out[agent] = upto > before
    return out
