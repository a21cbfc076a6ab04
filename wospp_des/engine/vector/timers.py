"""The timers of a vector simulation: whose timer expires at an instant, in setting order.

An agent has at most one timer; setting it again leaves the old entry behind, stale
(its key no longer the agent's ``tkey``), to be skipped when its time comes. At an
instant the live entries due expire in the order they were set (their keys), as the
SimPy engine's timeouts fire. Two forms keep them, with the same answers:

- :class:`ListTimers`, a dict from time to the entries set for it (numpy path);
- :class:`HeapTimers`, a binary heap of ``(time, key, agent)`` rows, filed and
  taken in compiled loops (:mod:`~wospp_des.engine.vector.compiled`). A swarm sets
  timers at nearly every instant, each for a time of its own, and filing them one by
  one in Python was the largest cost of a batch of small runs after the fan-out.
"""

from __future__ import annotations

import heapq

import numpy as np

from wospp_des.engine.vector import compiled

__all__ = ["HeapTimers", "ListTimers", "make_timers"]


class ListTimers:
    """Timer entries by time in a dict of lists, the times in a heap.

    Parameters
    ----------
    tkey, timer_at
        The simulation's per-agent arrays: the key of each agent's live timer (-1: none)
        and its time (-1: none), written as timers are set.
    """

    def __init__(self, tkey: np.ndarray, timer_at: np.ndarray) -> None:
        self._tkey = tkey
        self._at = timer_at
        self.count = 0
        self._tm: dict[int, tuple[list[int], list[int]]] = {}
        self._heap: list[int] = []

    def set(self, agents: np.ndarray, times: np.ndarray) -> None:
        """Set the timers of ``agents`` (distinct) to expire at ``times``, in this order."""
        k = np.arange(self.count, self.count + agents.size, dtype=np.int64)
        self.count += agents.size
        self._tkey[agents] = k
        self._at[agents] = times
        tm, heap = self._tm, self._heap
        if agents.size < 64:
            # timer entries (agents and keys, in registration order) filed under their time
            for a, kk, t in zip(agents.tolist(), k.tolist(), times.tolist(), strict=True):
                lst = tm.get(t)
                if lst is None:
                    tm[t] = ([a], [kk])
                    heapq.heappush(heap, t)
                else:
                    lst[0].append(a)
                    lst[1].append(kk)
            return
        order = np.argsort(times, kind="stable")
        ts = times[order]
        cut = np.flatnonzero(ts[1:] != ts[:-1]) + 1
        a_s, k_s = agents[order].tolist(), k[order].tolist()
        bounds = [0, *cut.tolist(), ts.size]
        # by distinct time, inlined: a swarm of 10^5 files about a hundred per instant
        for t, lo, hi in zip(ts[bounds[:-1]].tolist(), bounds, bounds[1:], strict=False):
            lst = tm.get(t)
            if lst is None:
                tm[t] = (a_s[lo:hi], k_s[lo:hi])
                heapq.heappush(heap, t)
            else:
                lst[0].extend(a_s[lo:hi])
                lst[1].extend(k_s[lo:hi])

    def next_time(self) -> int | None:
        """The earliest time with timer entries (live or stale), or None."""
        heap = self._heap
        while heap and heap[0] not in self._tm:
            heapq.heappop(heap)
        return heap[0] if heap else None

    def take(self, t: int) -> np.ndarray | None:
        """The agents whose live timers expire at ``t``, in setting order; their entries
        go (stale ones too). None if no entry was filed for ``t``."""
        entries = self._tm.pop(t, None)
        if entries is None:
            return None
        agents, keys = entries
        if len(agents) == 1:
            live = self._tkey[agents[0]] == keys[0]
            return np.array(agents if live else [], dtype=np.int64)
        a = np.asarray(agents, dtype=np.int64)
        return a[self._tkey[a] == np.asarray(keys, dtype=np.int64)]


class HeapTimers:
    """Timer entries in a binary heap of ``(time, key, agent)`` rows (compiled loops).

    The same interface and answers as :class:`ListTimers`: keys grow with every timer
    set, so the heap's order (time, then key) is each time's setting order.
    """

    def __init__(self, tkey: np.ndarray, timer_at: np.ndarray, capacity: int = 64) -> None:
        self._tkey = tkey
        self._at = timer_at
        self.count = 0
        self._size = np.zeros(1, dtype=np.int64)
        self._heap = np.empty((0, 3), dtype=np.int64)
        self._grow(capacity)

    def _grow(self, capacity: int) -> None:
        size = int(self._size[0])
        heap = np.empty((capacity, 3), dtype=np.int64)  # rows (time, key, agent)
        if size:
            heap[:size] = self._heap[:size]
        self._heap = heap
        self._out = np.empty(capacity, dtype=np.int64)

    def set(self, agents: np.ndarray, times: np.ndarray) -> None:
        """Set the timers of ``agents`` (distinct) to expire at ``times``, in this order."""
        m = agents.size
        if m == 0:
            return
        need = int(self._size[0]) + m
        if need > self._out.size:
            self._grow(max(need, 2 * self._out.size))
        agents = np.asarray(agents, dtype=np.int64)
        times = np.asarray(times, dtype=np.int64)
        compiled.timers_set(self._heap, self._size, agents, times, self.count, self._tkey, self._at)
        self.count += m

    def next_time(self) -> int | None:
        """The earliest time with timer entries (live or stale), or None."""
        return int(self._heap[0, 0]) if self._size[0] else None

    def take(self, t: int) -> np.ndarray | None:
        """The agents whose live timers expire at ``t``, in setting order; their entries
        go (stale ones too). None if no entry was filed for ``t``."""
        if not self._size[0] or self._heap[0, 0] != t:
            return None
        c = compiled.timers_take(self._heap, self._size, t, self._tkey, self._out)
        return self._out[:c].copy()


def make_timers(tkey: np.ndarray, timer_at: np.ndarray) -> ListTimers | HeapTimers:
    """The timers of a simulation: in a compiled heap if numba is there, else in lists."""
    return HeapTimers(tkey, timer_at) if compiled.ENABLED else ListTimers(tkey, timer_at)
