"""One entry point for experiment configs: build a topology from a ``[topology]`` table."""

from __future__ import annotations

import difflib
import inspect
import os
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from functools import cache
from pathlib import Path

import networkx as nx
import numpy as np

from wospp_des.errors import TopologyError
from wospp_des.topology.datasets import DATASETS
from wospp_des.topology.generators import (
    check_count,
    check_positive,
    grid,
    line,
    random_disc,
    random_geometric,
    ring,
    two_clusters,
)
from wospp_des.topology.io import (
    read_edgelist,
    read_gml,
    read_graphml,
    read_link_table,
    read_positions_csv,
)
from wospp_des.topology.link_models import LOG_NORMAL_KEYS, apply_link_model, check_link_model
from wospp_des.topology.validate import check_on_disconnected, validate_graph

__all__ = [
    "COMMON_KEYS",
    "FILE_KINDS",
    "GENERATOR_CHECKS",
    "GENERATOR_KINDS",
    "KINDS",
    "LINK_KEYS",
    "build_topology",
    "check_spec",
    "kind_parameters",
    "parse_source",
]

#: Topology kinds: kind -> the function that builds it. A spec's other keys are that
#: function's keyword parameters (``rng`` is supplied by :func:`build_topology`, and
#: ``path`` is resolved against ``base_dir``). See each function for its parameters.
KINDS: Mapping[str, Callable[..., nx.Graph]] = {
    "random_disc": random_disc,
    "geometric": random_geometric,
    "random_geometric": random_geometric,
    "grid": grid,
    "line": line,
    "ring": ring,
    "two_clusters": two_clusters,
    "graphml": read_graphml,
    "gml": read_gml,
    "edgelist": read_edgelist,
    "positions_csv": read_positions_csv,
    "link_table": read_link_table,
    **DATASETS,
}

#: Kinds read from a file (their spec needs ``path``).
FILE_KINDS = ("graphml", "gml", "edgelist", "positions_csv", "link_table")

#: Kinds drawn by a generator (neither a file nor a shipped dataset): their graphs can be
#: large and random, so config validation checks their specs without building them.
GENERATOR_KINDS = tuple(k for k in KINDS if k not in FILE_KINDS and k not in DATASETS)


def _count(minimum: int = 1) -> Callable[[str, object], object]:
    return lambda name, value: check_count(name, value, minimum)


def _positive(*, allow_zero: bool = False) -> Callable[[str, object], object]:
    return lambda name, value: check_positive(name, value, allow_zero=allow_zero)


_GEOMETRIC = {
    "n": _count(),
    "r": _positive(),
    "side": _positive(),
    "density": _positive(),
    "mean_degree": _positive(),
}

#: Per generator kind, the checks its function makes of single parameters before it
#: draws anything (the same functions, hence the same messages), so that a spec's values
#: can be checked without drawing the graph. What relates parameters (random_geometric's
#: one of side, density, mean_degree) or needs the draw (a connected placement) is
#: checked when the graph is drawn.
GENERATOR_CHECKS: Mapping[str, Mapping[str, Callable[[str, object], object]]] = {
    "random_disc": {"n": _count(), "radius": _positive(), "r": _positive(), "max_tries": _count()},
    "geometric": _GEOMETRIC,
    "random_geometric": _GEOMETRIC,
    "grid": {"rows": _count(), "cols": _count()},
    "line": {"n": _count()},
    "ring": {"n": _count(3)},
    "two_clusters": {
        "n1": _count(),
        "n2": _count(),
        "radius": _positive(),
        "distance": _positive(allow_zero=True),
        "r": _positive(),
        "max_tries": _count(),
    },
}

#: Keys every spec may have besides the kind's own parameters: ``kind``;
#: ``on_disconnected`` (``"fail"`` (default), ``"largest"`` or ``"keep"``); ``seed``
#: (an integer: draw the topology from its own generator, so every run of a sweep
#: gets the same graph, instead of from the run's ``rng``).
COMMON_KEYS = ("kind", "on_disconnected", "seed")

#: Keys of the link model any kind with positions may have: ``link_model``
#: (``"unit_disc"``, the default, or ``"log_normal"``) and the log-normal model's
#: parameters (see :mod:`wospp_des.topology.link_models`). With ``"log_normal"`` a
#: kind that takes a range ``r`` is built with ``r = d50`` unless ``r`` is given, and
#: ``G.graph["range"]`` (the perception range of direction and locomotion) is that ``r``.
LINK_KEYS = ("link_model", *LOG_NORMAL_KEYS)

