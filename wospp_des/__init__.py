"""wospp-des: discrete-event simulation of the Wave Oriented Swarm Programming Paradigm.

Agents talk only in 1-bit pings that travel as waves over a networkx graph. Each agent
is a SimPy process running the fixed loop of the paradigm; primitives supply the
Initiate and Relay code blocks.

Quick use::

    import wospp_des as w
    res = w.simulate("synchronization", n=15, radius=1.67, t_ref=20, tp_max=100,
                     seed=1, horizon="10 tp_max")
    res.summary["dphi_max_final"]

The names below are loaded on first use (PEP 562), so ``import wospp_des`` itself is
quick and loads neither pandas nor the engine.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from wospp_des.errors import ConfigError, TopologyError

if TYPE_CHECKING:
    from wospp_des.api import Simulation, run_config, simulate
    from wospp_des.engine.channel import ChannelSpec, DelayDistribution, Ping
    from wospp_des.engine.params import Params
    from wospp_des.engine.primitive import Primitive
    from wospp_des.engine.result import ReentryWarning
    from wospp_des.engine.simulation import Result
    from wospp_des.primitives import register
    from wospp_des.topology import random_disc
    from wospp_des.version import __version__

#: Where each public name lives.
_LAZY = {
    "simulate": "wospp_des.api",
    "run_config": "wospp_des.api",
    "ChannelSpec": "wospp_des.engine.channel",
    "DelayDistribution": "wospp_des.engine.channel",
    "Ping": "wospp_des.engine.channel",
    "Params": "wospp_des.engine.params",
    "Primitive": "wospp_des.engine.primitive",
    "ReentryWarning": "wospp_des.engine.result",
    "Result": "wospp_des.engine.simulation",
    # takes a primitive's name as well (the experiment layer resolves it)
    "Simulation": "wospp_des.api",
    "register": "wospp_des.primitives",
    "random_disc": "wospp_des.topology",
    "__version__": "wospp_des.version",  # reading the installed metadata takes a while
}

__all__ = [
    "ChannelSpec",
    "ConfigError",
    "DelayDistribution",
    "Params",
    "Ping",
    "Primitive",
    "ReentryWarning",
    "Result",
    "Simulation",
    "TopologyError",
    "__version__",
    "random_disc",
    "register",
    "run_config",
    "simulate",
]


def __getattr__(name: str) -> Any:
    """Load a public name from its module the first time it is asked for."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'wospp_des' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
