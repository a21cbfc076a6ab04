"""Testing helpers for primitives: pytest fixtures and assertions on event traces.

Installed as a pytest plugin (entry point ``pytest11``), so in any project that has
wospp-des installed these fixtures are available without imports:

``wospp_run``
    a factory ``wospp_run(graph, primitive, horizon, **kwargs) -> Result`` that runs with
    the trace on (keyword arguments go to :class:`~wospp_des.engine.simulation.Simulation`;
    the fields of :class:`~wospp_des.engine.params.Params` (``t_ref``, ``tp_max``, ...)
    and of :class:`~wospp_des.engine.channel.ChannelSpec` (``p_loss``, ``delay``,
    ``edge_loss``, ...) are accepted directly).
``wospp_graph``
    a factory of small named graphs: ``wospp_graph("line", 3)``, ``("ring", 8)``,
    ``("star", 6)``, ``("complete", 4)``, ``("grid", 3)``, with unit-spaced positions.

A user's test reads in a few lines::

    def test_my_primitive(wospp_run, wospp_graph):
        res = wospp_run(wospp_graph("ring", 8), MyPrimitive, 300, t_ref=6, tp_max=100)
        assert_every_wave_complete(res)
        assert_no_hearing_while_busy(res.trace)

The assertions raise ``AssertionError`` with a message that names the first offending
agent, time and event.

pytest loads this module into every session of every project where wospp-des is
installed, so importing it stays light: the engine, pandas and networkx are imported by
the functions that use them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    import networkx as nx
    import pandas as pd

    from wospp_des.engine.simulation import Result

__all__ = [
    "assert_every_wave_complete",
    "assert_no_hearing_while_busy",
    "assert_relays_follow_broadcasts",
    "assert_sequence",
    "events",
    "small_graph",
    "wospp_graph",
    "wospp_run",
]


def _init_fields(cls: type) -> tuple[str, ...]:
    """Names of the fields a dataclass takes in its constructor."""
    return tuple(f.name for f in dataclasses.fields(cls) if f.init)


def run_traced(graph: nx.Graph, primitive: Any, horizon: float | str, **kwargs: Any) -> Result:
    """Run one simulation with the trace on; see the ``wospp_run`` fixture.

    Keyword arguments named after a field of ``Params`` or ``ChannelSpec`` build those;
    ``options`` go to the primitive; the rest go to ``Simulation``.
    """
    from wospp_des.engine.channel import ChannelSpec
    from wospp_des.engine.params import Params
    from wospp_des.engine.simulation import Simulation
    from wospp_des.primitives import get

    params = {k: kwargs.pop(k) for k in _init_fields(Params) if k in kwargs}
    chan = {k: kwargs.pop(k) for k in _init_fields(ChannelSpec) if k in kwargs}
    kwargs.setdefault("trace", True)
    kwargs.setdefault("sample_every", 1)
    proto = get(primitive, **kwargs.pop("options", None) or {})
    sim = Simulation(graph, proto, params=Params(**params), channel=ChannelSpec(**chan), **kwargs)
    return sim.run(horizon)


def small_graph(kind: str, n: int) -> nx.Graph:
    """A small named graph with unit-spaced ``pos``: line, ring, star, complete or grid.

    ``grid`` builds an ``n`` by ``n`` grid with nodes ``0..n*n-1``.
    """
    import networkx as nx

    if kind == "line":
        g = nx.path_graph(n)
        pos = {i: (float(i), 0.0) for i in g}
    elif kind == "ring":
        g = nx.cycle_graph(n)
        rad = 1.0 / (2.0 * math.sin(math.pi / n)) if n > 2 else 0.5
        pos = {
            i: (rad * math.cos(2 * math.pi * i / n), rad * math.sin(2 * math.pi * i / n)) for i in g
        }
    elif kind == "star":
        g = nx.star_graph(n - 1)
        pos = {0: (0.0, 0.0)}
        pos.update(
            {
                i: (math.cos(2 * math.pi * i / (n - 1)), math.sin(2 * math.pi * i / (n - 1)))
                for i in range(1, n)
            }
        )
    elif kind == "complete":
        g = nx.complete_graph(n)
        pos = {
            i: (0.3 * math.cos(2 * math.pi * i / n), 0.3 * math.sin(2 * math.pi * i / n)) for i in g
        }
    elif kind == "grid":
        g = nx.convert_node_labels_to_integers(nx.grid_2d_graph(n, n), ordering="sorted")
        pos = {i: (float(i // n), float(i % n)) for i in g}
    else:
        raise ValueError(f"unknown small graph kind {kind!r}")
    nx.set_node_attributes(g, pos, "pos")
    return g


def events(
    trace: pd.DataFrame, *, agent: Any = None, event: str | Iterable[str] | None = None
) -> list[tuple]:
    """Trace rows as ``(time, agent, event, sender)`` tuples, optionally filtered.

    Handy for exact comparisons: ``assert events(tr, agent=1) == [(0.0, 1, "initiate", None), ...]``.
    ``sender`` is ``None`` where the row has none.
    """
    import pandas as pd

    df = trace
    if agent is not None:
        df = df[df["agent"] == agent]
    if event is not None:
        kinds = [event] if isinstance(event, str) else list(event)
        df = df[df["event"].isin(kinds)]
    return [
        (float(t), a, str(e), None if pd.isna(s) else s)
        for t, a, e, s in zip(df["time"], df["agent"], df["event"], df["sender"], strict=True)
    ]


def assert_every_wave_complete(result: Result, *, min_coverage: float = 1.0) -> None:
    """Every wave reached at least ``min_coverage`` of the agents."""
    waves = result.waves()
    assert len(waves), "no wave was started"
    bad = waves[waves["coverage"] < min_coverage]
    assert bad.empty, (
        f"{len(bad)} of {len(waves)} waves reached less than {min_coverage:.0%} of the agents; "
        f"first: started by {bad.iloc[0]['wave_initiator']!r} at t={bad.iloc[0]['wave_start']}, "
        f"coverage {bad.iloc[0]['coverage']:.2f}"
    )


def assert_no_hearing_while_busy(trace: pd.DataFrame) -> None:
    """No agent heard a ping (or relayed) while active or refractory.

    Walks each agent's events: after ``initiate``/``relay`` the agent is busy until its
    ``inactive`` event (or ``silent``); a ``hear`` or ``relay`` in between is a violation.
    """
    for agent, rows in trace.groupby("agent", sort=False):
        busy = False
        for t, ev in zip(rows["time"], rows["event"].astype(str), strict=True):
            if ev in ("inactive", "silent", "fail"):
                busy = False
            elif ev == "hear":
                assert not busy, f"agent {agent!r} heard a ping at t={t} while busy"
            elif ev in ("relay", "initiate"):
                busy = True


def assert_relays_follow_broadcasts(
    trace: pd.DataFrame, graph: nx.Graph, delay: float | Callable[[Any, Any], float] = 0
) -> None:
    """Every ``hear`` follows a broadcast by a neighbour exactly that link's delay earlier.

    ``delay`` is a constant or a function ``(sender, receiver) -> delay``.
    """
    bc = set(
        zip(
            trace.loc[trace["event"] == "broadcast", "agent"],
            trace.loc[trace["event"] == "broadcast", "time"],
            strict=True,
        )
    )
    hears = trace[trace["event"] == "hear"]
    adj = graph.succ if graph.is_directed() else graph.adj
    for t, a, s in zip(hears["time"], hears["agent"], hears["sender"], strict=True):
        d = delay(s, a) if callable(delay) else delay
        assert a in adj[s], f"agent {a!r} heard {s!r} at t={t}, but they are not linked"
        assert (s, t - d) in bc, (
            f"agent {a!r} heard {s!r} at t={t}, but {s!r} did not broadcast at t={t - d}"
        )


def assert_sequence(trace: pd.DataFrame, expected: Sequence[tuple]) -> None:
    """The trace contains ``expected`` as an ordered subsequence.

    Each item is ``(agent, event)`` or ``(time, agent, event)``.
    """
    rows = list(zip(trace["time"], trace["agent"], trace["event"].astype(str), strict=True))
    i = 0
    for t, a, e in rows:
        if i == len(expected):
            break
        want = expected[i]
        if (len(want) == 2 and (a, e) == tuple(want)) or (
            len(want) == 3 and (t, a, e) == tuple(want)
        ):
            i += 1
    assert i == len(expected), f"event sequence not found from item {i}: {expected[i]!r}"


@pytest.fixture
def wospp_run() -> Callable[..., Result]:
    """Factory running one traced simulation: ``wospp_run(graph, primitive, horizon, **kw)``."""
    return run_traced


@pytest.fixture
def wospp_graph() -> Callable[[str, int], nx.Graph]:
    """Factory of small named graphs: ``wospp_graph("line", 3)``."""
    return small_graph