_PATH_PARAMS = ("path", "positions")
#: Parameters of a kind's function that :func:`build_topology` sets, not the spec: the
#: generator and whether a generator redraws until its placement is connected (only
#: with ``on_disconnected = "fail"``; else the first placement is validated as it is).
_BUILT_IN = ("rng", "connected")


def kind_parameters(kind: str) -> tuple[dict[str, object], list[str]]:
    """The parameters a kind accepts.

    Parameters
    ----------
    kind
        A key of :data:`KINDS`.

    Returns
    -------
    optional : dict
        Parameter name -> default value.
    required : list of str
        Parameters without a default (``path`` for file kinds).
    """
    func = KINDS[kind]
    optional: dict[str, object] = {}
    required: list[str] = []
    for name, param in inspect.signature(func).parameters.items():
        if name in _BUILT_IN or param.kind in (param.VAR_KEYWORD, param.VAR_POSITIONAL):
            continue
        if param.default is inspect.Parameter.empty:
            required.append(name)
        else:
            optional[name] = param.default
    return optional, required


@cache
def _annotations(kind: str) -> dict[str, object]:
    """Parameter name -> evaluated type annotation of a kind's function."""
    sig = inspect.signature(KINDS[kind], eval_str=True)
    return {name: p.annotation for name, p in sig.parameters.items()}


def _matches(value: object, hint: object) -> bool | None:
    """Whether ``value`` fits the annotation ``hint`` (``None``: the hint says nothing)."""
    if hint is int:
        return isinstance(value, int | np.integer) and not isinstance(value, bool)
    if hint is float:
        return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
            value, bool
        )
    if hint is bool:
        return isinstance(value, bool | np.bool_)
    if hint is str:
        return isinstance(value, str)
    if hint is type(None):
        return value is None
    origin = typing.get_origin(hint)
    if origin is types.UnionType or origin is typing.Union:
        fits = [_matches(value, h) for h in typing.get_args(hint)]
        return None if None in fits and not any(fits) else any(fits)
    if origin is os.PathLike or hint is os.PathLike:
        return isinstance(value, os.PathLike)
    if origin in (Sequence, list, tuple):
        args = typing.get_args(hint)
        return isinstance(value, list | tuple) and all(
            _matches(v, args[0]) is not False for v in value if args
        )
    if origin is Mapping:
        return isinstance(value, Mapping)
    return None


_HINT_WORDS = {int: "an integer", float: "a number", bool: "true or false", str: "a string"}


def _describe(hint: object) -> list[str]:
    if hint in _HINT_WORDS:
        return [_HINT_WORDS[hint]]
    origin = typing.get_origin(hint)
    if origin is types.UnionType or origin is typing.Union:
        return [w for h in typing.get_args(hint) for w in _describe(h)]
    if origin is os.PathLike or hint is os.PathLike:
        return ["a file path"]
    if origin in (Sequence, list, tuple):
        items = _describe(typing.get_args(hint)[0]) if typing.get_args(hint) else []
        plural = {"an integer": "integers", "a number": "numbers", "a string": "strings"}
        return ["a list" + (f" of {plural[items[0]]}" if items and items[0] in plural else "")]
    if origin is Mapping:
        return ["a table"]
    return []


