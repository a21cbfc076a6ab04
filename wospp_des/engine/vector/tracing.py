"""Trace rows of the vector engine, in the order the SimPy engine's recorder writes them.

A mixin of :class:`~wospp_des.engine.vector.core.ArraySimulation`: rows are
appended as integer column arrays while the run goes and turned into the trace frame
of :meth:`Recorder.to_frame` at the end.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from wospp_des.engine.trace import EVENT_KINDS, TRACE_COLUMNS, Recorder, label_dtype
from wospp_des.engine.vector.state import ArrayState

__all__: list[str] = []

_KIND = {k: i for i, k in enumerate(EVENT_KINDS)}


class TraceRows(ArrayState):
    """Trace bookkeeping of a vector simulation (its rows, in recorder order)."""

    def _emit(self, t: Any, agent: Any, kind: str, sender: Any, w0: Any, w1: Any) -> int:
        """Append trace rows (arrays broadcast); returns the index of the first one."""
        agent = np.asarray(agent, dtype=np.int64)
        m = agent.size
        cols = tuple(
            np.broadcast_to(np.asarray(c, dtype=np.int64), (m,))
            for c in (t, agent, _KIND[kind], sender, w0, w1)
        )
        return self._emit_cols(cols)

    def _emit_cols(self, cols: tuple[np.ndarray, ...]) -> int:
        start = self._n_rows
        self._rows.append(cols)
        self._n_rows += cols[0].size
        return start

    def _trace_send(self, t, b, bw0, bw1, rep, pos, recv, snd, arrival, lost, deaf) -> None:
        k = b.size
        rows_t = [np.full(k, t), np.full(k, t + self.params.t_ref)]
        rows_a = [b, b]
        rows_e = [np.full(k, _KIND["broadcast"]), np.full(k, _KIND["inactive"])]
        rows_s = [np.full(k, -1), np.full(k, -1)]
        rows_w0 = [bw0, bw0]
        rows_w1 = [bw1, bw1]
        key1 = [np.arange(k), np.arange(k)]
        key2 = [np.zeros(k, dtype=np.int64), np.ones(k, dtype=np.int64)]
        arrival = np.broadcast_to(arrival, recv.shape)
        for mask, kind, when in (
            (lost, "lost", np.full(recv.size, t)),
            (deaf, "busy", arrival),
        ):
            if mask is None or not mask.any():
                continue
            rows_t.append(when[mask])
            rows_a.append(recv[mask])
            rows_e.append(np.full(int(mask.sum()), _KIND[kind]))
            rows_s.append(snd[mask])
            rows_w0.append(bw0[rep[mask]])
            rows_w1.append(bw1[rep[mask]])
            key1.append(rep[mask])
            key2.append(pos[mask] + 2)
        k1 = np.concatenate(key1)
        k2 = np.concatenate(key2)
        order = np.lexsort((k2, k1))
        cols = tuple(
            np.concatenate(c).astype(np.int64)[order]
            for c in (rows_t, rows_a, rows_e, rows_s, rows_w0, rows_w1)
        )
        start = self._emit_cols(cols)
        # row index of each broadcaster's "inactive" row, for a later withdrawal
        is_inactive = cols[2] == _KIND["inactive"]
        where = np.flatnonzero(is_inactive)
        self._inactive_row[cols[1][where]] = start + where

    def _trace_hear(self, t, recv, snd, w0, w1, seq, uniq, starts, wake, deaf_u) -> None:
        # group of each ping (groups: receivers sorted by index, as ``uniq``)
        by_seq = np.argsort(recv, kind="stable")  # each receiver's pings in seq order
        sizes = np.diff(np.concatenate((starts, [recv.size])))
        grp = np.empty(recv.size, dtype=np.int64)
        grp[by_seq] = np.repeat(np.arange(uniq.size), sizes)
        rank_of_group = np.empty(uniq.size, dtype=np.int64)
        rank_of_group[wake] = np.arange(uniq.size)
        rr = rank_of_group[grp]
        deaf = deaf_u[grp]
        # deaf receivers record "busy" rows in arrival order, hearers "hear" rows by sender
        sub = np.where(deaf, seq, snd)
        kind = np.where(deaf, _KIND["busy"], _KIND["hear"])
        cols = [np.full(recv.size, t), recv, kind, snd, w0, w1]
        key_r, key_s = rr, sub
        hear_g = np.flatnonzero(~deaf_u)
        if hear_g.size:
            # the relay row of each hearer: its first (lowest) sender's wave
            ping_of = np.full(uniq.size, -1, dtype=np.int64)
            cand = np.flatnonzero(~deaf)
            o = cand[np.lexsort((snd[cand], grp[cand]))]
            g_o = grp[o]
            head = np.concatenate(([True], g_o[1:] != g_o[:-1]))
            ping_of[g_o[head]] = o[head]
            f = ping_of[hear_g]
            big = np.iinfo(np.int64).max
            relay = [
                np.full(hear_g.size, t),
                uniq[hear_g],
                np.full(hear_g.size, _KIND["relay"]),
                snd[f],
                w0[f],
                w1[f],
            ]
            cols = [np.concatenate((c, r)) for c, r in zip(cols, relay, strict=True)]
            key_r = np.concatenate((key_r, rank_of_group[hear_g]))
            key_s = np.concatenate((key_s, np.full(hear_g.size, big)))
        order = np.lexsort((key_s, key_r))
        self._emit_cols(tuple(np.asarray(c, dtype=np.int64)[order] for c in cols))

    def _trace_frame(self) -> pd.DataFrame:
        """The trace as :meth:`Recorder.to_frame` builds it from the same rows."""
        if not self._rows:
            return Recorder(self.labels).to_frame(self.horizon)
        t, a, e, s, wi, ws = (np.concatenate(c) for c in zip(*self._rows, strict=True))
        keep = np.ones(t.size, dtype=bool)
        if self._withdrawn:
            keep[np.asarray(self._withdrawn, dtype=np.int64)] = False
        keep &= t <= self.horizon
        if not keep.any():
            return Recorder(self.labels).to_frame(self.horizon)
        t, a, e, s, wi, ws = (c[keep] for c in (t, a, e, s, wi, ws))
        labels = np.asarray(self.labels, dtype=object)
        dtype = label_dtype(self.labels)

        def lab(idx: np.ndarray) -> pd.Series:
            out = pd.Series(labels[np.where(idx >= 0, idx, 0)], dtype=dtype)
            return out.where(idx >= 0)

        ws_f = np.where(wi >= 0, ws.astype(float), np.nan)
        df = pd.DataFrame(
            {
                "time": t.astype(float),
                "agent": pd.Series(labels[a], dtype=dtype),
                "event": pd.Categorical.from_codes(e, categories=list(EVENT_KINDS)),  # type: ignore[call-overload]
                "sender": lab(s),
                "wave_initiator": lab(wi),
                "wave_start": ws_f,
            }
        )
        assert tuple(df.columns) == TRACE_COLUMNS
        return df.sort_values("time", kind="stable", ignore_index=True)
