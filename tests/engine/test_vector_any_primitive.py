"""Any primitive on the vector engine: its code blocks, run agent by agent, are the spec.

A primitive without a vector form, or a subclass that overrides a block and not its
vector form, runs on the vector engine through agent views with the SimPy engine's
results; :func:`wospp_des.testing.assert_forms_agree` checks every form of a primitive,
and catches a vector form that drifted from its blocks.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from wospp_des.engine.primitive import Primitive
from wospp_des.engine.simulation import Simulation
from wospp_des.engine.vector import runs_per_agent
from wospp_des.errors import ConfigError
from wospp_des.primitives import LeaderElection, SizeEstimation, SwarmCenter, Synchronization
from wospp_des.testing import assert_forms_agree

PARAMS = {"tp_max": 40, "t_ref": 3}


class CountPhases(Primitive):
    """A user's primitive: no vector form; reads phase, timer and draws in its blocks."""

    name = "count_phases"

    def setup(self, agent):
        agent.mem = {"heard": 0, "active_seen": 0}
        agent.random_timer()

    def initiate(self, agent):
        if agent.uniform() < 0.5:
            agent.go_silent()
        agent.random_timer()

    def relay(self, agent, pings):
        agent.mem["heard"] += len(pings)
        agent.mem["active_seen"] += agent.phase == "active"
        if agent.timer_remaining is not None and agent.timer_remaining < 3:
            agent.set_timer(agent.randint(2, 9))

    def sample(self, sim):
        return {"heard": float(sum(a.mem["heard"] for a in sim.agents))}

    def summarize(self, sim, metrics):
        return {"heard_final": int(sum(a.mem["heard"] for a in sim.agents))}

    def agent_table(self, sim):
        return {"heard": [a.mem["heard"] for a in sim.agents]}


class Drifted(Synchronization):
    """Overrides a code block but not its vector form: the block is what runs."""

    def relay(self, agent, pings):
        agent.deactivate_timer()
        agent.set_timer(7)


class WrongVectorForm(Synchronization):
    """A vector form that does not do what its block does: the helper must catch it."""

    def relay(self, agent, pings):
        super().relay(agent, pings)

    def vector_relay(self, vs, agents, pings):
        vs.set_timer(agents, np.full(len(agents), 3, dtype=np.int64))


def test_a_primitive_without_a_vector_form_runs_alike_agent_by_agent():
    assert runs_per_agent(CountPhases())
    assert assert_forms_agree(CountPhases, params=PARAMS, channel={"p_loss": 0.2}) == 8


def test_a_subclass_that_overrides_a_block_runs_its_block():
    assert runs_per_agent(Drifted()) and not runs_per_agent(Synchronization())
    assert_forms_agree(Drifted, params=PARAMS, seeds=(3,))
    g = nx.cycle_graph(10)
    a = Simulation(g, Drifted, seed=1).run(200)
    b = Simulation(g, Synchronization, seed=1).run(200)
    assert a.summary["broadcasts"] != b.summary["broadcasts"]  # the override matters


@pytest.mark.parametrize(
    ("cls", "options"),
    [
        (Synchronization, {}),
        (SizeEstimation, {"window": 3}),
        (LeaderElection, {}),
        (SwarmCenter, {}),
    ],
)
def test_built_in_primitives_agree_in_every_form(cls, options):
    assert assert_forms_agree(cls, options=options, params=PARAMS, seeds=(0,), horizon=150) == 4


def test_the_helper_catches_a_vector_form_that_drifted():
    with pytest.raises(AssertionError, match="vector form"):
        assert_forms_agree(WrongVectorForm, params=PARAMS, seeds=(0,))


def test_payloads_are_refused_by_name_on_the_vector_engine():
    class Payload(CountPhases):
        def initiate(self, agent):
            agent.payload = 1
            agent.random_timer()

    with pytest.raises(ConfigError, match=r"payload.*simpy"):
        Simulation(nx.cycle_graph(5), Payload, engine="vector").run(3000)


def test_a_primitive_that_declares_payloads_is_refused_before_it_runs():
    from wospp_des.primitives import HopCount

    with pytest.raises(ConfigError, match=r"primitive\.name.*payloads"):
        Simulation(nx.cycle_graph(5), HopCount, engine="vector")


@pytest.mark.parametrize(
    ("name", "options"),
    [("localize_object", {"sense_radius": 0.6}), ("periphery", {})],
)
def test_directional_built_ins_agree_in_every_form(name, options):
    from wospp_des.primitives import get

    assert assert_forms_agree(get(name, **options), params=PARAMS, seeds=(0,), horizon=120) == 4
