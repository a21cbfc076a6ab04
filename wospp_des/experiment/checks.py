"""The checks of one sweep point: its data, without building its simulation.

:class:`PointChecker` checks the resolved sections of one point (as
:attr:`wospp_des.experiment.spec.RunSpec.config`) with the engine's value objects --
:class:`~wospp_des.engine.params.Params`, :class:`~wospp_des.engine.channel.ChannelSpec`,
the primitive's class with the point's options,
:meth:`~wospp_des.engine.faults.Faults.from_dict` and
:func:`~wospp_des.engine.simulation.parse_horizon` -- which check themselves, and the
topology spec against its kind (:func:`~wospp_des.topology.kinds.check_spec`). Every
error is a :class:`~wospp_des.errors.ConfigError` whose ``key`` is the offending dotted
key, from which :mod:`wospp_des.experiment.validate` finds its line.
:func:`columns` gives a point's ``runs`` columns.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import networkx as nx

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.faults import Faults
from wospp_des.engine.primitive import Primitive, did_you_mean
from wospp_des.engine.rng import topology_rng
from wospp_des.engine.simulation import check_graph, parse_horizon
from wospp_des.engine.vector.membership import check_faults_supported
from wospp_des.engine.vector.support import check_graph_supported, check_supported
from wospp_des.errors import ConfigError
from wospp_des.experiment.build import (
    PARAM_FIELDS,
    check_import_path,
    names_code,
    primitive_class,
    split_params,
)
from wospp_des.experiment.physical import (
    PHYSICAL_SECTIONS,
    check_physical,
    check_physical_primitive,
)
from wospp_des.experiment.sweep import canonical_json, flatten
from wospp_des.topology.density import expected_isolated_disc, hopeless
from wospp_des.topology.kinds import GENERATOR_KINDS, build_topology, check_spec

__all__ = [
    "CHANNEL_KEYS",
    "MAX_HORIZON_PERIODS",
    "MAX_SAMPLES",
    "MAX_TRIES",
    "PointChecker",
    "columns",
]

#: Most samples a run may take (``horizon / sample_every``): each is a metrics row.
MAX_SAMPLES = 10**7
#: Longest horizon in timer periods (``horizon / tp_max``): a run's events grow with it.
MAX_HORIZON_PERIODS = 10**6
#: Most placement draws a generator may be given (``topology.max_tries``).
MAX_TRIES = 10**6

#: Channel keys that become ``runs`` columns only when a config sets them (the link
#: model's keys, so that configs without them keep their columns).
CHANNEL_KEYS_IF_SET = ("loss_model", "gilbert_elliott")
#: Keys of ``[channel]`` and their defaults.
CHANNEL_KEYS: Mapping[str, Any] = {
    f.name: f.default for f in dataclasses.fields(ChannelSpec) if f.init
}


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


class PointChecker:
    """Checks the points of one config (topology files are parsed once for all of them).

    Parameters
    ----------
    base_dir
        Folder relative topology paths are resolved against.
    import_code
        Import a ``"module:Class"`` primitive to check the point's options against it.
        Without it only the name's syntax is checked (what needs the class is checked
        when the run is built): a dry run of a config that names code imports nothing.
    """

    def __init__(self, base_dir: Path | None, *, import_code: bool = True) -> None:
        self.base_dir = base_dir
        self.import_code = import_code
        #: Topologies read from files or datasets, by canonical spec.
        self.graphs: dict[str, nx.Graph] = {}

    def check(self, config: Mapping[str, Mapping[str, Any]]) -> None:
        """Check one resolved point (sections as :attr:`RunSpec.config`); raise if invalid."""
        # Required keys may come from the sweep, so they are checked per point.
        if "name" not in config["primitive"]:
            raise ConfigError(
                "primitive.name is missing (for instance 'synchronization')", key="primitive.name"
            )
        if "kind" not in config["topology"]:
            raise ConfigError(
                "topology.kind is missing (for instance 'random_disc')", key="topology.kind"
            )
        if "horizon" not in config["experiment"]:
            raise ConfigError(
                "experiment.horizon is missing: a number of steps or '<k> tp_max'",
                key="experiment.horizon",
            )
        prim = config["primitive"].get("name")
        deferred = names_code(prim) and not self.import_code
        if deferred:
            check_import_path(str(prim))
        cls = None if deferred else primitive_class(prim)
        allowed = (*PARAM_FIELDS, *cls.options) if cls is not None else None
        for key in config["params"]:
            if cls is not None and allowed is not None and key not in allowed:
                raise ConfigError(
                    f"params.{key}: unknown key{did_you_mean(key, allowed)}; [params] holds "
                    f"{', '.join(PARAM_FIELDS)} and the options of primitive {prim!r}"
                    + (f" ({', '.join(cls.options)})" if cls.options else " (none)"),
                    key=f"params.{key}",
                )
        for key in config["channel"]:
            if key not in CHANNEL_KEYS:
                raise ConfigError(
                    f"channel.{key}: unknown key{did_you_mean(key, tuple(CHANNEL_KEYS))}",
                    key=f"channel.{key}",
                )
        exp = config["experiment"]
        horizon = exp["horizon"]
        if not isinstance(horizon, str) and not _is_number(horizon):
            raise ConfigError(
                f"experiment.horizon must be a number of steps or '<k> tp_max', got {horizon!r}",
                key="experiment.horizon",
            )
        every = exp.get("sample_every")
        if every is not None and not (_is_number(every) and every > 0 and math.isfinite(every)):
            raise ConfigError(
                f"experiment.sample_every must be a number of steps > 0, got {every!r}",
                key="experiment.sample_every",
            )
        check_physical(config)
        graph = self.topology(config["topology"])
        params, options = split_params(config["params"])
        channel = ChannelSpec(**config["channel"])
        steps = parse_horizon(horizon, params.tp_max)
        self.check_bounds(steps, every, params.tp_max)
        if cls is None:  # the rest needs the class: checked when the run is built
            if config.get("faults"):
                Faults.from_dict(config["faults"])
            return
        check_physical_primitive(config, cls)
        proto: Primitive = cls(**options)
        proto.check_params(params)
        if graph is not None:
            check_graph(graph, proto)
        if config.get("faults"):
            Faults.from_dict(config["faults"])
        if exp.get("engine", "simpy") == "vector":
            check_supported(proto, params, channel)
            if graph is not None:
                check_graph_supported(graph)
            if config.get("faults"):
                check_faults_supported(
                    Faults.from_dict(config["faults"]),
                    params.tp_max,
                    trace=bool(config["output"].get("traces", False)),
                    energy=bool(config.get("energy")),
                )

    @staticmethod
    def check_bounds(steps: float, every: float | None, tp_max: int) -> None:
        """Refuse runs too long to finish: too many samples or timer periods."""
        periods = steps / tp_max
        if periods > MAX_HORIZON_PERIODS:
            raise ConfigError(
                f"experiment.horizon: {steps:g} steps are {periods:.3g} timer periods "
                f"(horizon / params.tp_max), more than {MAX_HORIZON_PERIODS:g}; shorten "
                "experiment.horizon",
                key="experiment.horizon",
            )
        if every is None:
            every = max(1, tp_max // 10)
        samples = steps / every
        if samples > MAX_SAMPLES:
            raise ConfigError(
                f"experiment.sample_every: {steps:g} steps sampled every {every:g} are "
                f"{samples:.3g} samples (horizon / sample_every), more than {MAX_SAMPLES:g}; "
                "raise experiment.sample_every or shorten experiment.horizon",
                key="experiment.sample_every",
            )

    @staticmethod
    def check_density(spec: Mapping[str, Any], kind: str) -> None:
        """Refuse a disc whose connected placement is hopeless (without drawing one).

        Only for ``random_disc`` with the unit-disc link model and ``on_disconnected =
        "fail"``, which redraws placements until one is connected.
        """
        if kind != "random_disc" or spec.get("on_disconnected", "fail") != "fail":
            return
        if "link_model" in spec:
            return
        tries = spec.get("max_tries", 1000)
        n, radius, r = spec["n"], spec["radius"], spec.get("r", 1.0)
        isolated = expected_isolated_disc(n, radius, r)
        if hopeless(isolated, tries):
            raise ConfigError(
                f"topology.radius: a placement of n={n} agents in a disc of radius={radius} "
                f"leaves about {isolated:.3g} agents isolated on average (expected number), "
                f"so a connected one is not to be expected in max_tries={tries} draws: the "
                "density is too low; use a smaller radius, more agents, or "
                "topology.on_disconnected = 'largest'",
                key="topology.radius",
            )

    def topology(self, spec: Mapping[str, Any]) -> nx.Graph | None:
        """Check a point's ``[topology]``; the graph if it is read from a file, else None.

        A generator's spec is checked against its kind without drawing the graph (that
        happens when a run is built: its size can be millions of agents). Files and
        shipped datasets are parsed and validated, once per distinct spec; they take
        no randomness, so the graph is the one every run will get.
        """
        kind = check_spec(spec)
        tries = spec.get("max_tries")
        if isinstance(tries, int | float) and not isinstance(tries, bool) and tries > MAX_TRIES:
            raise ConfigError(
                f"topology.max_tries must be at most {MAX_TRIES:g} draws, got {tries!r}",
                key="topology.max_tries",
            )
        if kind in GENERATOR_KINDS:
            self.check_density(spec, kind)
            return None
        key = canonical_json(spec)
        if key not in self.graphs:
            try:
                graph = build_topology(spec, rng=topology_rng(0), base_dir=self.base_dir)
            except ConfigError:
                raise
            except (OSError, ValueError) as exc:  # a path the file system refuses
                reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
                shown = repr(str(spec.get("path", "")))
                shown = shown if len(shown) <= 200 else shown[:197] + "..."
                raise ConfigError(
                    f"topology.path: cannot read {shown}: {reason}", key="topology.path"
                ) from None
            self.graphs[key] = graph
        return self.graphs[key]


def columns(config: Mapping[str, Mapping[str, Any]], *, import_code: bool = True) -> dict[str, Any]:
    """Every parameter leaf of a resolved point, effective defaults included.

    Without ``import_code``, a ``"module:Class"`` primitive is not imported and only
    the options the point sets are columns (its defaults are known once it is).
    """
    name = config["primitive"]["name"]
    defaults = {} if names_code(name) and not import_code else primitive_class(name).options
    timing, given_options = split_params(config["params"])
    params = timing.to_dict()
    options = {**defaults, **given_options}
    exp = config["experiment"]
    every = exp.get("sample_every")
    if every is None:
        every = max(1, params["tp_max"] // 10)
    cols: dict[str, Any] = {"primitive": config["primitive"]["name"]}
    cols.update(flatten({"params": {**params, **options}}))
    cols.update(flatten({"topology": config["topology"]}))
    defaults = {k: v for k, v in CHANNEL_KEYS.items() if k not in CHANNEL_KEYS_IF_SET}
    cols.update(flatten({"channel": {**defaults, **config["channel"]}}))
    if config.get("faults"):  # configs without faults keep their columns
        cols.update(flatten({"faults": config["faults"]}))
    cols["experiment.horizon"] = exp["horizon"]
    cols["experiment.sample_every"] = every
    cols["experiment.seed"] = exp.get("seed", 0)
    cols["output.traces"] = bool(config["output"].get("traces", False))
    if "time_unit" in exp:  # physical sections: columns only when given
        cols["experiment.time_unit"] = exp["time_unit"]
    for section in PHYSICAL_SECTIONS:
        if config.get(section):
            cols.update(flatten({section: config[section]}))
    if exp.get("engine", "simpy") != "simpy":  # default runs keep their columns
        cols["experiment.engine"] = exp["engine"]
    return cols
