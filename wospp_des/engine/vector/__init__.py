"""The vector engine: the agent loop of Algorithm 1 as array operations per instant.

``Simulation(..., engine="vector")`` (or ``experiment.engine = "vector"``) runs the same
model as the SimPy engine (:mod:`wospp_des.engine.agent`, :mod:`wospp_des.engine.kernel`)
on numpy arrays: agent state (active, refractory end, pending broadcast, timer, wave
tag) lives in arrays, the graph in a CSR adjacency, and only instants with work are
visited. At one instant, in the kernel's phase order:

1. the broadcasts due now go out (in agent-index order): each sender's out-neighbours
   are one CSR slice; loss is the keyed draw ``uniform(keys.loss, sender, time_key(now),
   receiver)`` over all of them at once; pings that reach a busy receiver are dropped,
   the others are filed under their arrival time;
2. the pings arriving now are heard by the receivers that are inactive and not
   refractory; a receiver adopts the wave of its lowest-index sender; the primitive's
   vector Relay block runs on all of them at once;
3. the timers expiring now fire, with the expiry rules ``defer``, ``literal`` and
   ``skip``; the primitive's vector Initiate block runs;
4. metrics are sampled.

The draws are the SimPy engine's keyed draws (:mod:`wospp_des.engine.rng`), and the
order in which the SimPy engine records trace rows and registers timers is reproduced
(each ping and each timer carries the sequence number of the moment it was created),
so traces, metric series and summaries are identical bit for bit. Tests compare the
two engines on generated graphs and on the shipped configs.

Any primitive whose agents stay put runs here. Its scalar code blocks are the
specification; a vector form, declared next to the code blocks (in its own module), is
a fast path: ``vector_setup(vs)``, ``vector_initiate(vs, agents)``,
``vector_relay(vs, agents, pings)``, ``vector_sample(vs)``,
``vector_summarize(vs, metrics)`` and ``vector_agent_table(vs)``, where ``vs`` is the
:class:`VectorSimulation` and ``agents`` an integer array of agent indices in the order
the SimPy engine runs their code blocks (and, optionally, ``vector_sample_runs(vs,
runs)``: the samples of several runs of a batch at once). A primitive without vector
forms, a subclass that overrides a code block without overriding its vector form
(:func:`runs_per_agent`), and a class that sets ``vector_agents = True`` (the
directional primitives, whose blocks sum per-ping floats) have their own code blocks
run agent by agent, in the SimPy engine's order, on :class:`AgentView` objects, with the
SimPy engine's bearing code (:meth:`Channel.bearing`): the same results, more slowly.
:func:`wospp_des.testing.assert_forms_agree` checks a primitive's two forms agree.
Whatever else the engine does not model (locomotion,
faults, random or non-integer delays, shared clocks of compositions, any other channel
option) is refused with a :class:`~wospp_des.errors.ConfigError` that names it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from wospp_des.engine.vector.simulation import VectorSimulation
    from wospp_des.engine.vector.support import (
        VECTOR_METHODS,
        check_graph_supported,
        check_supported,
        runs_per_agent,
        vector_form_problem,
    )
    from wospp_des.engine.vector.views import AgentView, PingBatch

# The names are loaded on first use (PEP 562): importing the package, or only its
# support checks, loads neither the engine's compiled kernels nor numba.
_HOMES = {
    "VECTOR_METHODS": "support",
    "AgentView": "views",
    "PingBatch": "views",
    "VectorSimulation": "simulation",
    "check_graph_supported": "support",
    "check_supported": "support",
    "runs_per_agent": "support",
    "vector_form_problem": "support",
}

__all__ = [
    "VECTOR_METHODS",
    "AgentView",
    "PingBatch",
    "VectorSimulation",
    "check_graph_supported",
    "check_supported",
    "runs_per_agent",
    "vector_form_problem",
]


def __getattr__(name: str) -> Any:
    """Load an exported name from its module on first use."""
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value
