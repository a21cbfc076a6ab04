"""The kernel's seams: phases of an instant, call_at, the process-wide GC state, keys.

These pin down the contracts other modules rely on: the order of the phases at one
instant (:class:`~wospp_des.engine.kernel.Phase`), that a run leaves Python's garbage
collector as it found it, that the keyed streams and event kinds keep their values,
and that using an object in the wrong state raises ``RuntimeError``.
"""

from __future__ import annotations

import dataclasses
import gc

import networkx as nx
import numpy as np
import pandas as pd
import pytest
from test_engine_traces import OneShot

from wospp_des import Params, Simulation
from wospp_des.engine import rng as keyed
from wospp_des.engine.clock import ClockSpec
from wospp_des.engine.faults import apply_faults
from wospp_des.engine.kernel import Phase
from wospp_des.engine.trace import EVENT_KINDS, EventKind
from wospp_des.primitives import Interleaved, SizeEstimation


def _one_shot(start: dict, **kw) -> Simulation:
    return Simulation(
        nx.path_graph(3), OneShot, params=Params(t_ref=2), options={"start": start}, **kw
    )


# -- phases and call_at ------------------------------------------------------------------
def test_phases_of_one_instant_run_in_the_documented_order():
    # Agent 0's timer fires at 3 (TIMER phase) and its ping arrives at 1 and 2 at 4
    # (DELIVER phase). Calls scheduled in reverse phase order must still run in phase
    # order, and each must see the model state of its place in the instant.
    sim = _one_shot({0: 3})
    seen: list[tuple[float, str, str, str]] = []

    def probe(phase: Phase):
        def look():
            seen.append((sim.now, phase.name, sim.agents[0].phase, sim.agents[1].phase))

        return look

    for t in (3, 4):
        for phase in (Phase.SAMPLE, Phase.TIMER, Phase.DELIVER, Phase.BEFORE):
            sim.call_at(t, probe(phase), phase)
    sim.run(6)
    assert seen == [
        # at 3: the timer fires in TIMER. The kernel's timer phase was scheduled when
        # the agent set its timer, before this call (first in, first out), so the
        # call sees agent 0 active already.
        (3.0, "BEFORE", "inactive", "inactive"),
        (3.0, "DELIVER", "inactive", "inactive"),
        (3.0, "TIMER", "active", "inactive"),
        (3.0, "SAMPLE", "active", "inactive"),
        # at 4: agent 0 broadcasts and agent 1 hears in DELIVER
        (4.0, "BEFORE", "active", "inactive"),
        (4.0, "DELIVER", "active", "inactive"),
        (4.0, "TIMER", "refractory", "active"),
        (4.0, "SAMPLE", "refractory", "active"),
    ]


def test_lone_instants_of_a_drifting_clock_keep_the_phase_order():
    # With drift every time is a lone one (no other agent shares it): the instant and
    # the timer bucket at those times must still run in their phases, between the
    # calls scheduled before and after them.
    rate = 1.01
    sim = _one_shot({0: 3}, clock=ClockSpec.from_dict({"drift_ppm": 10_000}))
    t_timer = 3 / rate  # the local timer of 3 on a clock running 1% fast
    t_send = (t_timer * rate + 1) / rate  # t_activate = 1, local
    assert len({t_timer, t_send, 3.0, 4.0}) == 4
    seen: list[tuple[str, str, str]] = []

    def probe(phase: Phase):
        def look():
            seen.append((phase.name, sim.agents[0].phase, sim.agents[1].phase))

        return look

    for t in (t_timer, t_send):
        for phase in (Phase.SAMPLE, Phase.TIMER, Phase.DELIVER, Phase.BEFORE):
            sim.call_at(t, probe(phase), phase)
    sim.run(6)
    assert seen == [
        ("BEFORE", "inactive", "inactive"),
        ("DELIVER", "inactive", "inactive"),
        ("TIMER", "active", "inactive"),
        ("SAMPLE", "active", "inactive"),
        # the broadcast's instant was created when agent 0 activated, after these calls
        # were scheduled: its DELIVER call runs first, the hearing before TIMER
        ("BEFORE", "active", "inactive"),
        ("DELIVER", "active", "inactive"),
        ("TIMER", "refractory", "active"),
        ("SAMPLE", "refractory", "active"),
    ]


def test_phase_values_are_increasing_simpy_priorities():
    assert [p.name for p in sorted(Phase)] == ["BEFORE", "DELIVER", "TIMER", "SAMPLE", "STOP"]
    assert len({p.value for p in Phase}) == len(Phase)


def test_call_at_keeps_scheduling_order_within_a_phase():
    sim = _one_shot({})
    order: list[int] = []
    for i in range(5):
        sim.call_at(2.5, lambda i=i: order.append(i), Phase.TIMER)
    sim.run(3)
    assert order == [0, 1, 2, 3, 4]


def test_call_at_rejects_the_past_and_the_stop_phase():
    sim = _one_shot({})
    with pytest.raises(ValueError, match="before now"):
        sim.call_at(-1, lambda: None, Phase.TIMER)
    with pytest.raises(ValueError, match="before now"):
        sim.call_at(float("nan"), lambda: None, Phase.TIMER)
    with pytest.raises(ValueError, match="STOP"):
        sim.call_at(1, lambda: None, Phase.STOP)
    with pytest.raises(ValueError):
        sim.call_at(1, lambda: None, 17)


