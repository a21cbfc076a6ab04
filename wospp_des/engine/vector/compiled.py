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

__all__ = [
    "BIT_ROWS",
    "ENABLED",
    "bit_rows",
    "hear_direct",
    "join_slots",
    "mean_std",
    "timers_set",
    "timers_take",
]

#: Whether the compiled loops are used (numba is importable); tests switch it off.
ENABLED = numba is not None

#: How :func:`hear_direct` uses bit rows: 0 where they cost less, 1 always, -1 never
#: (tests force each path).
BIT_ROWS = 0

#: Largest run whose agents get bit rows (16 words a row).
BIT_ROWS_MAX_AGENTS = 1024

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_INV53 = 1.0 / (1 << 53)
# the lowest set bit of a word, times a de Bruijn sequence, indexes its position here
_DEBRUIJN = np.uint64(0x03F79D71B4CB0A89)
_CTZ = np.zeros(64, dtype=np.int64)
_CTZ[[(((1 << k) * 0x03F79D71B4CB0A89) % 2**64) >> 58 for k in range(64)]] = np.arange(64)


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
    bits: np.ndarray,
    row_at: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    free: np.ndarray,
    mode: int,
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Receivers that hear the broadcasts of ``b`` (sorted), in the order of their first
    ping, each one's first sender, and the numbers of pings sent and lost.

    ``first`` is a scratch array of -1 per agent (left so). Loss is drawn when
    ``sender_state`` is not empty: it holds, per agent, the keyed state after the loss
    key and the agent's index (``mix(key, sender)``), and the draw of a ping is
    ``uniform`` of that state, ``time_key`` and the receiver's index (``local[r]`` if
    ``local`` is not empty); the loss probability is ``edge_loss[e]`` if not empty,
    else ``loss``. ``lost_by`` (if not empty) counts lost pings per sender.

    Without loss, and with bit rows (``bits`` not empty, from :func:`bit_rows`; agent
    ``a``'s run is ``lo[a]..hi[a]-1``, ``free`` a scratch of the longest row's words),
    the senders of a run whose pings outnumber its agents plus two words per sender are
    fanned out by words of 64 receivers (``mode`` 1: always, -1: never, 0: by that count).
    """
    total = 0
    for s in b:
        total += indptr[s + 1] - indptr[s]
    cap = min(total, busy.size) + 1
    hearers = np.empty(cap, dtype=np.int64)
    k = 0
    n_lost = 0
    draws = sender_state.size > 0
    per_edge = edge_loss.size > 0
    has_local = local.size > 0
    by_sender = lost_by.size > 0
    by_words = bits.size > 0 and not draws and mode >= 0
    m = b.size
    i = 0
    while i < m:
        j = m
        if by_words:
            start = lo[b[i]]
            j = i + 1
            while j < m and lo[b[j]] == start:
                j += 1
            pings = 0
            for q in range(i, j):
                pings += indptr[b[q] + 1] - indptr[b[q]]
            size = hi[b[i]] - start
            words = (size + 63) >> 6
            if mode == 1 or pings > size + 2 * (j - i) * words:
                k = _hear_words(
                    b, i, j, busy, t, bits, row_at, start, size, free, first, hearers, k
                )
                i = j
                continue
        # every ping writes at k (and keeps it only if it counts): branch-free, the
        # receivers that hear are unpredictable to the processor's branch predictor
        for q in range(i, j):
            s = b[q]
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
        i = j
    senders = np.empty(k, dtype=np.int64)
    for q in range(k):
        senders[q] = first[hearers[q]]
        first[hearers[q]] = -1
    return hearers[:k], senders, total, n_lost


def _hear_words(
    b: np.ndarray,
    i: int,
    j: int,
    busy: np.ndarray,
    t: int,
    bits: np.ndarray,
    row_at: np.ndarray,
    start: int,
    size: int,
    free: np.ndarray,
    first: np.ndarray,
    hearers: np.ndarray,
    k: int,
) -> int:
    """The senders ``b[i:j]`` of the run of agents ``start..start+size-1``, by words.

    A word of ``free`` holds 64 agents that can hear and have not heard yet; a sender's
    row and'ed with it gives its new hearers, taken in ascending order (the adjacency
    order of a row, which :func:`bit_rows` requires). Appends them to ``hearers`` at
    ``k`` and marks each one's sender in ``first``, as the fan-out by pings does; returns
    the end.
    """
    words = (size + 63) >> 6
    if free.size < words:
        raise ValueError("the scratch of free receivers is shorter than a row")
    for w in range(words):
        free[w] = np.uint64(0)
    for a in range(size):
        bit = np.uint64(busy[start + a] <= t) << np.uint64(a & 63)
        free[a >> 6] |= bit
    one = np.uint64(1)
    for q in range(i, j):
        s = b[q]
        base = row_at[s]
        for w in range(words):
            c = bits[base + w] & free[w]
            if c == 0:
                continue
            free[w] ^= c
            off = start + (w << 6)
            while c != 0:
                low = c & (~c + one)
                r = off + _CTZ[(low * _DEBRUIJN) >> np.uint64(58)]
                hearers[k] = r
                first[r] = s
                k += 1
                c ^= low
    return k


def bit_rows(
    indptr: np.ndarray, indices: np.ndarray, lo: np.ndarray, hi: np.ndarray, max_size: int
) -> tuple[np.ndarray, np.ndarray]:
    """Each agent's out-neighbours as bits over its run's agents, for :func:`hear_direct`.

    Agent ``a``'s row is ``ceil((hi[a] - lo[a]) / 64)`` words from ``row_at[a]`` of
    ``bits``; bit ``c - lo[a]`` is set for each neighbour ``c``. Returns empty arrays
    (no bit rows) when a run has more than ``max_size`` agents (a row's words would
    cost more than its pings) or a row does not list its neighbours in ascending order
    (hearers are taken from a word in ascending order, and must come in adjacency order).
    """
    none = (np.empty(0, dtype=np.uint64), np.empty(0, dtype=np.int64))
    n = indptr.size - 1
    if n == 0 or int((hi - lo).max()) > max_size:
        return none
    deg = np.diff(indptr)
    src = np.repeat(np.arange(n, dtype=np.int64), deg)
    if indices.size > 1:
        same = src[1:] == src[:-1]
        if bool(np.any(indices[1:][same] <= indices[:-1][same])):
            return none
    words = (hi - lo + 63) >> 6
    row_at = np.zeros(n, dtype=np.int64)
    np.cumsum(words[:-1], out=row_at[1:])
    bits = np.zeros(int(words.sum()), dtype=np.uint64)
    rel = indices - lo[src]
    one = np.uint64(1)
    np.bitwise_or.at(bits, row_at[src] + (rel >> 6), one << (rel & 63).astype(np.uint64))
    return bits, row_at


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


def _block_sum(a: np.ndarray, lo: int, n: int) -> float:
    """``a[lo:lo+n].sum()`` for ``n <= 128``, as numpy adds float64 (see :func:`_pairwise_sum`)."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = lo + 8
    stop = lo + n - n % 8
    while i < stop:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < lo + n:
        res += a[i]
        i += 1
    return res


