"""Event traces: what happened, to whom, when, and on which wave.

Tracing is opt-in. When it is off nothing is recorded, so long runs need no memory
proportional to the horizon. When it is on, the :class:`Recorder` appends plain tuples
during the run and :meth:`Recorder.to_frame` builds one DataFrame at the end.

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

from collections.abc import Sequence
from enum import StrEnum
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "EVENT_KINDS",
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


class Recorder:
    """Collects trace rows during a run.

    Rows are tuples ``(time, agent, event, sender, wave_initiator, wave_start)`` with
    agent indices; :meth:`to_frame` maps indices to node ids.
    """

    __slots__ = ("labels", "rows")

    def __init__(self, labels: Sequence[Any]) -> None:
        self.labels = list(labels)
        self.rows: list[tuple | None] = []

    def event(
        self, time: float, agent: int, kind: str, wave: tuple | None, sender: int = -1
    ) -> int:
        """Record an agent event; returns the row index (so it can be withdrawn).

        ``kind`` is an :class:`EventKind` or its value (the engine passes the values
        as literals, which keeps the traced hot path free of enum look-ups).
        """
        w0, w1 = wave if wave is not None else (-1, np.nan)
        self.rows.append((time, agent, kind, sender, w0, w1))
        return len(self.rows) - 1

    def ping_event(self, time: float, agent: int, kind: str, sender: int, wave: tuple) -> None:
        """Record a ping event (``hear``, ``lost``, ``busy``) of ``sender``'s ping."""
        self.rows.append((time, agent, kind, sender, wave[0], wave[1]))

    def withdraw(self, row: int) -> None:
        """Remove a row recorded in advance that did not happen (e.g. an ``inactive``)."""
        self.rows[row] = None

    def to_frame(self, until: float = np.inf) -> pd.DataFrame:
        """The trace as a DataFrame sorted stably by time (ties keep event order).

        Rows recorded in advance for times after ``until`` (an ``inactive`` beyond the
        horizon) are left out.
        """
        rows = [r for r in self.rows if r is not None and r[0] <= until]
        if not rows:
            cols = {
                c: pd.Series(dtype="float64" if c in ("time", "wave_start") else "object")
                for c in TRACE_COLUMNS
            }
            df = pd.DataFrame(cols)
            df["event"] = pd.Categorical([], categories=EVENT_KINDS)
            return df
        t, a, e, s, wi, ws = zip(*rows, strict=True)
        labels = np.asarray(self.labels, dtype=object)
        s_arr = np.asarray(s)
        wi_arr = np.asarray(wi)

        def lab(idx: np.ndarray) -> pd.Series:
            out = pd.Series(labels[np.where(idx >= 0, idx, 0)], dtype=_label_dtype(self.labels))
            return out.where(idx >= 0)

        df = pd.DataFrame(
            {
                "time": np.asarray(t, dtype=float),
                "agent": pd.Series(labels[np.asarray(a)], dtype=_label_dtype(self.labels)),
                "event": pd.Categorical(e, categories=EVENT_KINDS),
                "sender": lab(s_arr),
                "wave_initiator": lab(wi_arr),
                "wave_start": np.asarray(ws, dtype=float),
            }
        )
        return df.sort_values("time", kind="stable", ignore_index=True)


def _label_dtype(labels: Sequence[Any]) -> str:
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
