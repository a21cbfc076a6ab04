"""Experiment configs: load and validate a TOML file into an :class:`Experiment`.

A config (documented field by field in ``experiments/README.md``) has the sections
``[experiment]``, ``[primitive]``, ``[params]``, ``[topology]``, ``[channel]``,
``[sweep]`` and ``[output]``. :func:`load_config` reads one, checks every key, type and
value -- for every point of the sweep, by building the point's simulation -- and returns
an :class:`Experiment`, whose :meth:`Experiment.runs` lists the runs to do. Problems
raise :class:`~wospp_des.errors.ConfigError` naming the file, the line (found by
scanning the TOML text, see :mod:`wospp_des.experiment.toml_lines`) and the key.

Sweep expansion, run ids and seeds live in :mod:`wospp_des.experiment.sweep`, the building of one
point's simulation in :mod:`wospp_des.experiment.build`; their public names are importable from
here too.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.primitive import did_you_mean
from wospp_des.engine.rng import topology_rng
from wospp_des.engine.simulation import ENGINES
from wospp_des.errors import ConfigError
from wospp_des.experiment.build import (
    PARAM_FIELDS,
    build_graph,
    build_simulation,
    primitive_class,
    split_params,
)
from wospp_des.experiment.sweep import (
    canonical_json,
    column_name,
    config_hash,
    flatten,
    run_id,
    run_seed,
    sweep_values,
)
from wospp_des.experiment.toml_lines import TomlLines

__all__ = [
    "CHANNEL_KEYS",
    "EXPERIMENT_KEYS",
    "PARAM_FIELDS",
    "SECTIONS",
    "Experiment",
    "Point",
    "RunSpec",
    "build_graph",
    "build_simulation",
    "canonical_json",
    "column_name",
    "flatten",
    "load_config",
    "parse_config",
    "primitive_class",
    "run_id",
    "run_seed",
]

#: Top-level tables of a config, in the order they are documented.
SECTIONS = (
    "experiment",
    "primitive",
    "params",
    "topology",
    "channel",
    "faults",
    "sweep",
    "output",
)
#: Keys of ``[experiment]``.
EXPERIMENT_KEYS = ("name", "seeds", "seed", "horizon", "sample_every", "engine")
#: Keys of ``[experiment]`` a sweep may vary.
SWEEPABLE_EXPERIMENT_KEYS = ("horizon", "sample_every")
#: Keys of ``[primitive]``.
PRIMITIVE_KEYS = ("name",)
#: Keys of ``[output]``.
OUTPUT_KEYS = ("traces",)
#: Keys of ``[channel]`` and their defaults.
CHANNEL_KEYS: Mapping[str, Any] = {
    f.name: f.default for f in dataclasses.fields(ChannelSpec) if f.init
}
#: Keys of a ``channel.delay`` table.
DELAY_KEYS = ("dist", "low", "high", "mean")

_KEY_IN_MESSAGE = re.compile(
    r"\b(experiment|primitive|params|topology|channel|output)\.([A-Za-z_][A-Za-z0-9_]*)"
)


# -- the experiment ----------------------------------------------------------------------
@dataclass(frozen=True)
class Point:
    """One point of a sweep.

    Attributes
    ----------
    values
        Swept values: dotted key -> value (``{}`` without a sweep).
    config
        The resolved sections of the point (base config with the values applied).
    columns
        Every parameter leaf of the point as ``runs`` columns (``primitive``,
        ``params.t_ref``, ``topology.kind``, ``channel.p_loss``, ...), defaults included.
    """

    values: dict[str, Any]
    config: dict[str, dict[str, Any]]
    columns: dict[str, Any]


@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs to do one run (picklable; a pure function of it).

    Attributes
    ----------
    run_id, replicate, seed
        Identity of the run (see :func:`run_id`, :func:`run_seed`).
    config_hash
        Hash of the experiment's sweep-independent config.
    point
        The swept values (dotted key -> value).
    config
        The resolved sections of the point.
    columns
        The parameter columns of the run's ``runs`` row.
    base_dir
        Folder relative topology paths are resolved against.
    """

    run_id: str
    replicate: int
    seed: int
    config_hash: str
    point: dict[str, Any]
    config: dict[str, dict[str, Any]]
    columns: dict[str, Any]
    base_dir: str | None


