"""Sweeps: expansion of a sweep into points, run ids, run seeds and config hashes.

A sweep point is a mapping from dotted keys (``"channel.p_loss"``, ``"topology"``) to
values; it overrides the base config. The grid keys of ``[sweep]`` expand as a full
product, combined with each entry of the optional ``points`` list
(:func:`sweep_values`).

Each run's seed is a pure function of the root seed, the point and the replicate index
(:func:`run_seed`), so growing a sweep or its seeds never changes existing runs. Values
are hashed through their canonical JSON (:func:`canonical_json`).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

#: Optional sections that exist only when a config gives them: absent, they add no
#: ``runs`` column and no entry to the config hash (runs without them are unchanged).
PHYSICAL_SECTIONS = ("energy", "clock", "radio")

__all__ = [
    "PHYSICAL_SECTIONS",
    "canonical_json",
    "column_name",
    "config_hash",
    "flatten",
    "point_values",
    "resolve",
    "run_id",
    "run_seed",
    "sweep_size",
    "sweep_values",
]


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


# -- expansion ---------------------------------------------------------------------------
def sweep_values(
    grid: Mapping[str, Sequence[Any]], entries: Sequence[Mapping[str, Any]]
) -> Iterator[tuple[int | None, dict[str, Any]]]:
    """The swept values of every point, in expansion order.

    Parameters
    ----------
    grid
        Grid keys of ``[sweep]`` and their values (expanded as a full product).
    entries
        The ``sweep.points`` tables (``[]`` without a ``points`` list).

    Yields
    ------
    tuple
        One point at a time, made when asked for (nothing is expanded in advance):
        ``(index, values)``, the index of the ``points`` entry the point comes from
        (``None`` without a ``points`` list) and its dotted key -> value mapping, the
        entry's values overridden by the grid's.
    """
    keys = list(grid)
    values = [list(v) for v in grid.values()]
    for index, entry in enumerate(entries or [{}]):
        # itertools.product is lazy: a point is made only when it is asked for, so the
        # expansion needs no memory for the points to come (the size is capped before)
        for combo in itertools.product(*values):
            yield (index if entries else None), {**entry, **dict(zip(keys, combo, strict=True))}


def sweep_size(grid: Mapping[str, Sequence[Any]], entries: Sequence[Mapping[str, Any]]) -> int:
    """Number of points :func:`sweep_values` yields (without making any of them)."""
    return max(1, len(entries)) * math.prod(len(v) for v in grid.values())


def point_values(
    grid: Mapping[str, Sequence[Any]], entries: Sequence[Mapping[str, Any]], index: int
) -> tuple[int | None, dict[str, Any]]:
    """The point number ``index`` of :func:`sweep_values`, made without the ones before.

    The expansion order is a mixed-radix count: entry by entry, and within an entry the
    grid's product with its last key varying fastest. ``index`` is decoded digit by digit
    from that last key, so any point is made in time proportional to the number of keys.

    Parameters
    ----------
    grid, entries
        As for :func:`sweep_values`.
    index
        ``0 <= index < sweep_size(grid, entries)``.

    Returns
    -------
    tuple
        What :func:`sweep_values` yields at that position.
    """
    rest, combo = index, []
    for options in reversed(list(grid.values())):
        rest, digit = divmod(rest, len(options))
        combo.append(options[digit])
    combo.reverse()
    entry = entries[rest] if entries else {}
    point = {**entry, **dict(zip(grid, combo, strict=True))}
    return (rest if entries else None), point


def resolve(
    base: dict[str, dict[str, Any]], values: Mapping[str, Any]
) -> dict[str, dict[str, Any]]:
    """The base config with a (validated) point's dotted values applied, copied.

    The same tables as the validator makes while it checks the point (which also says
    which values cannot be applied); used to remake a checked point when it is asked for.
    """
    config = copy.deepcopy(base)
    for key, value in values.items():
        parts = key.split(".")
        node: dict[str, Any] = config
        for part in parts[:-1]:
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            node = child
        node[parts[-1]] = copy.deepcopy(value)
    return config


def config_hash(
    base: dict[str, dict[str, Any]], grid: dict[str, list[Any]], entries: list[dict[str, Any]]
) -> str:
    """Hash of everything that shapes the runs but the name, the seeds and swept values.

    Swept keys themselves are included (adding a new sweep key changes the hash;
    adding values or points with the same keys does not), their base values are not.
    The engine is left out: both engines give the same runs, so a sweep started on one
    resumes on the other; so are ``allow_import``, a permission rather than a parameter,
    and ``run_timeout``, a limit on the work (raise it and ``--retry-failed`` the runs
    stopped by it).
    """
    hashed = copy.deepcopy(base)
    for section in PHYSICAL_SECTIONS:  # absent: hashed as before they existed
        if not hashed.get(section):
            hashed.pop(section, None)
    hashed["experiment"].pop("name", None)
    hashed["experiment"].pop("seeds", None)
    hashed["experiment"].pop("engine", None)
    hashed["experiment"].pop("allow_import", None)  # permission, not a parameter
    hashed["experiment"].pop("run_timeout", None)  # a limit on the work, not a parameter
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
