"""Graph generators, always seeded from a caller-supplied numpy Generator."""

from __future__ import annotations

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

from wospp_des.errors import TopologyError

__all__ = ["geometric_graph", "random_disc"]


def geometric_graph(positions: np.ndarray, r: float = 1.0) -> nx.Graph:
    """Unit-disc graph on ``positions``: an edge between agents closer than ``r``.

    Uses a k-d tree, so the cost grows with the number of edges, not with N squared.
    Node ids are ``0..N-1``; each node has a ``pos`` attribute.
    """
    pts = np.asarray(positions, dtype=float)
    g = nx.Graph(range=float(r))
    g.add_nodes_from((i, {"pos": (float(x), float(y))}) for i, (x, y) in enumerate(pts))
    pairs = cKDTree(pts).query_pairs(r, output_type="ndarray")
    g.add_edges_from(map(tuple, pairs.tolist()))
    return g


def random_disc(
    n: int,
    radius: float,
    *,
    rng: np.random.Generator,
    r: float = 1.0,
    max_tries: int = 1000,
) -> nx.Graph:
    """The paper's swarm: ``n`` agents uniform in a disc of radius ``radius`` (units of r).

    Positions are resampled until the unit-disc graph is connected, as the paper does
    ("such that every agent is connected to at least one neighbor"; we ask for the
    stronger, usual condition that the whole swarm is one component).

    Raises
    ------
    TopologyError
        If ``n`` or ``radius`` is invalid, or no connected sample is found within
        ``max_tries`` draws (the disc is too large for that many agents).
    """
    if not isinstance(n, int | np.integer) or n < 1:
        raise TopologyError(f"topology.n must be a positive integer, got {n!r}")
    if not np.isfinite(radius) or radius <= 0:
        raise TopologyError(f"topology.radius must be a positive number, got {radius!r}")
    for _ in range(max_tries):
        rho = radius * np.sqrt(rng.random(n))
        theta = 2.0 * np.pi * rng.random(n)
        pts = np.column_stack([rho * np.cos(theta), rho * np.sin(theta)])
        g = geometric_graph(pts, r)
        if nx.is_connected(g):
            g.graph["name"] = f"random_disc(n={n}, radius={radius})"
            return g
    raise TopologyError(
        f"random_disc: no connected placement of n={n} agents in a disc of radius={radius} "
        f"after max_tries={max_tries} draws; use a smaller radius or more agents"
    )