@dataclass(frozen=True)
class Experiment:
    """A validated experiment config.

    Attributes
    ----------
    name
        ``experiment.name`` (default: the file name without ``.toml``).
    path
        The config file (or ``None`` for a config given as text).
    text
        The config's TOML text (copied to the results directory).
    replicates
        Replicate indices (``seeds = 3`` gives ``(0, 1, 2)``).
    root_seed
        ``experiment.seed``.
    config_hash
        16 hex digits identifying everything but the name, the seeds and the swept values.
    sweep_keys
        The ``runs`` columns the sweep varies (dotted paths, ``primitive``).
    points
        The expanded sweep points, in expansion order.
    """

    name: str
    path: Path | None
    text: str
    replicates: tuple[int, ...]
    root_seed: int
    config_hash: str
    sweep_keys: tuple[str, ...]
    points: tuple[Point, ...]

    @property
    def n_runs(self) -> int:
        """Number of runs: points times replicates."""
        return len(self.points) * len(self.replicates)

    @property
    def base_dir(self) -> Path | None:
        """The config's folder (relative topology paths are resolved against it)."""
        return self.path.parent.resolve() if self.path is not None else None

    def runs(self) -> Iterator[RunSpec]:
        """The runs, point by point, replicate by replicate."""
        base = str(self.base_dir) if self.base_dir is not None else None
        for point in self.points:
            for rep in self.replicates:
                yield RunSpec(
                    run_id=run_id(self.config_hash, point.values, rep),
                    replicate=rep,
                    seed=run_seed(self.root_seed, point.values, rep),
                    config_hash=self.config_hash,
                    point=point.values,
                    config=point.config,
                    columns=point.columns,
                    base_dir=base,
                )

    def manifest(self) -> dict[str, Any]:
        """The ``manifest.json`` content: name, config_hash, version, sweep_keys, n_runs."""
        from wospp_des.version import __version__

        return {
            "name": self.name,
            "config_hash": self.config_hash,
            "version": __version__,
            "sweep_keys": list(self.sweep_keys),
            "n_runs": self.n_runs,
            "n_points": len(self.points),
            "replicates": list(self.replicates),
            "root_seed": self.root_seed,
        }


