"""Pure geometry and metric functions for the directional primitives.

Used by ``localize_object``, ``swarm_center`` and ``periphery`` and usable on their
own (analysis, tests). Angles are radians, counter-clockwise from +x; errors are
reported in degrees by the primitives. Every function takes plain arrays and returns
plain numbers or arrays: no simulation state.

Ground truth of the periphery
-----------------------------
:func:`periphery_truth` offers two geometric criteria, both free of the mechanism
they judge:

``"hull"`` (default)
    an agent is on the periphery if its distance to the boundary of the convex hull
    of the swarm is below ``depth`` (the periphery primitive uses 1 r). Good for the
    paper's convex, disc-shaped swarms; it does not see concave bays.
``"empty_disc"``
    an agent is on the periphery if some disc of radius ``alpha`` whose boundary
    passes through the agent contains no other agent (the alpha-shape boundary
    criterion, computed without building the shape: 360 candidate centres around
    the agent). Sees concavities larger than ``alpha``; ``alpha`` -> infinity gives
    the convex-hull vertices.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from wospp_des.engine.mobility import Coords
from wospp_des.metrics import circular_mean

__all__ = [
    "angle_error",
    "bearings_to",
    "circular_mean",
    "distance_score",
    "empty_bins",
    "farthest_point_object",
    "hull_depth",
    "outer_mask",
    "periphery_truth",
    "precision_recall",
    "spearman",
]


def angle_error(estimate: np.ndarray | float, truth: np.ndarray | float) -> np.ndarray:
    """Absolute angular difference in [0, pi] (radians), elementwise; NaN stays NaN."""
    d = np.asarray(estimate, dtype=float) - np.asarray(truth, dtype=float)
    return np.abs(np.mod(d + math.pi, 2.0 * math.pi) - math.pi)


def bearings_to(x: np.ndarray, y: np.ndarray, tx: float, ty: float) -> np.ndarray:
    """Bearing (radians) from each point ``(x[i], y[i])`` to the target ``(tx, ty)``."""
    return np.arctan2(ty - np.asarray(y, dtype=float), tx - np.asarray(x, dtype=float))


def outer_mask(x: np.ndarray, y: np.ndarray, fraction: float = 0.5) -> np.ndarray:
    """Agents farther from the centroid than ``fraction`` times the largest distance.

    The centre estimate is only meaningful away from the centre (at the centre every
    direction is right); the swarm-centre metric uses ``fraction = 0.5``: agents
    outside the inner half of the swarm's radius.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.size == 0:
        return np.zeros(0, dtype=bool)
    d = np.hypot(x - x.mean(), y - y.mean())
    return d > fraction * d.max()


def farthest_point_object(x: Coords, y: Coords, offset: float) -> tuple[float, float]:
    """A point ``offset`` beyond the agent farthest from the centroid, on the ray out.

    The default object position of ``localize_object``: at the swarm's edge, sensed by
    the few agents within the sensing radius of it.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    cx, cy = float(x.mean()), float(y.mean())
    d = np.hypot(x - cx, y - cy)
    i = int(np.argmax(d))
    if d[i] == 0.0:
        return (cx + offset, cy)
    ux, uy = (x[i] - cx) / d[i], (y[i] - cy) / d[i]
    return (float(x[i] + offset * ux), float(y[i] + offset * uy))


def empty_bins(counts: np.ndarray) -> np.ndarray:
    """Per row of bin counts (shape ``(n, k)``): True if at least one bin is empty."""
    c = np.asarray(counts)
    return (c == 0).any(axis=-1)


def distance_score(counts: np.ndarray) -> np.ndarray:
    """The paper's "two halves" estimate of distance from the centre, per row.

    The ``k`` (even) directional bins are merged into two halves of ``k/2`` adjacent
    bins; the split is the one that makes the halves most unequal. The score is
    ``1 - min_half / max_half``: 0 when pings come equally from both sides (the
    centre), 1 when one half is empty (the edge). NaN for rows with no pings.

    Parameters
    ----------
    counts
        Array of shape ``(n, k)`` of ping counts per bin (a single row ``(k,)`` is
        treated as ``(1, k)``).

    Returns
    -------
    numpy.ndarray
        Shape ``(n,)``.
    """
    c = np.atleast_2d(np.asarray(counts, dtype=float))
    k = c.shape[1]
    if k < 2 or k % 2:
        raise ValueError(f"distance_score needs an even number of bins >= 2, got {k}")
    h = k // 2
    total = c.sum(axis=1)
    # One half per split position s: bins s..s+h-1; the other half is the rest.
    halves = np.stack([np.roll(c, -s, axis=1)[:, :h].sum(axis=1) for s in range(h)], axis=1)
    lo = np.minimum(halves, total[:, None] - halves)
    hi = np.maximum(halves, total[:, None] - halves)
    score = np.full(len(c), np.nan)
    ok = total > 0  # then hi >= total / 2 > 0 for every split
    score[ok] = 1.0 - (lo[ok] / hi[ok]).min(axis=1)
    return score


def hull_depth(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Distance of each point to the boundary of the convex hull of all points.

    Degenerate sets (fewer than three points, or collinear) give depth 0 everywhere.
    """
    pts = np.column_stack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)])
    if len(pts) < 3:
        return np.zeros(len(pts))
    try:
        hull = ConvexHull(pts)
    except QhullError:
        return np.zeros(len(pts))
    # hull.equations rows: (a, b, c) with a*x + b*y + c <= 0 inside, (a, b) unit.
    eq = hull.equations
    signed = pts @ eq[:, :2].T + eq[:, 2]
    return np.maximum(0.0, -signed.max(axis=1))


