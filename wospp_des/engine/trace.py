"""Event traces: what happened, to whom, when, and on which wave.

Tracing is opt-in. When it is off nothing is recorded, so long runs need no memory
proportional to the horizon. When it is on, the :class:`Recorder` appends plain tuples
during the run, packs them into column arrays every :data:`CHUNK_ROWS` rows, and
:meth:`Recorder.to_frame` builds one DataFrame at the end; or, given a sink
(:meth:`Recorder.stream`), hands the trace out in sorted chunks while the run goes, so
that memory stays bounded by a chunk whatever the length of the trace.

Schema (:data:`TRACE_COLUMNS`), one row per event:

==================  ==========================================================
``time``            simulation time (steps)
``agent``           the agent the event happened to (graph node id)
``event``           one of :class:`EventKind` (a categorical of its values)
``sender``          the agent whose ping this is (ping events; for ``relay`` the
                    first ping heard), else missing
``wave_initiator``  the agent that started the wave the event belongs to
``wave_start``      the time that wave was started
==================  ==========================================================

Event kinds (:class:`EventKind`; members are the strings below):

``initiate``   the agent's timer fired and it became active (Initiate block ran)
``hear``       an inactive agent heard a ping (one row per ping heard at once)
``relay``      the agent became active because it heard a ping (Relay block ran)
``broadcast``  the agent sent its ping and became refractory
``inactive``   the agent's refractory period ended
``lost``       a ping was lost on the link to this agent (time: broadcast time)
``busy``       a ping arrived while the agent was active or refractory: not heard
``deferred``   the timer expired while busy and waits (expiry rule ``defer``)
``skipped``    the timer expired while busy; Initiate ran silently (rule ``skip``)
``silent``     the agent's code block made it inactive again without a ping
``fail``       the agent stopped (no sending, no hearing)
``join``       the agent started taking part

The wave tag is the simulator's omniscient bookkeeping for analysis; agents never see
it. A relay adopts the wave of the first ping it heard (pings heard at the same instant
are ordered by sender index).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from enum import StrEnum
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "CHUNK_ROWS",
    "EVENT_KINDS",
    "STAGE_ROWS",
    "TRACE_COLUMNS",
    "EventKind",
    "Recorder",
    "agent_timeline",
    "wave_table",
]


class EventKind(StrEnum):
    """The kinds of trace events (the module docstring says what each means).

    Members are strings: ``EventKind.RELAY == "relay"``, and a trace's ``event``
    column holds the plain values, in this order as its categories.
    """

    INITIATE = "initiate"
    HEAR = "hear"
    RELAY = "relay"
    BROADCAST = "broadcast"
    INACTIVE = "inactive"
    LOST = "lost"
    BUSY = "busy"
    DEFERRED = "deferred"
    SKIPPED = "skipped"
    SILENT = "silent"
    FAIL = "fail"
    JOIN = "join"


#: The values of :class:`EventKind`, in order (the categories of the ``event`` column).
EVENT_KINDS: tuple[str, ...] = tuple(kind.value for kind in EventKind)
TRACE_COLUMNS = ("time", "agent", "event", "sender", "wave_initiator", "wave_start")


#: Rows a recorder holds before it hands a chunk to its sink (when it has one).
CHUNK_ROWS = 100_000
#: Rows a recorder stages as tuples (about 150 bytes each) before packing them.
STAGE_ROWS = 10_000

_CODE = {kind: code for code, kind in enumerate(EVENT_KINDS)}


class Recorder:
    """Collects trace rows during a run, in compact column arrays.

    Rows ``(time, agent, event, sender, wave_initiator, wave_start)`` (agent indices)
    are appended as tuples to :attr:`rows`, the hot path, and every :data:`STAGE_ROWS`
    rows packed into column arrays of 49 bytes a row (a row index stays valid for
    :meth:`withdraw`); :meth:`to_frame` maps indices to node ids at the end.

    With a ``sink`` (:meth:`stream`) the trace goes out in chunks while the run goes:
    once ``chunk_rows`` rows are held, every row before the current time is handed to
    the sink as a frame of the :meth:`to_frame` schema, sorted, and dropped. No row is
    ever recorded for a time before the current one and only rows for later times are
    withdrawn (the ``inactive`` recorded in advance), so the chunks laid end to end are
    exactly the frame :meth:`to_frame` would give, and memory stays bounded by a chunk.

    Parameters
    ----------
    labels
        Node id of each agent index.
    chunk_rows
        Rows held, streaming, before a chunk is handed out (:data:`CHUNK_ROWS`); rows
        are packed every ``min(chunk_rows, STAGE_ROWS)``.
    """

    __slots__ = (
        "_base",
        "_children",
        "_clock",
        "_cut",
        "_gone",
        "_held",
        "_owner",
        "_sink",
        "_streamed",
        "chunk_rows",
        "labels",
        "rows",
        "stage_rows",
    )

    def __init__(self, labels: Sequence[Any], *, chunk_rows: int | None = None) -> None:
        self.labels = list(labels)
        self.rows: list[tuple | None] = []
        self.chunk_rows = self.stage_rows = 0
        self._chunk(chunk_rows if chunk_rows is not None else CHUNK_ROWS)
        self._base = 0  # row index of rows[0]
        self._held: list[tuple[np.ndarray, ...]] = []  # packed (index, t, a, e, s, w0, w1)
        self._gone: set[int] = set()  # withdrawn rows among the packed ones
        self._children: list[Recorder] = []
        self._owner: Recorder | None = None
        self._sink: Callable[[pd.DataFrame], None] | None = None
        self._clock: Callable[[], float] | None = None
        self._streamed = 0
        self._cut = -np.inf  # rows before this time were handed to the sink

    def event(
        self, time: float, agent: int, kind: str, wave: tuple | None, sender: int = -1
    ) -> int:
        """Record an agent event; returns the row index (so it can be withdrawn).

        ``kind`` is an :class:`EventKind` or its value (the engine passes the values
        as literals, which keeps the traced hot path free of enum look-ups).
        """
        w0, w1 = wave if wave is not None else (-1, np.nan)
        rows = self.rows
        rows.append((time, agent, kind, sender, w0, w1))
        row = self._base + len(rows) - 1
        if len(rows) >= self.stage_rows:
            self._packed()
        return row

    def ping_event(self, time: float, agent: int, kind: str, sender: int, wave: tuple) -> None:
        """Record a ping event (``hear``, ``lost``, ``busy``) of ``sender``'s ping."""
        rows = self.rows
        rows.append((time, agent, kind, sender, wave[0], wave[1]))
        if len(rows) >= self.stage_rows:
            self._packed()

    def withdraw(self, row: int) -> None:
        """Remove a row recorded in advance that did not happen (e.g. an ``inactive``)."""
        i = row - self._base
        if i >= 0:
            self.rows[i] = None
        else:
            self._gone.add(row)

    def time_of(self, row: int) -> float | None:
        """The time of a row still held, or None (withdrawn, or handed to the sink)."""
        i = row - self._base
        if i >= 0:
            rec = self.rows[i]
            return None if rec is None else float(rec[0])
        if row in self._gone:
            return None
        for block in self._held:
            j = int(np.searchsorted(block[0], row))
            if j < block[0].size and block[0][j] == row:
                return float(block[1][j])
        return None

    def adopt(self, child: Recorder) -> None:
        """Take ``child``'s rows into this trace (a composition's layer).

        Its rows follow this recorder's own among rows of the same time, and stream out
        through this recorder's sink.
        """
        child._owner = self
        child._chunk(min(child.chunk_rows, self.chunk_rows))
        self._children.append(child)

    def stream(
        self,
        sink: Callable[[pd.DataFrame], None],
        clock: Callable[[], float],
        *,
        chunk_rows: int | None = None,
    ) -> None:
        """Hand the trace to ``sink`` in chunks during the run (see the class docstring).

        ``clock`` gives the current simulation time; :meth:`close` hands out the rest.
        ``chunk_rows`` replaces the chunk size of this recorder and its children.
        """
        self._sink = sink
        self._clock = clock
        if chunk_rows is not None:
            for rec in (self, *self._children):
                rec._chunk(chunk_rows)

    @property
    def streaming(self) -> bool:
        """True once :meth:`stream` has given the recorder a sink."""
        return self._sink is not None

    def close(self, until: float = np.inf) -> int:
        """Hand every remaining row up to ``until`` to the sink; returns the rows streamed.

        A trace without rows hands out one empty frame, so that the sink always sees
        the schema.
        """
        if self._sink is None:
            raise RuntimeError("close() needs a sink: call stream() first")
        frame = self._take(np.inf, until)
        if len(frame) or not self._streamed:
            self._streamed += len(frame)
            self._sink(frame)
        return self._streamed

    def to_frame(self, until: float = np.inf) -> pd.DataFrame:
        """The trace as a DataFrame sorted stably by time (ties keep event order).

        Rows recorded in advance for times after ``until`` (an ``inactive`` beyond the
        horizon) are left out.
        """
        if self._sink is not None:
            raise RuntimeError("the trace was streamed to its sink; it is not kept")
        blocks = [self._columns()] + [c._columns() for c in self._children]
        return self._frame(tuple(np.concatenate(c) for c in zip(*blocks, strict=True)), until)

    # -- packing and streaming -----------------------------------------------------------
    def _chunk(self, rows: int) -> None:
        self.chunk_rows = max(1, int(rows))
        self.stage_rows = min(self.chunk_rows, STAGE_ROWS)

    def _packed(self) -> None:
        """Pack the staged rows into column arrays; stream a chunk if enough are held."""
        rows = self.rows
        if rows:
            index = np.arange(self._base, self._base + len(rows), dtype=np.int64)
            keep = [i for i, r in enumerate(rows) if r is not None]
            if len(keep) < len(rows):
                index = index[keep]
                rows = [rows[i] for i in keep]
            if rows:
                t, a, e, s, wi, ws = zip(*rows, strict=True)
                times = np.asarray(t, dtype=np.float64)
                root = self._owner if self._owner is not None else self
                if times.min() < root._cut:
                    raise RuntimeError(
                        f"trace row for time {times.min()} recorded after the trace up to "
                        f"{root._cut} was streamed"
                    )
                self._held.append(
                    (
                        index,
                        times,
                        np.asarray(a, dtype=np.int64),
                        pd.Categorical(e, categories=EVENT_KINDS).codes.astype(np.int8),
                        np.asarray(s, dtype=np.int64),
                        np.asarray(wi, dtype=np.int64),
                        np.asarray(ws, dtype=np.float64),
                    )
                )
            self._base += len(self.rows)
            self.rows.clear()
        root = self._owner if self._owner is not None else self
        if root._sink is not None and root._held_rows() >= root.chunk_rows:
            assert root._clock is not None
            root._cut = root._clock()
            frame = root._take(root._cut, np.inf)
            if len(frame):
                root._streamed += len(frame)
                root._sink(frame)

    def _held_rows(self) -> int:
        own = sum(b[0].size for b in self._held) + len(self.rows)
        return own + sum(c._held_rows() for c in self._children)

    def _columns(self) -> tuple[np.ndarray, ...]:
        """All held rows as one block (staged ones packed, withdrawn ones dropped)."""
        if self.rows:
            self._packed_only()
        blocks = self._held
        if not blocks:
            empty_i, empty_f = np.empty(0, np.int64), np.empty(0, np.float64)
            return (empty_i, empty_f, empty_i, np.empty(0, np.int8), empty_i, empty_i, empty_f)
        cols = tuple(np.concatenate(c) for c in zip(*blocks, strict=True))
        if self._gone:
            keep = ~np.isin(cols[0], np.fromiter(self._gone, np.int64, len(self._gone)))
            cols = tuple(c[keep] for c in cols)
            self._gone.clear()
        self._held = [cols]
        return cols

    def _packed_only(self) -> None:
        sink, self._sink = self._sink, None
        owner, self._owner = self._owner, None
        try:
            self._packed()
        finally:
            self._sink, self._owner = sink, owner

    def _take(self, before: float, until: float) -> pd.DataFrame:
        """Remove and return the rows with time < ``before`` (and <= ``until``), sorted."""
        parts = []
        for rec in (self, *self._children):
            cols = rec._columns()
            out = cols[1] < before
            parts.append(tuple(c[out] for c in cols))
            rest = ~out
            rec._held = [tuple(c[rest] for c in cols)] if rest.any() else []
        cols = tuple(np.concatenate(c) for c in zip(*parts, strict=True))
        return self._frame(cols, until)

    def _frame(self, cols: tuple[np.ndarray, ...], until: float) -> pd.DataFrame:
        """The trace frame of packed rows (index, t, a, e, s, w0, w1) up to ``until``."""
        _, t, a, e, s, wi, ws = cols
        keep = t <= until
        if not keep.all():
            t, a, e, s, wi, ws = (c[keep] for c in (t, a, e, s, wi, ws))
        if not t.size:
            frame = pd.DataFrame(
                {
                    c: pd.Series(dtype="float64" if c in ("time", "wave_start") else "object")
                    for c in TRACE_COLUMNS
                }
            )
            frame["event"] = pd.Categorical([], categories=EVENT_KINDS)
            return frame
        labels = np.asarray(self.labels, dtype=object)
        dtype = label_dtype(self.labels)

        def lab(idx: np.ndarray) -> pd.Series:
            out = pd.Series(labels[np.where(idx >= 0, idx, 0)], dtype=dtype)
            return out.where(idx >= 0)

        frame = pd.DataFrame(
            {
                "time": t,
                "agent": pd.Series(labels[a], dtype=dtype),
                "event": pd.Categorical.from_codes(e, categories=pd.Index(EVENT_KINDS)),
                "sender": lab(s),
                "wave_initiator": lab(wi),
                "wave_start": ws,
            }
        )
        return frame.sort_values("time", kind="stable", ignore_index=True)


