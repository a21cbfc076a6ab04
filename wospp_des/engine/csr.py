"""Graphs held as arrays: node positions and edge pairs, networkx dictionaries on demand.

A geometric graph of a million agents has about five million edges; building its
networkx dictionaries takes most of the time (and memory) of generating it. A
:class:`CSRGraph` is a :class:`networkx.Graph` that keeps the positions and the edge
pairs (from the k-d tree) as arrays and builds the dictionaries the first time anything
reads them, with the same code as a plain build, so the graph is the same in every
respect once built. The vector engine reads the arrays directly (:meth:`CSRGraph.csr`)
and never builds them; connectivity is read from the pairs too (:func:`is_connected`),
so generating and validating a graph does not build them either.
"""

from __future__ import annotations

from typing import Any

import networkx as nx
import numpy as np
from scipy.sparse import csr_array
from scipy.sparse.csgraph import connected_components

__all__ = ["CSRGraph", "graph_from_pairs", "is_connected", "pair_components"]


def graph_from_pairs(pts: np.ndarray, pairs: np.ndarray, r: float) -> nx.Graph:
    """A graph on nodes ``0..N-1`` with ``pos`` from ``pts`` and edges ``pairs``."""
    g = nx.Graph(range=float(r))
    n = len(pts)
    g.add_nodes_from(range(n))
    nx.set_node_attributes(
        g, dict(zip(range(n), map(tuple, pts[:, :2].tolist()), strict=True)), "pos"
    )
    if len(pairs):
        g.add_edges_from(zip(pairs[:, 0].tolist(), pairs[:, 1].tolist(), strict=True))
    return g


