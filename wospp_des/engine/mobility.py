"""Moving agents: a channel whose connectivity follows positions, and swarm geometry.

:class:`MobileChannel` is the channel of locomotion primitives (aggregation, following
a leader, gas expansion). It delivers pings with the same code as the static
:class:`~wospp_des.engine.channel.Channel`; only the answer to "who hears this broadcast"
differs: the agents within the perception range of the sender *at broadcast time*,
found in a uniform grid hash (:class:`SpatialHash`, cell size = range) that a move
updates in O(1). No graph is rebuilt per ping.

Units: distances in units of the perception range ``r``, read from the graph's
``graph["range"]`` (1.0 if absent). A primitive may shrink or widen the range it
perceives (:meth:`MobileChannel.set_range`; gas expansion does so).

What carries over from the static channel: the global ``p_loss``, the delay (constant
or random, keyed per ``(sender, receiver, broadcast time)``), angular noise and sector
quantisation of the bearing, the trace. What does not: per-edge ``p_loss`` and ``delay``
attributes. Links of moving agents come and go, so edge attributes of the initial
graph are ignored.

A ping's bearing is computed from the sender's position at broadcast time and the
receiver's position when the ping arrives (with ``delay = 0`` the same instant).
Collisions between agents are ignored, as in the paper: agents are points.

The module also holds the pure geometry metrics the locomotion primitives report:
:func:`centroid`, :func:`r_rms`, :func:`hull_area`, :func:`disc_components` and
:func:`nearest_neighbour_mean`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import networkx as nx
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError, cKDTree

from wospp_des.engine import rng as keyed
from wospp_des.engine.channel import Channel, ChannelSpec
from wospp_des.errors import ConfigError
from wospp_des.metrics import circular_mean

__all__ = [
    "MobileChannel",
    "Space",
    "SpatialHash",
    "centroid",
    "disc_components",
    "hull_area",
    "mean_bearing",
    "nearest_neighbour_mean",
    "r_rms",
]


class SpatialHash:
    """A uniform grid over shared position lists: cell -> set of agents.

    Parameters
    ----------
    x, y
        The position lists (shared, not copied; the owner updates them).
    cell
        Queries of radius up to ``cell`` look at the 3 x 3 cells around the query
        point. The cells' side is a hair larger (by a factor ``1 + 1e-9``): two points
        exactly ``cell`` apart, one on a cell boundary, would otherwise fall in cells two
        apart and miss each other (``floor(0.3 / 0.3) - floor(-1e-99 / 0.3) == 2``).
    """

    __slots__ = ("cell", "cells", "of", "x", "y")

    def __init__(self, x: list[float], y: list[float], cell: float) -> None:
        if not (cell > 0 and math.isfinite(cell)):
            raise ConfigError(f"perception range must be a finite number > 0, got {cell!r}")
        self.x = x
        self.y = y
        self.cell = float(cell) * (1.0 + 1e-9)
        self.cells: dict[tuple[int, int], set[int]] = {}
        self.of: list[tuple[int, int]] = []
        for i in range(len(x)):
            key = self._key(x[i], y[i])
            self.of.append(key)
            self.cells.setdefault(key, set()).add(i)

    def _key(self, x: float, y: float) -> tuple[int, int]:
        c = self.cell
        return (math.floor(x / c), math.floor(y / c))

    def moved(self, i: int) -> None:
        """Agent ``i``'s position changed (already written to the lists): re-file it."""
        key = self._key(self.x[i], self.y[i])
        old = self.of[i]
        if key != old:
            cells = self.cells
            members = cells[old]
            members.discard(i)
            if not members:
                del cells[old]
            cells.setdefault(key, set()).add(i)
            self.of[i] = key

    def within(self, i: int, r: float) -> list[int]:
        """Agents other than ``i`` at distance ``<= r`` from ``i`` (``r <= cell``), sorted."""
        x = self.x
        y = self.y
        xi = x[i]
        yi = y[i]
        cx, cy = self.of[i]
        r2 = r * r
        out: list[int] = []
        cells = self.cells
        for gx in (cx - 1, cx, cx + 1):
            for gy in (cy - 1, cy, cy + 1):
                members = cells.get((gx, gy))
                if members:
                    out += [
                        j for j in members if (dx := x[j] - xi) * dx + (dy := y[j] - yi) * dy <= r2
                    ]
        out.remove(i)
        out.sort()
        return out


class Space:
    """Agent positions plus the grid hashes built over them (one per cell size).

    Several channels may share one space (the layers of an interleaved composition
    move the same physical agents); each asks for the hash of its own range.

    Parameters
    ----------
    x, y
        Initial positions; the lists are kept and updated in place.
    """

    __slots__ = ("hashes", "x", "y")

    def __init__(self, x: list[float], y: list[float]) -> None:
        self.x = x
        self.y = y
        self.hashes: dict[float, SpatialHash] = {}

    def hash_for(self, cell: float) -> SpatialHash:
        """The grid hash with cell side ``cell`` (built on first use)."""
        h = self.hashes.get(cell)
        if h is None:
            h = self.hashes[cell] = SpatialHash(self.x, self.y, cell)
        return h

    def move(self, i: int, x: float, y: float) -> None:
        """Put agent ``i`` at ``(x, y)``; O(1) per hash."""
        self.x[i] = x
        self.y[i] = y
        for h in self.hashes.values():
            h.moved(i)


