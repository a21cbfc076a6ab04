"""The primitives' outcome flags, checked directly on hand-made end states.

A run is bound and started on a small graph (horizon 0: every agent a candidate), then
its end state is set by hand: no candidate left, one, several, several of which only
one is alive. ``leader_found`` must be true exactly when one live candidate is left,
``leader`` must name it and ``time_to_one_leader`` say since when; on both engines.
The synchronisation flag is checked on hand-made ``dphi_max`` series: ``synced`` holds
when the series ends within the threshold and stays there, and ``time_to_sync`` is
the first sample from which it stays.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.primitives import get
from wospp_des.topology.generators import line


def _leader_state(engine: str, candidates: list[int], dead: tuple[int, ...] = ()) -> dict:
    sim = Simulation(
        line(5), get("leader_election"), params=Params(t_ref=2, tp_max=20), seed=0, engine=engine
    )
    sim.run(0)
    prim = sim.primitive
    prim.candidates = 0
    prim.one_since = math.nan
    if engine == "simpy":
        for a in sim.agents:
            a.mem = a.index in candidates
            if a.index in dead:
                a.alive = False
        live = [i for i in candidates if i not in dead]
    else:
        prim.candidate = np.isin(np.arange(sim.n), candidates)
        sim.alive[list(dead)] = False
        live = [i for i in candidates if i not in dead]
    # the count as the blocks keep it: one left since t = 7
    prim.candidates = len(live)
    prim.one_since = 7.0 if len(live) == 1 else math.nan
    summarize = prim.summarize if engine == "simpy" else prim.vector_summarize
    return summarize(sim, pd.DataFrame(columns=["time", "metric", "value"]))


@pytest.mark.parametrize("engine", ["simpy", "vector"])
@pytest.mark.parametrize(
    ("candidates", "dead", "found", "leader"),
    [
        ([], (), False, None),
        ([3], (), True, 3),
        ([0], (), True, 0),
        ([1, 3], (), False, None),
        ([0, 2, 4], (), False, None),
        ([0, 1, 2, 3, 4], (), False, None),
        ([1, 3], (1,), True, 3),
        ([2], (2,), False, None),
    ],
)
def test_leader_found_exactly_when_one_live_candidate_is_left(
    engine, candidates, dead, found, leader
):
    s = _leader_state(engine, candidates, dead)
    live = len([c for c in candidates if c not in dead])
    assert s["candidates_final"] == live
    assert s["leader_found"] is found
    assert s["leader"] == leader
    if found:
        assert s["time_to_one_leader"] == 7.0
    else:
        assert math.isnan(s["time_to_one_leader"])


def _sync_summary(values: list[float], threshold: float = 0.5) -> dict:
    sim = Simulation(
        line(3),
        get("synchronization", threshold=threshold),
        params=Params(t_ref=2, tp_max=20),
        seed=0,
    )
    sim.run(0)
    times = [10.0 * i for i in range(len(values))]
    metrics = pd.DataFrame({"time": times, "metric": "dphi_max", "value": values})
    return sim.primitive.summarize(sim, metrics)


@pytest.mark.parametrize(
    ("values", "synced", "since"),
    [
        ([3.0, 2.0, 1.0, 0.9], False, math.nan),  # never within 0.5
        ([3.0, 0.1, 0.2, 2.0], False, math.nan),  # within, then out again at the end
        ([3.0, 0.4, 2.0, 0.3, 0.2], True, 30.0),  # stays from the last entry on
        ([0.1, 0.2, 0.0], True, 0.0),  # synchronised from the start
        ([1.0, 0.5, 0.5], True, 10.0),  # the threshold itself counts
    ],
)
def test_synced_holds_when_the_phase_spread_ends_and_stays_within_the_threshold(
    values, synced, since
):
    s = _sync_summary(values)
    assert s["synced"] is synced
    assert s["dphi_max_final"] == values[-1]
    assert s["sync_threshold"] == 0.5
    if synced:
        assert s["time_to_sync"] == since
    else:
        assert math.isnan(s["time_to_sync"])
