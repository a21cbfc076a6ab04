"""The engine: the fixed agent loop and everything it runs on.

Modules, one job each, in the order a ping meets them: :mod:`~.rng` (keyed random
draws), :mod:`~.params` (timing parameters), :mod:`~.kernel` (the clock and the
per-instant phases), :mod:`~.agent` (Algorithm 1's loop), :mod:`~.channel` (who hears
a broadcast, when, from where), :mod:`~.mobility` (the channel of moving agents),
:mod:`~.trace` (event traces), :mod:`~.faults` (agents failing and joining),
:mod:`~.primitive` (the :class:`Primitive` base class) and :mod:`~.simulation`
(wiring one run).

The engine imports nothing above it: it takes a :class:`Primitive` class or instance,
never a name (names are resolved by :mod:`wospp_des.primitives`).
"""

from wospp_des.engine.channel import ChannelSpec, DelayDistribution, Ping
from wospp_des.engine.kernel import Phase
from wospp_des.engine.params import Params
from wospp_des.engine.primitive import Primitive
from wospp_des.engine.simulation import Result, Simulation, parse_horizon

__all__ = [
    "ChannelSpec",
    "DelayDistribution",
    "Params",
    "Phase",
    "Ping",
    "Primitive",
    "Result",
    "Simulation",
    "parse_horizon",
]
