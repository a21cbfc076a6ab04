"""Re-entry bookkeeping of the vector engine: who took part in which wave, on arrays.

The counterpart of :class:`~wospp_des.engine.kernel.WaveLedger`. Every wave gets a
number when it starts (0 is reserved: no wave); agents and pings in flight carry it,
and per wave the table keeps its initiator, start time and *reach*: the last instant
at which it can still do anything, ``t + t_activate + max delay`` after its latest
activation (an activation at ``t`` broadcasts at ``t + t_activate``, its pings arrive
at most ``max delay`` later). A wave past its reach is dead: no agent is active for it
and none of its pings is in flight, so it can never come back.

Who took part. Each agent keeps the numbers of the last :data:`SLOTS` waves it took
part in, in a row of an ``(n, SLOTS)`` array; a batch of relays (distinct agents) takes
its rows with one gather (``take``: a copy of 32 bytes per agent, several times faster
than a fancy index per slot) and is tested against them with one comparison. A new
membership takes a slot of the agent that is empty or holds a dead wave; only if all
of its waves are alive is the oldest one moved to an overflow set (key ``wave * n + agent``), which is tested too
while it is not empty and from which dead waves are dropped whenever it has doubled.
So memory is ``8 * SLOTS`` bytes per agent and 25 bytes per wave, plus the overflow of
agents that are in more than ``SLOTS`` live waves at once (none in the shipped configs).
"""

from __future__ import annotations

import numpy as np

from wospp_des.engine.vector import compiled

__all__ = ["SLOTS", "WaveTable"]

#: Waves remembered per agent in its row (more live ones at once go to the overflow set).
SLOTS = 4
_MIN_PRUNE = 1 << 12
#: Batches up to this size are joined agent by agent (:meth:`WaveTable._join_few`).
_FEW = 8


def _any_in_row(b: np.ndarray) -> np.ndarray:
    """Whether each row of the boolean ``(m, k)`` array ``b`` has a True.

    A row of up to 8 booleans is read as one unsigned integer: numpy's ``any`` along a
    short axis costs a hundred times more.
    """
    k = b.shape[1]
    if k not in (1, 2, 4, 8):
        return np.asarray(b.any(axis=1))
    return np.ascontiguousarray(b).view(f"<u{k}")[:, 0] != 0


def _first_in_row(b: np.ndarray) -> np.ndarray:
    """Column of each row's first True in the boolean ``(m, k)`` array ``b`` (k if none).

    As in :func:`_any_in_row`, a row is one little-endian integer whose byte ``j`` is
    column ``j``; the first True comes after the columns whose low bytes are all zero.
    """
    k = b.shape[1]
    if k not in (1, 2, 4, 8):
        return np.where(b.any(axis=1), b.argmax(axis=1), k)
    v = np.ascontiguousarray(b).view(f"<u{k}")[:, 0]
    col = (v == 0).astype(np.int64)
    for low in _LOW_BYTES[k]:
        col += (v & low) == 0
    return col


#: Masks of the low 1..k-1 bytes of a row of k booleans read as an integer (_first_in_row).
_LOW_BYTES = {
    k: [np.array((1 << 8 * j) - 1, dtype=f"<u{k}") for j in range(1, k)] for k in (1, 2, 4, 8)
}


