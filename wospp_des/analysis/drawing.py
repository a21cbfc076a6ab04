"""Pictures of a swarm: snapshots (PNG, SVG, PDF) and animations (GIF) in the paper's colours.

Agents are dots coloured by state -- inactive black, active red, refractory green
(failed agents light grey) -- with, where the primitive provides them, direction
estimates as arrows, periphery agents ringed in orange, trajectories as lines (moving
primitives, when ``Result.positions`` has several times) and the object as a square.
Every picture has a legend of what it shows.

Waves are drawn as a trail: agents that broadcast in the last ``trail`` time units
before a frame (``(t - trail, t]``) get a gold halo. A wave passes an agent in a
few steps, far less than the time between the frames of a run's animation, so frames
at evenly spaced times would rarely catch an agent active; by default an animation's
trail is the longest time between two of its frames, so every broadcast of the run
appears in at least one frame. A snapshot has no trail unless asked for.

States at a time are reconstructed from the trace
(:func:`~wospp_des.analysis.swarm_view.agent_states`); without a trace every alive
agent is drawn inactive, and there is no trail.

Per-agent estimates over time come from the primitive's ``agent_history(sim)`` (the
directional primitives record them at every sample): build the view with
:func:`view` from the simulation *and* its result. From a :class:`Result` alone only
the final estimates (``Result.agents``) are known; they are drawn at times at or after
the horizon only.

matplotlib is imported inside the drawing functions, and draws on its Agg canvas (no
pyplot, no change of the user's backend): ``import wospp_des`` never loads it. The
command-line verbs ``wospp snapshot`` and ``wospp animate``, which run a config and
draw it, live in :mod:`wospp_des.cli.pictures`; this module only draws.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wospp_des.analysis.swarm_view import (
    STATE_COLOURS,
    SwarmView,
    agent_states,
    as_view,
    recent_broadcasts,
    view,
)
from wospp_des.errors import ConfigError

__all__ = [
    "STATE_COLOURS",
    "TRAIL_COLOUR",
    "Frames",
    "SwarmView",
    "agent_states",
    "animate",
    "animation_frames",
    "default_trail",
    "frame_times",
    "legend_handles",
    "recent_broadcasts",
    "snapshot",
    "snapshot_figure",
    "view",
]

#: Colour of the halo of agents that broadcast within the trail.
TRAIL_COLOUR = "gold"
#: Formats :func:`snapshot` writes (by the file's extension) and :func:`animate` writes.
SNAPSHOT_FORMATS = ("png", "svg", "pdf")
ANIMATION_FORMATS = ("gif",)


def _figure(size: tuple[float, float]) -> Any:
    """A matplotlib Figure on its own Agg canvas."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ModuleNotFoundError as exc:
        raise ModuleNotFoundError(
            "pictures need matplotlib; install the plot extra: pip install 'wospp-des[plot]'",
            name="matplotlib",
        ) from exc
    figure = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _format(path: str | Path, formats: Sequence[str]) -> tuple[Path, str]:
    out = Path(path)
    suffix = out.suffix.lower().lstrip(".")
    if suffix not in formats:
        shown = ", ".join(f".{f}" for f in formats)
        raise ConfigError(f"{str(out)!r}: unsupported picture format; supported formats: {shown}")
    return out, suffix


def _steps(value: float) -> str:
    return f"{value:g} step" + ("" if value == 1 else "s")


