"""Compiled inner loops of the vector engine (numba, optional), the same numbers as numpy.

The costliest step of an instant is the fan-out of its broadcasts: every ping of every
sender, its keyed loss draw, and for each receiver that can hear (not active, not
refractory) its first ping. In numpy that is a dozen passes over arrays as long as the
pings; most pings reach receivers that cannot hear, and are built only to be dropped.
:func:`hear_direct` does it in one pass that keeps only the first ping of each
receiver that hears, with the SimPy engine's keyed draws (SplitMix64 on 64-bit
integers, as :mod:`wospp_des.engine.rng`), so results are identical bit for bit.

numba is an optional dependency (``pip install 'wospp-des[fast]'``): a well-kept
compiler of numeric Python, which does this loop better than numpy calls we could
chain. Without it (or with :data:`ENABLED` set false) the engine takes its numpy path;
tests run both and compare them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

try:  # optional: the numpy path runs without it
    import numba
except ImportError:  # pragma: no cover - exercised where numba is not installed
    numba = None  # type: ignore[assignment]

__all__ = ["ENABLED", "hear_direct", "join_slots"]

#: Whether the compiled loops are used (numba is importable); tests switch it off.
ENABLED = numba is not None

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_INV53 = 1.0 / (1 << 53)


def _fmix(z: Any) -> Any:
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def _hear_direct(
    indptr: np.ndarray,
    indices: np.ndarray,
    b: np.ndarray,
    busy: np.ndarray,
    t: int,
    first: np.ndarray,
    sender_state: np.ndarray,
    time_key: np.uint64,
    local: np.ndarray,
    edge_loss: np.ndarray,
    loss: float,
    lost_by: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Receivers that hear the broadcasts of ``b`` (sorted), in the order of their first
    ping, each one's first sender, and the numbers of pings sent and lost.

    ``first`` is a scratch array of -1 per agent (left so). Loss is drawn when
    ``sender_state`` is not empty: it holds, per agent, the keyed state after the loss
    key and the agent's index (``mix(key, sender)``), and the draw of a ping is
    ``uniform`` of that state, ``time_key`` and the receiver's index (``local[r]`` if
    ``local`` is not empty); the loss probability is ``edge_loss[e]`` if not empty,
    else ``loss``. ``lost_by`` (if not empty) counts lost pings per sender.
    """
    total = 0
    for s in b:
        total += indptr[s + 1] - indptr[s]
    # every ping writes at k (and keeps it only if it counts): branch-free, the receivers
    # that hear are unpredictable to the processor's branch predictor
    cap = min(total, busy.size) + 1
    hearers = np.empty(cap, dtype=np.int64)
    k = 0
    n_lost = 0
    draws = sender_state.size > 0
    per_edge = edge_loss.size > 0
    has_local = local.size > 0
    by_sender = lost_by.size > 0
    for s in b:
        if draws:
            zs = _fmix(sender_state[s] + _GOLDEN + time_key)
        for e in range(indptr[s], indptr[s + 1]):
            r = indices[e]
            keep = busy[r] <= t
            if draws:
                rr = local[r] if has_local else r
                u = (_fmix(zs + _GOLDEN + np.uint64(rr)) >> np.uint64(11)) * _INV53
                p = edge_loss[e] if per_edge else loss
                n_lost += u < p
                if by_sender:
                    lost_by[s] += u < p
                keep = keep & (u >= p)
            hear = keep & (first[r] < 0)
            hearers[k] = r
            first[r] = s if hear else first[r]
            k += hear
    senders = np.empty(k, dtype=np.int64)
    for i in range(k):
        senders[i] = first[hearers[i]]
        first[hearers[i]] = -1
    return hearers[:k], senders, total, n_lost


def _join_slots(
    rows: np.ndarray, seen: np.ndarray, agents: np.ndarray, wids: np.ndarray, t: int
) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`WaveTable._join <wospp_des.engine.vector.waves.WaveTable>` without overflow
    (``rows``: the ``(n, SLOTS)`` wave slots).

    For each agent (distinct) and its wave: a re-entry if one of its slots holds the
    wave already; otherwise the wave takes its first slot that is empty or dead
    (``seen < t``). Returns the re-entries and the agents whose slots all hold live
    waves (the caller moves one of those to its overflow set), as index masks.
    """
    m = agents.size
    again = np.zeros(m, dtype=np.bool_)
    full = np.zeros(m, dtype=np.bool_)
    slots = rows.shape[1]
    for j in range(m):
        a = agents[j]
        w = wids[j]
        for k in range(slots):
            if rows[a, k] == w:
                again[j] = True
                break
        if again[j]:
            continue
        col = -1
        for k in range(slots):
            if seen[rows[a, k]] < t:
                col = k
                break
        if col < 0:
            full[j] = True
        else:
            rows[a, col] = w
    return again, full


#: :func:`_hear_direct` and :func:`_join_slots` compiled (None without numba).
hear_direct: Any = None
join_slots: Any = None


def _jit(fn: Any, **options: Any) -> Any:
    """``fn`` compiled, cached on disk where numba can write its cache, else not."""
    try:
        return numba.njit(cache=True, **options)(fn)
    except (RuntimeError, OSError):  # no writable cache folder: compile in each process
        return numba.njit(cache=False, **options)(fn)


if numba is not None:
    _fmix = _jit(_fmix, inline="always")
    hear_direct = _jit(_hear_direct)
    join_slots = _jit(_join_slots)