class WaveTable:
    """Waves (initiator, start, reach) and the memberships of the live ones.

    Parameters
    ----------
    n
        Number of agents.
    reach
        ``t_activate`` plus the largest link delay: how long after an activation a
        wave can still be heard.
    runs
        In a batch of runs (:mod:`.batch`): the run of each agent, so that re-entries
        are also counted per run (:attr:`run_reentries`, :attr:`run_waves_reentrant`).
    """

    __slots__ = (
        "_count",
        "_n",
        "_next_prune",
        "_over",
        "_reach",
        "_rows",
        "_runs",
        "_seen",
        "_tagged",
        "init",
        "reentries",
        "run_reentries",
        "run_waves_reentrant",
        "start",
        "waves_reentrant",
    )

    def __init__(self, n: int, reach: int, runs: np.ndarray | None = None) -> None:
        #: Activations for a wave the agent had already taken part in.
        self.reentries = 0
        #: Distinct waves with at least one re-entry.
        self.waves_reentrant = 0
        self._runs = runs
        n_runs = int(runs.max()) + 1 if runs is not None and runs.size else 0
        #: Per run of a batch: re-entries and distinct re-entrant waves.
        self.run_reentries = np.zeros(n_runs, dtype=np.int64)
        self.run_waves_reentrant = np.zeros(n_runs, dtype=np.int64)
        self._n = n
        self._reach = int(reach)
        self._rows = np.zeros((n, SLOTS), dtype=np.int64)
        self._over: set[int] = set()
        self._next_prune = _MIN_PRUNE
        self._count = 1
        cap = 1024
        #: Initiator and start time of each wave, by number.
        self.init = np.full(cap, -1, dtype=np.int64)
        self.start = np.full(cap, -1, dtype=np.int64)
        self._seen = np.full(cap, -1, dtype=np.int64)
        self._tagged = np.zeros(cap, dtype=bool)

    def _grow(self, need: int) -> None:
        cap = self.init.size
        while cap < need:
            cap *= 2
        for name, fill in (("init", -1), ("start", -1), ("_seen", -1), ("_tagged", False)):
            old = getattr(self, name)
            new = np.full(cap, fill, dtype=old.dtype)
            new[: old.size] = old
            setattr(self, name, new)

    def initiate(self, agents: np.ndarray, t: int) -> np.ndarray:
        """``agents`` (distinct) start waves of their own at ``t``; returns their numbers."""
        m = agents.size
        c = self._count
        if c + m > self.init.size:
            self._grow(c + m)
        wids = np.arange(c, c + m, dtype=np.int64)
        self._count = c + m
        self.init[c : c + m] = agents
        self.start[c : c + m] = t
        self._join(agents, wids, t)
        return wids

    def relay(self, agents: np.ndarray, wids: np.ndarray, t: int) -> None:
        """``agents`` (distinct) become active at ``t`` for the waves numbered ``wids``."""
        if agents.size:
            self._join(agents, wids, t)

    def _join(self, agents: np.ndarray, wids: np.ndarray, t: int) -> None:
        self._seen[wids] = t + self._reach  # activations at t: nothing later can be earlier
        if agents.size <= _FEW:
            self._join_few(agents.tolist(), wids.tolist(), t)
            return
        if compiled.ENABLED and not self._over:
            again, full = compiled.join_slots(self._rows, self._seen, agents, wids, t)
            if again.any():
                self._count_again(wids[again])
            if full.any():
                self._overflow(agents[full], wids[full], t)
            return
        held = self._rows.take(agents, axis=0)  # (agents, SLOTS): each agent's waves
        again = _any_in_row(held == wids[:, None])
        over = self._over
        if over:
            keys = (wids * self._n + agents).tolist()
            if not over.isdisjoint(keys):
                again |= np.fromiter((k in over for k in keys), dtype=bool, count=len(keys))
        if again.any():
            self._count_again(wids[again])
            new = ~again
            agents, wids, held = agents[new], wids[new], held[new]
            if not agents.size:
                return
        # the first slot that is empty (0) or holds a dead wave (wave 0's reach is -1)
        col = _first_in_row(self._seen.take(held) < t)
        full = col == held.shape[1]
        if full.any():
            self._overflow(agents[full], wids[full], t)
            ok = ~full
            agents, wids, col = agents[ok], wids[ok], col[ok]
        self._rows.reshape(-1)[agents * self._rows.shape[1] + col] = wids

    def _overflow(self, agents: np.ndarray, wids: np.ndarray, t: int) -> None:
        """``agents`` join ``wids`` with every slot holding a live wave: the oldest
        (smallest number) moves to the overflow set and the new wave takes its slot."""
        held = self._rows[agents]
        oldest = held.argmin(axis=1)
        moved = held[np.arange(oldest.size), oldest]
        self._over.update((moved * self._n + agents).tolist())
        self._rows[agents, oldest] = wids
        if len(self._over) >= self._next_prune:
            self._prune(t)

    def _join_few(self, agents: list[int], wids: list[int], t: int) -> None:
        """:meth:`_join` agent by agent: for a handful, cheaper than array calls."""
        rows, seen, n = self._rows, self._seen, self._n
        again = []
        for a, w in zip(agents, wids, strict=True):
            held = rows[a].tolist()
            if w in held or (self._over and w * n + a in self._over):
                again.append(w)
                continue
            dead = [k for k, x in enumerate(held) if seen[x] < t]
            if dead:
                k = dead[0]
            else:
                # every slot holds a live wave: the oldest (smallest number) overflows
                k = held.index(min(held))
                self._over.add(held[k] * n + a)
                if len(self._over) >= self._next_prune:
                    self._prune(t)
            rows[a, k] = w
        if again:
            self._count_again(np.asarray(again, dtype=np.int64))

    def _count_again(self, wids: np.ndarray) -> None:
        self.reentries += wids.size
        fresh = np.unique(wids[~self._tagged[wids]])
        self._tagged[fresh] = True
        self.waves_reentrant += fresh.size
        if self._runs is not None:
            # a wave belongs to its initiator's run
            np.add.at(self.run_reentries, self._runs[self.init[wids]], 1)
            np.add.at(self.run_waves_reentrant, self._runs[self.init[fresh]], 1)

    def _prune(self, t: int) -> None:
        keys = np.fromiter(self._over, dtype=np.int64, count=len(self._over))
        keep = keys[self._seen[keys // self._n] >= t]
        self._over = set(keep.tolist())
        self._next_prune = max(_MIN_PRUNE, 2 * len(self._over))