def legend_handles(
    v: SwarmView, times: Sequence[float], states: pd.DataFrame, *, arrows: bool, trail: float
) -> list[Any]:
    """The legend entries of a picture of ``v`` at ``times``.

    One entry per state colour (``failed`` only if an agent is failed at one of the
    times), then the trail (if ``trail > 0`` and there is a trace), periphery rings,
    direction arrows, trajectories and the object, where the picture has them.
    """
    from matplotlib.lines import Line2D

    def dot(colour: str, label: str, **style: Any) -> Any:
        spec: dict[str, Any] = {"marker": "o", "linestyle": "", "markersize": 6}
        spec.update(markerfacecolor=colour, markeredgecolor=colour)
        spec.update(style)
        return Line2D([], [], label=label, **spec)

    failed = bool((states == "failed").to_numpy().any())
    handles = [
        dot(colour, state) for state, colour in STATE_COLOURS.items() if state != "failed" or failed
    ]
    if trail > 0 and v.trace is not None:
        label = f"broadcast in the last {_steps(trail)}"
        handles.append(dot(TRAIL_COLOUR, label, markersize=11, alpha=0.6))
    if any(v.column_at("periphery", t) is not None for t in times):
        handles.append(
            dot("none", "periphery", markersize=10, markeredgecolor="orange", markeredgewidth=1.5)
        )
    if arrows and any(v.column_at("estimate", t) is not None for t in times):
        handles.append(Line2D([], [], color="tab:blue", label="direction estimate"))
    if v.moving:
        handles.append(Line2D([], [], color="0.6", linewidth=0.6, label="trajectory"))
    if v.obj is not None:
        handles.append(dot("red", "object", marker="s", markersize=8, markeredgecolor="black"))
    return handles


def _draw(
    ax: Any, v: SwarmView, t: float, states: pd.Series, recent: pd.Series, *, arrows: bool
) -> None:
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
    lit = np.array([bool(recent[a]) for a in v.agents], dtype=bool)
    if lit.any():
        ax.scatter(x[lit], y[lit], s=150, c=TRAIL_COLOUR, alpha=0.6, linewidths=0, zorder=2)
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


def snapshot_figure(
    data: Any,
    times: Sequence[float],
    *,
    arrows: bool = True,
    ncols: int | None = None,
    trail: float = 0.0,
) -> Any:
    """The figure :func:`snapshot` saves: one panel per time and a legend below.

    Parameters are those of :func:`snapshot`; returns the
    :class:`matplotlib.figure.Figure` (on an Agg canvas), for inspection or a
    ``savefig`` of one's own.
    """
    v = as_view(data)
    times = [float(t) for t in times]
    if not times:
        raise ConfigError("snapshot needs at least one time")
    if not trail >= 0:
        raise ConfigError(f"trail must be >= 0, got {trail}")
    states = agent_states(v.trace, v.agents, times)
    recent = recent_broadcasts(v.trace, v.agents, times, trail)
    n = len(times)
    cols = ncols or min(n, 4)
    rows = math.ceil(n / cols)
    fig = _figure((3.6 * cols, 3.6 * rows + 0.5))
    axes = fig.subplots(rows, cols, squeeze=False)
    xl, yl = _limits(v)
    for k, ax in enumerate(axes.flat):
        if k >= n:
            ax.axis("off")
            continue
        _draw(ax, v, times[k], states.iloc[k], recent.iloc[k], arrows=arrows)
        ax.set_xlim(*xl)
        ax.set_ylim(*yl)
    handles = legend_handles(v, times, states, arrows=arrows, trail=trail)
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 4))
    return fig


def snapshot(
    data: Any,
    times: Sequence[float],
    path: str | Path,
    *,
    arrows: bool = True,
    ncols: int | None = None,
    dpi: int = 100,
    trail: float = 0.0,
) -> Path:
    """Draw the swarm at each of ``times`` side by side into a picture file.

    Parameters
    ----------
    data
        A :class:`SwarmView`, a :class:`~wospp_des.engine.simulation.Result`, or a pair
        ``(sim, result)``.
    times
        Times of the panels (steps).
    path
        Output file; the format follows the extension (``.png``, ``.svg``, ``.pdf``).
    arrows
        Draw direction estimates where available.
    ncols
        Panels per row (default: all in one row, at most 4).
    dpi
        Resolution.
    trail
        Agents that broadcast in ``(t - trail, t]`` get a halo (default 0: none).

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ConfigError
        No times, a negative trail or an unsupported file extension.
    """
    out, fmt = _format(path, SNAPSHOT_FORMATS)
    fig = snapshot_figure(data, times, arrows=arrows, ncols=ncols, trail=trail)
    fig.savefig(out, dpi=dpi, format=fmt)
    return out


