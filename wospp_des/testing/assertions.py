"""Assertions on event traces, for a Result, a trace DataFrame or a stored ``traces.parquet``.

Each takes a *trace source* (:mod:`wospp_des.testing.traces`) and raises
``AssertionError`` with a message that names the first offending run (for a stored
trace of several), agent, time and event, in plain numbers. A trace of several runs is
checked run by run. They raise ``AssertionError`` themselves rather than using
``assert``, so the messages stay theirs under pytest's assertion rewriting and under
``python -O``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wospp_des.testing.traces import load_trace, one_run, plain, runs_of

if TYPE_CHECKING:
    import networkx as nx
    import pandas as pd

__all__ = [
    "assert_every_wave_complete",
    "assert_hears_follow_broadcasts",
    "assert_no_hearing_while_busy",
    "assert_relays_follow_broadcasts",
    "assert_relays_follow_hears",
    "assert_sequence",
]


def _where(run_id: Any) -> str:
    return "" if run_id is None else f"run {run_id}: "


def _n_agents(source: Any, n_agents: int | None) -> Callable[[Any], int]:
    """The swarm size of each run: given, the Result's, or from ``runs.parquet`` beside."""
    if n_agents is not None:
        return lambda _run: int(n_agents)
    if hasattr(source, "n_agents") and getattr(source, "trace", None) is not None:
        return lambda _run: int(source.n_agents)
    runs_table = getattr(source, "runs", None)
    if getattr(source, "traces", None) is not None and runs_table is not None:
        sizes = dict(zip(runs_table["run_id"], runs_table["n_agents"].astype(int), strict=True))
        return lambda run: int(sizes[run])
    if isinstance(source, str | Path):
        path = Path(source)
        folder = path if (path / "runs.parquet").exists() else path.parent
        if (folder / "runs.parquet").exists():
            import pandas as pd

            runs = pd.read_parquet(folder / "runs.parquet", columns=["run_id", "n_agents"])
            sizes = {r: int(n) for r, n in zip(runs["run_id"], runs["n_agents"], strict=True)}
            return lambda run: sizes[run]
    raise ValueError("pass n_agents= (the swarm size): a bare trace does not record it")


def assert_every_wave_complete(
    source: Any, *, min_coverage: float = 1.0, n_agents: int | None = None
) -> None:
    """Every wave reached at least ``min_coverage`` of the agents.

    ``n_agents`` (the swarm size) comes from a Result, from the ``runs`` of loaded
    results, or from the ``runs.parquet`` beside a stored trace; give it for a bare
    trace DataFrame.
    """
    from wospp_des.engine.trace import wave_table

    size = _n_agents(source, n_agents)
    for run_id, trace in runs_of(source):
        waves = wave_table(trace, size(run_id))
        if not len(waves):
            raise AssertionError(f"{_where(run_id)}no wave was started")
        bad = waves[waves["coverage"] < min_coverage]
        if bad.empty:
            continue
        first = bad.iloc[0]
        raise AssertionError(
            f"{_where(run_id)}{len(bad)} of {len(waves)} waves reached less than "
            f"{min_coverage:.0%} of the agents; first: started by agent "
            f"{plain(first['wave_initiator'])} at t={plain(first['wave_start'])}, "
            f"coverage {float(first['coverage']):.2f}"
        )


def assert_no_hearing_while_busy(source: Any) -> None:
    """No agent heard a ping (or relayed) while active or refractory.

    Walks each agent's events: after ``initiate``/``relay`` the agent is busy until its
    ``inactive`` event (or ``silent``, or ``fail``); a ``hear`` in between is a
    violation.
    """
    for run_id, trace in runs_of(source):
        for agent, rows in trace.groupby("agent", sort=False, observed=True):
            busy = False
            for t, ev in zip(rows["time"], rows["event"].astype(str), strict=True):
                if ev in ("inactive", "silent", "fail"):
                    busy = False
                elif ev == "hear" and busy:
                    raise AssertionError(
                        f"{_where(run_id)}agent {plain(agent)} heard a ping at t={plain(t)} "
                        "while busy"
                    )
                elif ev in ("relay", "initiate"):
                    busy = True


