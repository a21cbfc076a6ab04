"""Graph generators, always seeded from a caller-supplied numpy Generator.

Every generator returns a :class:`networkx.Graph` whose nodes are the integers
``0..N-1`` with a ``pos`` attribute ``(x, y)`` in units of the perception range, and
whose ``graph`` dictionary holds ``name`` and ``range``. None of them touches the
global random state: all randomness comes from the keyword-only ``rng``.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

from wospp_des.engine.csr import CSRGraph, is_connected
from wospp_des.errors import TopologyError
from wospp_des.topology.density import expected_isolated_disc, hopeless

__all__ = [
    "geometric_graph",
    "geometric_pairs",
    "grid",
    "line",
    "random_disc",
    "random_geometric",
    "ring",
    "two_clusters",
]


def check_count(name: str, value: object, minimum: int = 1) -> int:
    """Return ``value`` as an int, or raise naming ``topology.<name>``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise TopologyError(
            f"topology.{name} must be an integer >= {minimum}, got {value!r}",
            key=f"topology.{name}",
        )
    return int(value)


def check_positive(name: str, value: object, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite positive float, or raise naming ``topology.<name>``."""
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    if ok:
        value = float(value)  # type: ignore[arg-type]
        ok = math.isfinite(value) and (value > 0 or (allow_zero and value == 0))
    if not ok:
        what = "a non-negative" if allow_zero else "a positive"
        raise TopologyError(
            f"topology.{name} must be {what} number, got {value!r}", key=f"topology.{name}"
        )
    return float(value)  # type: ignore[arg-type]


def geometric_pairs(
    positions: np.ndarray, r: float = 1.0, *, boxsize: float | None = None
) -> np.ndarray:
    """Index pairs ``(i, j)``, ``i < j``, of points at distance ``<= r``.

    Parameters
    ----------
    positions
        Array of shape ``(N, d)``.
    r
        Range.
    boxsize
        Side of a periodic box (torus); points must lie in ``[0, boxsize)``.

    Returns
    -------
    numpy.ndarray
        Integer array of shape ``(E, 2)``, sorted lexicographically.

    Notes
    -----
    Uses :class:`scipy.spatial.cKDTree`, so the cost grows with the number of pairs,
    not with ``N**2``.
    """
    pts = np.asarray(positions, dtype=float)
    if len(pts) == 0:
        return np.empty((0, 2), dtype=np.intp)
    tree = cKDTree(pts, boxsize=boxsize)
    pairs = tree.query_pairs(r, output_type="ndarray")
    if len(pairs):
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return pairs


def geometric_graph(positions: np.ndarray, r: float = 1.0) -> nx.Graph:
    """Unit-disc graph on ``positions``: an edge between agents closer than ``r``.

    Uses a k-d tree, so the cost grows with the number of edges, not with N squared.
    Node ids are ``0..N-1``; each node has a ``pos`` attribute.

    Parameters
    ----------
    positions
        Array of shape ``(N, 2)``.
    r
        Perception range; agents at distance ``<= r`` are neighbours.

    Returns
    -------
    networkx.Graph
        With ``G.graph["range"] = r``.
    """
    pts = np.asarray(positions, dtype=float)
    return _graph_from_pairs(pts, geometric_pairs(pts, r), r)


def _graph_from_pairs(pts: np.ndarray, pairs: np.ndarray, r: float) -> nx.Graph:
    """A graph on nodes ``0..N-1`` with ``pos`` from ``pts`` and edges ``pairs``.

    A :class:`~wospp_des.engine.csr.CSRGraph`: the networkx dictionaries are built the
    first time something reads them, the vector engine reads the arrays instead.
    """
    return CSRGraph(pts, pairs, r)


def _disc_points(n: int, radius: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` points uniform in a disc of radius ``radius`` centred on the origin."""
    rho = radius * np.sqrt(rng.random(n))
    theta = 2.0 * np.pi * rng.random(n)
    return np.column_stack([rho * np.cos(theta), rho * np.sin(theta)])


def random_disc(
    n: int,
    radius: float,
    *,
    rng: np.random.Generator,
    r: float = 1.0,
    max_tries: int = 1000,
    connected: bool = True,
) -> nx.Graph:
    """The paper's swarm: ``n`` agents uniform in a disc of radius ``radius`` (units of r).

    Positions are resampled until the unit-disc graph is connected, as the paper does
    ("such that every agent is connected to at least one neighbor"; we ask for the
    stronger, usual condition that the whole swarm is one component). Connectivity is
    read from the edge pairs, so the networkx dictionaries are not built. When the
    expected number of isolated agents of a placement
    (:func:`~wospp_des.topology.density.expected_isolated_disc`) makes a connected one
    hopeless within ``max_tries`` draws, no placement is drawn: the error says the
    density is too low.

    Parameters
    ----------
    n
        Number of agents.
    radius
        Radius of the disc, in the same units as ``r``.
    rng
        Source of randomness.
    r
        Perception range.
    max_tries
        Number of placements drawn before giving up.
    connected
        ``False``: the first placement, connected or not (a topology with
        ``on_disconnected = "largest"`` or ``"keep"`` is built so).

    Returns
    -------
    networkx.Graph
        Unit-disc graph on nodes ``0..n-1``, connected unless ``connected`` is false.

    Raises
    ------
    TopologyError
        If ``n`` or ``radius`` is invalid, or no connected sample is found within
        ``max_tries`` draws (the disc is too large for that many agents).
    """
    n = check_count("n", n)
    radius = check_positive("radius", radius)
    r = check_positive("r", r)
    max_tries = check_count("max_tries", max_tries)
    name = f"random_disc(n={n}, radius={radius})"
    if not connected:
        g = geometric_graph(_disc_points(n, radius, rng), r)
        g.graph["name"] = name
        return g
    isolated = expected_isolated_disc(n, radius, r)
    advice = (
        f"a placement leaves about {isolated:.3g} agents isolated on average (expected "
        f"number), so the density is too low for a connected placement; use a smaller "
        "radius, more agents, or on_disconnected = 'largest'"
    )
    if hopeless(isolated, max_tries):
        raise TopologyError(
            f"random_disc: no connected placement of n={n} agents in a disc of "
            f"radius={radius} is to be expected in max_tries={max_tries} draws: {advice}"
        )
    for _ in range(max_tries):
        g = geometric_graph(_disc_points(n, radius, rng), r)
        if is_connected(g):
            g.graph["name"] = name
            return g
    raise TopologyError(
        f"random_disc: no connected placement of n={n} agents in a disc of radius={radius} "
        f"after max_tries={max_tries} draws: {advice}"
    )


def random_geometric(
    n: int,
    *,
    rng: np.random.Generator,
    side: float | None = None,
    density: float | None = None,
    mean_degree: float | None = None,
    torus: bool = False,
    r: float = 1.0,
) -> nx.Graph:
    """Random geometric graph: ``n`` agents uniform in a square (or a torus).

    Give exactly one of ``side``, ``density`` or ``mean_degree`` to size the square.

    Parameters
    ----------
    n
        Number of agents.
    rng
        Source of randomness.
    side
        Side of the square, in the units of ``r``.
    density
        Agents per unit area; ``side = sqrt(n / density)``.
    mean_degree
        Target mean degree; ``side = sqrt((n - 1) * pi * r**2 / mean_degree)``. Exact in
        expectation on the torus; in the square, agents near the border have fewer
        neighbours, so the mean is slightly lower.
    torus
        Periodic boundaries (distances wrap around), removing border effects.
    r
        Perception range.

    Returns
    -------
    networkx.Graph
        Nodes ``0..n-1`` with ``pos`` in ``[0, side)^2``; ``G.graph`` holds ``range``,
        ``side``, ``torus`` and ``name``. The graph may be disconnected (see
        :func:`wospp_des.topology.validate_graph`).

    Notes
    -----
    Neighbour search uses a k-d tree (periodic via ``boxsize`` on the torus). The graph
    keeps the positions and edge pairs as arrays and builds its networkx dictionaries
    when first read (:class:`~wospp_des.engine.csr.CSRGraph`); the vector engine reads
    the arrays, so a million agents with mean degree 10 take seconds, not a minute.
    """
    n = check_count("n", n)
    r = check_positive("r", r)
    sizes = {"side": side, "density": density, "mean_degree": mean_degree}
    given = {k: v for k, v in sizes.items() if v is not None}
    if len(given) != 1:
        raise TopologyError(
            "random_geometric: give exactly one of topology.side, topology.density, "
            f"topology.mean_degree (got {sorted(given) or 'none'})",
            key="topology.side",
        )
    key, value = next(iter(given.items()))
    value = check_positive(key, value)
    if key == "side":
        length = value
    elif key == "density":
        length = math.sqrt(n / value)
    else:
        length = math.sqrt(max(n - 1, 1) * math.pi * r * r / value)
    if torus and 2 * r >= length:
        raise TopologyError(
            f"random_geometric: the torus side {length:g} must exceed twice the range r={r:g}"
        )
    pts = rng.random((n, 2)) * length
    if torus:
        pts = np.mod(pts, length)  # guard against rounding up to exactly `length`
    pairs = geometric_pairs(pts, r, boxsize=length if torus else None)
    g = _graph_from_pairs(pts, pairs, r)
    g.graph["side"] = float(length)
    g.graph["torus"] = bool(torus)
    shape = "torus" if torus else "square"
    g.graph["name"] = f"random_geometric(n={n}, {shape} side={length:.4g}, r={r:g})"
    return g


def grid(rows: int, cols: int) -> nx.Graph:
    """Square lattice with unit spacing, 4-neighbour connectivity.

    Parameters
    ----------
    rows, cols
        Lattice size.

    Returns
    -------
    networkx.Graph
        Node ``row * cols + col`` at ``pos = (col, row)``, with attributes ``row`` and
        ``col``. It is the unit-disc graph of its positions (``range = 1``).
    """
    rows = check_count("rows", rows)
    cols = check_count("cols", cols)
    g = nx.Graph(range=1.0, name=f"grid({rows}x{cols})")
    for i in range(rows):
        for j in range(cols):
            g.add_node(i * cols + j, pos=(float(j), float(i)), row=i, col=j)
    for i in range(rows):
        for j in range(cols):
            u = i * cols + j
            if j + 1 < cols:
                g.add_edge(u, u + 1)
            if i + 1 < rows:
                g.add_edge(u, u + cols)
    return g


def line(n: int) -> nx.Graph:
    """Path of ``n`` agents at unit spacing along the x axis.

    Parameters
    ----------
    n
        Number of agents.

    Returns
    -------
    networkx.Graph
        Node ``i`` at ``pos = (i, 0)``, edges ``i - (i+1)``, ``range = 1``.
    """
    n = check_count("n", n)
    g = nx.Graph(range=1.0, name=f"line({n})")
    g.add_nodes_from((i, {"pos": (float(i), 0.0)}) for i in range(n))
    g.add_edges_from((i, i + 1) for i in range(n - 1))
    return g


def ring(n: int) -> nx.Graph:
    """Cycle of ``n >= 3`` agents on a regular polygon with unit side.

    Parameters
    ----------
    n
        Number of agents.

    Returns
    -------
    networkx.Graph
        Node ``i`` at angle ``2 pi i / n`` on a circle of radius ``1 / (2 sin(pi / n))``
        centred on the origin, so neighbours are exactly 1 apart and every other pair
        is further than 1: the graph is the unit-disc graph of its positions.
    """
    n = check_count("n", n, minimum=3)
    radius = 1.0 / (2.0 * math.sin(math.pi / n))
    g = nx.Graph(range=1.0, name=f"ring({n})")
    for i in range(n):
        a = 2.0 * math.pi * i / n
        g.add_node(i, pos=(radius * math.cos(a), radius * math.sin(a)))
    g.add_edges_from((i, (i + 1) % n) for i in range(n))
    return g


def two_clusters(
    n1: int,
    n2: int,
    radius: float,
    distance: float,
    *,
    rng: np.random.Generator,
    r: float = 1.0,
    require: str | None = None,
    max_tries: int = 1000,
) -> nx.Graph:
    """Two disc-shaped swarms whose centres are ``distance`` apart.

    Each cluster is resampled until it is connected on its own (like
    :func:`random_disc`); the two are then joined by every pair within range ``r``.
    Whether they end up joined depends on ``distance`` (and chance near
    ``distance ~ 2 * radius + r``); ``require`` resamples until the wanted outcome.

    Parameters
    ----------
    n1, n2
        Agents in cluster 0 (centred at ``(-distance/2, 0)``) and cluster 1 (centred at
        ``(distance/2, 0)``).
    radius
        Radius of both discs.
    distance
        Distance between the centres.
    rng
        Source of randomness.
    r
        Perception range.
    require
        ``None`` (accept either), ``"joined"`` (one component) or ``"split"`` (no
        link between the clusters).
    max_tries
        Draws per cluster, and draws of the pair when ``require`` is set.

    Returns
    -------
    networkx.Graph
        Nodes ``0..n1-1`` (cluster 0) then ``n1..n1+n2-1`` (cluster 1), node attribute
        ``cluster`` in {0, 1}; ``G.graph["joined"]`` tells whether it is connected.
    """
    n1 = check_count("n1", n1)
    n2 = check_count("n2", n2)
    radius = check_positive("radius", radius)
    distance = check_positive("distance", distance, allow_zero=True)
    r = check_positive("r", r)
    max_tries = check_count("max_tries", max_tries)
    if require not in (None, "joined", "split"):
        raise TopologyError(
            f"topology.require must be 'joined', 'split' or absent, got {require!r}",
            key="topology.require",
        )
    if require == "split" and distance <= r:
        raise TopologyError(
            f"two_clusters: require='split' is impossible with distance={distance} <= r={r}"
        )

    def cluster(n: int, cx: float) -> np.ndarray:
        for _ in range(max_tries):
            pts = _disc_points(n, radius, rng)
            if is_connected(geometric_graph(pts, r)):
                return pts + np.array([cx, 0.0])
        raise TopologyError(
            f"two_clusters: no connected placement of {n} agents in a disc of "
            f"radius={radius} after max_tries={max_tries} draws"
        )

    for _ in range(max_tries if require else 1):
        pts = np.vstack([cluster(n1, -distance / 2.0), cluster(n2, distance / 2.0)])
        g = geometric_graph(pts, r)
        joined = is_connected(g)
        if require is None or joined == (require == "joined"):
            break
    else:
        raise TopologyError(
            f"two_clusters: no {require} placement after max_tries={max_tries} draws; "
            f"change distance={distance}"
        )
    nx.set_node_attributes(g, {i: (0 if i < n1 else 1) for i in range(n1 + n2)}, "cluster")
    g.graph["joined"] = joined
    g.graph["name"] = f"two_clusters(n1={n1}, n2={n2}, radius={radius}, distance={distance})"
    return g
