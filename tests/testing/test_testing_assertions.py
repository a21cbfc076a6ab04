"""The trace assertions of wospp_des.testing: they pass on real traces, fail on doctored ones.

Each assertion is checked on a Result, on its trace DataFrame and on a stored
``traces.parquet`` of a small sweep; each is then shown a trace with one row changed
and must fail with a message in plain numbers.
"""

from __future__ import annotations

import re

import pandas as pd
import pytest

from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.validate import load_config
from wospp_des.testing import (
    assert_every_wave_complete,
    assert_hears_follow_broadcasts,
    assert_no_hearing_while_busy,
    assert_relays_follow_broadcasts,
    assert_relays_follow_hears,
    assert_sequence,
    events,
    load_trace,
    run_traced,
    small_graph,
)

from helpers.primitives import OneShot
from helpers.results import write_small

RING = small_graph("ring", 6)


@pytest.fixture(scope="module")
def ring_run():
    """Two waves on a ring of 6, from agent 0 at t = 3 and agent 2 at t = 30: both complete."""
    return run_traced(RING, OneShot, 60, t_ref=6, options={"start": {0: 3, 2: 30}})


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """A results directory of 4 synchronisation runs with traces."""
    folder = tmp_path_factory.mktemp("stored")
    exp = load_config(write_small(folder, traces=True, losses="[0.0]"))
    run_experiment(exp, folder / "out", workers=1, progress=False)
    return folder / "out"


def _no_numpy_in(message: str) -> None:
    assert not re.search(r"np\.|int64|float64", message), message


def _doctor(trace: pd.DataFrame, index, **values) -> pd.DataFrame:
    out = trace.copy()
    for col, v in values.items():
        if col == "event":
            out[col] = out[col].astype(str)
        out.loc[index, col] = v
    return out


def test_every_assertion_passes_on_a_result_and_on_its_trace(ring_run):
    for source in (ring_run, ring_run.trace):
        assert_no_hearing_while_busy(source)
        assert_relays_follow_hears(source)
        assert_hears_follow_broadcasts(source, RING)
        assert_relays_follow_broadcasts(source, RING)
    assert_every_wave_complete(ring_run)
    assert_every_wave_complete(ring_run.trace, n_agents=6)


def test_every_assertion_passes_on_a_stored_trace_path_and_frame(stored):
    assert len(load_trace(stored)["run_id"].unique()) == 2
    for source in (stored, stored / "traces.parquet", pd.read_parquet(stored / "traces.parquet")):
        assert_no_hearing_while_busy(source)
        assert_relays_follow_hears(source)
    # the runs table beside the trace gives each run's swarm size; synchronisation
    # waves collide and die
    assert_every_wave_complete(stored, min_coverage=0.0)
    with pytest.raises(AssertionError, match=r"^run \w+: \d+ of \d+ waves reached less than"):
        assert_every_wave_complete(stored)
    with pytest.raises(ValueError, match="n_agents"):
        assert_every_wave_complete(pd.read_parquet(stored / "traces.parquet"))
    # and the results as load_results gives them
    from wospp_des.analysis import load_results

    loaded = load_results(stored)
    assert_relays_follow_hears(loaded)
    assert_every_wave_complete(loaded, min_coverage=0.0)
    with pytest.raises(AssertionError, match=r"^run \w+: "):
        assert_every_wave_complete(loaded)


def test_a_stored_trace_reads_with_the_in_memory_dtypes(stored, ring_run):
    stored_trace = load_trace(stored)
    for col in ("agent", "sender", "event"):
        assert stored_trace[col].dtype == ring_run.trace[col].dtype, col
    assert stored_trace.loc[stored_trace["event"] == "initiate", "sender"].isna().all()


def test_the_hears_of_a_stored_trace_follow_broadcasts_on_each_runs_graph(stored):
    from wospp_des.experiment.build import build_simulation

    exp = load_config(stored / "experiment.toml")
    graphs = {
        s.run_id: build_simulation(s.config, s.seed, base_dir=None)[0].graph for s in exp.runs()
    }
    assert_relays_follow_broadcasts(stored, graphs)
    with pytest.raises(AssertionError):  # each run on another run's graph
        assert_relays_follow_broadcasts(
            stored, dict(zip(graphs, reversed(graphs.values()), strict=True))
        )


