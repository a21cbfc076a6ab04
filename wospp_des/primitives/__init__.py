"""Primitives: code blocks for the fixed agent loop, looked up by name.

Use :func:`get` to build one from a config name and options, :func:`register` to add
your own class so configs can name it.
"""

from __future__ import annotations

from typing import Any

from wospp_des.errors import ConfigError
from wospp_des.primitives.aggregation import Aggregation, AggregationObject
from wospp_des.primitives.base import Primitive, did_you_mean
from wospp_des.primitives.composition import Interleaved, Sequential
from wospp_des.primitives.follow_leader import FollowLeader
from wospp_des.primitives.gas_expansion import GasExpansion
from wospp_des.primitives.gradient_taxis import GradientTaxis
from wospp_des.primitives.hop_count import HopCount
from wospp_des.primitives.leader_election import LeaderElection
from wospp_des.primitives.localize_object import LocalizeObject
from wospp_des.primitives.periphery import Periphery
from wospp_des.primitives.size_estimation import SizeEstimation
from wospp_des.primitives.swarm_center import SwarmCenter
from wospp_des.primitives.synchronization import Synchronization

__all__ = [
    "REGISTRY",
    "Aggregation",
    "AggregationObject",
    "FollowLeader",
    "GasExpansion",
    "GradientTaxis",
    "HopCount",
    "Interleaved",
    "LeaderElection",
    "LocalizeObject",
    "Periphery",
    "Primitive",
    "Sequential",
    "SizeEstimation",
    "SwarmCenter",
    "Synchronization",
    "get",
    "register",
]

#: Primitive classes by config name.
REGISTRY: dict[str, type[Primitive]] = {}


def register(cls: type[Primitive]) -> type[Primitive]:
    """Make a :class:`Primitive` subclass available by its ``name`` (usable as decorator)."""
    if not cls.name:
        raise ConfigError(f"{cls.__name__} needs a non-empty class attribute 'name'")
    REGISTRY[cls.name] = cls
    return cls


for _cls in (Synchronization, SizeEstimation, LeaderElection):
    register(_cls)
for _cls in (LocalizeObject, SwarmCenter, Periphery, HopCount):
    register(_cls)
for _cls in (Aggregation, AggregationObject, GradientTaxis, FollowLeader, GasExpansion):
    register(_cls)
for _cls in (Sequential, Interleaved):
    register(_cls)


def get(name: str | Primitive | type[Primitive], **options: Any) -> Primitive:
    """A primitive instance from a registered name, a class, or an instance."""
    if isinstance(name, Primitive):
        if options:
            raise ConfigError("options cannot be given with a primitive instance")
        return name
    if isinstance(name, type) and issubclass(name, Primitive):
        return name(**options)
    cls = REGISTRY.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ConfigError(
            f"primitive.name: unknown primitive {name!r}"
            + (did_you_mean(name, tuple(REGISTRY)) if isinstance(name, str) else "")
            + f"; known: {', '.join(sorted(REGISTRY))}"
        )
    return cls(**options)