def assert_hears_follow_broadcasts(
    source: Any,
    graph: nx.Graph | Mapping[Any, nx.Graph],
    delay: float | Callable[[Any, Any], float] = 0,
) -> None:
    """Every ``hear`` follows a broadcast by a neighbour exactly that link's delay earlier.

    ``delay`` is a constant or a function ``(sender, receiver) -> delay``. On a
    directed graph the link must run from the sender to the receiver. For a stored
    trace of several runs on different graphs, ``graph`` maps each ``run_id`` to its
    graph.
    """
    for run_id, trace in runs_of(source):
        g = graph[run_id] if isinstance(graph, Mapping) else graph
        adj = g.succ if g.is_directed() else g.adj
        is_bc = trace["event"] == "broadcast"
        bc = set(zip(trace.loc[is_bc, "agent"], trace.loc[is_bc, "time"], strict=True))
        hears = trace[trace["event"] == "hear"]
        for t, a, s in zip(hears["time"], hears["agent"], hears["sender"], strict=True):
            where = f"{_where(run_id)}agent {plain(a)} heard {plain(s)} at t={plain(t)}"
            if s not in adj or a not in adj[s]:
                raise AssertionError(f"{where}, but there is no link from {plain(s)}")
            d = delay(s, a) if callable(delay) else delay
            if (s, t - d) not in bc:
                raise AssertionError(
                    f"{where}, but {plain(s)} did not broadcast at t={plain(t - d)}"
                )


def assert_relays_follow_hears(source: Any) -> None:
    """Every ``relay`` follows a ping the agent heard at that instant.

    A relay's ``sender`` is the first ping heard: the trace must hold a ``hear`` of
    that agent, from that sender, at the same time, before the relay (and with the same
    wave tag, where the trace has one).
    """
    for run_id, trace in runs_of(source):
        tag = "wave_initiator" in trace.columns and "wave_start" in trace.columns
        heard: set[tuple] = set()
        cols = [trace["time"], trace["agent"], trace["event"].astype(str), trace["sender"]]
        if tag:
            cols += [trace["wave_initiator"], trace["wave_start"]]
        for row in zip(*cols, strict=True):
            t, a, ev, s = row[:4]
            key = (t, a, s, *row[4:])
            if ev == "hear":
                heard.add(key)
            elif ev == "relay" and key not in heard:
                raise AssertionError(
                    f"{_where(run_id)}agent {plain(a)} relayed at t={plain(t)} without hearing "
                    f"a ping from {plain(s)} at that instant"
                    + (f" on the wave of agent {plain(row[4])} at t={plain(row[5])}" if tag else "")
                )


def assert_relays_follow_broadcasts(
    source: Any,
    graph: nx.Graph | Mapping[Any, nx.Graph],
    delay: float | Callable[[Any, Any], float] = 0,
) -> None:
    """Every relay follows a heard ping, and every hear a neighbour's broadcast.

    :func:`assert_relays_follow_hears` and :func:`assert_hears_follow_broadcasts`
    together: the chain broadcast -> hear (the link's delay later) -> relay.
    """
    trace = load_trace(source)
    assert_hears_follow_broadcasts(trace, graph, delay)
    assert_relays_follow_hears(trace)


def assert_sequence(source: Any, expected: Sequence[tuple], *, run_id: Any = None) -> None:
    """The trace contains ``expected`` as an ordered subsequence.

    Each item is ``(agent, event)`` or ``(time, agent, event)``. ``run_id`` picks one
    run of a stored trace of several.
    """
    trace: pd.DataFrame = one_run(source, run_id)
    rows = zip(trace["time"], trace["agent"], trace["event"].astype(str), strict=True)
    i = 0
    for t, a, e in rows:
        if i == len(expected):
            break
        want = tuple(expected[i])
        if (len(want) == 2 and (a, e) == want) or (len(want) == 3 and (t, a, e) == want):
            i += 1
    if i < len(expected):
        after = "the start of the trace" if i == 0 else _item(expected[i - 1])
        raise AssertionError(
            f"event sequence not found from item {i}: {_item(expected[i])} after {after}"
        )


def _item(item: Sequence[Any]) -> str:
    """An expected trace item in plain numbers: ``(4, 1, relay)``."""
    return "(" + ", ".join(v if isinstance(v, str) else plain(v) for v in item) + ")"