def load_config(path: str | Path, *, engine: str | None = None) -> Experiment:
    """Read and validate an experiment config file.

    Parameters
    ----------
    path
        A TOML file (see ``experiments/README.md``).
    engine
        Overrides ``experiment.engine`` (the command line's ``--engine``).

    Returns
    -------
    Experiment
        With every sweep point expanded and validated.

    Raises
    ------
    ConfigError
        The file cannot be read, is not TOML, or any key, type or value is invalid; the
        message names the file, the line where it can be found, and the key.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read config: {exc}", source=str(path)) from None
    return parse_config(text, path=path, engine=engine)


def parse_config(text: str, *, path: Path | None = None, engine: str | None = None) -> Experiment:
    """Validate a config given as TOML text (``path`` names it in messages).

    See :func:`load_config`; relative topology paths resolve against ``path``'s folder,
    or the working directory without a path.
    """
    return _Validator(text, path, engine).experiment()


# -- validation --------------------------------------------------------------------------
def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _kind(value: Any) -> str:
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "a table",
    }.get(type(value), type(value).__name__)


class _Validator:
    """Validates one config text and builds its :class:`Experiment`."""

    def __init__(self, text: str, path: Path | None, engine: str | None = None) -> None:
        self.engine = engine
        self.text = text
        self.path = path
        self.source = str(path) if path is not None else "<config>"
        self.lines = TomlLines(text)
        self.base_dir = path.parent.resolve() if path is not None else None
        self.grid: dict[str, list[Any]] = {}
        self.entries: list[dict[str, Any]] = []

    # errors
    def fail(self, message: str, line: int | None) -> ConfigError:
        where = f"{self.source}:{line}" if line is not None else self.source
        return ConfigError(message, source=where)

    def at(self, section: str, key: str | None, message: str) -> ConfigError:
        dotted = f"{section}.{key}" if key else section
        return self.fail(f"{dotted}: {message}", self.lines.find(section, key))

    # entry point
    def experiment(self) -> Experiment:
        try:
            raw = tomllib.loads(self.text)
        except tomllib.TOMLDecodeError as exc:
            m = re.search(r"line (\d+)", str(exc))
            raise self.fail(f"not valid TOML: {exc}", int(m.group(1)) if m else None) from None
        for section in raw:
            if section not in SECTIONS:
                raise self.at(
                    section,
                    None,
                    f"unknown section{did_you_mean(section, SECTIONS)}; "
                    f"sections: {', '.join(SECTIONS)}",
                )
            if not isinstance(raw[section], dict):
                raise self.at(section, None, f"must be a table, got {_kind(raw[section])}")
        base = {s: dict(raw.get(s, {})) for s in SECTIONS if s != "sweep"}
        exp = base["experiment"]
        self.check_keys("experiment", exp, EXPERIMENT_KEYS)
        self.check_keys("primitive", base["primitive"], PRIMITIVE_KEYS)
        self.check_keys("channel", base["channel"], tuple(CHANNEL_KEYS))
        self.check_keys("output", base["output"], OUTPUT_KEYS)
        if self.engine is not None:
            exp["engine"] = self.engine
        if exp.get("engine", "simpy") not in ENGINES:
            raise self.at(
                "experiment",
                "engine",
                f"must be one of {', '.join(ENGINES)}, got {exp['engine']!r}",
            )
        name = self.check_name(exp)
        replicates = self.check_seeds(exp)
        root_seed = exp.get("seed", 0)
        if not _is_int(root_seed) or root_seed < 0:
            raise self.at("experiment", "seed", f"must be an integer >= 0, got {root_seed!r}")
        traces = base["output"].get("traces", False)
        if not isinstance(traces, bool):
            raise self.at("output", "traces", f"must be true or false, got {traces!r}")
        grid, entries = self.check_sweep(raw.get("sweep", {}))
        self.grid, self.entries = grid, entries
        points = self.expand(base, grid, entries)
        digest = config_hash(base, grid, entries)
        sweep_keys: dict[str, None] = {}
        for point in points:
            for key in flatten(point.values):
                sweep_keys.setdefault(column_name(key), None)
        return Experiment(
            name=name,
            path=self.path,
            text=self.text,
            replicates=replicates,
            root_seed=root_seed,
            config_hash=digest,
            sweep_keys=tuple(sweep_keys),
            points=tuple(points),
        )

    # sections
    def check_keys(self, section: str, table: Mapping[str, Any], allowed: Sequence[str]) -> None:
        for key in table:
            if key not in allowed:
                raise self.at(
                    section,
                    key,
                    f"unknown key{did_you_mean(key, allowed)}; "
                    f"keys of [{section}]: {', '.join(allowed)}",
                )

    def check_name(self, exp: Mapping[str, Any]) -> str:
        default = self.path.stem if self.path is not None else "experiment"
        name = exp.get("name", default)
        if not isinstance(name, str) or not name.strip():
            raise self.at("experiment", "name", f"must be a non-empty string, got {name!r}")
        if "/" in name or "\\" in name or name in (".", ".."):
            raise self.at("experiment", "name", f"must not be a path, got {name!r}")
        return name

    def check_seeds(self, exp: Mapping[str, Any]) -> tuple[int, ...]:
        seeds = exp.get("seeds", 1)
        if _is_int(seeds):
            if seeds < 1:
                raise self.at("experiment", "seeds", f"must be >= 1, got {seeds!r}")
            return tuple(range(seeds))
        if isinstance(seeds, list) and seeds:
            for s in seeds:
                if not _is_int(s) or s < 0:
                    raise self.at(
                        "experiment",
                        "seeds",
                        f"a list of seeds must hold replicate indices (integers >= 0), got {s!r}",
                    )
            if len(set(seeds)) != len(seeds):
                raise self.at("experiment", "seeds", f"lists a replicate twice: {seeds!r}")
            return tuple(seeds)
        raise self.at(
            "experiment",
            "seeds",
            f"must be a count (integer >= 1) or a non-empty list of integers, got {_kind(seeds)} "
            f"{seeds!r}",
        )

    # sweep
    def check_sweep(
        self, sweep: Mapping[str, Any]
    ) -> tuple[dict[str, list[Any]], list[dict[str, Any]]]:
        grid: dict[str, list[Any]] = {}
        entries: list[dict[str, Any]] = []
        for key, values in sweep.items():
            if key == "points":
                entries = self.check_points(values)
                continue
            self.check_sweep_key(key, self.lines.find("sweep", key))
            if not isinstance(values, list) or not values:
                raise self.at(
                    "sweep", key, f"must be a non-empty list of values, got {_kind(values)}"
                )
            seen: set[str] = set()
            for v in values:
                text = canonical_json(v)
                if text in seen:
                    raise self.at("sweep", key, f"lists the value {v!r} twice")
                seen.add(text)
            grid[key] = values
        for entry in entries:
            for key in entry:
                if key in grid:
                    raise self.at(
                        "sweep", "points", f"{key!r} is both a grid key and set by a point"
                    )
        keys = list(grid) + [k for e in entries for k in e]
        for a in keys:
            for b in keys:
                if b.startswith(a + "."):
                    raise self.at(
                        "sweep", b, f"overlaps the swept key {a!r} (one is inside the other)"
                    )
        return grid, entries

    def check_points(self, values: Any) -> list[dict[str, Any]]:
        line = self.lines.find("sweep", "points")
        if not isinstance(values, list) or not values:
            raise self.at(
                "sweep", "points", f"must be a non-empty list of tables, got {_kind(values)}"
            )
        entries = []
        seen: set[str] = set()
        for i, entry in enumerate(values):
            if not isinstance(entry, dict) or not entry:
                raise self.fail(
                    f"sweep.points[{i}]: must be a non-empty table of dotted keys, got {entry!r}",
                    line,
                )
            for key in entry:
                skip = sum(1 for e in values[:i] if isinstance(e, dict) and key in e)
                self.check_sweep_key(
                    key, self.lines.find_after(line, key, skip) or line, f"sweep.points[{i}]"
                )
            text = canonical_json(entry)
            if text in seen:
                raise self.fail(f"sweep.points[{i}]: repeats an earlier point {entry!r}", line)
            seen.add(text)
            entries.append(dict(entry))
        return entries

    def check_sweep_key(self, key: str, line: int | None, where: str = "sweep") -> None:
        """A swept key must name something a config can set."""
        parts = key.split(".")
        section = parts[0]
        prefix = f"{where}: {key!r}"
        if section not in SECTIONS or section == "sweep" or any(not p for p in parts):
            choices = [s for s in SECTIONS if s != "sweep"]
            raise self.fail(
                f"{prefix} names nothing: a swept key is a dotted path into "
                f"{', '.join(choices)}{did_you_mean(section, choices)}",
                line,
            )
        rest = parts[1:]
        if section == "experiment":
            if len(rest) != 1 or rest[0] not in SWEEPABLE_EXPERIMENT_KEYS:
                raise self.fail(
                    f"{prefix} names nothing a sweep can vary"
                    f"{did_you_mean('.'.join(rest), SWEEPABLE_EXPERIMENT_KEYS)}; experiment keys "
                    f"that can be swept: {', '.join(SWEEPABLE_EXPERIMENT_KEYS)}",
                    line,
                )
        elif section == "primitive":
            if rest != ["name"]:
                raise self.fail(f"{prefix} names nothing (did you mean 'primitive.name'?)", line)
        elif section == "output":
            raise self.fail(f"{prefix}: [output] cannot be swept", line)
        elif section == "channel" and rest:
            ok = rest[0] in CHANNEL_KEYS and (
                len(rest) == 1 or (rest[0] == "delay" and len(rest) == 2 and rest[1] in DELAY_KEYS)
            )
            if not ok:
                choices = [f"channel.{k}" for k in CHANNEL_KEYS] + [
                    f"channel.delay.{k}" for k in DELAY_KEYS
                ]
                raise self.fail(
                    f"{prefix} names nothing{did_you_mean(key, choices)}; channel keys: "
                    f"{', '.join(CHANNEL_KEYS)}",
                    line,
                )
        elif section == "params" and len(rest) != 1:
            raise self.fail(f"{prefix} names nothing: params keys are not tables", line)
        # Option names depend on the point's primitive, and topology parameters on the
        # point's kind: both are checked per point (check_point).

    def expand(
        self,
        base: dict[str, dict[str, Any]],
        grid: dict[str, list[Any]],
        entries: list[dict[str, Any]],
    ) -> list[Point]:
        graphs: dict[str, nx.Graph] = {}
        return [
            self.point(base, values, graphs, index) for index, values in sweep_values(grid, entries)
        ]

    def point(
        self,
        base: dict[str, dict[str, Any]],
        values: dict[str, Any],
        graphs: dict[str, nx.Graph],
        entry: int | None,
    ) -> Point:
        config = copy.deepcopy(base)
        for key, value in values.items():
            self.apply(config, key, copy.deepcopy(value), entry)
        try:
            self.check_point(config, values, graphs)
        except ConfigError as exc:
            raise self.point_error(exc, values, entry) from None
        except (TypeError, ValueError) as exc:  # a constructor rejecting a value
            bad = ConfigError(f"invalid value: {type(exc).__name__}: {exc}")
            raise self.point_error(bad, values, entry) from None
        return Point(values=dict(values), config=config, columns=self.columns(config))

    def apply(self, config: dict[str, Any], key: str, value: Any, entry: int | None) -> None:
        parts = key.split(".")
        node = config
        for i, part in enumerate(parts[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                inside = ".".join(parts[: i + 1])
                raise self.sweep_error(key, f"{inside} is not a table", entry)
            node = child
        if len(parts) == 1 and not isinstance(value, dict):
            raise self.sweep_error(
                key,
                f"replaces the whole [{key}] table, so its values must be tables, got {value!r}",
                entry,
            )
        node[parts[-1]] = value

    def sweep_line(self, key: str, entry: int | None) -> int | None:
        """Line where ``key`` is swept: its grid line, or the line of points[entry]."""
        if entry is None or key in self.grid:
            return self.lines.find("sweep", key)
        start = self.lines.find("sweep", "points")
        skip = sum(1 for e in self.entries[:entry] if key in e)
        return self.lines.find_after(start, key, skip) or start

    def sweep_error(self, key: str, message: str, entry: int | None) -> ConfigError:
        return self.fail(f"sweep: {key!r} {message}", self.sweep_line(key, entry))

    def point_error(
        self, exc: ConfigError, values: dict[str, Any], entry: int | None
    ) -> ConfigError:
        """Re-raise a point's error with the file, the line and the point."""
        message = str(exc)
        m = _KEY_IN_MESSAGE.search(message)
        line = None
        if m:
            dotted = m.group(0)
            swept = [k for k in values if dotted == k or dotted.startswith(k + ".")]
            if swept:
                line = self.sweep_line(swept[0], entry)
            else:
                line = self.lines.find(m.group(1), m.group(2))
        if not values:
            return self.fail(message, line)
        shown = ", ".join(f"{k} = {canonical_json(v)}" for k, v in values.items())
        return self.fail(f"{message} (in sweep point {shown})", line)

    def check_point(
        self, config: dict[str, dict[str, Any]], values: dict[str, Any], graphs: dict[str, nx.Graph]
    ) -> None:
        """Validate one resolved point by building its simulation (graphs are cached)."""
        # Required keys may come from the sweep, so they are checked per point.
        if "name" not in config["primitive"]:
            raise ConfigError("primitive.name is missing (for instance 'synchronization')")
        if "kind" not in config["topology"]:
            raise ConfigError("topology.kind is missing (for instance 'random_disc')")
        if "horizon" not in config["experiment"]:
            raise ConfigError("experiment.horizon is missing: a number of steps or '<k> tp_max'")
        prim = config["primitive"].get("name")
        cls = primitive_class(prim)
        allowed = (*PARAM_FIELDS, *cls.options)
        for key in config["params"]:
            if key not in allowed:
                raise ConfigError(
                    f"params.{key}: unknown key{did_you_mean(key, allowed)}; [params] holds "
                    f"{', '.join(PARAM_FIELDS)} and the options of primitive {prim!r}"
                    + (f" ({', '.join(cls.options)})" if cls.options else " (none)")
                )
        for key in config["channel"]:
            if key not in CHANNEL_KEYS:
                raise ConfigError(
                    f"channel.{key}: unknown key{did_you_mean(key, tuple(CHANNEL_KEYS))}"
                )
        exp = config["experiment"]
        horizon = exp["horizon"]
        if not isinstance(horizon, str) and not _is_number(horizon):
            raise ConfigError(
                f"experiment.horizon must be a number of steps or '<k> tp_max', got {horizon!r}"
            )
        every = exp.get("sample_every")
        if every is not None and not (_is_number(every) and every > 0 and math.isfinite(every)):
            raise ConfigError(
                f"experiment.sample_every must be a number of steps > 0, got {every!r}"
            )
        seed = run_seed(exp.get("seed", 0), values, 0)
        key = canonical_json(config["topology"])
        if key not in graphs:
            graphs[key] = build_graph(
                config["topology"], rng=topology_rng(seed), base_dir=self.base_dir
            )
        build_simulation(config, seed, base_dir=self.base_dir, graph=graphs[key])

    @staticmethod
    def columns(config: dict[str, dict[str, Any]]) -> dict[str, Any]:
        """Every parameter leaf of a resolved point, effective defaults included."""
        cls = primitive_class(config["primitive"]["name"])
        timing, given_options = split_params(config["params"])
        params = timing.to_dict()
        options = {**cls.options, **given_options}
        exp = config["experiment"]
        every = exp.get("sample_every")
        if every is None:
            every = max(1, params["tp_max"] // 10)
        cols: dict[str, Any] = {"primitive": config["primitive"]["name"]}
        cols.update(flatten({"params": {**params, **options}}))
        cols.update(flatten({"topology": config["topology"]}))
        cols.update(flatten({"channel": {**CHANNEL_KEYS, **config["channel"]}}))
        cols["experiment.horizon"] = exp["horizon"]
        cols["experiment.sample_every"] = every
        cols["experiment.seed"] = exp.get("seed", 0)
        cols["output.traces"] = bool(config["output"].get("traces", False))
        if exp.get("engine", "simpy") != "simpy":  # default runs keep their columns
            cols["experiment.engine"] = exp["engine"]
        return cols
