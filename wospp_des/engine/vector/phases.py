"""The phases of one instant of the vector engine: broadcasts, fan-out, delivery, timers.

A mixin of :class:`~wospp_des.engine.vector.simulation.VectorSimulation`: scheduling
(the instant heap, timers, pending broadcasts), the CSR fan-out of broadcasts with
keyed loss draws, the delivery of pings to receivers in the SimPy engine's order, and
timer expiry under the ``defer``, ``literal`` and ``skip`` rules.
"""

from __future__ import annotations

import heapq
import itertools

import numpy as np

from wospp_des.engine import rng as keyed
from wospp_des.engine.vector.tracing import _KIND
from wospp_des.engine.vector.views import PingBatch

__all__: list[str] = []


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


class Phases:
    """What happens at one instant, on the arrays of a vector simulation."""

    # -- scheduling ----------------------------------------------------------------
    def _push(self, t: int) -> None:
        heapq.heappush(self._heap, int(t))

    def _add_timers(self, agents: np.ndarray, times: np.ndarray) -> None:
        k = np.arange(self._tcount, self._tcount + agents.size, dtype=np.int64)
        self._tcount += agents.size
        self._tkey[agents] = k
        self.timer_at[agents] = times
        if agents.size < 64:
            for a, kk, t in zip(agents.tolist(), k.tolist(), times.tolist(), strict=True):
                self._file_timers(t, [a], [kk])
            return
        order = np.argsort(times, kind="stable")
        ts = times[order]
        cut = np.flatnonzero(ts[1:] != ts[:-1]) + 1
        a_s, k_s = agents[order].tolist(), k[order].tolist()
        bounds = [0, *cut.tolist(), ts.size]
        for lo, hi in itertools.pairwise(bounds):
            self._file_timers(int(ts[lo]), a_s[lo:hi], k_s[lo:hi])

    def _file_timers(self, t: int, agents: list[int], k: list[int]) -> None:
        """File timer entries (agents and their keys, in registration order) under ``t``."""
        lst = self._tm.get(t)
        if lst is None:
            self._tm[t] = (agents, k)
            self._push(t)
        else:
            lst[0].extend(agents)
            lst[1].extend(k)

    def _schedule_broadcasts(self, agents: np.ndarray) -> None:
        agents = agents[self.active[agents] & (self.bpending[agents] < 0)]
        if agents.size == 0:
            return
        t = self._now + self.params.t_activate
        self.bpending[agents] = t
        lst = self._bc.get(t)
        if lst is None:
            self._bc[t] = [agents]
            self._push(t)
        else:
            lst.append(agents)

    # -- the phases of one instant -----------------------------------------------
    def _deliver(self, t: int) -> None:
        p = self.params
        bl = self._bc.pop(t, None)
        if bl is not None:
            # an agent has at most one broadcast pending, so the senders are distinct
            b = np.sort(np.concatenate(bl)) if len(bl) > 1 else np.sort(bl[0])
            b = b[self.bpending[b] == t]
            self._send(t, b)
        chunks = self._dl.pop(t, None)
        if chunks is None:
            return
        if len(chunks) == 1:
            # pings of one send phase are in (sender, adjacency) order: sorting them
            # stably by receiver leaves each receiver's pings in sender order
            recv, snd, w0, w1, seq = chunks[0]
            order = _stable_order(recv)
        else:
            recv, snd, w0, w1, seq = (np.concatenate(c) for c in zip(*chunks, strict=True))
            order = np.lexsort((snd, recv))
        r_sorted = recv[order]
        m = r_sorted.size
        brk = np.flatnonzero(r_sorted[1:] != r_sorted[:-1]) + 1
        starts = np.concatenate(([0], brk))
        counts = np.diff(np.concatenate((starts, [m])))
        uniq = r_sorted[starts]
        # receivers are heard in the order of their first ping (the SimPy engine's dict)
        if len(chunks) == 1:
            first_seq = seq[order[starts]]
        else:
            first_seq = np.minimum.reduceat(seq[order], starts)
        wake = np.argsort(first_seq)
        deaf_u = self.active[uniq] | (self.busy[uniq] > t)
        if self._trace:
            self._trace_hear(t, recv, snd, w0, w1, seq, uniq, starts, wake, deaf_u)
        g = wake[~deaf_u[wake]]  # groups of the hearers, in wake order
        if g.size == 0:
            return
        hearers = uniq[g]
        fpos = order[starts[g]]
        self.active[hearers] = True
        self.busy[hearers] = t + p.t_activate + p.t_ref
        self.kernel.n_relays += hearers.size
        self.wave_i[hearers] = hw0 = w0[fpos]
        self.wave_t[hearers] = hw1 = w1[fpos]
        self.kernel.waves.relay(hearers, hw0, hw1)
        pings = PingBatch(counts[g], starts[g], order, snd)
        if self._per_agent:
            self._relay_agents(hearers, pings)
        else:
            self.primitive.vector_relay(self, hearers, pings)
        self._schedule_broadcasts(hearers)

    def _send(self, t: int, b: np.ndarray) -> None:
        if b.size == 0:
            return
        p = self.params
        ch = self.channel
        self.active[b] = False
        self.bpending[b] = -1
        self.busy[b] = t + p.t_ref
        self.kernel.n_broadcasts += b.size
        bw0 = self.wave_i[b]
        bw1 = self.wave_t[b]
        starts = self.indptr[b]
        lens = self.indptr[b + 1] - starts
        total = int(lens.sum())
        ch.n_sent += total
        rep = np.repeat(np.arange(b.size), lens)
        offs = np.cumsum(lens) - lens
        eidx = np.repeat(starts - offs, lens)
        eidx += np.arange(total)
        recv = self.indices[eidx]
        snd = b[rep]
        lost = None
        if self._ploss is not None:
            u = keyed.uniform_arrays(self.keys.loss, snd, keyed.time_key(t), recv)
            pl = self._ploss[eidx] if isinstance(self._ploss, np.ndarray) else self._ploss
            lost = u < pl
            ch.n_lost += int(lost.sum())
        arrival = (t + self._delay[eidx]) if self._delay is not None else t + self._d0
        deaf = self.busy[recv] > arrival
        if lost is not None:
            deaf &= ~lost
            ok = ~(lost | deaf)
        else:
            ok = ~deaf
        if self._trace:
            pos = eidx - starts[rep]
            self._trace_send(t, b, bw0, bw1, rep, pos, recv, snd, arrival, lost, deaf)
        if not ok.any():
            return
        if lost is not None or deaf.any():
            recv, rep, snd = recv[ok], rep[ok], snd[ok]
        m = recv.size
        seq = np.arange(self._seq, self._seq + m, dtype=np.int64)
        self._seq += m
        item = (recv, snd, bw0[rep], bw1[rep], seq)
        if self._delay is None:
            self._file_pings(t + self._d0, item)
            return
        arr = arrival[ok]
        for a in np.unique(arr).tolist():
            sel = arr == a
            self._file_pings(a, tuple(c[sel] for c in item))

    def _file_pings(self, t: int, item: tuple[np.ndarray, ...]) -> None:
        lst = self._dl.get(t)
        if lst is None:
            self._dl[t] = [item]
            if t != self._now:
                self._push(t)
        else:
            lst.append(item)

    def _expire(self, t: int) -> None:
        entries = self._tm.pop(t, None)
        if entries is None:
            return
        a = np.asarray(entries[0], dtype=np.int64)
        due = a[self._tkey[a] == np.asarray(entries[1], dtype=np.int64)]
        if due.size == 0:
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
        self.kernel.n_initiations += fa.size
        self.wave_i[fa] = fa
        self.wave_t[fa] = t
        self.kernel.waves.initiate(fa, t)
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
            self.kernel.n_initiations += busy_agents.size
            ref = busy_agents[~self.active[busy_agents]]
            if self._trace and ref.size:
                rows = self._inactive_row[ref]
                self._withdrawn.extend(rows[rows >= 0].tolist())
            self.active[ref] = True
            self.busy[ref] = t + p.t_activate + p.t_ref
            self.wave_i[ref] = ref
            self.wave_t[ref] = t
            self.kernel.waves.initiate(ref, t)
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
