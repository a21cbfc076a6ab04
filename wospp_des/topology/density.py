"""How many agents a random placement leaves isolated: is a connected one to be had?

A placement of ``n`` agents uniform in a disc of radius ``R`` with range ``r`` leaves an
agent at distance ``rho`` from the centre isolated with probability
``(1 - A(rho) / (pi R^2)) ** (n - 1)``, where ``A(rho)`` is the area of its range disc
inside the swarm's disc (the lens of two circles near the rim). The expected number of
isolated agents is ``n`` times its mean over ``rho`` (density ``2 rho / R^2``): about
``n exp(-mean degree)`` in the interior, more near the rim, where agents have fewer
neighbours. A connected placement has no isolated agent, so when that number is large
(the chance of none is about ``exp(-expected)``) redrawing placements is hopeless.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["expected_isolated_disc", "hopeless"]

#: Points of the quadrature over ``rho**2 / R**2`` (uniform for a uniform placement).
_POINTS = 20_000


def _covered(rho: np.ndarray, radius: float, r: float) -> np.ndarray:
    """Area of the disc of radius ``r`` at distance ``rho`` from the centre, inside the disc."""
    inside = rho + r <= radius
    within = rho + radius <= r
    area = np.where(inside, math.pi * r * r, math.pi * radius * radius)
    lens = ~(inside | within)
    p = rho[lens]
    a1 = np.clip((p * p + r * r - radius * radius) / (2.0 * p * r), -1.0, 1.0)
    a2 = np.clip((p * p + radius * radius - r * r) / (2.0 * p * radius), -1.0, 1.0)
    k = (-p + r + radius) * (p + r - radius) * (p - r + radius) * (p + r + radius)
    area[lens] = (
        r * r * np.arccos(a1) + radius * radius * np.arccos(a2) - 0.5 * np.sqrt(np.maximum(k, 0))
    )
    return area


def expected_isolated_disc(n: int, radius: float, r: float) -> float:
    """Expected number of agents without a neighbour in a uniform placement in a disc.

    Parameters
    ----------
    n
        Number of agents.
    radius
        Radius of the disc.
    r
        Range of a link (the unit-disc model).

    Returns
    -------
    float
        ``n`` times the mean probability that an agent has no other agent within ``r``.
    """
    if n < 2:
        return float(n)
    u = (np.arange(_POINTS) + 0.5) / _POINTS
    rho = radius * np.sqrt(u)
    share = _covered(rho, radius, r) / (math.pi * radius * radius)
    with np.errstate(divide="ignore"):  # share 1 (a range over the whole disc): log 0
        alone = np.exp((n - 1) * np.log1p(-np.minimum(share, 1.0)))
    return float(n * alone.mean())


def hopeless(expected: float, tries: int) -> bool:
    """Whether ``tries`` placements are very unlikely to give one with no isolated agent.

    A placement has no isolated agent with a chance of about ``exp(-expected)`` (isolated
    agents are rare and nearly independent); ``tries`` draws then succeed with a chance
    below 5% once ``expected > ln(tries) + 3``. Only large numbers (at least 10) count:
    below that the estimate is not sharp enough to refuse a placement on.
    """
    return expected >= 10.0 and expected > math.log(max(tries, 1)) + 3.0
