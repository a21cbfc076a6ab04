"""Validation of topology graphs against the conventions the engine relies on."""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable

import networkx as nx
import numpy as np

from wospp_des.engine.csr import CSRGraph
from wospp_des.errors import TopologyError

__all__ = [
    "ON_DISCONNECTED",
    "check_on_disconnected",
    "components",
    "connecting_range",
    "parse_pos",
    "validate_graph",
]

#: Accepted values of ``on_disconnected``.
ON_DISCONNECTED = ("fail", "largest", "keep")

_MAX_LISTED = 8


def _number(value: object) -> float | None:
    """``value`` as a float if it is a real number (or numeric string), else None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float | np.integer | np.floating):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value.strip())
        except ValueError:
            return None
    return None


def parse_pos(value: object) -> tuple[float, float] | None:
    """Read a position given as a pair/triple of numbers or a string ``"x,y"``.

    Parameters
    ----------
    value
        A tuple, list or array of 2 or 3 numbers, or a string such as ``"1.5,2"``,
        ``"(1.5, 2)"``, ``"[1.5 2 0.3]"``. A third coordinate (z) is dropped.

    Returns
    -------
    tuple of float or None
        ``(x, y)``, or None when ``value`` is not a valid finite position.
    """
    if isinstance(value, str):
        text = value.strip().strip("()[]")
        parts = [p for p in text.replace(",", " ").split() if p]
    elif isinstance(value, list | tuple | np.ndarray):
        parts = list(value)
    else:
        return None
    if len(parts) not in (2, 3):
        return None
    x, y = _number(parts[0]), _number(parts[1])
    if x is None or y is None or not (math.isfinite(x) and math.isfinite(y)):
        return None
    return (x, y)


def components(g: nx.Graph) -> list[set[Hashable]]:
    """Connected components (strongly connected for a DiGraph), largest first.

    Ties in size are broken by the position of a component's first node in
    ``g.nodes`` order, so the result is deterministic for a given graph.

    Parameters
    ----------
    g
        The graph.

    Returns
    -------
    list of set
        The components.
    """
    comps = nx.strongly_connected_components(g) if g.is_directed() else nx.connected_components(g)
    order = {node: i for i, node in enumerate(g.nodes)}
    return sorted(comps, key=lambda c: (-len(c), min(order[v] for v in c)))


def _listing(items: Iterable[object]) -> str:
    items = list(items)
    shown = ", ".join(repr(x) for x in items[:_MAX_LISTED])
    return shown + (f", ... ({len(items)} in all)" if len(items) > _MAX_LISTED else "")


def check_on_disconnected(value: object, source: str | None = None) -> None:
    """Raise a :class:`TopologyError` unless ``value`` is one of :data:`ON_DISCONNECTED`."""
    if not isinstance(value, str) or value not in ON_DISCONNECTED:
        raise TopologyError(
            f"topology.on_disconnected must be one of {', '.join(ON_DISCONNECTED)}, got {value!r}",
            source=source,
            key="topology.on_disconnected",
        )


def connecting_range(g: nx.Graph) -> float | None:
    """Smallest unit-disc range that connects the graph's positions, if it has them.

    The longest edge of the Euclidean minimum spanning tree (found on the Delaunay
    triangulation, which contains it); ``None`` without positions on every node.
    """
    n = g.number_of_nodes()
    pos = [d.get("pos") for _, d in g.nodes(data=True)]
    if n < 2 or any(p is None for p in pos):
        return None
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import minimum_spanning_tree
    from scipy.spatial import Delaunay, QhullError

    pts = np.asarray(pos, dtype=float)[:, :2]
    try:
        tri = Delaunay(pts).simplices
        ij = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]])
    except (QhullError, ValueError):  # collinear or too few distinct points
        if n > 2000:
            return None
        ij = np.array(np.triu_indices(n, 1)).T
    w = np.hypot(*(pts[ij[:, 0]] - pts[ij[:, 1]]).T) + 1e-300
    tree = minimum_spanning_tree(coo_matrix((w, (ij[:, 0], ij[:, 1])), shape=(n, n)))
    return float(tree.max()) if tree.nnz else 0.0


def _range_hint(g: nx.Graph) -> str:
    r = connecting_range(g)
    if r is None:
        return ""
    return (
        f"; the node positions are connected by links of range r >= {r:.4g} (in their own "
        "unit): for a position-only input, set topology.r (or a log-normal d50) to about that"
    )


def _arrays_pass(g: CSRGraph, on_disconnected: str) -> bool:
    """Whether an unbuilt ``g`` passes every check of :func:`validate_graph` as it is.

    Read from the arrays, so the networkx dictionaries are not built: positions are
    finite pairs, the pairs are in range and no self-loops, there are no edge
    attributes (none exist before the build), and the graph is connected unless
    ``on_disconnected == "keep"``. False when any of it fails or the graph is already
    built: :func:`validate_graph` then checks the dictionaries, with its usual messages
    (and returns the largest component when asked).
    """
    pairs = g.edge_pairs()
    if pairs is None:
        return False
    n = g.number_of_nodes()
    pos = g.positions()
    if n == 0 or pos.shape != (n, 2) or not np.isfinite(pos).all():
        return False
    if pairs.ndim != 2 or pairs.shape[1] != 2 or not np.issubdtype(pairs.dtype, np.integer):
        return False
    if len(pairs) and (pairs.min() < 0 or pairs.max() >= n or (pairs[:, 0] == pairs[:, 1]).any()):
        return False
    if on_disconnected == "keep":
        return True
    return g.component_count() == 1


def validate_graph(
    g: nx.Graph,
    *,
    on_disconnected: str = "fail",
    needs_positions: bool = False,
    source: str | None = None,
) -> nx.Graph:
    """Check a topology graph and return it (or its largest component).

    Checks, each failing with a :class:`TopologyError` naming the node or edge and the
    bad value: the graph is a simple ``Graph``/``DiGraph`` (no multigraph) and not
    empty; no self-loops; ``pos`` (where present, and on every node when
    ``needs_positions``) is a pair of finite numbers; edge ``p_loss`` is a number in
    [0, 1]; edge ``delay`` is a finite number >= 0; and the graph is connected
    (strongly connected when directed), unless told otherwise. An unbuilt
    :class:`~wospp_des.engine.csr.CSRGraph` that passes is checked on its arrays and
    stays unbuilt; one that fails is built and checked as any graph, with the same
    messages.

    Parameters
    ----------
    g
        The graph to check. It is not modified.
    on_disconnected
        ``"fail"``: raise, listing component sizes; ``"largest"``: return a copy of the
        largest component (ties: the one whose first node comes first), with the removed
        nodes listed in ``G.graph["dropped"]``; ``"keep"``: accept as is.
    needs_positions
        Require a ``pos`` on every node (directional primitives, moving agents).
    source
        File or description the graph came from, prefixed to error messages.

    Returns
    -------
    networkx.Graph
        ``g`` itself, or a copy of its largest component.

    Raises
    ------
    TopologyError
        On any violation.
    """
    check_on_disconnected(on_disconnected, source)
    if not isinstance(g, nx.Graph):
        raise TopologyError(f"expected a networkx graph, got {type(g).__name__}", source=source)
    if isinstance(g, CSRGraph) and _arrays_pass(g, on_disconnected):
        return g  # a lazy graph that passes stays unbuilt
    if g.is_multigraph():
        pairs = [(u, v) for u, v in g.edges() if g.number_of_edges(u, v) > 1]
        raise TopologyError(
            f"duplicate edges (parallel links) are not supported: {_listing(dict.fromkeys(pairs))}",
            source=source,
        )
    if g.number_of_nodes() == 0:
        raise TopologyError("empty graph: no nodes", source=source)
    loops = list(nx.selfloop_edges(g))
    if loops:
        raise TopologyError(
            f"self-loop on node {loops[0][0]!r} ({len(loops)} self-loop(s) in all); "
            "an agent never hears its own ping",
            source=source,
        )
    for node, data in g.nodes(data=True):
        if "pos" in data:
            if parse_pos(data["pos"]) is None:
                raise TopologyError(
                    f"node {node!r}: pos must be two finite numbers (x, y), got {data['pos']!r}",
                    source=source,
                )
        elif needs_positions:
            raise TopologyError(f"node {node!r} has no position (pos)", source=source)
    for u, v, data in g.edges(data=True):
        if "p_loss" in data:
            p = _number(data["p_loss"])
            if p is None or not 0.0 <= p <= 1.0:
                raise TopologyError(
                    f"edge {u!r} -> {v!r}: p_loss must be a number in [0, 1], got "
                    f"{data['p_loss']!r}",
                    source=source,
                )
        if "delay" in data:
            d = _number(data["delay"])
            if d is None or not math.isfinite(d) or d < 0:
                raise TopologyError(
                    f"edge {u!r} -> {v!r}: delay must be a finite number >= 0, got "
                    f"{data['delay']!r}",
                    source=source,
                )
    if on_disconnected == "keep":
        return g
    comps = components(g)
    if len(comps) == 1:
        return g
    kind = "strongly connected components" if g.is_directed() else "connected components"
    if on_disconnected == "fail":
        sizes = [len(c) for c in comps]
        shown = ", ".join(map(str, sizes[:_MAX_LISTED])) + (", ..." if len(sizes) > 8 else "")
        small = [v for c in comps[1:] for v in c]
        raise TopologyError(
            f"graph is disconnected: {len(comps)} {kind} of sizes {shown} "
            f"(nodes outside the largest: {_listing(small)}); set "
            "topology.on_disconnected = 'largest' to keep the largest one, or 'keep'"
            + _range_hint(g),
            source=source,
            key="topology.on_disconnected",
        )
    keep = comps[0]
    h = g.subgraph([v for v in g.nodes if v in keep]).copy()
    dropped = list(g.graph.get("dropped", [])) + [v for v in g.nodes if v not in keep]
    h.graph["dropped"] = dropped
    return h
