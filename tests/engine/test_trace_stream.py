"""A trace streamed in chunks equals the trace kept in memory, row for row.

Each case runs the same simulation twice, once keeping the trace and once handing it to
a sink in chunks of a few rows (so that rows recorded in advance, withdrawals, pings
arriving later and a composition's layers all straddle chunk boundaries), and compares
the concatenated chunks with the kept frame.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from wospp_des.api import topology_rng
from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.faults import apply_faults
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.engine.trace import Recorder
from wospp_des.primitives import Aggregation, Interleaved, LeaderElection, Synchronization
from wospp_des.topology import random_disc

LAYERS = [
    {"primitive": "synchronization", "tp_max": 100, "t_ref": 20},
    {"primitive": "leader_election", "t_ref": 10, "tp_max": 100, "label": "election"},
]

CASES = {
    "sync literal, lossy, delays": {
        "primitive": Synchronization,
        "params": Params(t_ref=20, tp_max=100, expiry="literal"),
        "channel": ChannelSpec(p_loss=0.2, delay={"dist": "uniform_int", "low": 0, "high": 3}),
    },
    "sync with failures": {
        "primitive": Synchronization,
        "params": Params(t_ref=20, tp_max=100),
        "channel": ChannelSpec(p_loss=0.1),
        "faults": True,
    },
    "leader election, defer": {
        "primitive": LeaderElection,
        "params": Params(t_ref=10, tp_max=100, expiry="defer"),
        "channel": ChannelSpec(delay=1),
    },
    "aggregation (moving)": {
        "primitive": Aggregation,
        "params": Params(t_ref=10, tp_max=100),
        "channel": ChannelSpec(),
    },
    "interleaved layers": {
        "primitive": Interleaved,
        "params": Params(t_ref=5, tp_max=200),
        "channel": ChannelSpec(p_loss=0.1),
        "options": {"layers": LAYERS},
    },
}


def _sim(case: dict, seed: int) -> Simulation:
    graph = random_disc(25, 1.5, rng=topology_rng(seed))
    sim = Simulation(
        graph,
        case["primitive"],
        params=case["params"],
        channel=case["channel"],
        seed=seed,
        trace=True,
        options=case.get("options"),
    )
    if case.get("faults"):
        apply_faults(sim, {"fail_at": [{"time": 300, "fraction": 0.3}]})
    return sim


@pytest.mark.slow
@pytest.mark.parametrize("chunk_rows", [13, 250])
@pytest.mark.parametrize("name", list(CASES))
def test_streamed_chunks_equal_the_kept_trace(name, chunk_rows):
    case = CASES[name]
    kept = _sim(case, 3).run("8 tp_max")
    chunks: list[pd.DataFrame] = []
    sim = _sim(case, 3)
    sim.stream_trace(chunks.append, chunk_rows=chunk_rows)
    streamed = sim.run("8 tp_max")
    assert streamed.trace is None
    assert len(kept.trace) > 20 * chunk_rows or chunk_rows == 250
    if chunk_rows < 250:
        assert len(chunks) > 10  # it really streamed
    assert all(c["time"].is_monotonic_increasing for c in chunks)
    joined = pd.concat(chunks, ignore_index=True)
    pd.testing.assert_frame_equal(joined, kept.trace)
    assert streamed.summary == kept.summary


def test_a_trace_without_rows_streams_one_empty_frame():
    chunks: list[pd.DataFrame] = []
    rec = Recorder([0, 1])
    rec.stream(chunks.append, lambda: 0.0)
    assert rec.close() == 0
    assert len(chunks) == 1 and chunks[0].empty
    assert list(chunks[0].columns) == list(Recorder([0, 1]).to_frame().columns)


def test_packed_rows_keep_their_index_for_withdrawal():
    rec = Recorder(["a", "b"], chunk_rows=2)
    first = rec.event(1.0, 0, "broadcast", (0, 1.0))
    ahead = rec.event(5.0, 0, "inactive", (0, 1.0))
    rec.event(2.0, 1, "fail", None)  # packs the first two rows
    assert rec.time_of(ahead) == 5.0
    rec.withdraw(ahead)
    assert rec.time_of(ahead) is None
    frame = rec.to_frame()
    assert frame["event"].tolist() == ["broadcast", "fail"]
    assert rec.time_of(first) == 1.0
    assert frame["agent"].tolist() == ["a", "b"]


def test_a_row_recorded_into_the_streamed_past_is_refused():
    chunks: list[pd.DataFrame] = []
    now = [10.0]
    rec = Recorder([0], chunk_rows=1)
    rec.stream(chunks.append, lambda: now[0])
    rec.event(1.0, 0, "initiate", (0, 1.0))  # streamed: 1 < 10
    assert len(chunks) == 1
    with pytest.raises(RuntimeError, match="streamed"):
        rec.event(5.0, 0, "broadcast", (0, 1.0))


def test_packed_columns_are_compact():
    """49 bytes a row once packed (8 index, 8 time, 8 agent, 1 event, 8 sender, 8+8 wave)."""
    rec = Recorder(list(range(10)), chunk_rows=1000)
    for i in range(5000):
        rec.event(float(i), i % 10, "broadcast", (i % 10, float(i)))
    assert not rec.rows
    held = sum(c.nbytes for block in rec._held for c in block)
    assert held == 5000 * 49
    assert np.all(rec.to_frame()["time"].to_numpy() == np.arange(5000.0))
