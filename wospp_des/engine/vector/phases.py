"""The phases of one instant of the vector engine: broadcasts, fan-out, delivery, timers.

A mixin of :class:`~wospp_des.engine.vector.core.ArraySimulation`: scheduling
(the instant heap, pending broadcasts; the timers are kept by :mod:`.timers`), the CSR
fan-out of broadcasts with keyed loss draws, the delivery of pings to receivers in the
SimPy engine's order, and timer expiry under the ``defer``, ``literal`` and ``skip``
rules.
"""

from __future__ import annotations

import heapq
import itertools
from typing import Any

import numpy as np

from wospp_des.engine import rng as keyed
from wospp_des.engine.vector import compiled
from wospp_des.engine.vector.state import ArrayState
from wospp_des.engine.vector.tracing import _KIND
from wospp_des.engine.vector.views import PingBatch

__all__: list[str] = []

#: Instants with up to this many broadcasts are fanned out on adjacency lists
#: (:meth:`Phases._hear_few`): on small swarms, Python dicts beat two dozen array calls.
_FEW_SENDERS = 8
#: Instants where this many live timers expire (1) take :meth:`Phases._expire_one`.
_ONE_TIMER = 1
#: Adjacency lists are kept (for :meth:`Phases._hear_few`) on graphs up to this many edges.
LIST_EDGES = 1 << 18


def _stable_order(r: np.ndarray) -> np.ndarray:
    """``np.argsort(r, kind="stable")`` of non-negative integers below 2**32, in linear time.

    numpy sorts 16-bit integers stably with a radix sort; two passes (low, then high
    16 bits) give the stable order of 32-bit ones.
    """
    lo = np.argsort(r.astype(np.uint16), kind="stable")
    if r.size == 0 or int(r.max()) < 1 << 16:
        return lo
    hi = (r[lo] >> 16).astype(np.uint16)
    return lo[np.argsort(hi, kind="stable")]