def _empty_disc(pts: np.ndarray, alpha: float, n_dirs: int = 360) -> np.ndarray:
    n = len(pts)
    if n <= 1:
        return np.ones(n, dtype=bool)
    tree = cKDTree(pts)
    theta = np.linspace(0.0, 2.0 * math.pi, n_dirs, endpoint=False)
    dirs = np.column_stack([np.cos(theta), np.sin(theta)])
    out = np.zeros(n, dtype=bool)
    for i in range(n):
        centres = pts[i] + alpha * dirs
        # Nearest other agent to each candidate centre; the agent itself is at alpha.
        d, _ = tree.query(centres, k=2)
        nearest_other = np.where(np.isclose(d[:, 0], alpha), d[:, 1], d[:, 0])
        out[i] = bool((nearest_other >= alpha * (1.0 - 1e-9)).any())
    return out


def periphery_truth(
    x: np.ndarray,
    y: np.ndarray,
    method: str = "hull",
    depth: float = 0.5,
    alpha: float = 1.0,
) -> np.ndarray:
    """Geometric ground truth of "on the periphery" (see the module docstring).

    Parameters
    ----------
    x, y
        Agent positions (alive agents only).
    method
        ``"hull"`` or ``"empty_disc"``.
    depth
        ``"hull"``: agents closer than this to the hull boundary are peripheral.
    alpha
        ``"empty_disc"``: radius of the empty disc.
    """
    if method == "hull":
        return hull_depth(x, y) < depth
    if method == "empty_disc":
        pts = np.column_stack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)])
        return _empty_disc(pts, alpha)
    raise ValueError(f"periphery truth method must be 'hull' or 'empty_disc', got {method!r}")


def precision_recall(predicted: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """Precision and recall of boolean ``predicted`` against boolean ``truth``.

    Precision is NaN when nothing is predicted, recall NaN when nothing is true.
    """
    p = np.asarray(predicted, dtype=bool)
    t = np.asarray(truth, dtype=bool)
    tp = int((p & t).sum())
    n_pred = int(p.sum())
    n_true = int(t.sum())
    precision = tp / n_pred if n_pred else math.nan
    recall = tp / n_true if n_true else math.nan
    return precision, recall


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman rank correlation of ``a`` and ``b`` (pairs with a NaN are dropped).

    :func:`scipy.stats.spearmanr` (ties get their average rank). NaN if fewer than three
    pairs remain or either side is constant.
    """
    from scipy.stats import spearmanr

    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ok = ~(np.isnan(a) | np.isnan(b))
    a, b = a[ok], b[ok]
    if len(a) < 3 or np.all(a == a[0]) or np.all(b == b[0]):
        return math.nan
    # SciPy reads its coefficient below the diagonal of the correlation matrix; with the
    # arguments swapped it divides by the two spreads in the order of the hand-written
    # version this replaced, so the shipped results keep their last bits.
    return float(spearmanr(b, a).statistic)
