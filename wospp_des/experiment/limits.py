"""Bounds on a sweep point's values: finite numbers, printable names, a swarm that fits.

:func:`check_limits` is called on every resolved point of a config after its values
are checked (so a field's own message, such as the 64-bit one of an integer, comes
first). It refuses

* a number that is not finite or is larger than :data:`MAX_MAGNITUDE` in absolute value
  (every field but seeds and the swarm's size: times in steps, ranges and lengths,
  loss rates, options; today's largest sensible value is far below it);
* a string or key holding a control character, a line or paragraph separator or a
  bidirectional control (:data:`UNSAFE`): such a name can hide or reorder what a
  message, a table or a report shows;
* a generated swarm whose run could not fit in memory: :func:`run_memory` estimates
  the bytes one run takes from the agents and links the spec asks for, and
  :func:`memory_limit` is the machine's physical memory (or ``WOSPP_MEMORY_LIMIT``).

Each refusal is a :class:`~wospp_des.errors.ConfigError` naming the dotted key.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from typing import Any

from wospp_des.errors import ConfigError

__all__ = [
    "BYTES_PER_AGENT",
    "BYTES_PER_LINK",
    "MAX_MAGNITUDE",
    "MEMORY_LIMIT_ENV",
    "UNSAFE",
    "check_limits",
    "check_text",
    "memory_limit",
    "run_memory",
]

#: Largest absolute value of a number in a config, seeds and swarm sizes aside.
MAX_MAGNITUDE = 1e12
#: Keys exempt from :data:`MAX_MAGNITUDE`: seeds (any int64) and the swarm's size
#: (bounded by the memory a run needs instead).
_EXEMPT = frozenset({"seed", "seeds", "n", "n1", "n2", "rows", "cols"})
#: Control characters, line and paragraph separators, bidirectional controls.
UNSAFE = re.compile("[\x00-\x1f\x7f-\x9f\u061c\u200e\u200f\u2028-\u202e\u2066-\u2069]")
#: Peak resident memory of one run, per agent and per link (undirected edge), fitted
#: from runs of the geometric kind at mean degree 10 and 30 through the experiment
#: runner (graph, simulation and run): vector engine N = 100,000 and 300,000, SimPy
#: engine N = 10,000 and 30,000. Rounded up; the interpreter's own 300 MB aside.
BYTES_PER_AGENT = {"simpy": 3_000, "vector": 1_300}
BYTES_PER_LINK = {"simpy": 220, "vector": 200}
#: Environment variable that replaces the physical memory as the limit (bytes; a
#: suffix K, M, G or T multiplies by 1024's powers).
MEMORY_LIMIT_ENV = "WOSPP_MEMORY_LIMIT"


def check_text(text: str, key: str) -> None:
    """Refuse a string or key with a character of :data:`UNSAFE`, naming ``key``.

    Parameters
    ----------
    text
        The string.
    key
        The dotted key it is (or is the value of), for the message.

    Raises
    ------
    ConfigError
        Naming the key and the character's code point.
    """
    bad = UNSAFE.search(text)
    if bad is not None:
        shown = UNSAFE.sub(lambda match: f"\\u{ord(match.group()):04x}", key)
        raise ConfigError(
            f"{shown}: contains the control or bidirectional character "
            f"U+{ord(bad.group()):04X} at position {bad.start()}; names and values must "
            "be printable text",
            key=key,
        )


def check_limits(config: Mapping[str, Mapping[str, Any]]) -> None:
    """Check one resolved point (sections as ``RunSpec.config``) against the bounds.

    Raises
    ------
    ConfigError
        A number out of range, an unsafe character, or a swarm too large for memory,
        naming the dotted key.
    """
    for section, table in config.items():
        _walk(table, (section,))
    _check_memory(config)


def _walk(value: Any, path: tuple[str, ...]) -> None:
    """Check every key, string and number under ``value`` (its dotted name built on error)."""
    if isinstance(value, Mapping):
        for key, item in value.items():
            if UNSAFE.search(str(key)):
                check_text(str(key), ".".join((*path, str(key))))
            _walk(item, (*path, str(key)))
    elif isinstance(value, list | tuple):
        for item in value:
            _walk(item, path)
    elif isinstance(value, str):
        if UNSAFE.search(value):
            check_text(value, ".".join(path))
    elif (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and (not math.isfinite(value) or abs(value) > MAX_MAGNITUDE)
        and path[-1] not in _EXEMPT
    ):
        dotted = ".".join(path)
        raise ConfigError(
            f"{dotted} must be a finite number of magnitude at most {MAX_MAGNITUDE:g}, "
            f"got {value!r}",
            key=dotted,
        )


def memory_limit() -> int:
    """The bytes one run may need: ``WOSPP_MEMORY_LIMIT`` if set, else physical memory.

    Returns
    -------
    int
        The limit; 0 when neither is known (no limit).

    Raises
    ------
    ConfigError
        If ``WOSPP_MEMORY_LIMIT`` is not a size such as ``8G`` or ``500000000``.
    """
    given = os.environ.get(MEMORY_LIMIT_ENV, "").strip()
    if given:
        match = re.fullmatch(r"(\d+(?:\.\d+)?)\s*([KMGT]?)B?", given, flags=re.IGNORECASE)
        if match is None:
            raise ConfigError(
                f"{MEMORY_LIMIT_ENV} must be a size in bytes such as 8G or 500000000, got {given!r}"
            )
        power = " KMGT".index(match.group(2).upper() or " ")
        return int(float(match.group(1)) * 1024**power)
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 0


def run_memory(spec: Mapping[str, Any], engine: str) -> tuple[str, int, float, int] | None:
    """Estimate the memory of one run of a generated topology.

    Parameters
    ----------
    spec
        The point's ``[topology]`` table (its values already checked).
    engine
        ``"simpy"`` or ``"vector"``.

    Returns
    -------
    tuple or None
        ``(size key, agents, expected links, bytes)``; None for a topology read from a
        file or dataset (bounded when it is read) or a spec without a size.
    """
    kind = spec.get("kind")
    r = _number(spec.get("r", 1.0)) or 1.0
    if kind in ("random_disc", "geometric", "random_geometric", "line", "ring"):
        key, agents = "topology.n", _number(spec.get("n"))
    elif kind == "grid":
        key, agents = "topology.rows", _number(spec.get("rows")) * _number(spec.get("cols"))
    elif kind == "two_clusters":
        key, agents = "topology.n1", _number(spec.get("n1")) + _number(spec.get("n2"))
    else:
        return None
    if agents <= 0:
        return None
    if kind == "random_disc":
        degree = (agents - 1) * (r / (_number(spec.get("radius")) or r)) ** 2
    elif kind == "two_clusters":
        degree = 0.5 * agents * (r / (_number(spec.get("radius")) or r)) ** 2
    elif kind in ("geometric", "random_geometric"):
        degree = _geometric_degree(spec, agents, r)
    else:
        degree = 4.0 if kind == "grid" else 2.0
    links = 0.5 * agents * min(max(degree, 0.0), agents - 1)
    name = engine if engine in BYTES_PER_AGENT else "simpy"
    need = agents * BYTES_PER_AGENT[name] + links * BYTES_PER_LINK[name]
    return key, int(agents), links, int(need)


def _geometric_degree(spec: Mapping[str, Any], agents: float, r: float) -> float:
    """Expected degree of a random geometric graph (boundary effects ignored)."""
    if "mean_degree" in spec:
        return _number(spec["mean_degree"])
    if "density" in spec:
        return _number(spec["density"]) * math.pi * r * r
    side = _number(spec.get("side"))
    return agents * math.pi * r * r / (side * side) if side > 0 else 0.0


def _number(value: Any) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    return float(value) if ok and math.isfinite(value) else 0.0


def _check_memory(config: Mapping[str, Mapping[str, Any]]) -> None:
    engine = str(config.get("experiment", {}).get("engine", "simpy"))
    estimate = run_memory(config.get("topology", {}), engine)
    if estimate is None:
        return
    key, agents, links, need = estimate
    limit = memory_limit()
    if limit <= 0 or need <= limit:
        return
    source = f"{MEMORY_LIMIT_ENV}" if os.environ.get(MEMORY_LIMIT_ENV) else "physical memory"
    name = engine if engine in BYTES_PER_AGENT else "simpy"
    raise ConfigError(
        f"{key}: a swarm of {agents:,} agents and about {links:.3g} links needs about "
        f"{_size(need)} of memory for one run (engine {name}: about "
        f"{BYTES_PER_AGENT[name]:,} bytes per agent and {BYTES_PER_LINK[name]} per link), "
        f"more than the {_size(limit)} of {source}; use a smaller swarm"
        + ("" if name == "vector" else " or the vector engine")
        + f" (or set {MEMORY_LIMIT_ENV} if this estimate is wrong for this machine)",
        key=key,
    )


def _size(n_bytes: float) -> str:
    for unit, scale in (("TB", 1024**4), ("GB", 1024**3), ("MB", 1024**2)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes:.0f} bytes"