@dataclass
class Frames:
    """An animation's figure and its frames, as :func:`animate` saves them.

    Attributes
    ----------
    figure
        The :class:`matplotlib.figure.Figure` (Agg canvas), with the legend.
    times
        Time of each frame.
    trail
        The trail of the frames (see the module docstring).
    draw
        ``draw(k)`` draws frame ``k`` on the figure.
    """

    figure: Any
    times: list[float]
    trail: float
    draw: Callable[[int], None]


def frame_times(data: Any, frames: int) -> list[float]:
    """``frames`` times evenly spaced over ``[0, horizon]``, rounded to whole steps.

    The horizon is the run's, or the last recorded position's time when it is unknown.
    """
    if frames < 1:
        raise ConfigError(f"animate needs frames >= 1, got {frames}")
    v = as_view(data)
    end = v.horizon if math.isfinite(v.horizon) else float(v.positions["time"].max())
    grid = np.linspace(0.0, end, frames) if frames > 1 else np.zeros(1)
    return [float(round(t)) for t in grid]


def default_trail(times: Sequence[float]) -> float:
    """The longest time between two consecutive frames (0 for a single frame).

    With it, the windows ``(t - trail, t]`` of the frames cover the whole animation, so
    every broadcast after the first frame's window starts shows in some frame.
    """
    gaps = np.diff(np.sort(np.asarray(times, dtype=float)))
    return float(gaps.max()) if gaps.size else 0.0


def animation_frames(
    data: Any,
    *,
    frames: int = 60,
    times: Sequence[float] | None = None,
    arrows: bool = True,
    trail: float | None = None,
) -> Frames:
    """The figure and frames of :func:`animate` (same parameters), without saving them."""
    v = as_view(data)
    times = frame_times(v, frames) if times is None else [float(t) for t in times]
    if not times:
        raise ConfigError("animate needs at least one frame time")
    if trail is None:
        trail = default_trail(times)
    if not trail >= 0:
        raise ConfigError(f"trail must be >= 0, got {trail}")
    states = agent_states(v.trace, v.agents, times)
    recent = recent_broadcasts(v.trace, v.agents, times, trail)
    fig = _figure((4.5, 5.1))
    ax = fig.add_subplot()
    handles = legend_handles(v, times, states, arrows=arrows, trail=trail)
    fig.legend(
        handles=handles, loc="outside lower center", ncols=min(len(handles), 2), fontsize="small"
    )
    xl, yl = _limits(v)

    def draw(k: int) -> None:
        ax.clear()
        _draw(ax, v, times[k], states.iloc[k], recent.iloc[k], arrows=arrows)
        ax.set_xlim(*xl)
        ax.set_ylim(*yl)

    return Frames(figure=fig, times=times, trail=trail, draw=draw)


def animate(
    data: Any,
    path: str | Path,
    *,
    frames: int = 60,
    times: Sequence[float] | None = None,
    fps: int = 10,
    arrows: bool = True,
    dpi: int = 80,
    trail: float | None = None,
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
    trail
        Agents that broadcast in ``(t - trail, t]`` get a halo; default: the longest
        time between two frames, so that every broadcast shows in some frame.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ConfigError
        No frames, a negative trail, ``fps < 1`` or a file that is not ``.gif``.
    """
    from matplotlib.animation import FuncAnimation, PillowWriter

    out, _fmt = _format(path, ANIMATION_FORMATS)
    if fps < 1:
        raise ConfigError(f"animate needs fps >= 1, got {fps}")
    anim = animation_frames(data, frames=frames, times=times, arrows=arrows, trail=trail)

    def frame(k: int) -> list:
        anim.draw(k)
        return []

    player = FuncAnimation(anim.figure, frame, frames=len(anim.times), blit=False)
    player.save(str(out), writer=PillowWriter(fps=fps), dpi=dpi)
    return out
