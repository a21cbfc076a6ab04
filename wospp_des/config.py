"""Experiment configs: load and validate a TOML file, expand its sweep into runs.

A config (documented field by field in ``experiments/README.md``) has the sections
``[experiment]``, ``[primitive]``, ``[params]``, ``[topology]``, ``[channel]``,
``[sweep]`` and ``[output]``. :func:`load_config` reads one, checks every key, type and
value -- for every point of the sweep, by building the point's simulation -- and returns
an :class:`Experiment`, whose :meth:`Experiment.runs` lists the runs to do. Problems
raise :class:`~wospp_des.errors.ConfigError` naming the file, the line (found by
scanning the TOML text, as :mod:`tomllib` gives no positions) and the key.

A sweep point is a mapping from dotted keys (``"channel.p_loss"``, ``"topology"``) to
values; it overrides the base config. The grid keys of ``[sweep]`` expand as a full
product, combined with each entry of the optional ``points`` list.

Each run's seed is a pure function of the root seed, the point and the replicate index
(:func:`run_seed`), so growing a sweep or its seeds never changes existing runs.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import hashlib
import importlib
import itertools
import json
import math
import re
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np

from wospp_des.api import topology_rng
from wospp_des.channel import ChannelSpec
from wospp_des.errors import ConfigError
from wospp_des.faults import apply_faults
from wospp_des.params import Params
from wospp_des.primitives import REGISTRY, Primitive
from wospp_des.simulation import Simulation, parse_horizon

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
EXPERIMENT_KEYS = ("name", "seeds", "seed", "horizon", "sample_every")
#: Keys of ``[experiment]`` a sweep may vary.
SWEEPABLE_EXPERIMENT_KEYS = ("horizon", "sample_every")
#: Keys of ``[primitive]``.
PRIMITIVE_KEYS = ("name",)
#: Keys of ``[output]``.
OUTPUT_KEYS = ("traces",)
#: Timing fields of ``[params]`` (the rest of ``[params]`` are the primitive's options).
PARAM_FIELDS = tuple(f.name for f in dataclasses.fields(Params) if f.init)
#: Keys of ``[channel]`` and their defaults.
CHANNEL_KEYS: Mapping[str, Any] = {
    f.name: f.default for f in dataclasses.fields(ChannelSpec) if f.init
}
#: Keys of a ``channel.delay`` table.
DELAY_KEYS = ("dist", "low", "high", "mean")

_KEY_IN_MESSAGE = re.compile(
    r"\b(experiment|primitive|params|topology|channel|output)\.([A-Za-z_][A-Za-z0-9_]*)"
)


# -- hashing and seeds -------------------------------------------------------------------
def _canonical(value: Any) -> Any:
    """``value`` with integral floats as ints and tables with sorted keys (for hashing)."""
    if isinstance(value, Mapping):
        return {str(k): _canonical(value[k]) for k in sorted(value)}
    if isinstance(value, list | tuple):
        return [_canonical(v) for v in value]
    if isinstance(value, float) and math.isfinite(value) and value == int(value):
        return int(value)
    return value


def canonical_json(value: Any) -> str:
    """Canonical JSON text of a config value: sorted keys, no spaces, ``1.0`` as ``1``.

    Parameters
    ----------
    value
        Tables, lists and scalars as read from TOML.

    Returns
    -------
    str
        The same text for values that are equal as configs (``0`` and ``0.0`` included).
    """
    return json.dumps(
        _canonical(value), sort_keys=True, separators=(",", ":"), ensure_ascii=False, default=str
    )


def _sha256(text: str) -> bytes:
    return hashlib.sha256(text.encode("utf-8")).digest()


def run_seed(root_seed: int, point: Mapping[str, Any], replicate: int) -> int:
    """The seed of one run: root seed, swept values and replicate through a SeedSequence.

    Parameters
    ----------
    root_seed
        ``experiment.seed`` (an integer >= 0).
    point
        The run's swept values (dotted key -> value); ``{}`` without a sweep.
    replicate
        The replicate index (0, 1, ...).

    Returns
    -------
    int
        A non-negative integer below 2**63: ``SeedSequence(root_seed, spawn_key=(w0, w1,
        w2, w3, replicate)).generate_state(1, uint64) >> 1``, where ``w0..w3`` are the
        first 16 bytes of the SHA-256 of the point's canonical JSON as uint32 words. It
        depends on nothing else, so adding sweep values or seeds leaves it unchanged.
    """
    words = np.frombuffer(_sha256(canonical_json(dict(point)))[:16], dtype="<u4")
    seq = np.random.SeedSequence(
        int(root_seed), spawn_key=(*(int(w) for w in words), int(replicate))
    )
    return int(seq.generate_state(1, np.uint64)[0] >> np.uint64(1))


def run_id(config_hash: str, point: Mapping[str, Any], replicate: int) -> str:
    """Stable id of one run: 16 hex digits of SHA-256 of config hash, point and replicate."""
    text = f"{config_hash}|{canonical_json(dict(point))}|{int(replicate)}"
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


# -- columns -----------------------------------------------------------------------------
def column_name(dotted: str) -> str:
    """Column of a dotted config key in the ``runs`` table (``primitive.name`` -> ``primitive``)."""
    return "primitive" if dotted == "primitive.name" else dotted


def flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Leaves of a nested table as dotted keys: ``{"a": {"b": 1}}`` -> ``{"a.b": 1}``.

    Lists stay values. Keys that are already dotted (sweep keys) keep their dots.
    """
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


