"""Refusal checks of the vector engine: what it does not model, refused by name.

:func:`check_supported` is shared by the engine and config validation, so a config the
vector engine cannot run is refused before anything runs; :func:`vector_form_problem`
refuses what the engine does not model of a primitive, and :func:`runs_per_agent` says
whether a primitive's vector forms stand for its code blocks or its blocks run agent by
agent.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import networkx as nx
import numpy as np

from wospp_des.engine.channel import ChannelSpec, DelayDistribution
from wospp_des.engine.links import link_delays
from wospp_des.engine.params import Params
from wospp_des.engine.primitive import Primitive
from wospp_des.errors import ConfigError

__all__ = [
    "VECTOR_METHODS",
    "check_graph_supported",
    "check_supported",
    "refuse_edge_delay",
    "runs_per_agent",
    "vector_form_gap",
    "vector_form_problem",
]

#: Code block or measurement -> its vector form, as a primitive declares them.
VECTOR_METHODS = {
    "setup": "vector_setup",
    "initiate": "vector_initiate",
    "relay": "vector_relay",
    "sample": "vector_sample",
    "summarize": "vector_summarize",
    "agent_table": "vector_agent_table",
}
_CHANNEL_MODELLED = (
    "p_loss",
    "delay",
    "noise",
    "sectors",
    "edge_loss",
    "loss_model",
    "gilbert_elliott",
)


def _owner(cls: type, name: str) -> type | None:
    for klass in cls.__mro__:
        if name in vars(klass):
            return klass
    return None


def vector_form_problem(primitive: Primitive) -> str | None:
    """Why ``primitive`` cannot run on the vector engine, or ``None`` if it can.

    Any primitive whose agents stay put runs: with vector forms that cover its code
    blocks on arrays, else its own code blocks agent by agent (:func:`runs_per_agent`).
    Moving agents (locomotion), payloads (``carries_payloads``) and a run-level
    ``counters`` hook of its own (the layers of a composition) are not modelled.
    """
    cls = type(primitive)
    name = primitive.name or cls.__name__
    if primitive.mobile:
        return f"primitive {name!r} moves its agents (locomotion)"
    if primitive.carries_payloads:
        return f"primitive {name!r} gives its pings payloads (carries_payloads)"
    if _owner(cls, "counters") is not Primitive:
        return f"primitive {name!r} reports its own counters (a composition)"
    return None


def vector_form_gap(cls: type[Primitive]) -> str | None:
    """Why the vector forms of ``cls`` do not stand for its code blocks, or ``None``.

    Every code block and measurement needs a vector form defined in the same class as
    the block or in a subclass of it: a subclass that overrides a block but not its
    vector form (or a class without vector forms) has none that agrees with its blocks.
    """
    for block, vec in VECTOR_METHODS.items():
        v_owner = _owner(cls, vec)
        if v_owner is None:
            return f"{cls.__name__} declares no vector form ({vec})"
        b_owner = _owner(cls, block)
        if b_owner is not None and not issubclass(v_owner, b_owner):
            return (
                f"{b_owner.__name__}.{block} overrides the code block but its vector form "
                f"{vec} is {v_owner.__name__}'s"
            )
    return None


def runs_per_agent(primitive: Primitive) -> bool:
    """Whether the vector engine runs ``primitive``'s own code blocks agent by agent.

    A primitive's scalar code blocks are its specification; its vector forms are a fast
    path, taken only when they cover every block (:func:`vector_form_gap`) and the
    class does not ask for its blocks (``vector_agents = True``: per-ping float work,
    such as directions of arrival, is then the same code). Otherwise the engine runs
    the blocks on :class:`~wospp_des.engine.vector.views.AgentView` objects, with the
    SimPy engine's results.
    """
    cls = type(primitive)
    return bool(getattr(cls, "vector_agents", False)) or vector_form_gap(cls) is not None


def _refuse(key: str, why: str) -> ConfigError:
    return ConfigError(
        f"{key}: {why}; the vector engine does not model it (use engine 'simpy')", key=key
    )


def check_supported(primitive: Primitive, params: Params, channel: ChannelSpec) -> None:
    """Refuse, naming the feature, what the vector engine does not model.

    Checks the primitive's vector form (:func:`vector_form_problem`), integer timing and
    a constant integer delay or random integer delays (``uniform_int``), and that every other channel field is at its default. Per-edge
    delays are checked by :func:`check_graph_supported` (validation, for a graph read from
    a file) and when the graph is read. Config validation calls this for runs on the
    vector engine, so an unsupported config is refused before anything runs.

    Raises
    ------
    ConfigError
        Naming the unsupported key.
    """
    problem = vector_form_problem(primitive)
    if problem is not None:
        raise _refuse("primitive.name", problem)
    for name in ("t_ref", "t_activate"):
        v = getattr(params, name)
        if not _is_int(v):
            raise _refuse(f"params.{name}", f"a non-integer value ({v!r})")
    model = channel.delay_model
    if isinstance(model, DelayDistribution):
        if model.dist != "uniform_int":
            raise _refuse("channel.delay", f"a continuous delay distribution ({model.dist})")
    elif not _is_int(model):
        raise _refuse("channel.delay", f"a non-integer delay ({model!r})")
    for f in dataclasses.fields(ChannelSpec):
        if f.init and f.name not in _CHANNEL_MODELLED and getattr(channel, f.name) != f.default:
            raise _refuse(f"channel.{f.name}", f"{getattr(channel, f.name)!r}")


def refuse_edge_delay(v: Any, u: Any, delay: Any) -> ConfigError:
    """The refusal of an edge whose delay is not a whole number of steps."""
    return _refuse(
        "channel.delay", f"edge {v!r}->{u!r} has delay {delay!r}, not a whole number of steps"
    )


def check_graph_supported(graph: nx.Graph) -> None:
    """Refuse a graph whose links the vector engine does not model (per-edge delays
    that are not whole numbers, read by :func:`~wospp_des.engine.links.link_delays`).

    Raises
    ------
    ConfigError
        Naming ``channel.delay`` and the first such edge.
    """
    nodes = list(graph.nodes)
    adj = graph.succ if graph.is_directed() else graph.adj
    delays = link_delays(graph, nodes, adj)
    if delays is None:
        return
    for v, row in zip(nodes, delays, strict=True):
        for u, d in zip(adj[v], row, strict=True):
            if d is not None and not isinstance(d, int):
                raise refuse_edge_delay(v, u, d)


def _is_int(v: Any) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool)