def label_dtype(labels: Sequence[Any]) -> str:
    """The pandas dtype of a trace's agent labels: ``"Int64"`` for integers, else object."""
    if labels and all(isinstance(v, int | np.integer) for v in labels):
        return "Int64"
    return "object"


def wave_table(trace: pd.DataFrame, n_agents: int) -> pd.DataFrame:
    """One row per wave: who started it, how far it got, and whether it collided.

    Parameters
    ----------
    trace
        A trace DataFrame (schema :data:`TRACE_COLUMNS`).
    n_agents
        Number of agents the wave could reach (the swarm size).

    Returns
    -------
    DataFrame
        Columns ``wave_initiator, wave_start, reached`` (agents that initiated or
        relayed on the wave), ``coverage`` (reached / n_agents), ``end`` (time of the
        wave's last broadcast), ``complete`` (coverage == 1), ``collided`` (some ping
        of the wave arrived at an agent busy with a *different* wave), ``died`` (not
        complete), ``reentries`` (activations of an agent for the wave beyond its
        first: the wave came back to agents that had already relayed it, see
        ``docs/waves.md``) and ``reentrant`` (``reentries > 0``). Summed over waves,
        ``reentries`` is the run summary's ``reentries``.
    """
    acts = trace[trace["event"].isin(["initiate", "relay"])]
    keys = ["wave_initiator", "wave_start"]
    if acts.empty:
        return pd.DataFrame(
            columns=[
                *keys,
                "reached",
                "coverage",
                "end",
                "complete",
                "collided",
                "died",
                "reentries",
                "reentrant",
            ]
        )
    g = acts.groupby(keys, sort=True, dropna=False)
    out = g["agent"].nunique().rename("reached").to_frame()
    activations = g["agent"].size()
    bc = trace[trace["event"] == "broadcast"].groupby(keys, dropna=False)["time"].max()
    out["coverage"] = out["reached"] / n_agents
    out["end"] = bc.reindex(out.index)
    out["complete"] = out["reached"] >= n_agents
    # A collision: a busy ping whose receiver's current activation is another wave.
    busy = trace[trace["event"] == "busy"]
    collided = set()
    if not busy.empty:
        act_sorted = acts.sort_values("time", kind="stable")
        merged = pd.merge_asof(
            busy.sort_values("time", kind="stable").reset_index(drop=True),
            act_sorted[["time", "agent", *keys]].rename(
                columns={"wave_initiator": "own_initiator", "wave_start": "own_start"}
            ),
            on="time",
            by="agent",
            direction="backward",
        )
        other = merged[
            merged["own_initiator"].notna()
            & (
                (merged["own_initiator"] != merged["wave_initiator"])
                | (merged["own_start"] != merged["wave_start"])
            )
        ]
        collided = set(zip(other["wave_initiator"], other["wave_start"], strict=True))
        collided |= set(zip(other["own_initiator"], other["own_start"], strict=True))
    out["collided"] = [k in collided for k in out.index]
    out["died"] = ~out["complete"]
    out["reentries"] = (activations - out["reached"]).astype(int)
    out["reentrant"] = out["reentries"] > 0
    return out.reset_index()


def agent_timeline(trace: pd.DataFrame, agent: Any) -> pd.DataFrame:
    """All events of one agent, in time order (ping events it received included)."""
    return trace[trace["agent"] == agent].reset_index(drop=True)
