"""The reference of the compositions (options and metrics), kept beside ``composition.py``.

:class:`~wospp_des.primitives.composition.Sequential` and
:class:`~wospp_des.primitives.composition.Interleaved` report metrics of their parts as
well as their own; :func:`sequential_metrics` and :func:`interleaved_metrics` list them
for an instance (its phases or layers), the class declarations list the patterns.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from wospp_des.engine.primitive import RUN_FACT_METRICS, Metric, Option

if TYPE_CHECKING:
    from wospp_des.primitives.composition import Part

__all__ = [
    "INTERLEAVED_METRICS",
    "INTERLEAVED_OPTIONS",
    "SEQUENTIAL_METRICS",
    "SEQUENTIAL_OPTIONS",
    "interleaved_metrics",
    "sequential_metrics",
]

_PART_KEYS = (
    "a table with primitive (a registered name), the part's timing keys t_ref, tp_max, "
    "t_activate, expiry (default: the run's [params]) and any option of that primitive"
)

SEQUENTIAL_OPTIONS: tuple[Option, ...] = (
    Option(
        "phases",
        "list of tables (required)",
        f"The phases, in order; each is {_PART_KEYS}, plus duration (steps > 0, required).",
    ),
    Option(
        "loop",
        "boolean",
        "Start again with the first phase after the last; false: the "
        "last phase runs until the horizon.",
    ),
)

_POS = "on topologies with positions"
#: Geometry of the whole swarm that compositions sample (at the topology's range).
_GEOMETRY: tuple[Metric, ...] = (
    Metric("r_rms", "series", "R_rms of the alive agents.", "r", when=_POS),
    Metric("centroid_x", "series", "Centroid of the alive agents, x.", "r", when=_POS),
    Metric("centroid_y", "series", "Centroid of the alive agents, y.", "r", when=_POS),
    Metric("area", "series", "Area of the alive agents' convex hull.", "r^2", when=_POS),
    Metric(
        "components",
        "series",
        "Components of the unit-disc graph at the topology's range.",
        "components",
        when=_POS,
    ),
)
_GEOMETRY_SUMMARY: tuple[Metric, ...] = (
    Metric(
        "centroid_shift",
        "summary",
        "Distance between the first and the last sampled centroid.",
        "r",
        when=_POS,
    ),
    Metric("r_rms_initial", "summary", "R_rms at the first sample.", "r", when=_POS),
    Metric("r_rms_final", "summary", "R_rms at the last sample.", "r", when=_POS),
    Metric(
        "r_rms_ratio",
        "summary",
        "r_rms_final / r_rms_initial.",
        "fraction",
        nan="r_rms_initial is 0",
        when=_POS,
    ),
    Metric("area_final", "summary", "Hull area at the last sample.", "r^2", when=_POS),
    Metric(
        "components_final",
        "summary",
        "Components at the last sample.",
        "components",
        "int",
        when=_POS,
    ),
    Metric(
        "connected_final", "summary", "One component at the last sample.", type="bool", when=_POS
    ),
)

SEQUENTIAL_METRICS: tuple[Metric, ...] = (
    Metric("phase", "series", "Index of the running phase (0 = the first).", "index"),
    *_GEOMETRY,
    Metric(
        "<phase metric>",
        "series",
        "The running phase's own series (its primitive's names), sampled while it runs.",
    ),
    Metric("phases_started", "summary", "Phases entered, the first included.", "phases", "int"),
    Metric(
        "cycles_completed",
        "summary",
        "Complete passes through the list of phases.",
        "cycles",
        "int",
    ),
    Metric("phase_final", "summary", "Primitive name of the phase running at the end.", type="str"),
    *_GEOMETRY_SUMMARY,
)

INTERLEAVED_OPTIONS: tuple[Option, ...] = (
    Option(
        "layers",
        "list of tables (required)",
        f"The layers, each an independent 1-bit channel; each is {_PART_KEYS}, plus label "
        "(prefix of its metric names; default: the primitive's name, _2, _3 ... for repeats).",
    ),
)

_MOVING = "when a layer moves agents"
INTERLEAVED_METRICS: tuple[Metric, ...] = (
    *(Metric(m.name, m.kind, m.meaning, m.unit, m.type, m.nan, _MOVING) for m in _GEOMETRY),
    Metric("<label>_<metric>", "both", "Each layer's series and summary under its label."),
    Metric(
        "<label>_<count>",
        "summary",
        "Each layer's event counts (initiations, relays, "
        "broadcasts, pings_sent, pings_lost, reentries, waves_reentrant); the run's own "
        "counts are their sums.",
        "events",
        "int",
    ),
    *(Metric(m.name, m.kind, m.meaning, m.unit, m.type, m.nan, _MOVING) for m in _GEOMETRY_SUMMARY),
)

#: The event counts of a layer (:meth:`~wospp_des.engine.primitive.Primitive.counters`).
_COUNTS = tuple(m for m in RUN_FACT_METRICS if m.name not in ("n_agents", "n_edges", "horizon"))


def _concrete(metrics: Sequence[Metric]) -> list[Metric]:
    return [m for m in metrics if not m.name.startswith("<")]


def sequential_metrics(parts: Sequence[Part]) -> tuple[Metric, ...]:
    """The metrics of a sequential composition of ``parts``: its own and its phases' series."""
    out = {m.name: m for m in _concrete(SEQUENTIAL_METRICS)}
    for part in parts:
        for m in part.proto.declared_metrics():
            if m.series and m.name not in out:
                out[m.name] = Metric(
                    m.name,
                    "series",
                    m.meaning,
                    m.unit,
                    m.type,
                    m.nan,
                    f"while a {part.proto.name} phase runs",
                )
    return tuple(out.values())


def interleaved_metrics(parts: Sequence[Part]) -> tuple[Metric, ...]:
    """The metrics of an interleaved composition of ``parts``, layer names prefixed."""
    out = _concrete(INTERLEAVED_METRICS)
    for part in parts:
        for m in (*part.proto.declared_metrics(), *_COUNTS):
            name = f"{part.label}_{m.name}"
            out.append(Metric(name, m.kind, m.meaning, m.unit, m.type, m.nan, m.when))
    return tuple(out)