def test_a_hear_while_busy_is_caught(ring_run):
    tr = ring_run.trace
    bc = tr.index[tr["event"] == "broadcast"][0]
    agent = tr.at[bc, "agent"]
    bad = pd.concat([tr.loc[:bc], _doctor(tr.loc[[bc]], bc, event="hear"), tr.loc[bc + 1 :]])
    with pytest.raises(
        AssertionError, match=rf"agent {agent} heard a ping at t=\d+ while busy"
    ) as e:
        assert_no_hearing_while_busy(bad.reset_index(drop=True))
    _no_numpy_in(str(e.value))


def test_a_relay_without_its_hear_is_caught(ring_run):
    tr = ring_run.trace
    relay = tr.index[tr["event"] == "relay"][0]
    t, a, s = tr.at[relay, "time"], tr.at[relay, "agent"], tr.at[relay, "sender"]
    hear = tr.index[(tr["event"] == "hear") & (tr["time"] == t) & (tr["agent"] == a)]
    with pytest.raises(
        AssertionError, match=rf"agent {a} relayed at t={t:.0f} without hearing a ping from {s}"
    ) as e:
        assert_relays_follow_hears(tr.drop(index=hear))
    _no_numpy_in(str(e.value))
    with pytest.raises(AssertionError):
        assert_relays_follow_broadcasts(tr.drop(index=hear), RING)
    # a relay tagged with another wave than the ping heard
    with pytest.raises(AssertionError, match="on the wave of agent"):
        assert_relays_follow_hears(_doctor(tr, relay, wave_start=tr.at[relay, "wave_start"] + 1))


def test_a_hear_without_a_broadcast_the_delay_earlier_is_caught(ring_run):
    tr = ring_run.trace
    hear = tr.index[tr["event"] == "hear"][0]
    with pytest.raises(AssertionError, match=r"did not broadcast at t=\d+$") as e:
        assert_hears_follow_broadcasts(_doctor(tr, hear, time=tr.at[hear, "time"] + 1), RING)
    _no_numpy_in(str(e.value))
    with pytest.raises(AssertionError, match="did not broadcast"):
        assert_hears_follow_broadcasts(tr, RING, delay=1)
    far = (tr.at[hear, "agent"] + 3) % 6  # opposite on the ring: not a neighbour
    with pytest.raises(AssertionError, match=f"no link from {far}"):
        assert_hears_follow_broadcasts(_doctor(tr, hear, sender=far), RING)


def test_a_wave_that_stops_short_is_caught(ring_run):
    tr = ring_run.trace
    first = tr.iloc[0]
    wave = (tr["wave_initiator"] == first["wave_initiator"]) & (
        tr["wave_start"] == first["wave_start"]
    )
    last_relay = tr.index[wave & (tr["event"] == "relay")][-1]
    with pytest.raises(AssertionError, match=r"^1 of 2 waves reached less than 100%") as e:
        assert_every_wave_complete(tr.drop(index=last_relay), n_agents=6)
    _no_numpy_in(str(e.value))
    assert "coverage 0.83" in str(e.value)
    assert_every_wave_complete(tr.drop(index=last_relay), n_agents=6, min_coverage=0.8)
    with pytest.raises(AssertionError, match="no wave was started"):
        assert_every_wave_complete(tr.iloc[:0], n_agents=6)


def test_a_sequence_is_found_in_order_and_a_missing_one_named(ring_run):
    ev = events(ring_run)
    (t0, a0, e0, _), (t1, a1, e1, _) = ev[0], ev[1]
    assert_sequence(ring_run, [(a0, e0), (t1, a1, e1)])
    with pytest.raises(AssertionError, match=rf"from item 1: \({t0:.0f}, {a0}, {e0}\) after") as e:
        assert_sequence(ring_run, [(t1, a1, e1), (t0, a0, e0)])
    _no_numpy_in(str(e.value))


def test_events_are_plain_values_and_a_stored_trace_of_several_runs_needs_a_run_id(stored):
    run_id = pd.read_parquet(stored / "runs.parquet")["run_id"].iloc[0]
    ev = events(stored, run_id=run_id)
    assert {type(a) for _, a, _, _ in ev} == {int}
    assert {type(s) for *_, s in ev} <= {int, type(None)}
    with pytest.raises(ValueError, match="holds 2 runs: pass run_id="):
        events(stored)
    with pytest.raises(KeyError):
        events(stored, run_id="nope")


def test_a_source_that_is_no_trace_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="file not found"):
        load_trace(tmp_path / "missing.parquet")
    with pytest.raises(ValueError, match="no column"):
        load_trace(pd.DataFrame({"time": [0.0]}))
    with pytest.raises(TypeError):
        load_trace(3)
    untraced = run_traced(RING, "leader_election", 10, trace=False)
    with pytest.raises(ValueError, match="trace=True"):
        assert_no_hearing_while_busy(untraced)