# -- primitives and topologies -----------------------------------------------------------
def primitive_class(name: str) -> type[Primitive]:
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
        raise ConfigError(f"primitive.name must be a non-empty string, got {name!r}")
    if ":" not in name:
        if name in REGISTRY:
            return REGISTRY[name]
        raise ConfigError(
            f"primitive.name: unknown primitive {name!r}{_suggest(name, list(REGISTRY))}; "
            f"known: {', '.join(sorted(REGISTRY))} (or 'module:Class')"
        )
    module_name, _, attr = name.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(f"primitive.name: cannot import module {module_name!r}: {exc}") from None
    cls = getattr(module, attr, None)
    if not (isinstance(cls, type) and issubclass(cls, Primitive)):
        raise ConfigError(
            f"primitive.name: {name!r} is not a Primitive subclass "
            f"(module {module_name!r} has no such class)"
        )
    return cls


def _random_disc_only(
    spec: Mapping[str, Any], *, rng: np.random.Generator, base_dir: Path | None = None
) -> nx.Graph:
    """Stand-in for the topology package's builder: kind ``random_disc`` only."""
    from wospp_des.topology.generators import random_disc

    params = {k: v for k, v in spec.items() if k != "kind"}
    if spec.get("kind") != "random_disc":
        raise ConfigError(f"topology.kind: unknown kind {spec.get('kind')!r}; known: random_disc")
    allowed = ("n", "radius", "r", "max_tries")
    for key in params:
        if key not in allowed:
            raise ConfigError(f"topology.{key}: unknown parameter{_suggest(key, list(allowed))}")
    for key in ("n", "radius"):
        if key not in params:
            raise ConfigError(f"topology.{key} is required for kind 'random_disc'")
    return random_disc(rng=rng, **params)


def build_graph(
    spec: Mapping[str, Any], *, rng: np.random.Generator, base_dir: Path | None
) -> nx.Graph:
    """Build a run's topology from its ``[topology]`` table.

    Uses :func:`wospp_des.topology.build_topology` (every kind of
    :data:`wospp_des.topology.KINDS`); without it, only ``random_disc`` is known.

    Parameters
    ----------
    spec
        The ``[topology]`` table (``kind`` plus the kind's parameters).
    rng
        The run's topology generator (:func:`wospp_des.api.topology_rng` of its seed).
    base_dir
        Folder relative ``path`` values are resolved against (the config's folder).
    """
    try:
        from wospp_des.topology import build_topology
    except ImportError:
        build_topology = _random_disc_only
    return build_topology(spec, rng=rng, base_dir=base_dir)


def build_simulation(
    config: Mapping[str, Mapping[str, Any]],
    seed: int,
    *,
    base_dir: Path | None,
    graph: nx.Graph | None = None,
) -> tuple[Simulation, float]:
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
    graph
        A graph to use instead of building the topology (validation reuses one).

    Raises
    ------
    ConfigError
        Any invalid value (the message names the key).
    """
    cls = primitive_class(config["primitive"]["name"])
    given = dict(config["params"])
    params = Params(**{k: v for k, v in given.items() if k in PARAM_FIELDS})
    options = {k: v for k, v in given.items() if k not in PARAM_FIELDS}
    channel = ChannelSpec(**config["channel"])
    experiment = config["experiment"]
    horizon = parse_horizon(experiment["horizon"], params.tp_max)
    if graph is None:
        graph = build_graph(config["topology"], rng=topology_rng(seed), base_dir=base_dir)
    sim = Simulation(
        graph,
        cls,
        params=params,
        channel=channel,
        seed=seed,
        trace=bool(config["output"].get("traces", False)),
        sample_every=experiment.get("sample_every"),
        options=options,
    )
    if config.get("faults"):
        apply_faults(sim, config["faults"])
    return sim, horizon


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
        from wospp_des import __version__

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


def load_config(path: str | Path) -> Experiment:
    """Read and validate an experiment config file.

    Parameters
    ----------
    path
        A TOML file (see ``experiments/README.md``).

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
    return parse_config(text, path=path)


def parse_config(text: str, *, path: Path | None = None) -> Experiment:
    """Validate a config given as TOML text (``path`` names it in messages).

    See :func:`load_config`; relative topology paths resolve against ``path``'s folder,
    or the working directory without a path.
    """
    return _Validator(text, path).experiment()