class Phases(ArrayState):
    """What happens at one instant, on the arrays of a vector simulation."""

    #: Broadcasts per agent, counted only for energy accounting
    #: (:func:`wospp_des.engine.energy.start_counting`); ``None``: not counted.
    sent: np.ndarray | None = None

    # -- event counts (a batch of runs also counts them per agent) -----------------
    def _count_broadcasts(self, agents: np.ndarray) -> None:
        self.kernel.n_broadcasts += agents.size
        if self.sent is not None:
            self.sent[agents] += 1  # the agents of one instant's broadcasts are distinct

    def _count_relays(self, agents: np.ndarray) -> None:
        self.kernel.n_relays += agents.size

    def _count_initiations(self, agents: np.ndarray) -> None:
        self.kernel.n_initiations += agents.size

    # -- scheduling ----------------------------------------------------------------
    def _push(self, t: int) -> None:
        heapq.heappush(self._heap, int(t))

    def _add_timers(self, agents: np.ndarray, times: np.ndarray) -> None:
        self._timers.set(agents, times)

    def _schedule_broadcasts(self, agents: np.ndarray) -> None:
        agents = agents[self.active[agents] & (self.bpending[agents] < 0)]
        if agents.size == 0:
            return
        t = int(self._now + self.params.t_activate)  # whole numbers (check_supported)
        self.bpending[agents] = t
        lst = self._bc.get(t)
        if lst is None:
            self._bc[t] = [agents]
            self._push(t)
        else:
            lst.append(agents)

    # -- the phases of one instant -----------------------------------------------
    def _deliver(self, t: int) -> None:
        bl = self._bc.pop(t, None)
        if bl is not None:
            # an agent has at most one broadcast pending, so the senders are distinct
            b = np.sort(np.concatenate(bl)) if len(bl) > 1 else np.sort(bl[0])
            b = b[self.bpending[b] == t]
            if self._direct:
                if self._nbrs is not None and b.size <= _FEW_SENDERS:
                    self._hear_few(t, b)
                elif compiled.ENABLED:
                    self._hear_compiled(t, b)
                else:
                    self._hear_direct(t, *self._send_direct(t, b))
                return
            self._send(t, b)
        chunks = self._dl.pop(t, None)
        if chunks is None:
            return
        if len(chunks) == 1 and not self._trace:
            # pings of one send phase are in (sender, adjacency) order and in creation
            # order: each receiver's first ping is its lowest sender's, and receivers
            # are heard in the order of their first ping (the SimPy engine's dict)
            recv, snd, wid, _seq = chunks[0]
            fpos = self._first_pings(recv)
            cand = recv[fpos]
            ok = ~self.active[cand] & (self.busy[cand] <= t)
            hearers = cand[ok]
            fpos = fpos[ok]
        else:
            hearers, fpos, recv, snd, wid = self._hearers(t, chunks)
        if hearers.size:
            self._relay(
                t, hearers, wid[fpos], PingBatch(recv, snd, hearers, by_sender=len(chunks) > 1)
            )

    def _first_pings(self, recv: np.ndarray) -> np.ndarray:
        """Index of each receiver's first ping, in ping order.

        numpy assigns repeated indices in order, so the last write wins: assigning the
        pings in reverse leaves each receiver's first one, in about a third of the time
        ``np.minimum.at`` and resetting the entries took. Every receiver's entry is
        written, so what earlier instants left in the scratch array never matters.
        """
        first = self._first
        idx = np.arange(recv.size)
        first[recv[::-1]] = idx[::-1]
        return np.flatnonzero(first.take(recv) == idx)

    def _hear_direct(self, t: int, recv: np.ndarray, snd: np.ndarray) -> None:
        """Pings heard the instant they are sent (delay 0 on every link, no trace).

        Nothing runs between the send and the delivery, so a receiver is deaf to all of
        the instant's pings or to none, and a sender still carries the wave it sent.
        The pings to deaf receivers are dropped first: what is left are the pings of the
        hearers, in order, so the first-ping pass runs over those only (a quarter of the
        pings at N = 100,000 in the benchmark job). ``compress``, not a boolean index:
        on a mask this mixed numpy's boolean indexing is four times slower.
        """
        ok = self.busy.take(recv) <= t  # an active agent is busy: busy > now from activation on
        recv, snd = recv.compress(ok), snd.compress(ok)
        fpos = self._first_pings(recv)
        hearers = recv.take(fpos)
        if hearers.size:
            wid = self.wave_id.take(snd.take(fpos))
            self._relay(t, hearers, wid, PingBatch(recv, snd, hearers, by_sender=False))

    def _hear_few(self, t: int, b: np.ndarray) -> None:
        """:meth:`_send_direct` and :meth:`_hear_direct` for a few senders ``b`` (sorted).

        The same pings in the same order (sender, then adjacency), from Python lists:
        the receivers in the order of their first ping are the keys of one dict, and
        each one's first sender is the lowest sender that reaches it.
        """
        if b.size == 0:
            return
        self.active[b] = False
        self.bpending[b] = -1
        self.busy[b] = t + self.params.t_ref
        self._count_broadcasts(b)
        nbrs = self._nbrs
        assert nbrs is not None
        bl = b.tolist()
        rows = [nbrs[s] for s in bl]
        lens = list(map(len, rows))
        self.channel.n_sent += sum(lens)
        order = dict.fromkeys(itertools.chain.from_iterable(rows))
        if not order:
            return
        cand = np.fromiter(order, dtype=np.int64, count=len(order))
        hearers = cand[self.busy[cand] <= t]  # active agents are busy (see _hear_direct)
        if hearers.size == 0:
            return
        first: dict[int, int] = {}
        for s, row in zip(reversed(bl), reversed(rows), strict=True):
            first.update(dict.fromkeys(row, s))  # lower senders overwrite higher ones
        wid = self.wave_id[[first[r] for r in hearers.tolist()]]

        def pings() -> tuple[np.ndarray, np.ndarray]:
            recv = np.fromiter(itertools.chain.from_iterable(rows), dtype=np.int64)
            return recv, np.repeat(b, lens)

        self._relay(t, hearers, wid, PingBatch(None, None, hearers, by_sender=False, source=pings))

    def _relay(self, t: int, hearers: np.ndarray, hwid: np.ndarray, pings: PingBatch) -> None:
        """``hearers`` (in wake order) relay the waves ``hwid`` of their first pings."""
        p = self.params
        waves = self.kernel.waves
        self.active[hearers] = True
        self.busy[hearers] = t + p.t_activate + p.t_ref
        self._count_relays(hearers)
        self.wave_id[hearers] = hwid
        if self._trace:
            # only trace rows read them (waves.init and start of wave_id, by agent)
            self.wave_i[hearers] = waves.init[hwid]
            self.wave_t[hearers] = waves.start[hwid]
        waves.relay(hearers, hwid, t)
        if self._per_agent:
            self._relay_agents(hearers, pings)
        else:
            self.primitive.vector_relay(self, hearers, pings)
        self._schedule_broadcasts(hearers)

    def _hearers(self, t: int, chunks: list[tuple[np.ndarray, ...]]) -> tuple[np.ndarray, ...]:
        """Hearers in wake order and their first pings, with the trace rows of hearing."""
        if len(chunks) == 1:
            # pings of one send phase are in (sender, adjacency) order: sorting them
            # stably by receiver leaves each receiver's pings in sender order
            recv, snd, wid, seq = chunks[0]
            order = _stable_order(recv)
        else:
            recv, snd, wid, seq = (np.concatenate(c) for c in zip(*chunks, strict=True))
            order = np.lexsort((snd, recv))
        r_sorted = recv[order]
        brk = np.flatnonzero(r_sorted[1:] != r_sorted[:-1]) + 1
        starts = np.concatenate(([0], brk))
        uniq = r_sorted[starts]
        # receivers are heard in the order of their first ping (the SimPy engine's dict)
        if len(chunks) == 1:
            first_seq = seq[order[starts]]
        else:
            first_seq = np.minimum.reduceat(seq[order], starts)
        wake = np.argsort(first_seq)
        deaf_u = self.active[uniq] | (self.busy[uniq] > t)
        if self._trace:
            waves = self.kernel.waves
            w0, w1 = waves.init[wid], waves.start[wid]
            self._trace_hear(t, recv, snd, w0, w1, seq, uniq, starts, wake, deaf_u)
        g = wake[~deaf_u[wake]]  # groups of the hearers, in wake order
        return uniq[g], order[starts[g]], recv, snd, wid

    def _fan_out(self, t: int, b: np.ndarray) -> tuple[np.ndarray, ...]:
        """Broadcasts of ``b`` (sorted): receivers, senders and edge index of each ping."""
        self._broadcast(t, b)
        pings = self._edge_pings(b)
        self.channel.n_sent += pings[2].size
        return pings

    def _broadcast(self, t: int, b: np.ndarray) -> None:
        """The senders ``b`` broadcast at ``t``: inactive, refractory until ``t + t_ref``."""
        self.active[b] = False
        self.bpending[b] = -1
        self.busy[b] = t + self.params.t_ref
        self._count_broadcasts(b)

    def _edge_pings(self, b: np.ndarray) -> tuple[np.ndarray, ...]:
        """Receivers, senders, edge indices, CSR starts and lengths of the pings of ``b``."""
        starts = self.indptr[b]
        lens = self.indptr[b + 1] - starts
        total = int(lens.sum())
        offs = np.cumsum(lens) - lens
        eidx = np.repeat(starts - offs, lens)
        eidx += np.arange(total)
        # take: a fifth faster than fancy indexing for gathers this large
        return self.indices.take(eidx), np.repeat(b, lens), eidx, starts, lens

    def _lost(self, t: int, recv: np.ndarray, snd: np.ndarray, eidx: np.ndarray) -> np.ndarray:
        """Which pings the links lose: the keyed draw of (sender, time, receiver), or
        the link's Gilbert-Elliott chain (:mod:`wospp_des.engine.bursts`)."""
        if self._ploss is not None:
            lost = self._loss_draws(t, recv, snd) < self._loss_probability(eidx)
        else:
            lost = np.zeros(recv.size, dtype=bool)
        if self._bursts is not None:
            lost |= self._bursts.lost(t, snd, recv, eidx)
        self._count_lost(snd, lost)
        return lost

    def _loss_probability(self, eidx: np.ndarray) -> np.ndarray | float:
        """Loss probability of the pings on edges ``eidx`` (per edge, or one for all)."""
        ploss = self._ploss
        assert ploss is not None  # only asked where links lose pings
        return ploss[eidx] if isinstance(ploss, np.ndarray) else ploss

    def _loss_draws(self, t: int, recv: np.ndarray, snd: np.ndarray) -> np.ndarray:
        return keyed.uniform_arrays(self.keys.loss, snd, keyed.time_key(t), recv)

    def _count_lost(self, snd: np.ndarray, lost: np.ndarray) -> None:
        self.channel.n_lost += int(lost.sum())

    def _kept_pings(self, t: int, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Receivers and senders of the pings of ``b`` at ``t`` the links keep (no counts)."""
        recv, snd, eidx, _, _ = self._edge_pings(b)
        if self._ploss is None:
            return recv, snd
        kept = self._loss_draws(t, recv, snd) >= self._loss_probability(eidx)
        return recv[kept], snd[kept]

    def _hear_compiled(self, t: int, b: np.ndarray) -> None:
        """:meth:`_send_direct` and :meth:`_hear_direct` in one compiled pass (numba).

        The same hearers, in the same order, with the same first senders and counts
        (:func:`~wospp_des.engine.vector.compiled.hear_direct`); the pings themselves
        are built only if the Relay block asks for them.
        """
        if b.size == 0:
            return
        self._broadcast(t, b)
        hearers, first, n_sent, n_lost = compiled.hear_direct(
            self.indptr,
            self.indices,
            b,
            self.busy,
            t,
            self._scratch(),
            *self._loss_args(t),
            *self._bit_args(),
        )
        self.channel.n_sent += n_sent
        self.channel.n_lost += n_lost
        if hearers.size:
            wid = self.wave_id[first]

            def pings() -> tuple[np.ndarray, np.ndarray]:
                return self._kept_pings(t, b)

            batch = PingBatch(None, None, hearers, by_sender=False, source=pings)
            self._relay(t, hearers, wid, batch)

    def _send_direct(self, t: int, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The pings of ``b`` that the links do not lose, for :meth:`_hear_direct`."""
        if b.size == 0:
            return b, b
        recv, snd, eidx, _, _ = self._fan_out(t, b)
        if self._ploss is not None:
            kept = ~self._lost(t, recv, snd, eidx)
            recv, snd = recv[kept], snd[kept]
        return recv, snd

    def _send(self, t: int, b: np.ndarray) -> None:
        if b.size == 0:
            return
        recv, snd, eidx, starts, lens = self._fan_out(t, b)
        lossy = self._ploss is not None or self._bursts is not None
        lost = self._lost(t, recv, snd, eidx) if lossy else None
        arrival = self._arrivals(t, recv, snd, eidx)
        deaf = self.busy[recv] > arrival
        if lost is not None:
            deaf &= ~lost
            ok = ~(lost | deaf)
        else:
            ok = ~deaf
        if self._trace:
            rep = np.repeat(np.arange(b.size), lens)
            pos = eidx - starts[rep]
            bw0, bw1 = self.wave_i[b], self.wave_t[b]
            self._trace_send(t, b, bw0, bw1, rep, pos, recv, snd, arrival, lost, deaf)
        wid = np.repeat(self.wave_id[b], lens)
        if lost is not None or deaf.any():
            recv, snd, wid = recv[ok], snd[ok], wid[ok]
        if recv.size == 0:
            return
        m = recv.size
        seq = np.arange(self._seq, self._seq + m, dtype=np.int64)
        self._seq += m
        item = (recv, snd, wid, seq)
        if self._delay is None and self._dist is None:
            self._file_pings(t + self._d0, item)
            return
        arr = np.asarray(arrival)[ok]
        for a in np.unique(arr).tolist():
            sel = arr == a
            self._file_pings(a, tuple(c[sel] for c in item))

    def _arrivals(self, t: int, recv: np.ndarray, snd: np.ndarray, eidx: np.ndarray) -> Any:
        """Arrival time of each ping: ``t`` plus its edge's delay, else the channel's
        (constant, or random integers: the keyed draw of sender, time and receiver)."""
        if self._dist is None:
            return (t + self._delay[eidx]) if self._delay is not None else t + self._d0
        u = keyed.uniform_arrays(self.keys.delay, snd, keyed.time_key(t), recv)
        d = self._dist.sample(u)
        if self._edge_delay is not None and self._delay is not None:
            d = np.where(self._edge_delay[eidx], self._delay[eidx], d)
        return t + d

    def _file_pings(self, t: int, item: tuple[np.ndarray, ...]) -> None:
        lst = self._dl.get(t)
        if lst is None:
            self._dl[t] = [item]
            if t != self._now:
                self._push(t)
        else:
            lst.append(item)

    def _expire(self, t: int) -> None:
        due = self._timers.take(t)
        if due is None or due.size == 0:
            return
        if due.size <= _ONE_TIMER and not self._trace:
            self._expire_one(t, int(due[0]))
            return
        p = self.params
        free = ~self.active[due] & (self.busy[due] <= t)
        rule = p.expiry
        busy_agents = due[~free]
        kinds = np.full(due.size, _KIND["initiate"])
        if self._trace:
            w0 = self.wave_i[due].copy()
            w1 = self.wave_t[due].copy()
        fa = due[free]
        self._tkey[fa] = -1
        self.timer_at[fa] = -1
        self.active[fa] = True
        self.busy[fa] = t + p.t_activate + p.t_ref
        self._count_initiations(fa)
        self.wave_i[fa] = fa
        self.wave_t[fa] = t
        self.wave_id[fa] = self.kernel.waves.initiate(fa, t)
        if rule == "defer":
            if busy_agents.size:
                self._add_timers(busy_agents, self.busy[busy_agents].copy())
            kinds[~free] = _KIND["deferred"]
            woken = fa
        elif rule == "skip":
            self._tkey[busy_agents] = -1
            self.timer_at[busy_agents] = -1
            kinds[~free] = _KIND["skipped"]
            woken = due
        else:  # literal
            self._tkey[busy_agents] = -1
            self.timer_at[busy_agents] = -1
            self._count_initiations(busy_agents)
            ref = busy_agents[~self.active[busy_agents]]
            if self._trace and ref.size:
                rows = self._inactive_row[ref]
                self._withdrawn.extend(rows[rows >= 0].tolist())
            self.active[ref] = True
            self.busy[ref] = t + p.t_activate + p.t_ref
            self.wave_i[ref] = ref
            self.wave_t[ref] = t
            self.wave_id[ref] = self.kernel.waves.initiate(ref, t)
            woken = due
        if self._trace:
            own = free | (rule == "literal")
            w0 = np.where(own, due, w0)
            w1 = np.where(own, t, w1)
            cols = (np.full(due.size, t), due, kinds, np.full(due.size, -1), w0, w1)
            self._emit_cols(tuple(np.asarray(c, dtype=np.int64) for c in cols))
        if woken.size:
            if self._per_agent:
                for i in woken.tolist():
                    self.primitive.initiate(self.agents[i])
            else:
                self.primitive.vector_initiate(self, woken)
            self._schedule_broadcasts(woken)

    def _expire_one(self, t: int, a: int) -> None:
        """:meth:`_expire` of a single live timer (agent ``a``), no trace.

        The same writes in the same order, read and decided on scalars: at most instants
        of a small swarm one timer expires, and two dozen array calls would cost more.
        """
        p = self.params
        one = np.array([a], dtype=np.int64)
        waves = self.kernel.waves
        if not self.active[a] and self.busy[a] <= t:
            own = True
        elif p.expiry == "defer":
            self._add_timers(one, self.busy[one].copy())
            return
        else:  # skip or literal: the timer goes; literal initiates anyway
            own = False
            self._tkey[a] = -1
            self.timer_at[a] = -1
            if p.expiry == "literal":
                self._count_initiations(one)
                if not self.active[a]:
                    self.active[a] = True
                    self.busy[a] = t + p.t_activate + p.t_ref
                    self.wave_i[a] = a
                    self.wave_t[a] = t
                    self.wave_id[a] = waves.initiate(one, t)[0]
        if own:
            self._tkey[a] = -1
            self.timer_at[a] = -1
            self.active[a] = True
            self.busy[a] = t + p.t_activate + p.t_ref
            self._count_initiations(one)
            self.wave_i[a] = a
            self.wave_t[a] = t
            self.wave_id[a] = waves.initiate(one, t)[0]
        if self._per_agent:
            self.primitive.initiate(self.agents[a])
        else:
            self.primitive.vector_initiate(self, one)
        self._schedule_broadcasts(one)