def pair_components(n: int, pairs: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of the graph on nodes ``0..n-1`` with edges ``pairs``.

    Computed on the arrays (:func:`scipy.sparse.csgraph.connected_components`), so no
    networkx dictionaries are needed.

    Parameters
    ----------
    n
        Number of nodes.
    pairs
        Edges as index pairs, shape ``(E, 2)``, each in ``0..n-1``; rows sorted by their
        first column take the quicker way to the sparse matrix.

    Returns
    -------
    count : int
        Number of components.
    labels : numpy.ndarray
        Component of each node, shape ``(n,)``.
    """
    if n == 0:
        return 0, np.empty(0, dtype=np.int32)
    pairs = np.asarray(pairs).reshape(-1, 2)
    rows, cols = pairs[:, 0], pairs[:, 1]
    ones = np.ones(len(pairs))  # float64: connected_components would convert any other
    if len(pairs) < 2 or bool(np.all(rows[1:] >= rows[:-1])):
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
        adj = csr_array((ones, np.ascontiguousarray(cols), indptr), shape=(n, n))
    else:
        adj = csr_array((ones, (rows, cols)), shape=(n, n))
    count, labels = connected_components(adj, directed=False)
    return int(count), labels


def is_connected(g: nx.Graph) -> bool:
    """Whether the undirected graph ``g`` is connected, without building a lazy graph.

    An unbuilt :class:`CSRGraph` is answered from its edge pairs
    (:func:`pair_components`); any other graph by :func:`networkx.is_connected`
    (which raises on a graph without nodes).
    """
    count = g.component_count() if isinstance(g, CSRGraph) else None
    if count is not None:
        return count == 1
    return bool(nx.is_connected(g))


class CSRGraph(nx.Graph):
    """An undirected graph on nodes ``0..N-1`` with positions, built lazily.

    Parameters
    ----------
    pts
        Node positions, shape ``(N, 2)`` (the ``pos`` attribute of node ``i`` is row ``i``).
    pairs
        Edges as index pairs ``(i, j)``, ``i < j``, sorted lexicographically (as
        :func:`~wospp_des.topology.generators.geometric_pairs` returns them).
    r
        The range, kept as ``graph["range"]``.

    Without arguments (as networkx's ``copy`` and ``subgraph`` call it) it is an empty
    ordinary graph. Memory before the dictionaries are built: 16 bytes per node and per
    edge (positions and pairs), plus the CSR arrays once :meth:`csr` has been called
    (8 bytes per node and 16 per edge).
    """

    def __init__(
        self, pts: np.ndarray | None = None, pairs: np.ndarray | None = None, r: float = 1.0
    ) -> None:
        if pts is None:
            self.__dict__["_lazy"] = None
            super().__init__()
            return
        self.__dict__["_lazy"] = (np.asarray(pts, dtype=float), np.asarray(pairs), float(r))
        self.__dict__["_csr"] = None
        self.graph = {"range": float(r)}
        self.__networkx_cache__: dict[str, Any] = {}

    # -- the dictionaries, built on first use ----------------------------------------
    def _build(self) -> None:
        pts, pairs, r = self.__dict__["_lazy"]
        g = graph_from_pairs(pts, pairs, r)
        attrs = self.graph
        self.__dict__["_lazy"] = None
        self.__dict__["_node_d"] = g._node
        self.__dict__["_adj_d"] = g._adj
        self.graph = {**g.graph, **attrs}

    @property
    def _node(self) -> dict[Any, Any]:
        if self.__dict__.get("_lazy") is not None:
            self._build()
        return self.__dict__["_node_d"]

    @_node.setter
    def _node(self, value: dict[Any, Any]) -> None:
        self.__dict__["_node_d"] = value
        self.__dict__.pop("nodes", None)

    @property
    def _adj(self) -> dict[Any, Any]:
        if self.__dict__.get("_lazy") is not None:
            self._build()
        return self.__dict__["_adj_d"]

    @_adj.setter
    def _adj(self, value: dict[Any, Any]) -> None:
        self.__dict__["_adj_d"] = value
        for name in ("adj", "edges", "degree"):
            self.__dict__.pop(name, None)

    # -- what is known without building ----------------------------------------------
    @property
    def built(self) -> bool:
        """Whether the networkx dictionaries exist (then the arrays are not used)."""
        return self.__dict__.get("_lazy") is None

    def number_of_nodes(self) -> int:
        """Number of nodes."""
        lazy = self.__dict__.get("_lazy")
        return len(lazy[0]) if lazy is not None else super().number_of_nodes()

    def __len__(self) -> int:
        return self.number_of_nodes()

    def number_of_edges(self, u: Any = None, v: Any = None) -> int:
        """Number of edges (or of edges between ``u`` and ``v``)."""
        lazy = self.__dict__.get("_lazy")
        if lazy is not None and u is None:
            return len(lazy[1])
        return int(super().number_of_edges(u, v))

    def positions(self) -> np.ndarray:
        """Node positions, shape ``(N, 2)``, without building the graph."""
        lazy = self.__dict__.get("_lazy")
        if lazy is not None:
            return lazy[0][:, :2]
        return np.array([self._node[v]["pos"] for v in range(len(self._node))], dtype=float)

    def edge_pairs(self) -> np.ndarray | None:
        """The edge pairs ``(i, j)``, shape ``(E, 2)``; ``None`` once the graph is built."""
        lazy = self.__dict__.get("_lazy")
        return None if lazy is None else lazy[1]

    def component_count(self) -> int | None:
        """Number of connected components, from the arrays (:func:`pair_components`).

        ``None`` once the dictionaries are built (they may have been changed since).
        Kept, as the arrays do not change: the generator and the validation both ask.
        """
        lazy = self.__dict__.get("_lazy")
        if lazy is None:
            return None
        count = self.__dict__.get("_count")
        if count is None:
            count = self.__dict__["_count"] = pair_components(len(lazy[0]), lazy[1])[0]
        return int(count)

    def csr(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(indptr, indices)`` of the adjacency, neighbours in networkx's order.

        ``None`` once the dictionaries are built (they may have been changed since).
        networkx lists the neighbours of ``v`` in the order their edges were added;
        with the pairs sorted, that is ascending, which a stable sort by row gives.
        """
        if self.__dict__.get("_lazy") is None:
            return None
        got = self.__dict__["_csr"]
        if got is None:
            pts, pairs, _ = self.__dict__["_lazy"]
            n = len(pts)
            # rows then columns: (j, i) before (i, j), so row v lists u < v, then w > v
            rows = np.concatenate((pairs[:, 1], pairs[:, 0])).astype(np.int64)
            cols = np.concatenate((pairs[:, 0], pairs[:, 1])).astype(np.int64)
            order = np.argsort(rows, kind="stable")
            indices = cols[order]
            indptr = np.zeros(n + 1, dtype=np.int64)
            np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
            got = self.__dict__["_csr"] = (indptr, indices)
        return got
