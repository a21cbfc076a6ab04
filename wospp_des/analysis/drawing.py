"""Pictures of a swarm: snapshots (PNG) and animations (GIF) in the paper's colours.

Agents are dots coloured by state -- inactive black, active red, refractory green
(failed agents light grey) -- with, where the primitive provides them, direction
estimates as arrows, periphery agents ringed in orange, trajectories as lines (moving
primitives, when ``Result.positions`` has several times) and the object as a square.

States at a time are reconstructed from the trace (:func:`agent_states`): active
from ``initiate``/``relay`` to ``broadcast``, refractory from ``broadcast`` to
``inactive``, inactive again after ``silent``; ``fail``/``join`` in between. Without a
trace every alive agent is drawn inactive.

Per-agent estimates over time come from the primitive's ``agent_history(sim)`` (the
directional primitives record them at every sample): build the view with
:func:`view` from the simulation *and* its result. From a :class:`Result` alone only
the final estimates (``Result.agents``) are known; they are drawn at times at or after
the horizon only.

matplotlib is imported inside the drawing functions: ``import wospp_des`` never loads
it. The command-line verbs ``wospp snapshot`` and ``wospp animate``, which run a config
and draw it, live in :mod:`wospp_des.cli.pictures`; this module only draws.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    from wospp_des.engine.simulation import Result, Simulation

__all__ = [
    "STATE_COLOURS",
    "SwarmView",
    "agent_states",
    "animate",
    "snapshot",
    "view",
]

#: Colours of the agent states (the paper's figures 3 and 4).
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


def view(result: Result, sim: Simulation | None = None, *, title: str = "") -> SwarmView:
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


def _as_view(data: Any) -> SwarmView:
    if isinstance(data, SwarmView):
        return data
    if isinstance(data, tuple) and len(data) == 2:
        return view(data[1], data[0]) if hasattr(data[0], "primitive") else view(data[0], data[1])
    return view(data)


def _draw(ax: Any, v: SwarmView, t: float, states: pd.Series, *, arrows: bool) -> None:
    """Draw the swarm at time ``t`` on ``ax``."""
    from matplotlib.collections import LineCollection

    x, y = v.positions_at(t)
    index = {a: i for i, a in enumerate(v.agents)}
    if v.edges and not v.moving:
        segs = [
            [(x[index[a]], y[index[a]]), (x[index[b]], y[index[b]])]
            for a, b in v.edges
            if a in index and b in index
        ]
        ax.add_collection(LineCollection(segs, colors="0.85", linewidths=0.5, zorder=0))
    if v.moving:
        past = v.positions[v.positions["time"] <= t]
        for _agent, p in past.groupby("agent", sort=False):
            ax.plot(p["x"], p["y"], color="0.6", linewidth=0.6, zorder=1)
    colours = [STATE_COLOURS[states[a]] for a in v.agents]
    alive = np.array([states[a] != "failed" for a in v.agents])
    per = v.column_at("periphery", t)
    if per is not None:
        ring = np.array([bool(p) if p is not None else False for p in per]) & alive
        ax.scatter(
            x[ring],
            y[ring],
            s=110,
            facecolors="none",
            edgecolors="orange",
            linewidths=1.5,
            zorder=2,
            label="periphery",
        )
    ax.scatter(x, y, s=22, c=colours, zorder=3)
    est = v.column_at("estimate", t) if arrows else None
    if est is not None:
        e = np.asarray(est, dtype=float)
        ok = alive & np.isfinite(e)
        length = 0.45
        ax.quiver(
            x[ok],
            y[ok],
            length * np.cos(e[ok]),
            length * np.sin(e[ok]),
            angles="xy",
            scale_units="xy",
            scale=1.0,
            width=0.004,
            color="tab:blue",
            zorder=4,
        )
    if v.obj is not None:
        ax.scatter([v.obj[0]], [v.obj[1]], marker="s", s=90, c="red", edgecolors="black", zorder=5)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(f"{v.title} t = {t:g}".strip(), fontsize=9)


def _limits(v: SwarmView) -> tuple[tuple[float, float], tuple[float, float]]:
    xs = v.positions["x"].to_numpy(dtype=float)
    ys = v.positions["y"].to_numpy(dtype=float)
    if v.obj is not None:
        xs = np.append(xs, v.obj[0])
        ys = np.append(ys, v.obj[1])
    pad = 0.8
    return (xs.min() - pad, xs.max() + pad), (ys.min() - pad, ys.max() + pad)


def snapshot(
    data: Any,
    times: Sequence[float],
    path: str | Path,
    *,
    arrows: bool = True,
    ncols: int | None = None,
    dpi: int = 100,
) -> Path:
    """Draw the swarm at each of ``times`` side by side into a PNG file.

    Parameters
    ----------
    data
        A :class:`SwarmView`, a :class:`~wospp_des.engine.simulation.Result`, or a pair
        ``(sim, result)``.
    times
        Times of the panels (steps).
    path
        Output file (``.png``).
    arrows
        Draw direction estimates where available.
    ncols
        Panels per row (default: all in one row, at most 4).
    dpi
        Resolution.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    v = _as_view(data)
    times = [float(t) for t in times]
    if not times:
        raise ConfigError("snapshot needs at least one time")
    states = agent_states(v.trace, v.agents, times)
    n = len(times)
    cols = ncols or min(n, 4)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.6 * rows), squeeze=False)
    xl, yl = _limits(v)
    for k, ax in enumerate(axes.flat):
        if k >= n:
            ax.axis("off")
            continue
        _draw(ax, v, times[k], states.iloc[k], arrows=arrows)
        ax.set_xlim(*xl)
        ax.set_ylim(*yl)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=dpi, format="png")
    plt.close(fig)
    return out


def animate(
    data: Any,
    path: str | Path,
    *,
    frames: int = 60,
    times: Sequence[float] | None = None,
    fps: int = 10,
    arrows: bool = True,
    dpi: int = 80,
) -> Path:
    """Animate the swarm into a GIF (matplotlib animation, Pillow writer).

    Parameters
    ----------
    data
        A :class:`SwarmView`, a :class:`~wospp_des.engine.simulation.Result`, or a pair
        ``(sim, result)``.
    path
        Output file (``.gif``).
    frames
        Number of frames, evenly spaced over ``[0, horizon]`` (ignored with ``times``).
    times
        Explicit frame times.
    fps
        Frames per second.
    arrows
        Draw direction estimates where available.
    dpi
        Resolution.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    v = _as_view(data)
    if times is None:
        if frames < 1:
            raise ConfigError(f"animate needs frames >= 1, got {frames}")
        end = v.horizon if math.isfinite(v.horizon) else float(v.positions["time"].max())
        grid = np.linspace(0.0, end, frames) if frames > 1 else [0.0]
        times = [float(round(t)) for t in grid]
    times = [float(t) for t in times]
    states = agent_states(v.trace, v.agents, times)
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    xl, yl = _limits(v)

    def frame(k: int) -> list:
        ax.clear()
        _draw(ax, v, times[k], states.iloc[k], arrows=arrows)
        ax.set_xlim(*xl)
        ax.set_ylim(*yl)
        return []

    anim = FuncAnimation(fig, frame, frames=len(times), blit=False)
    out = Path(path)
    anim.save(str(out), writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
    return out