# -- the garbage collector ------------------------------------------------------------------
def _small_run() -> Simulation:
    sim = Simulation(
        nx.convert_node_labels_to_integers(nx.grid_2d_graph(6, 6)),
        SizeEstimation,
        params=Params(t_ref=3, tp_max=30),
        seed=1,
    )
    sim.run(120)
    return sim


def test_a_run_freezes_only_for_its_duration_when_nothing_was_frozen():
    assert gc.get_freeze_count() == 0
    during: list[int] = []
    sim = Simulation(
        nx.convert_node_labels_to_integers(nx.grid_2d_graph(4, 4)),
        SizeEstimation,
        params=Params(t_ref=3, tp_max=30),
        seed=1,
    )
    sim.call_at(10, lambda: during.append(gc.get_freeze_count()), Phase.SAMPLE)
    sim.run(20)
    assert during and during[0] > 0  # the speed-up applies
    assert gc.get_freeze_count() == 0


def test_a_run_leaves_the_garbage_collector_as_it_found_it():
    old = gc.get_threshold()
    keep = [[i] for i in range(100)]  # objects of the caller's, frozen below
    gc.set_threshold(1234, 11, 12)
    gc.freeze()
    try:
        # A frozen object that dies by reference counting leaves the permanent
        # generation (the first run replaces cached objects, and a background thread of
        # the test process may drop a few more), so the count may fall a little; a run
        # that unfroze would leave 0, one that froze again would raise it.
        _small_run()
        frozen = gc.get_freeze_count()
        assert frozen > 1000
        _small_run()
        assert gc.get_threshold() == (1234, 11, 12)
        assert gc.isenabled()
        assert 0.99 * frozen <= gc.get_freeze_count() <= frozen  # the caller's stay frozen
        gc.disable()
        _small_run()
        assert not gc.isenabled()
        assert 0.99 * frozen <= gc.get_freeze_count() <= frozen
    finally:
        gc.enable()
        gc.unfreeze()
        gc.set_threshold(*old)
    assert len(keep) == 100


# -- keyed streams and event kinds ----------------------------------------------------------
def test_keys_hold_one_slot_per_purpose_with_the_spawned_seed_keys():
    ss = np.random.SeedSequence(42, spawn_key=(3,))
    keys = keyed.Keys(ss)
    assert [f.name for f in dataclasses.fields(keyed.Keys)] == ["seed", *keyed.PURPOSES]
    assert not hasattr(keys, "__dict__")
    for i, purpose in enumerate(keyed.PURPOSES):
        child = np.random.SeedSequence(42, spawn_key=(3, 1000 + i))
        assert getattr(keys, purpose) == int(child.generate_state(1, dtype=np.uint64)[0])
    assert keyed.Keys(7).timer == keyed.Keys(np.random.SeedSequence(7)).timer


def test_event_kinds_are_strings_and_traces_store_plain_values(tmp_path):
    assert tuple(k.value for k in EventKind) == EVENT_KINDS
    assert EventKind.RELAY == "relay" and f"{EventKind.BUSY}" == "busy"
    g = nx.convert_node_labels_to_integers(nx.grid_2d_graph(5, 5))
    sim = Simulation(g, SizeEstimation, params=Params(t_ref=3, tp_max=30), seed=2, trace=True)
    apply_faults(sim, {"fail_at": {"time": 40, "count": 3}, "join_at": {"time": 60, "count": 3}})
    trace = sim.run(90).trace
    assert trace["event"].notna().all()  # every kind recorded is a member
    assert {"fail", "join", "relay", "hear", "busy"} <= set(trace["event"])
    assert list(trace["event"].cat.categories) == list(EVENT_KINDS)
    trace.to_parquet(tmp_path / "t.parquet")
    back = pd.read_parquet(tmp_path / "t.parquet")
    assert back["event"].astype(str).tolist() == trace["event"].astype(str).tolist()
    assert all(type(v) is str for v in back["event"].cat.categories)


# -- misuse of state --------------------------------------------------------------------
def test_misusing_a_simulation_raises_runtime_error():
    sim = _one_shot({})
    with pytest.raises(RuntimeError, match="start"):
        sim.step()
    with pytest.raises(RuntimeError, match="start"):
        sim.finish()
    assert not sim.started
    sim.run(5)
    assert sim.started
    with pytest.raises(RuntimeError, match="already run"):
        sim.run(5)
    with pytest.raises(RuntimeError, match="before it runs"):
        apply_faults(sim, {"fail_rate": 0.1})


def test_layer_trace_without_a_trace_raises_runtime_error():
    layers = [{"primitive": "synchronization"}, {"primitive": "leader_election"}]
    sim = Simulation(
        nx.path_graph(4), Interleaved, params=Params(tp_max=20), options={"layers": layers}
    )
    sim.run(10)
    with pytest.raises(RuntimeError, match="trace"):
        sim.primitive.layer_trace(0)
