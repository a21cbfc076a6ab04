"""Building one run: the primitive class, the topology and the simulation of a point.

:func:`build_simulation` turns the resolved sections of one sweep point (as
:attr:`wospp_des.experiment.spec.RunSpec.config`) and a seed into a
:class:`~wospp_des.engine.simulation.Simulation` and its horizon when the run runs;
:func:`primitive_class` (also used while validating a config) resolves the primitive and
:func:`wospp_des.topology.build_topology` draws or reads the topology. Invalid values
raise :class:`~wospp_des.errors.ConfigError` naming the key.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.engines import CONFIG_DEFAULT_ENGINE
from wospp_des.engine.faults import apply_faults
from wospp_des.engine.params import Params
from wospp_des.engine.primitive import Primitive
from wospp_des.engine.result import parse_horizon
from wospp_des.engine.rng import topology_rng
from wospp_des.engine.simulation import Simulation, make_simulation
from wospp_des.errors import ConfigError
from wospp_des.experiment.physical import (
    check_physical_primitive,
    clock_spec,
    prepare,
    radio_spec,
)
from wospp_des.primitives import primitive_class as registered_class
from wospp_des.topology import build_topology

if TYPE_CHECKING:
    from wospp_des.engine.vector.simulation import VectorSimulation

__all__ = [
    "PARAM_FIELDS",
    "build_simulation",
    "check_import_path",
    "names_code",
    "primitive_class",
    "split_params",
]

_BASE_CLASS = f"{Primitive.__module__}:{Primitive.__name__}"
_IMPORT_PATH = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*")

#: Timing fields of ``[params]`` (the rest of ``[params]`` are the primitive's options).
PARAM_FIELDS = tuple(f.name for f in dataclasses.fields(Params) if f.init)


def split_params(given: Mapping[str, Any]) -> tuple[Params, dict[str, Any]]:
    """Split a ``[params]`` table into its timing :class:`Params` and the primitive's options."""
    params = Params(**{k: v for k, v in given.items() if k in PARAM_FIELDS})
    options = {k: v for k, v in given.items() if k not in PARAM_FIELDS}
    return params, options


def names_code(name: Any) -> bool:
    """True if a ``primitive.name`` is an import path (``"module:Class"``), not a registered name."""
    return isinstance(name, str) and ":" in name


def check_import_path(name: str) -> None:
    """Check the syntax of a ``"package.module:ClassName"`` name without importing it.

    Raises
    ------
    ConfigError
        ``name`` is not dotted identifiers, a colon and an identifier.
    """
    if not _IMPORT_PATH.fullmatch(name):
        shown = name if len(name) <= 80 else name[:80] + "..."
        raise ConfigError(
            f"primitive.name: {shown!r} is not an import path 'package.module:ClassName'",
            key="primitive.name",
        )
    if name == _BASE_CLASS:
        raise _base_class_error(name)


def _base_class_error(name: str) -> ConfigError:
    return ConfigError(
        f"primitive.name: {name!r} is the Primitive base class, which has no behaviour; "
        "name a subclass of it",
        key="primitive.name",
    )


def primitive_class(name: object) -> type[Primitive]:
    """The primitive class a config names: a registered name or ``"module:Class"``.

    Parameters
    ----------
    name
        A key of :data:`wospp_des.primitives.REGISTRY` (``"synchronization"``) or an
        import path ``"package.module:ClassName"`` of a :class:`Primitive` subclass
        (the module must be importable where the runs execute).

    Raises
    ------
    ConfigError
        Unknown name (with a suggestion), module not importable, or not a Primitive.
    """
    if not isinstance(name, str) or not name:
        raise ConfigError(
            f"primitive.name must be a non-empty string, got {name!r}", key="primitive.name"
        )
    if ":" not in name:
        return registered_class(name)
    check_import_path(name)
    module_name, _, attr = name.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(
            f"primitive.name: cannot import module {module_name!r}: {exc}", key="primitive.name"
        ) from None
    cls = getattr(module, attr, None)
    if not (isinstance(cls, type) and issubclass(cls, Primitive)):
        raise ConfigError(
            f"primitive.name: {name!r} is not a Primitive subclass "
            f"(module {module_name!r} has no such class)",
            key="primitive.name",
        )
    if cls is Primitive:
        raise _base_class_error(name)
    return cls


def build_simulation(
    config: Mapping[str, Mapping[str, Any]],
    seed: int,
    *,
    base_dir: Path | None,
) -> tuple[Simulation | VectorSimulation, float]:
    """The simulation of one resolved config (one sweep point) and its horizon in steps.

    Parameters
    ----------
    config
        Resolved sections (``experiment``, ``primitive``, ``params``, ``topology``,
        ``channel``, ``output``) of one point, as :attr:`RunSpec.config`.
    seed
        The run's seed; the topology is built with ``topology_rng(seed)``.
    base_dir
        Folder relative topology paths are resolved against.

    Raises
    ------
    ConfigError
        Any invalid value (the message names the key).
    """
    cls = primitive_class(config["primitive"]["name"])
    params, options = split_params(dict(config["params"]))
    channel = ChannelSpec(**config["channel"])
    experiment = config["experiment"]
    horizon = parse_horizon(experiment["horizon"], params.tp_max)
    graph = build_topology(config["topology"], rng=topology_rng(seed), base_dir=base_dir)
    engine = experiment.get("engine", CONFIG_DEFAULT_ENGINE)
    if engine == "auto" and any(config.get(k) for k in ("faults", "radio", "clock")):
        engine = "simpy"  # faults (by auto's choice), the radio and clocks: the SimPy engine
    clock = clock_spec(config)
    check_physical_primitive(config, cls)
    physical: dict[str, Any] = {"clock": clock} if clock is not None else {}
    radio = radio_spec(config)
    if radio is not None:
        physical["radio"] = radio
    sim = make_simulation(
        graph,
        cls,
        params=params,
        channel=channel,
        seed=seed,
        trace=bool(config["output"].get("traces", False)),
        sample_every=experiment.get("sample_every"),
        options=options,
        engine=engine,
        **physical,
    )
    if config.get("faults") and isinstance(sim, Simulation):
        apply_faults(sim, config["faults"])
    elif config.get("faults"):  # the vector engine (validation refused what it cannot)
        from wospp_des.engine.faults import Faults
        from wospp_des.engine.vector.membership import VectorFaults
        from wospp_des.engine.vector.simulation import VectorSimulation

        assert isinstance(sim, VectorSimulation)  # the engines are these two
        VectorFaults(sim, Faults.from_dict(config["faults"]))
    prepare(config, sim)
    return sim, horizon