class MobileChannel(Channel):
    """A channel over moving agents: neighbours are the agents within range now.

    Same constructor as :class:`~wospp_des.engine.channel.Channel`; the graph supplies the
    agents, their initial ``pos`` and the range ``graph.graph["range"]`` (default 1.0).
    Its edges are not used after construction.

    Parameters
    ----------
    graph
        Graph with a ``pos`` for every node.
    spec
        Loss, delay and direction sensing; global values only (see the module notes).
    keys
        The run's keyed random streams.
    kernel
        The kernel whose instants receive deliveries.
    busy_until
        Shared list: the time until which each agent is certainly deaf.
    recorder
        Trace recorder or ``None``.

    Raises
    ------
    ConfigError
        If some node has no position.
    """

    # Positions always exist here (the graph must give every node a ``pos``).
    x: list[float]
    y: list[float]

    #: Neighbours follow positions: :meth:`targets` answers, not the graph's edges.
    static_targets = False

    def __init__(
        self,
        graph: nx.Graph,
        spec: ChannelSpec,
        keys: keyed.Keys,
        kernel: Any,
        busy_until: list[float],
        recorder: Any = None,
    ) -> None:
        super().__init__(graph, spec, keys, kernel, busy_until, recorder)
        if not self.has_positions:
            raise ConfigError("moving agents need a position ('pos') on every node of the topology")
        base = graph.graph.get("range", 1.0)
        if not isinstance(base, int | float) or isinstance(base, bool) or not base > 0:
            raise ConfigError(f"topology range must be a number > 0, got {base!r}")
        #: The perception range the topology was built with (the unit ``r``).
        self.base_range = float(base)
        self.range = self.base_range
        # Per-edge values do not exist for moving agents: global loss and delay only.
        self._ploss = None
        self._delay = None
        self._fast = spec.p_loss == 0.0 and self._dist is None and self._ge is None
        self.space = Space(self.x, self.y)
        self._hash = self.space.hash_for(self.range)

    def set_range(self, r: float) -> None:
        """Perceive pings up to distance ``r`` from now on (e.g. gas expansion's reduced range)."""
        if (
            isinstance(r, bool)
            or not isinstance(r, int | float)
            or not (r > 0 and math.isfinite(r))
        ):
            raise ConfigError(f"perception_range must be a finite number > 0, got {r!r}")
        self.range = float(r)
        self._hash = self.space.hash_for(self.range)

    def share_space(self, other: MobileChannel) -> None:
        """Use ``other``'s positions from now on (both channels see the same agents move)."""
        self.space = other.space
        self.x = other.space.x
        self.y = other.space.y
        self._hash = self.space.hash_for(self.range)

    def targets(self, sender: int) -> list[int]:
        """Agents within range of ``sender`` at its current position, sorted by index."""
        return self._hash.within(sender, self.range)

    def neighbours(self, agent: int, r: float | None = None) -> list[int]:
        """Agents within ``r`` (default: the current range, at most it) of ``agent``."""
        if r is None or r == self.range:
            return self._hash.within(agent, self.range)
        return self.space.hash_for(float(r)).within(agent, float(r))

    def move(self, agent: int, x: float, y: float) -> None:
        """Put ``agent`` at ``(x, y)``; O(1)."""
        self.space.move(agent, x, y)


# -- code-block helper ------------------------------------------------------------------
def mean_bearing(bearings: Sequence[float | None]) -> float | None:
    """Direction of the mean of unit vectors along ``bearings`` (radians).

    ``None`` when there is no bearing or the vectors cancel (resultant length below
    1e-9), so the caller does not move.
    """
    mean = circular_mean(b for b in bearings if b is not None)
    return None if math.isnan(mean) else mean


# -- geometry metrics -------------------------------------------------------------------
#: Coordinates accepted by the geometry metrics: a list of floats or a 1-D array.
Coords = Sequence[float] | np.ndarray


def _points(x: Coords, y: Coords) -> np.ndarray:
    return np.column_stack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)])


def centroid(x: Coords, y: Coords) -> tuple[float, float]:
    """Mean position of the points ``(x[i], y[i])``; NaN for no points."""
    if len(x) == 0:
        return (math.nan, math.nan)
    return (float(np.mean(x)), float(np.mean(y)))


def r_rms(x: Coords, y: Coords) -> float:
    """Root-mean-square distance of the points to their centroid (the paper's R_rms)."""
    pts = _points(x, y)
    if len(pts) == 0:
        return math.nan
    d = pts - pts.mean(axis=0)
    return float(math.sqrt(float(np.mean(np.sum(d * d, axis=1)))))


def hull_area(x: Coords, y: Coords) -> float:
    """Area of the convex hull of the points; 0 for fewer than 3 or collinear points."""
    pts = _points(x, y)
    if len(np.unique(pts, axis=0)) < 3:
        return 0.0
    try:
        return float(ConvexHull(pts).volume)  # in 2-D, "volume" is the area
    except QhullError:
        return 0.0


def disc_components(x: Coords, y: Coords, r: float) -> np.ndarray:
    """Component label of each point in the unit-disc graph at range ``r``.

    Points at distance ``<= r`` are linked. Labels are integers ``0..k-1``; the number
    of components is ``labels.max() + 1`` (0 for no points).
    """
    pts = _points(x, y)
    n = len(pts)
    if n == 0:
        return np.zeros(0, dtype=int)
    pairs = cKDTree(pts).query_pairs(r, output_type="ndarray")
    adj = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(adj, directed=False)
    return labels


def nearest_neighbour_mean(x: Coords, y: Coords) -> float:
    """Mean distance from each point to its nearest other point; NaN for < 2 points."""
    pts = _points(x, y)
    if len(pts) < 2:
        return math.nan
    d, _ = cKDTree(pts).query(pts, k=2)
    return float(np.mean(d[:, 1]))