def _pairwise_sum(a: np.ndarray, lo: int, n: int) -> float:
    """``a[lo:lo+n].sum()`` as numpy adds float64 (its pairwise summation), bit for bit.

    Blocks of up to 128 in eight running sums, longer spans halved (at a multiple of 8)
    and their halves' sums added: numpy's ``pairwise_sum``, walked with a stack instead
    of recursion (numba cannot cache recursive functions), so a mean or a standard
    deviation computed from it is the one ``ndarray.mean`` and ``ndarray.std`` give.
    """
    if n <= 128:
        return _block_sum(a, lo, n)
    # spans to sum (start, length, stage: 0 new, 1 left half done, 2 both halves done)
    starts = np.empty(64, dtype=np.int64)
    lens = np.empty(64, dtype=np.int64)
    stage = np.zeros(64, dtype=np.int64)
    sums = np.empty(64)
    top, done = 0, 0
    starts[0], lens[0] = lo, n
    while top >= 0:
        s, m = starts[top], lens[top]
        if m <= 128:
            sums[done] = _block_sum(a, s, m)
            done += 1
            top -= 1
            continue
        half = m // 2
        half -= half % 8
        if stage[top] == 2:
            sums[done - 2] = sums[done - 2] + sums[done - 1]
            done -= 1
            stage[top] = 0
            top -= 1
            continue
        stage[top] += 1
        first = stage[top] == 1
        top += 1
        starts[top] = s if first else s + half
        lens[top] = half if first else m - half
        stage[top] = 0
    return sums[0]


