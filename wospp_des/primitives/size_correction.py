"""Bias corrections for the swarm-size estimate (paper section 5.5, figures 8 and 9).

Algorithm 6 counts the waves an agent relays per own cycle. Waves that collide are
missed (two initiations close in time merge into one wave; an agent that is active or
refractory hears nothing), so the count undercounts: N_est ≈ 31 for N = 50 on the
figure-8 swarm, ≈ 7 for N = 100 at tp_max = 100. The functions here turn what one agent
observes into an estimate of N that does not have this bias. They use only what an
agent knows: its own activation times (relays and initiations), its own cycle lengths
and the parameters ``t_ref``, ``t_activate`` (and, for the model rate, ``tp_max``) --
never the true N.

The quiet-gap estimator (:func:`residual_hazard`, :func:`quiet_size`)
    After a wave has passed an agent it is busy for ``t_activate + t_ref`` steps, and
    initiations that were deferred meanwhile follow within a few hops. Once the agent
    has heard nothing for a *quiet threshold* ``g0 = t_activate + t_ref + margin``
    steps, the time to the next wave it hears is the time to the next initiation
    anywhere in the swarm (plus a hop delay): collisions only merge later initiations
    into the first one, they do not delay it. Every agent's timer is a stationary
    renewal process of uniform ``1..tp_max`` intervals, so the chance that none of the
    ``N`` timers expires in the next ``j`` steps is ``q(j)**N`` with
    ``q(j) = (L - j)(L - j + 1) / (L (L + 1))``, ``L = tp_max - g0``; for small ``j``
    the swarm starts waves at rate ``2 N / tp_max``. The excess ``e = g - g0`` of the
    agent's quiet gaps ``g > g0`` then gives the maximum-likelihood estimate
    ``N̂ = (number of quiet gaps) / Σ H(e - 1/2)`` with ``H = -log q``
    (:func:`residual_hazard`; the half step is the continuity correction of whole-step
    gaps), plus 1/2 for the initiator of the last wave, whose timer is fresh and
    expires at half the rate of the others. The agent needs two running sums, and knows its
    own standard error, about ``N̂ / sqrt(number of quiet gaps)`` (:func:`quiet_size_se`).
    When waves come faster than the busy period (``2 N (t_activate + t_ref) / tp_max ≳ 3``) quiet
    gaps become rare and the estimator abstains (NaN): the counts then saturate near one
    wave per ``t_activate + t_ref + 1`` steps and carry almost no information about N.

The memoryless limit (:func:`quiet_rate`)
    For timers of unknown law, the excess of the quiet gaps is about geometric with the
    swarm's initiation rate ``λ``; ``N ≈ λ T`` with ``T`` the agent's mean cycle. This
    overestimates N when ``tp_max`` is not large against ``g0 + 1/λ`` (timers near the
    end of their range expire sooner than a constant rate says).

The dead-time estimator (:func:`dead_time_rate`, :func:`dead_time_size`)
    The textbook model of a counter that is blind for ``τ`` after every event: it sees
    ``μ = λ / (1 + λ τ)``, so ``λ = μ / (1 - μ τ)``. Here ``μ`` is the rate of waves the
    agent takes part in (its counts plus its own initiations per unit time). It needs a
    calibrated ``τ`` and diverges as ``μ τ → 1``; it is kept for comparison.

What is held out and what is not
    The quiet margin (the one calibrated number, :data:`DEFAULT_MARGIN`) was chosen on
    the figure-9 grid (R_s = 1 r, t_ref = 5, t_activate = 1, no loss), on the cells
    whose row + column index is even, and checked on the odd cells. The two halves are
    interleaved like a chessboard on one grid, so that check is an *interpolation*: it
    says nothing about another ``t_ref``, radius or loss. Off the grid
    (``tests/primitives/test_correction_heldout.py``; deviation of the agents' mean
    from N, mean ± sd over 20 seeds): t_ref = 10 at R_s = 1 r, -1.4 ± 10.2 %; loss 0.2
    at R_s = 1 r, -2.4 ± 4.2 %; R_s = 2 r, +8.6 ± 5.2 % (the margin is short for a
    wider swarm); t_ref = 10, R_s = 2 r, loss 0.1, +21.6 ± 10.5 %; the figure-8 swarm
    (N = 50, R_s = 3.34 r) is unbiased without loss (-1.7 ± 6.1 %) but fails under
    loss: -14 % at 0.1, -30 % at 0.2, -45 ± 15 % at 0.3. Probably lost pings cut waves short,
    so a sparse swarm's agents hear fewer waves and their "quiet" gaps are not quiet.

All functions are pure and vectorised over NumPy arrays (one entry per agent, say).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

__all__ = [
    "DEFAULT_MARGIN",
    "DEFAULT_MIN_QUIET",
    "dead_time_rate",
    "dead_time_size",
    "model_initiation_rate",
    "quiet_rate",
    "quiet_size",
    "quiet_size_se",
    "quiet_threshold",
    "residual_hazard",
    "residual_hazard_one",
]

#: Steps beyond the busy period ``t_activate + t_ref`` after which a gap counts as quiet
#: (calibrated on the figure-9 grid, R_s = 1 r; a wider swarm needs a wider margin,
#: about twice its hop diameter).
DEFAULT_MARGIN: float = 4.0
#: Fewest quiet gaps an agent needs before it gives a corrected estimate: the estimate's
#: relative standard error is about ``1 / sqrt(count)``, so 100 means about 10 %.
DEFAULT_MIN_QUIET: int = 100

ArrayLike = npt.ArrayLike
FloatArray = npt.NDArray[np.float64]


def model_initiation_rate(n: ArrayLike, tp_max: ArrayLike) -> FloatArray:
    """Swarm-wide rate of wave initiations of the model, ``2 N / (tp_max + 1)``.

    Each agent draws its timer uniformly from ``1..tp_max`` (mean ``(tp_max + 1) / 2``)
    and redraws it when it initiates, so with no deferred expiries ``N`` agents start
    waves at this rate (per step). For simulations and tests; agents do not know ``N``.

    Parameters
    ----------
    n
        Swarm size(s).
    tp_max
        Timer maximum(s), steps.

    Returns
    -------
    numpy.ndarray
        Initiations per step.
    """
    return 2.0 * np.asarray(n, dtype=float) / (np.asarray(tp_max, dtype=float) + 1.0)


def quiet_threshold(t_ref: float, t_activate: float = 1.0, margin: float = DEFAULT_MARGIN) -> float:
    """The gap after which an agent's wait for the next wave is memoryless.

    Parameters
    ----------
    t_ref
        Refractory length, steps.
    t_activate
        Steps from becoming active to broadcasting.
    margin
        Extra steps for initiations deferred during the busy period, which follow it
        within about twice the swarm's hop diameter.

    Returns
    -------
    float
        ``t_activate + t_ref + margin`` (steps).

    Raises
    ------
    ValueError
        If a parameter is negative or ``t_activate`` is not positive.
    """
    if t_ref < 0 or margin < 0 or t_activate <= 0:
        raise ValueError(
            f"need t_ref >= 0, t_activate > 0, margin >= 0; got {t_ref}, {t_activate}, {margin}"
        )
    return float(t_activate + t_ref + margin)


def quiet_rate(
    excess_sum: ArrayLike,
    count: ArrayLike,
    *,
    discrete: bool = True,
    min_quiet: int = DEFAULT_MIN_QUIET,
) -> FloatArray:
    """Maximum-likelihood wave-initiation rate from an agent's quiet gaps.

    Parameters
    ----------
    excess_sum
        Sum over the agent's quiet gaps ``g > g0`` of ``g - g0`` (steps).
    count
        Number of quiet gaps.
    discrete
        Integer times (delay 0, integer ``t_ref``, ``t_activate`` and ``g0``): the
        excess is geometric on ``1, 2, ...`` with ``p = 1 - exp(-λ)``, so
        ``λ̂ = -log(1 - count / excess_sum)``. Otherwise exponential:
        ``λ̂ = count / excess_sum``.
    min_quiet
        Fewer quiet gaps than this give NaN (no estimate).

    Returns
    -------
    numpy.ndarray
        Initiations per step; NaN where there are too few quiet gaps or where every
        excess is one step (discrete: the rate is not identifiable, the swarm is
        saturated).
    """
    s = np.asarray(excess_sum, dtype=float)
    k = np.asarray(count, dtype=float)
    s, k = np.broadcast_arrays(s, k)
    rate = np.full(s.shape, np.nan)
    ok = (k >= max(min_quiet, 1)) & (s > 0)
    if discrete:
        p = np.divide(k, s, out=np.ones_like(s), where=ok)
        ok &= p < 1.0
        rate[ok] = -np.log1p(-p[ok])
    else:
        rate[ok] = k[ok] / s[ok]
    return rate


def residual_hazard(
    excess: ArrayLike, tp_max: float, threshold: float, *, discrete: bool = True
) -> FloatArray:
    """Cumulative hazard, per agent, of the wait beyond the quiet threshold.

    ``H(x) = -log q(x)`` with ``q(x) = (L - x)(L - x + 1) / (L (L + 1))`` and
    ``L = tp_max - threshold``: the log-probability that one agent's timer (uniform
    ``1..tp_max`` intervals, observed at a random time, already quiet for ``threshold``
    steps) does not expire within ``x`` more steps. ``H(x) ≈ 2 x / tp_max`` for small
    ``x``. ``x`` is the excess less half a step when ``discrete``; it is clipped to
    ``L - 1`` so that every gap has a finite hazard.

    Parameters
    ----------
    excess
        Quiet-gap excesses ``g - threshold`` (steps, > 0).
    tp_max
        Timer maximum (steps).
    threshold
        The quiet threshold (:func:`quiet_threshold`), below ``tp_max - 1``.
    discrete
        Whole-step gaps (apply the half-step continuity correction).

    Returns
    -------
    numpy.ndarray
        ``H`` per excess.

    Raises
    ------
    ValueError
        If ``threshold >= tp_max - 1``.
    """
    span = float(tp_max) - float(threshold)
    if span <= 1.0:
        raise ValueError(f"quiet threshold {threshold} leaves no room below tp_max {tp_max}")
    x = np.asarray(excess, dtype=float) - (0.5 if discrete else 0.0)
    x = np.clip(x, 0.0, span - 1.0)
    return -(np.log((span - x) / span) + np.log((span - x + 1.0) / (span + 1.0)))


def residual_hazard_one(excess: float, span: float, discrete: bool = True) -> float:
    """:func:`residual_hazard` of one excess, without NumPy (the per-relay hot path).

    Parameters
    ----------
    excess
        One quiet-gap excess (steps, > 0).
    span
        ``tp_max - threshold`` (> 1).
    discrete
        Apply the half-step continuity correction.

    Returns
    -------
    float
        ``H`` of that excess.
    """
    x = excess - 0.5 if discrete else excess
    x = min(max(x, 0.0), span - 1.0)
    return -(math.log((span - x) / span) + math.log((span - x + 1.0) / (span + 1.0)))


def quiet_size(
    count: ArrayLike, hazard_sum: ArrayLike, *, min_quiet: int = DEFAULT_MIN_QUIET
) -> FloatArray:
    """Corrected size estimate from an agent's quiet gaps.

    ``N̂ = count / hazard_sum + 1/2`` (see the module docstring): the maximum-likelihood
    number of timers that kept the agent waiting, plus half for the fresh timer of the
    last wave's initiator.

    Parameters
    ----------
    count
        Number of the agent's quiet gaps.
    hazard_sum
        Sum of :func:`residual_hazard` over them.
    min_quiet
        Fewer quiet gaps than this give NaN (no estimate).

    Returns
    -------
    numpy.ndarray
        The estimate of N per entry; NaN where the agent abstains.

    Examples
    --------
    40 quiet gaps that waited on average 25 steps beyond the threshold, with
    ``tp_max = 500`` and a threshold of 10 steps:

    >>> h = residual_hazard(np.full(40, 25.0), tp_max=500, threshold=10).sum()
    >>> float(quiet_size(40, h).round(2))
    10.36
    """
    k = np.asarray(count, dtype=float)
    h = np.asarray(hazard_sum, dtype=float)
    k, h = np.broadcast_arrays(k, h)
    out = np.full(k.shape, np.nan)
    ok = (k >= max(min_quiet, 1)) & (h > 0)
    out[ok] = k[ok] / h[ok] + 0.5
    return out


def quiet_size_se(count: ArrayLike, hazard_sum: ArrayLike) -> FloatArray:
    """Asymptotic standard error of :func:`quiet_size` (without its abstention rule).

    The quiet gaps are independent draws whose likelihood is that of an exponential
    sample of rate ``N`` on the hazard scale, so the estimate's standard error is
    ``(count / hazard_sum) / sqrt(count)``: an agent knows how far to trust itself.
    Quiet spells are shared by the whole swarm, so agents' errors are correlated and
    averaging over agents does not shrink it.

    Parameters
    ----------
    count
        Number of quiet gaps.
    hazard_sum
        Sum of :func:`residual_hazard` over them.

    Returns
    -------
    numpy.ndarray
        The standard error (agents); NaN without quiet gaps.
    """
    k = np.asarray(count, dtype=float)
    h = np.asarray(hazard_sum, dtype=float)
    k, h = np.broadcast_arrays(k, h)
    out = np.full(k.shape, np.nan)
    ok = (k > 0) & (h > 0)
    out[ok] = k[ok] / h[ok] / np.sqrt(k[ok])
    return out


def dead_time_rate(mu: ArrayLike, tau: float) -> FloatArray:
    """True event rate of a non-paralysable counter with dead time ``tau``.

    Parameters
    ----------
    mu
        Observed rate (events per step).
    tau
        Dead time after each observed event (steps, >= 0).

    Returns
    -------
    numpy.ndarray
        ``mu / (1 - mu tau)``; NaN where ``mu tau >= 1`` (saturated).

    Raises
    ------
    ValueError
        If ``tau`` is negative.
    """
    if tau < 0:
        raise ValueError(f"tau must be >= 0, got {tau}")
    m = np.asarray(mu, dtype=float)
    denominator = 1.0 - m * tau
    return np.divide(m, denominator, out=np.full(m.shape, np.nan), where=denominator > 0)


def dead_time_size(n_est: ArrayLike, mean_cycle: ArrayLike, tau: float) -> FloatArray:
    """Dead-time corrected size estimate from an agent's count and cycle length.

    The agent takes part in ``n_est + 1`` waves per cycle (the ones it counted and its
    own), so it observes ``μ = (n_est + 1) / T̄``; the estimate is
    ``dead_time_rate(μ, tau) · T̄``.

    Parameters
    ----------
    n_est
        The agent's Algorithm-6 estimate (mean count per cycle).
    mean_cycle
        The agent's mean cycle length (steps).
    tau
        Dead time (steps), calibrated.

    Returns
    -------
    numpy.ndarray
        The estimate of N; NaN where saturated.
    """
    cycle = np.asarray(mean_cycle, dtype=float)
    mu = (np.asarray(n_est, dtype=float) + 1.0) / cycle
    return dead_time_rate(mu, tau) * cycle