def check_spec(spec: Mapping[str, typing.Any]) -> str:
    """Check a ``[topology]`` table without building its graph; return its kind.

    Checks what the spec says on its face: the kind, that every key is a parameter of
    the kind or one of :data:`COMMON_KEYS`, that the required parameters are given,
    ``seed`` and ``on_disconnected``, the values of a generator's parameters its
    function checks one by one (:data:`GENERATOR_CHECKS`), and the type of every other
    parameter against the annotation of the kind's function (an ``int`` parameter takes
    an integer, a ``float`` one any number, ...). Files and the graph itself are
    checked by :func:`build_topology`, which calls this first.

    Raises
    ------
    TopologyError
        Naming ``topology.<key>`` (also as the error's ``key``).
    """
    if not isinstance(spec, Mapping):
        raise TopologyError(
            f"topology must be a table of keys, got {type(spec).__name__}", key="topology"
        )
    if "kind" not in spec:
        raise TopologyError(
            f"topology.kind is missing (one of: {', '.join(KINDS)})", key="topology.kind"
        )
    kind = spec["kind"]
    if not isinstance(kind, str) or kind not in KINDS:
        hint = _suggest(kind, list(KINDS)) if isinstance(kind, str) else ""
        raise TopologyError(
            f"topology.kind: unknown kind {kind!r}{hint} (known: {', '.join(KINDS)})",
            key="topology.kind",
        )
    optional, required = kind_parameters(kind)
    allowed = [*required, *optional, *COMMON_KEYS, *LINK_KEYS]
    for key in spec:
        if key not in allowed:
            raise TopologyError(
                f"topology.{key}: unknown parameter for kind {kind!r}{_suggest(str(key), allowed)} "
                f"(parameters: {', '.join(k for k in allowed if k != 'kind')})",
                key=f"topology.{key}",
            )
    for key in required:
        if key not in spec:
            raise TopologyError(
                f"topology.{key} is required for kind {kind!r}", key=f"topology.{key}"
            )
    if "seed" in spec:
        seed = spec["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise TopologyError(
                f"topology.seed must be a non-negative integer, got {seed!r}", key="topology.seed"
            )
    if "path" not in spec:  # a file's spec is checked with the file's name as source
        check_on_disconnected(spec.get("on_disconnected", "fail"), f"topology (kind {kind!r})")
    check_link_model(
        spec.get("link_model", "unit_disc"), {k: spec[k] for k in LOG_NORMAL_KEYS if k in spec}
    )
    hints = _annotations(kind)
    checks = GENERATOR_CHECKS.get(kind, {})
    for key, value in spec.items():
        if key in checks:
            checks[key](key, value)
            continue
        if key in _PATH_PARAMS:  # a file name (positions may also be a mapping, from Python)
            mapping = key == "positions" and isinstance(value, Mapping)
            if not (isinstance(value, str | os.PathLike) or mapping):
                raise TopologyError(
                    f"topology.{key} must be a file path, got {value!r}", key=f"topology.{key}"
                )
            continue
        if key in COMMON_KEYS or _matches(value, hints.get(key)) is not False:
            continue
        words = " or ".join(dict.fromkeys(_describe(hints[key])))
        raise TopologyError(f"topology.{key} must be {words}, got {value!r}", key=f"topology.{key}")
    return kind


