"""The paradigm's timing parameters, validated once.

Units: time in steps. ``t_ref`` is the refractory length, ``tp_max`` the timer maximum
(fresh timers are uniform integers in 1..tp_max), ``t_activate`` the active phase between
becoming active and broadcasting. ``expiry`` decides what a timer expiry does while the
agent is busy (active or refractory):

``"defer"`` (default)
    the expiry waits; the agent initiates at the first instant it is inactive again,
    unless a ping reaches it first and its Relay block resets or deactivates the timer.
``"literal"``
    Algorithm 1 read literally: the agent becomes active and initiates anyway, even
    mid-refractory; if it is active already (it relayed at that instant) both code
    blocks run and it still broadcasts once.
``"skip"``
    the Initiate block runs silently: no state change, no ping.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from wospp_des.errors import ConfigError

__all__ = ["EXPIRY_RULES", "INT64_MAX", "Params"]

EXPIRY_RULES = ("defer", "literal", "skip")
#: Largest value an integer of a config may take: results store integers as int64.
INT64_MAX = 2**63 - 1


def _check_number(name: str, value: Any, *, minimum: float, strict: bool, integer: bool) -> None:
    ok_type = isinstance(value, int | float) and not isinstance(value, bool)
    if not ok_type or not math.isfinite(value):
        raise ConfigError(
            f"params.{name} must be a finite number, got {value!r}", key=f"params.{name}"
        )
    if abs(value) > INT64_MAX:
        raise ConfigError(
            f"params.{name} must fit a 64-bit integer (at most {INT64_MAX}), got {value!r}",
            key=f"params.{name}",
        )
    if integer and value != int(value):
        raise ConfigError(f"params.{name} must be an integer, got {value!r}", key=f"params.{name}")
    if value < minimum or (strict and value == minimum):
        rel = ">" if strict else ">="
        raise ConfigError(
            f"params.{name} must be {rel} {minimum:g}, got {value!r}", key=f"params.{name}"
        )


@dataclass(frozen=True, kw_only=True)
class Params:
    """Timing parameters shared by every primitive.

    Parameters
    ----------
    t_ref
        Refractory length in steps (>= 0).
    tp_max
        Timer maximum in steps (integer >= 1).
    t_activate
        Steps between becoming active and broadcasting (> 0; the paper uses 1).
    expiry
        Rule for a timer that expires while the agent is busy: ``"defer"``,
        ``"literal"`` or ``"skip"`` (see the module docstring).
    """

    t_ref: float = 5
    tp_max: int = 1000
    t_activate: float = 1
    expiry: str = "defer"

    def __post_init__(self) -> None:
        _check_number("t_ref", self.t_ref, minimum=0, strict=False, integer=False)
        _check_number("tp_max", self.tp_max, minimum=1, strict=False, integer=True)
        _check_number("t_activate", self.t_activate, minimum=0, strict=True, integer=False)
        if self.expiry not in EXPIRY_RULES:
            raise ConfigError(
                f"params.expiry must be one of {', '.join(EXPIRY_RULES)}, got {self.expiry!r}",
                key="params.expiry",
            )
        object.__setattr__(self, "tp_max", int(self.tp_max))

    def to_dict(self) -> dict[str, Any]:
        """The parameters as a plain dict (for tables and configs)."""
        return asdict(self)
