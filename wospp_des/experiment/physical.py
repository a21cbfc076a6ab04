"""The physical sections of a config: ``experiment.time_unit``, ``[energy]``, ``[clock]``,
``[radio]``.

:func:`check_physical` checks them on one resolved point (called by the point checker),
:func:`clock_spec` and :func:`radio_spec` give the clocks and the radio a simulation is
built with, :func:`prepare` readies
a built simulation for them and :func:`complete` adds what they give to a finished
run's result. With the sections absent the three do nothing, so a
config without them runs exactly as before.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from wospp_des.engine.clock import ClockSpec
from wospp_des.engine.energy import EnergySpec, add_energy, start_counting
from wospp_des.engine.radio import RadioSpec
from wospp_des.engine.result import Result
from wospp_des.engine.time_unit import parse_time_unit
from wospp_des.errors import ConfigError
from wospp_des.experiment.sweep import PHYSICAL_SECTIONS

__all__ = [
    "PHYSICAL_SECTIONS",
    "check_physical",
    "check_physical_primitive",
    "clock_spec",
    "complete",
    "prepare",
    "radio_spec",
    "time_unit_of",
]


def time_unit_of(config: Mapping[str, Mapping[str, Any]]) -> float | None:
    """``experiment.time_unit`` of a resolved point in seconds, or ``None`` if unset.

    Raises
    ------
    ConfigError
        The value is not a length like ``"1 ms"``.
    """
    value = config["experiment"].get("time_unit")
    return None if value is None else parse_time_unit(value)


def _energy(config: Mapping[str, Mapping[str, Any]]) -> EnergySpec | None:
    table = config.get("energy")
    return EnergySpec.from_dict(table, time_unit_of(config)) if table else None


def clock_spec(config: Mapping[str, Mapping[str, Any]]) -> ClockSpec | None:
    """The point's ``[clock]`` (``None`` without one).

    Raises
    ------
    ConfigError
        A bad value, or the vector engine (it keeps one ideal clock), naming the key.
    """
    table = config.get("clock")
    if not table:
        return None
    engine = config["experiment"].get("engine", "simpy")
    if engine != "simpy":
        raise ConfigError(
            f"clock: the {engine} engine does not model local clocks (use engine 'simpy')",
            key="clock",
        )
    return ClockSpec.from_dict(table)


def radio_spec(config: Mapping[str, Mapping[str, Any]]) -> RadioSpec | None:
    """The point's ``[radio]`` (``None`` without one, or an empty one).

    The SimPy engine models it (``engine = "auto"`` runs such a point there); the
    vector engine refuses it, naming the first key it does not model.

    Raises
    ------
    ConfigError
        A bad value (naming the key), or ``[radio]`` under ``engine = "vector"``.
    """
    table = config.get("radio")
    if not table:
        return None
    spec = RadioSpec.from_dict(table, time_unit_of(config))
    engine = config["experiment"].get("engine", "simpy")
    if engine not in ("simpy", "auto"):
        ideal = RadioSpec()
        key = next(
            (
                k
                for k in ("airtime", "collisions", "half_duplex")
                if getattr(spec, k) != getattr(ideal, k)
            ),
            None,
        )
        what = f"radio.{key}" if key is not None else "radio"
        raise ConfigError(
            f"{what}: the {engine} engine does not model the radio (airtime, collisions, "
            "half duplex, their counters; use engine 'simpy')",
            key=what,
        )
    return spec


def check_physical_primitive(config: Mapping[str, Mapping[str, Any]], cls: type) -> None:
    """Refuse a physical section for a primitive that runs simulations of its own.

    An interleaved composition's layers are simulations of their own, whose agents do
    the signalling: neither their clocks nor their energy are modelled.

    Raises
    ------
    ConfigError
        The point has ``[clock]`` or ``[energy]`` and ``cls`` is an interleaved
        composition (naming the section).
    """
    from wospp_des.primitives.composition import Interleaved

    if not issubclass(cls, Interleaved):
        return
    for section, what in (("clock", "local clocks"), ("energy", "energy"), ("radio", "radios")):
        if config.get(section):
            raise ConfigError(
                f"{section}: {what} are not modelled for an interleaved composition (its "
                "layers run simulations of their own)",
                key=section,
            )


def check_physical(config: Mapping[str, Mapping[str, Any]]) -> None:
    """Check the physical sections of one resolved point.

    Raises
    ------
    ConfigError
        Naming the offending key.
    """
    time_unit_of(config)
    _energy(config)
    clock_spec(config)
    radio_spec(config)


def prepare(config: Mapping[str, Mapping[str, Any]], sim: Any) -> None:
    """Ready a built simulation for the point's physical sections (before it runs)."""
    if config.get("energy"):
        start_counting(sim)


def complete(config: Mapping[str, Mapping[str, Any]], sim: Any, result: Result) -> Result:
    """Add the physical outputs of the point to a finished run's ``result``."""
    spec = _energy(config)
    if spec is not None:
        unit = time_unit_of(config)
        assert unit is not None  # EnergySpec.from_dict requires it
        add_energy(result, sim, spec, unit)
    return result