def _suggest(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _resolve(value: object, key: str, base_dir: Path | None) -> Path:
    if not isinstance(value, str | os.PathLike) or not str(value):
        raise TopologyError(
            f"topology.{key} must be a file path, got {value!r}", key=f"topology.{key}"
        )
    path = Path(value).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    if not path.is_file():
        raise TopologyError(f"topology.{key}: file not found: {path}", key=f"topology.{key}")
    return path


def build_topology(
    spec: Mapping[str, typing.Any],
    *,
    rng: np.random.Generator | None = None,
    base_dir: Path | None = None,
) -> nx.Graph:
    """Build the topology described by a config's ``[topology]`` table.

    Parameters
    ----------
    spec
        ``spec["kind"]`` is a key of :data:`KINDS` (a generator, a file format or a
        shipped dataset name); the other keys are that kind's parameters (see
        :func:`kind_parameters`) plus :data:`COMMON_KEYS`. Examples::

            {"kind": "random_disc", "n": 50, "radius": 3.34}
            {"kind": "geometric", "n": 1000, "mean_degree": 10, "torus": True}
            {"kind": "graphml", "path": "net.graphml", "on_disconnected": "largest"}
            {"kind": "intel_lab", "threshold": 0.3}

    rng
        Randomness for generators and log-normal links (``numpy.random.default_rng(
        spec["seed"])`` when the spec has a ``seed``); files and datasets need none.
    base_dir
        Folder that relative paths are resolved against (usually the config's folder);
        the working directory when None.

    Returns
    -------
    networkx.Graph
        Validated (:func:`~wospp_des.topology.validate_graph`) with the spec's
        ``on_disconnected`` (default ``"fail"``); ``G.graph["kind"]`` is the kind.

    Raises
    ------
    TopologyError
        Unknown kind or key (naming ``topology.<key>`` with a suggestion), missing
        parameter, bad value, or invalid graph.
    """
    kind = check_spec(spec)
    optional, _ = kind_parameters(kind)
    if "seed" in spec:
        rng = np.random.default_rng(spec["seed"])
    params = {k: v for k, v in spec.items() if k not in COMMON_KEYS and k not in LINK_KEYS}
    link_model = spec.get("link_model", "unit_disc")
    link_params = {k: spec[k] for k in LOG_NORMAL_KEYS if k in spec}
    if link_model == "log_normal" and "r" in optional and "r" not in params:
        d50 = link_params.get("d50")
        if isinstance(d50, int | float) and not isinstance(d50, bool) and d50 > 0:
            params["r"] = d50
    for key in _PATH_PARAMS:
        if key in params and isinstance(params[key], str | os.PathLike):
            params[key] = _resolve(params[key], key, base_dir)
    func = KINDS[kind]
    accepted = inspect.signature(func).parameters
    if "rng" in accepted:
        params["rng"] = _needed(rng, f"kind {kind!r}")
    on_disconnected = spec.get("on_disconnected", "fail")
    if "connected" in accepted:
        params["connected"] = on_disconnected == "fail"
    g = func(**params)
    source = str(params["path"]) if "path" in params else f"topology (kind {kind!r})"
    if "link_model" in spec or link_params:
        random = _needed(rng, "link_model 'log_normal'") if link_model == "log_normal" else rng
        g = apply_link_model(g, link_model, link_params, random)  # type: ignore[arg-type]
        if link_model == "log_normal":
            g.graph["range"] = float(params.get("r", link_params["d50"]))
    g = validate_graph(g, on_disconnected=on_disconnected, source=source)
    g.graph["kind"] = kind
    return g


def _needed(rng: np.random.Generator | None, what: str) -> np.random.Generator:
    """``rng``, or the error that a random topology was asked for without one."""
    if rng is None:
        raise TopologyError(
            f"topology {what} draws at random: give build_topology an rng "
            "(e.g. wospp_des.api.topology_rng(seed)) or the spec a 'seed'",
            key="topology",
        )
    return rng


def _parse_value(text: str) -> object:
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered in ("none", "null"):
        return None
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text.strip()


def _guess_file_kind(path: Path) -> str:
    ext = path.suffix.lower()
    if ext in (".graphml", ".xml"):
        return "graphml"
    if ext == ".gml":
        return "gml"
    if ext in (".csv", ".tsv"):
        # Sniff the header: x/y columns -> positions, a probability column -> link table.
        from wospp_des.topology.parsing import PRR_NAMES, read_rows

        try:
            _, first = next(iter(read_rows(path, None)))
        except StopIteration:
            raise TopologyError("empty file", source=str(path)) from None
        names = {f.strip().lower() for f in first}
        if {"x", "y"} <= names or {"x_m", "y_m"} <= names:
            return "positions_csv"
        if names & set(PRR_NAMES):
            return "link_table"
    return "edgelist"


def parse_source(source: str, *, base_dir: Path | None = None) -> dict[str, object]:
    """Turn a command-line SOURCE into a topology spec for :func:`build_topology`.

    Parameters
    ----------
    source
        A file (kind from the extension: ``.graphml``/``.xml``, ``.gml``, ``.csv``
        (positions if it has x, y columns, a link table if it has a probability column,
        else an edge list), anything else an edge list); a shipped dataset or generator
        name; or ``kind:key=value,key=value`` such as
        ``random_disc:n=50,radius=3.34,seed=1`` or ``intel_lab:threshold=0.3``; or
        ``FILE:key=value,...``, a file with keys of its kind (``positions.csv:r=9``).
    base_dir
        Folder relative file paths are resolved against.

    Returns
    -------
    dict
        A spec with ``on_disconnected = "keep"`` unless given.

    Raises
    ------
    TopologyError
        If SOURCE is none of these.
    """
    kind, sep, rest = source.partition(":")
    if kind in KINDS and (sep or kind not in FILE_KINDS):
        spec: dict[str, object] = {"kind": kind, **_key_values(source, rest)}
    else:
        path = _file(source, base_dir)
        keys: dict[str, object] = {}
        head, sep, tail = source.rpartition(":")
        if not path.is_file() and sep and "=" in tail:
            path, keys = _file(head, base_dir), _key_values(source, tail)
            if "path" in keys:
                raise TopologyError(f"{source}: the file is the part before the colon, not a key")
            if path.suffix and not path.is_file():
                raise TopologyError(f"{source}: file not found: {head!r}")
        if not path.is_file():
            hint = _suggest(kind, list(KINDS))
            raise TopologyError(
                f"{source!r} is not a file, a dataset name or a generator spec "
                f"(kind:key=value,... or FILE:key=value,...){hint}"
            )
        spec = {"kind": _guess_file_kind(path), "path": str(path), **keys}
    spec.setdefault("on_disconnected", "keep")
    return spec


def _file(source: str, base_dir: Path | None) -> Path:
    path = Path(source).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    return path


def _key_values(source: str, text: str) -> dict[str, object]:
    """The ``key=value,key=value`` after a SOURCE's colon, values parsed."""
    spec: dict[str, object] = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise TopologyError(f"{source}: expected key=value, got {item!r}")
        spec[key.strip()] = _parse_value(value)
    return spec
