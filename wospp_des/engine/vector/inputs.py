"""The vector engine's inputs: a graph and a channel read into CSR arrays.

:class:`GraphInputs`, a mix-in of :class:`~wospp_des.engine.vector.simulation.
VectorSimulation`, reads the node labels, the CSR adjacency (from a generator's arrays
without building networkx dictionaries, or from the graph's own), the links' loss and
delays from the link table both engines read (:mod:`wospp_des.engine.links`), the
channel's delay model and the positions.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from typing import Any

import networkx as nx
import numpy as np

from wospp_des.engine import links
from wospp_des.engine.channel import ChannelSpec, DelayDistribution
from wospp_des.engine.csr import CSRGraph
from wospp_des.engine.vector.state import ArrayState
from wospp_des.engine.vector.support import refuse_edge_delay
from wospp_des.engine.vector.views import ChannelReadout

__all__ = ["GraphInputs"]


class GraphInputs(ArrayState):
    """Reads a graph and a channel into the arrays of a vector simulation."""

    graph: Any
    channel_spec: ChannelSpec

    def _read_graph(self, graph: nx.Graph) -> None:
        """Labels, CSR adjacency, per-edge loss and delay and positions of ``graph``."""
        csr = graph.csr() if isinstance(graph, CSRGraph) else None
        if csr is not None:
            # the generator's arrays: no networkx dictionaries are built
            self.labels = list(range(graph.number_of_nodes()))
            self.n = len(self.labels)
            self._read_csr(graph, csr)
        else:
            self.labels = list(graph.nodes)
            self.n = len(self.labels)
            self._build_graph(graph, self.labels)

    def _read_csr(self, graph: CSRGraph, csr: tuple[np.ndarray, np.ndarray]) -> None:
        self.indptr, self.indices = csr
        spec = self.channel_spec
        self._ploss = float(spec.p_loss) if spec.p_loss > 0.0 else None
        self._read_delay_model(spec)
        self._delay = None
        pos = graph.positions()
        self.channel = ChannelReadout(pos[:, 0].tolist(), pos[:, 1].tolist(), spec, self.keys)

    def _build_graph(self, graph: nx.Graph, labels: list) -> None:
        # networkx's public views of the neighbours (a graph read from a file; generated
        # graphs come as CSR arrays, _read_csr)
        adj = graph.succ if graph.is_directed() else graph.adj
        raw = adj
        n = len(labels)
        lens = np.fromiter(map(len, (raw[v] for v in labels)), dtype=np.int64, count=n)
        self.indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(lens, out=self.indptr[1:])
        flat_nbrs: Iterator[Any] = itertools.chain.from_iterable(raw[v] for v in labels)
        if labels != list(range(n)):
            flat_nbrs = map({v: i for i, v in enumerate(labels)}.__getitem__, flat_nbrs)
        self.indices = np.fromiter(flat_nbrs, dtype=np.int64, count=int(lens.sum()))
        attrs = set()
        for nbrs in raw.values():
            for d in nbrs.values():
                if d:
                    attrs.update(d)
        spec = self.channel_spec
        ploss = links.link_loss(graph, labels, adj, spec) if "p_loss" in attrs else None
        if ploss is not None:
            self._ploss = np.concatenate([np.asarray(r, dtype=float) for r in ploss] + [[]])
        elif spec.p_loss > 0.0:
            self._ploss = float(spec.p_loss)
        else:
            self._ploss = None
        self._read_delay_model(spec)
        delays = links.link_delays(graph, labels, adj) if "delay" in attrs else None
        self._delay = None
        if delays is not None:
            flat = []
            for v, row in zip(labels, delays, strict=True):
                for u, d in zip(adj[v], row, strict=True):
                    if d is not None and not isinstance(d, int):
                        raise refuse_edge_delay(v, u, d)
                    flat.append(-1 if d is None else d)
            given = np.asarray(flat, dtype=np.int64)
            # an edge without a delay has the channel's: the constant, or a random one
            self._edge_delay = given >= 0 if self._dist is not None else None
            self._delay = np.where(given >= 0, given, self._d0)
        pos = nx.get_node_attributes(graph, "pos")
        if len(pos) == len(labels) and labels:
            x = [float(pos[v][0]) for v in labels]
            y = [float(pos[v][1]) for v in labels]
            self.channel = ChannelReadout(x, y, spec, self.keys)
        else:
            self.channel = ChannelReadout(None, None, spec, self.keys)

    def _read_delay_model(self, spec: ChannelSpec) -> None:
        """The channel's delay: a constant ``_d0``, or random integers (``_dist``)."""
        model = spec.delay_model
        self._edge_delay: np.ndarray | None = None
        if isinstance(model, DelayDistribution):  # uniform_int (check_supported)
            self._dist: DelayDistribution | None = model
            self._d0 = 0
        else:
            self._dist = None
            self._d0 = int(model)
