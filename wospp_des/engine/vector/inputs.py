"""The vector engine's inputs: a graph and a channel read into CSR arrays.

:func:`read_graph` reads the node labels, the CSR adjacency (from a generator's arrays
without building networkx dictionaries, or from the graph's own), the links' loss and
delays from the link table both engines read (:mod:`wospp_des.engine.links`), the
channel's delay model, the Gilbert-Elliott chains and the positions, into one
:class:`LinkArrays`: the record every array simulation is built from (a single run's
from its graph, a batch's as the union of its runs', :mod:`.batch`).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterator
from typing import Any

import networkx as nx
import numpy as np

from wospp_des.engine import links
from wospp_des.engine import rng as keyed
from wospp_des.engine.bursts import BurstArrays
from wospp_des.engine.channel import ChannelSpec, DelayDistribution
from wospp_des.engine.csr import CSRGraph
from wospp_des.engine.vector.support import refuse_edge_delay
from wospp_des.engine.vector.views import ChannelReadout

__all__ = ["LinkArrays", "read_graph"]


@dataclasses.dataclass
class LinkArrays:
    """The agents and links of an array simulation, as the engine runs them.

    Attributes
    ----------
    labels
        Node ids, in agent-index order.
    indptr, indices
        The CSR adjacency (out-neighbours), agent indices.
    ploss
        Loss probability: ``None`` (lossless), one float for every link, or one per
        link in CSR order.
    d0
        The channel's constant delay (0 with random delays).
    delay
        Per-link delays in CSR order, or ``None`` (all ``d0``).
    dist
        The random integer delay model (``uniform_int``), or ``None``.
    edge_delay
        With ``dist``: which links have a delay of their own; else ``None``.
    bursts
        Gilbert-Elliott chains per link, or ``None``.
    channel
        Positions and the channel's readout (bearings, counts).
    n_edges
        The graph's number of edges (a summary column).
    """

    labels: list[Any]
    indptr: np.ndarray
    indices: np.ndarray
    ploss: float | np.ndarray | None
    d0: int
    delay: np.ndarray | None
    dist: DelayDistribution | None
    edge_delay: np.ndarray | None
    bursts: BurstArrays | None
    channel: ChannelReadout
    n_edges: int

    @property
    def n(self) -> int:
        """Number of agents."""
        return len(self.labels)


def read_graph(graph: nx.Graph, spec: ChannelSpec, keys: keyed.Keys) -> LinkArrays:
    """The :class:`LinkArrays` of ``graph`` under the channel ``spec`` (draw ``keys``)."""
    csr = graph.csr() if isinstance(graph, CSRGraph) else None
    model = spec.delay_model
    dist = model if isinstance(model, DelayDistribution) else None  # uniform_int
    d0 = 0 if isinstance(model, DelayDistribution) else int(model)
    if csr is not None:
        # the generator's arrays: no networkx dictionaries are built
        labels: list[Any] = list(range(graph.number_of_nodes()))
        indptr, indices = csr
        ploss: float | np.ndarray | None = float(spec.p_loss) if spec.p_loss > 0.0 else None
        delay, edge_delay = None, None
        pos = graph.positions()
        channel = ChannelReadout(pos[:, 0].tolist(), pos[:, 1].tolist(), spec, keys)
    else:
        labels = list(graph.nodes)
        indptr, indices, ploss, delay, edge_delay = _read_networkx(graph, labels, spec, dist, d0)
        channel = _positions(graph, labels, spec, keys)
    ge = spec.burst_model
    return LinkArrays(
        labels=labels,
        indptr=indptr,
        indices=indices,
        ploss=ploss,
        d0=d0,
        delay=delay,
        dist=dist,
        edge_delay=edge_delay,
        bursts=BurstArrays(ge, keys.burst, indices.size) if ge else None,
        channel=channel,
        n_edges=graph.number_of_edges(),
    )


def _read_networkx(
    graph: nx.Graph, labels: list, spec: ChannelSpec, dist: DelayDistribution | None, d0: int
) -> tuple[np.ndarray, np.ndarray, float | np.ndarray | None, Any, Any]:
    """CSR adjacency, loss, per-link delays and own-delay mask of a networkx graph."""
    # networkx's public views of the neighbours (a graph read from a file; generated
    # graphs come as CSR arrays)
    adj = graph.succ if graph.is_directed() else graph.adj
    n = len(labels)
    lens = np.fromiter(map(len, (adj[v] for v in labels)), dtype=np.int64, count=n)
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(lens, out=indptr[1:])
    flat_nbrs: Iterator[Any] = itertools.chain.from_iterable(adj[v] for v in labels)
    if labels != list(range(n)):
        flat_nbrs = map({v: i for i, v in enumerate(labels)}.__getitem__, flat_nbrs)
    indices = np.fromiter(flat_nbrs, dtype=np.int64, count=int(lens.sum()))
    attrs = set()
    for nbrs in adj.values():
        for d in nbrs.values():
            if d:
                attrs.update(d)
    rows = links.link_loss(graph, labels, adj, spec) if "p_loss" in attrs else None
    ploss: float | np.ndarray | None
    if rows is not None:
        ploss = np.concatenate([np.asarray(r, dtype=float) for r in rows] + [[]])
    elif spec.p_loss > 0.0:
        ploss = float(spec.p_loss)
    else:
        ploss = None
    delays = links.link_delays(graph, labels, adj) if "delay" in attrs else None
    delay, edge_delay = None, None
    if delays is not None:
        flat = []
        for v, row in zip(labels, delays, strict=True):
            for u, d in zip(adj[v], row, strict=True):
                if d is not None and not isinstance(d, int):
                    raise refuse_edge_delay(v, u, d)
                flat.append(-1 if d is None else d)
        given = np.asarray(flat, dtype=np.int64)
        # an edge without a delay has the channel's: the constant, or a random one
        edge_delay = given >= 0 if dist is not None else None
        delay = np.where(given >= 0, given, d0)
    return indptr, indices, ploss, delay, edge_delay


def _positions(graph: nx.Graph, labels: list, spec: ChannelSpec, keys: keyed.Keys) -> Any:
    """The channel readout with the graph's node positions (``pos``), if all have one."""
    pos = nx.get_node_attributes(graph, "pos")
    if len(pos) == len(labels) and labels:
        x = [float(pos[v][0]) for v in labels]
        y = [float(pos[v][1]) for v in labels]
        return ChannelReadout(x, y, spec, keys)
    return ChannelReadout(None, None, spec, keys)
