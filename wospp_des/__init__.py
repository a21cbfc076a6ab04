"""wospp-des: discrete-event simulation of the Wave Oriented Swarm Programming Paradigm.

Agents talk only in 1-bit pings that travel as waves over a networkx graph. Each agent
is a SimPy process running the fixed loop of the paradigm; primitives supply the
Initiate and Relay code blocks.

Quick use::

    import wospp_des as w
    res = w.simulate("synchronization", n=15, radius=1.67, t_ref=20, tp_max=100,
                     seed=1, horizon="10 tp_max")
    res.summary["dphi_max_final"]
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from wospp_des.api import simulate
from wospp_des.channel import ChannelSpec, DelayDistribution, Ping
from wospp_des.errors import ConfigError, TopologyError
from wospp_des.params import Params
from wospp_des.primitives import Primitive, register
from wospp_des.simulation import Result, Simulation
from wospp_des.topology import random_disc

try:
    __version__ = version("wospp-des")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = [
    "ChannelSpec",
    "ConfigError",
    "DelayDistribution",
    "Params",
    "Ping",
    "Primitive",
    "Result",
    "Simulation",
    "TopologyError",
    "__version__",
    "random_disc",
    "register",
    "simulate",
]
