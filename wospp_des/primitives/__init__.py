"""The primitive catalogue: code blocks for the fixed agent loop, looked up by name.

This is the one place names are resolved: :func:`primitive_class` finds a registered
class by its config name, :func:`get` builds an instance from a name and options, and
:func:`register` adds your own class so configs can name it. The engine never looks a
name up; it takes a :class:`Primitive` class or instance.
"""

from __future__ import annotations

from wospp_des.engine.primitive import Primitive
from wospp_des.primitives.aggregation import Aggregation, AggregationObject
from wospp_des.primitives.composition import Interleaved, Sequential
from wospp_des.primitives.follow_leader import FollowLeader
from wospp_des.primitives.gas_expansion import GasExpansion
from wospp_des.primitives.gradient_taxis import GradientTaxis
from wospp_des.primitives.hop_count import HopCount
from wospp_des.primitives.leader_election import LeaderElection
from wospp_des.primitives.localize_object import LocalizeObject
from wospp_des.primitives.periphery import Periphery
from wospp_des.primitives.registry import REGISTRY, get, primitive_class, register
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
    "primitive_class",
    "register",
]

_cls: type[Primitive]
for _cls in (Synchronization, SizeEstimation, LeaderElection):
    register(_cls)
for _cls in (LocalizeObject, SwarmCenter, Periphery, HopCount):
    register(_cls)
for _cls in (Aggregation, AggregationObject, GradientTaxis, FollowLeader, GasExpansion):
    register(_cls)
for _cls in (Sequential, Interleaved):
    register(_cls)
