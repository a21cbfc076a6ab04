"""Graphs for tests, and a traced run: small named graphs and seeded random swarms.

Every random graph is a pure function of its arguments (its ``seed`` feeds a numpy
Generator), so a failing test can be rerun exactly. networkx, numpy and the engine are
imported inside the functions: the pytest plugin imports this module in every session.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import networkx as nx

    from wospp_des.engine.simulation import Result

__all__ = [
    "SMALL_KINDS",
    "directed_graph",
    "lossy_graph",
    "random_disc_graph",
    "run_traced",
    "small_graph",
]

#: The kinds :func:`small_graph` builds.
SMALL_KINDS = ("line", "ring", "star", "complete", "grid")


def _init_fields(cls: type) -> tuple[str, ...]:
    """Names of the fields a dataclass takes in its constructor."""
    return tuple(f.name for f in dataclasses.fields(cls) if f.init)


def run_traced(graph: nx.Graph, primitive: Any, horizon: float | str, **kwargs: Any) -> Result:
    """Run one simulation with the trace on and metrics sampled every step.

    Parameters
    ----------
    graph
        The topology.
    primitive
        A primitive name, class or instance.
    horizon
        Steps, or ``"<k> tp_max"``.
    **kwargs
        Fields of ``Params`` (``t_ref``, ``tp_max``, ``t_activate``, ``expiry``) and of
        ``ChannelSpec`` (``p_loss``, ``delay``, ``edge_loss``, ...) build those, or
        change the ``params=`` and ``channel=`` given; ``options`` go to the primitive;
        the rest go to ``Simulation`` (``seed``, ...).

    Returns
    -------
    Result
        The run's result, with ``trace``.
    """
    from wospp_des.engine.channel import ChannelSpec
    from wospp_des.engine.params import Params
    from wospp_des.engine.simulation import Simulation
    from wospp_des.primitives import get

    fields = {k: kwargs.pop(k) for k in _init_fields(Params) if k in kwargs}
    chan = {k: kwargs.pop(k) for k in _init_fields(ChannelSpec) if k in kwargs}
    params = kwargs.pop("params", None)
    channel = kwargs.pop("channel", None)
    params = dataclasses.replace(params, **fields) if params is not None else Params(**fields)
    channel = dataclasses.replace(channel, **chan) if channel is not None else ChannelSpec(**chan)
    kwargs.setdefault("trace", True)
    kwargs.setdefault("sample_every", 1)
    proto = get(primitive, **kwargs.pop("options", None) or {})
    sim = Simulation(graph, proto, params=params, channel=channel, **kwargs)
    return sim.run(horizon)


def small_graph(kind: str, n: int) -> nx.Graph:
    """A small named graph with unit-spaced ``pos``: line, ring, star, complete or grid.

    ``grid`` builds an ``n`` by ``n`` grid with nodes ``0..n*n-1``.
    """
    import networkx as nx

    if kind == "line":
        g = nx.path_graph(n)
        pos = {i: (float(i), 0.0) for i in g}
    elif kind == "ring":
        g = nx.cycle_graph(n)
        rad = 1.0 / (2.0 * math.sin(math.pi / n)) if n > 2 else 0.5
        pos = {
            i: (rad * math.cos(2 * math.pi * i / n), rad * math.sin(2 * math.pi * i / n)) for i in g
        }
    elif kind == "star":
        g = nx.star_graph(n - 1)
        pos = {0: (0.0, 0.0)}
        pos.update(
            {
                i: (math.cos(2 * math.pi * i / (n - 1)), math.sin(2 * math.pi * i / (n - 1)))
                for i in range(1, n)
            }
        )
    elif kind == "complete":
        g = nx.complete_graph(n)
        pos = {
            i: (0.3 * math.cos(2 * math.pi * i / n), 0.3 * math.sin(2 * math.pi * i / n)) for i in g
        }
    elif kind == "grid":
        g = nx.convert_node_labels_to_integers(nx.grid_2d_graph(n, n), ordering="sorted")
        pos = {i: (float(i // n), float(i % n)) for i in g}
    else:
        raise ValueError(f"unknown small graph kind {kind!r}; one of {', '.join(SMALL_KINDS)}")
    nx.set_node_attributes(g, pos, "pos")
    return g


def random_disc_graph(n: int = 20, radius: float = 2.0, *, seed: int = 0) -> nx.Graph:
    """A random geometric swarm: ``n`` agents uniform in a disc, perception range 1.

    The paper's topology (``wospp_des.topology.random_disc``), resampled until
    connected; ``radius`` is in units of the perception range. Nodes ``0..n-1`` with
    ``pos``.
    """
    import numpy as np

    from wospp_des.topology import random_disc

    return random_disc(n, radius, rng=np.random.default_rng(seed))


def directed_graph(
    n: int = 20, radius: float = 2.0, *, one_way: float = 0.3, seed: int = 0
) -> nx.DiGraph:
    """A random disc swarm in which a fraction of the links carry pings one way only.

    Each link of :func:`random_disc_graph` becomes one-way with probability
    ``one_way`` (the direction drawn at random), as measured links often are. The draw
    is repeated (with the same seeded generator) until the graph is strongly
    connected, so every agent can still reach every other; ``ValueError`` after 100
    tries.
    """
    import networkx as nx
    import numpy as np

    if not 0 <= one_way <= 1:
        raise ValueError(f"one_way must be in [0, 1], got {one_way!r}")
    base = random_disc_graph(n, radius, seed=seed)
    rng = np.random.default_rng([seed, 1])
    edges = sorted(base.edges)
    for _ in range(100):
        g = nx.DiGraph()
        g.add_nodes_from(base.nodes(data=True))
        g.graph.update(base.graph)
        cut = rng.random(len(edges)) < one_way
        keep_forward = rng.random(len(edges)) < 0.5
        for (u, v), c, fwd in zip(edges, cut, keep_forward, strict=True):
            if not c or fwd:
                g.add_edge(u, v)
            if not c or not fwd:
                g.add_edge(v, u)
        if nx.is_strongly_connected(g):
            return g
    raise ValueError(
        f"no strongly connected draw in 100 tries (n={n}, radius={radius}, one_way={one_way}); "
        "lower one_way or radius"
    )


def lossy_graph(
    n: int = 20, radius: float = 2.0, *, p_loss: tuple[float, float] = (0.0, 0.5), seed: int = 0
) -> nx.Graph:
    """A random disc swarm whose links lose pings: edge attribute ``p_loss`` per link.

    Each link's loss probability is uniform in ``p_loss = (low, high)``; it combines
    with the channel's own loss as ``ChannelSpec.edge_loss`` says.
    """
    import numpy as np

    low, high = p_loss
    if not 0 <= low <= high <= 1:
        raise ValueError(f"p_loss must be (low, high) with 0 <= low <= high <= 1, got {p_loss!r}")
    g = random_disc_graph(n, radius, seed=seed)
    rng = np.random.default_rng([seed, 2])
    edges = sorted(g.edges)
    for (u, v), p in zip(edges, rng.uniform(low, high, len(edges)), strict=True):
        g.edges[u, v]["p_loss"] = float(p)
    return g