def _mean_std(
    values: np.ndarray, keep: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``x.mean()`` and ``x.std()`` of ``x = values[lo[i]:hi[i]][keep[lo[i]:hi[i]]]``
    for each ``i`` (float64), with numpy's arithmetic; NaN for an empty ``x``."""
    m = lo.size
    means = np.empty(m)
    stds = np.empty(m)
    buf = np.empty(values.size)
    for j in range(m):
        k = 0
        for i in range(lo[j], hi[j]):
            if keep[i]:
                buf[k] = values[i]
                k += 1
        if k == 0:
            means[j] = np.nan
            stds[j] = np.nan
            continue
        mean = (0.0 + _pairwise_sum(buf, 0, k)) / k
        for i in range(k):
            d = buf[i] - mean
            buf[i] = d * d
        means[j] = mean
        stds[j] = np.sqrt((0.0 + _pairwise_sum(buf, 0, k)) / k)
    return means, stds


def _before(h: np.ndarray, i: int, t: int, k: int) -> bool:
    """Whether heap entry ``i`` comes before time ``t`` and key ``k``."""
    return h[i, 0] < t or (h[i, 0] == t and h[i, 1] < k)


def _timers_set(
    h: np.ndarray,
    size: np.ndarray,
    agents: np.ndarray,
    times: np.ndarray,
    first_key: int,
    tkey: np.ndarray,
    timer_at: np.ndarray,
) -> None:
    """Push a timer entry per agent (key ``first_key + i``) onto the heap ``h`` of
    ``size[0]`` rows ``(time, key, agent)``, ordered by time then key; mark each agent's
    live timer. (A row per entry: a step down the heap reads one cache line, not three.)"""
    n = size[0]
    for i in range(agents.size):
        a = agents[i]
        t = times[i]
        k = first_key + i
        tkey[a] = k
        timer_at[a] = t
        j = n
        n += 1
        while j > 0:
            up = (j - 1) >> 1
            if _before(h, up, t, k):
                break
            h[j, 0], h[j, 1], h[j, 2] = h[up, 0], h[up, 1], h[up, 2]
            j = up
        h[j, 0], h[j, 1], h[j, 2] = t, k, a
    size[0] = n


def _timers_take(h: np.ndarray, size: np.ndarray, t: int, tkey: np.ndarray, out: np.ndarray) -> int:
    """Pop the heap's entries for time ``t``; the agents of the live ones (their key still
    the agent's ``tkey``) go to ``out`` in key order. Returns how many."""
    c = 0
    n = size[0]
    while n > 0 and h[0, 0] == t:
        a = h[0, 2]
        if tkey[a] == h[0, 1]:
            out[c] = a
            c += 1
        n -= 1
        if n == 0:
            break
        lt, lk, la = h[n, 0], h[n, 1], h[n, 2]
        j = 0
        while True:
            m = 2 * j + 1
            if m >= n:
                break
            if m + 1 < n and _before(h, m + 1, h[m, 0], h[m, 1]):
                m += 1
            if not _before(h, m, lt, lk):
                break
            h[j, 0], h[j, 1], h[j, 2] = h[m, 0], h[m, 1], h[m, 2]
            j = m
        h[j, 0], h[j, 1], h[j, 2] = lt, lk, la
    size[0] = n
    return c


#: The compiled loops (None without numba).
hear_direct: Any = None
join_slots: Any = None
mean_std: Any = None
timers_set: Any = None
timers_take: Any = None


def _jit(fn: Any, **options: Any) -> Any:
    """``fn`` compiled, cached on disk where numba can write its cache, else not."""
    try:
        return numba.njit(cache=True, **options)(fn)
    except (RuntimeError, OSError):  # no writable cache folder: compile in each process
        return numba.njit(cache=False, **options)(fn)


if numba is not None:
    _fmix = _jit(_fmix, inline="always")
    _hear_words = _jit(_hear_words)
    hear_direct = _jit(_hear_direct)
    join_slots = _jit(_join_slots)
    _block_sum = _jit(_block_sum)
    _pairwise_sum = _jit(_pairwise_sum)
    mean_std = _jit(_mean_std)
    _before = _jit(_before, inline="always")
    timers_set = _jit(_timers_set)
    timers_take = _jit(_timers_take)
