"""The physical length of one model time unit (``experiment.time_unit``).

A run counts time in model units (steps). ``experiment.time_unit = "1 ms"`` says how
long one unit is in seconds; every physical output (seconds, joules) needs it. Without
it a run has no physical outputs, and a section given in seconds is refused with a
message saying to set it (:func:`require_time_unit`).
"""

from __future__ import annotations

import math
import re

from wospp_des.errors import ConfigError

__all__ = ["UNITS", "parse_time_unit", "require_time_unit"]

#: Accepted unit names and their length in seconds.
UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}

_KEY = "experiment.time_unit"
_FORM = re.compile(r"^\s*([0-9]+(?:\.[0-9]*)?(?:[eE][+-]?[0-9]+)?)\s*([a-zµ]+)\s*$")


def parse_time_unit(value: object, key: str = _KEY) -> float:
    """One model time unit in seconds, from a string like ``"1 ms"`` or ``"100 us"``.

    Parameters
    ----------
    value
        A positive number followed by a unit of :data:`UNITS` (``s``, ``ms``, ``us``
        or ``µs``, ``ns``).
    key
        The config key named in messages.

    Raises
    ------
    ConfigError
        ``value`` is not a string of that form, or the length is not finite and > 0.
    """
    shown = repr(value)
    if not isinstance(value, str):
        raise ConfigError(
            f"{key} must be a string like '1 ms' (a number and a unit), got {shown}", key=key
        )
    m = _FORM.match(value)
    if m is None or m.group(2) not in UNITS:
        raise ConfigError(
            f"{key} must be a number and a unit of {', '.join(UNITS)} (like '1 ms'), got {shown}",
            key=key,
        )
    seconds = float(m.group(1)) * UNITS[m.group(2)]
    if not (math.isfinite(seconds) and seconds > 0):
        raise ConfigError(f"{key} must be a length > 0, got {shown}", key=key)
    return seconds


def require_time_unit(time_unit_s: float | None, key: str) -> float:
    """``time_unit_s``, or a :class:`ConfigError` for ``key``, given in seconds without it.

    Raises
    ------
    ConfigError
        ``time_unit_s`` is ``None``: the message says to set ``experiment.time_unit``.
    """
    if time_unit_s is None:
        raise ConfigError(
            f"{key} is given in seconds: set experiment.time_unit (e.g. '1 ms') to say how "
            "long one model time unit is",
            key=key,
        )
    return time_unit_s