# -- validation --------------------------------------------------------------------------
def _suggest(word: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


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


class _Lines:
    """Where keys are in a TOML text: a line scanner (tomllib gives no positions)."""

    _HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
    _KEY = re.compile(r"""^\s*(?:"((?:[^"\\]|\\.)*)"|'([^']*)'|([A-Za-z0-9_.\-]+))\s*=""")

    def __init__(self, text: str) -> None:
        self.lines = text.splitlines()
        self.headers: dict[str, int] = {}
        self.keys: dict[tuple[str, str], int] = {}
        table = ""
        for no, line in enumerate(self.lines, start=1):
            m = self._HEADER.match(line)
            if m:
                table = m.group(2).replace('"', "").replace("'", "").replace(" ", "")
                self.headers.setdefault(table, no)
                continue
            k = self._KEY.match(line)
            if k:
                key = next(g for g in k.groups() if g is not None)
                full = f"{table}.{key}" if table else key
                section, _, rest = full.partition(".")
                if table == "sweep":
                    section, rest = "sweep", key
                self.keys.setdefault((section, rest), no)

    def find(self, section: str, key: str | None = None) -> int | None:
        """Line of ``key`` in ``section`` (or of the section's header), if found."""
        if key is not None and (section, key) in self.keys:
            return self.keys[(section, key)]
        if key is not None and section != "sweep":
            parts = key.split(".")
            for n in range(len(parts) - 1, 0, -1):
                line = self.keys.get((section, ".".join(parts[:n])))
                if line is not None:
                    return line
        if key is not None and f"{section}.{key}" in self.headers:
            return self.headers[f"{section}.{key}"]
        if section in self.headers:
            return self.headers[section]
        return self.keys.get(("", section))

    def find_after(self, start: int | None, key: str, skip: int = 0) -> int | None:
        """Line of the ``skip``-th assignment of ``key`` at or after line ``start``.

        Inline tables count (``{ "params.t_ref" = 3 }``), so with one point per line
        ``skip`` = the number of earlier points setting ``key`` finds a point's line.
        """
        if start is None:
            return None
        pattern = re.compile(
            rf"""(^|[{{,\s])("{re.escape(key)}"|'{re.escape(key)}'|{re.escape(key)})\s*="""
        )
        for no in range(start, len(self.lines) + 1):
            if pattern.search(self.lines[no - 1]):
                if skip == 0:
                    return no
                skip -= 1
        return None


class _Validator:
    """Validates one config text and builds its :class:`Experiment`."""

    def __init__(self, text: str, path: Path | None) -> None:
        self.text = text
        self.path = path
        self.source = str(path) if path is not None else "<config>"
        self.lines = _Lines(text)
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
                    f"unknown section{_suggest(section, SECTIONS)}; "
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
        config_hash = self.config_hash(base, grid, entries)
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
            config_hash=config_hash,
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
                    f"unknown key{_suggest(key, allowed)}; "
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
                f"{', '.join(choices)}{_suggest(section, choices)}",
                line,
            )
        rest = parts[1:]
        if section == "experiment":
            if len(rest) != 1 or rest[0] not in SWEEPABLE_EXPERIMENT_KEYS:
                raise self.fail(
                    f"{prefix} names nothing a sweep can vary"
                    f"{_suggest('.'.join(rest), SWEEPABLE_EXPERIMENT_KEYS)}; experiment keys "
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
                    f"{prefix} names nothing{_suggest(key, choices)}; channel keys: "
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
        keys = list(grid)
        combos = [dict(zip(keys, c, strict=True)) for c in itertools.product(*grid.values())]
        points = []
        graphs: dict[str, nx.Graph] = {}
        for index, entry in enumerate(entries or [{}]):
            for combo in combos:
                values = {**entry, **combo}
                points.append(self.point(base, values, graphs, index if entries else None))
        return points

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
                    f"params.{key}: unknown key{_suggest(key, allowed)}; [params] holds "
                    f"{', '.join(PARAM_FIELDS)} and the options of primitive {prim!r}"
                    + (f" ({', '.join(cls.options)})" if cls.options else " (none)")
                )
        for key in config["channel"]:
            if key not in CHANNEL_KEYS:
                raise ConfigError(f"channel.{key}: unknown key{_suggest(key, tuple(CHANNEL_KEYS))}")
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
        given = config["params"]
        params = Params(**{k: v for k, v in given.items() if k in PARAM_FIELDS}).to_dict()
        options = {**cls.options, **{k: v for k, v in given.items() if k not in PARAM_FIELDS}}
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
        return cols

    @staticmethod
    def config_hash(
        base: dict[str, dict[str, Any]], grid: dict[str, list[Any]], entries: list[dict[str, Any]]
    ) -> str:
        """Hash of everything that shapes the runs but the name, the seeds and swept values.

        Swept keys themselves are included (adding a new sweep key changes the hash;
        adding values or points with the same keys does not), their base values are not.
        """
        hashed = copy.deepcopy(base)
        hashed["experiment"].pop("name", None)
        hashed["experiment"].pop("seeds", None)
        swept = sorted(set(grid) | {k for e in entries for k in e})
        for key in swept:
            node: Any = hashed
            parts = key.split(".")
            for part in parts[:-1]:
                node = node.get(part) if isinstance(node, dict) else None
            if isinstance(node, dict):
                node.pop(parts[-1], None)
        hashed["sweep"] = {"keys": swept, "points": bool(entries)}
        return hashlib.sha256(canonical_json(hashed).encode("utf-8")).hexdigest()[:16]
