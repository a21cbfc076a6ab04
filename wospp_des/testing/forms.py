"""Check that a primitive's forms agree: its code blocks on both engines, its vector form.

A primitive's scalar code blocks (``setup``, ``initiate``, ``relay`` and its
measurements) are its specification. The vector engine runs them agent by agent when the
primitive has no vector form, and its vector form (``vector_setup``, ...) when it has
one. :func:`assert_forms_agree` runs a primitive on generated graphs under

* the SimPy engine (the reference),
* the vector engine with the code blocks run agent by agent, and
* the vector engine with the vector form, if the primitive has one,

and checks that traces, metric series, agent tables and summaries are equal, values and
types. Use it in a primitive's tests::

    from wospp_des.testing import assert_forms_agree

    def test_my_primitive_runs_alike_on_both_engines():
        assert_forms_agree(MyPrimitive, horizon="5 tp_max", params={"tp_max": 60})
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import networkx as nx

    from wospp_des.engine.primitive import Primitive
    from wospp_des.engine.result import Result

__all__ = ["assert_forms_agree", "assert_same_result", "form_graphs"]


def assert_same_result(a: Result, b: Result, *, what: str = "") -> None:
    """Traces, metrics, agent tables, positions and summaries equal, values and types.

    Raises
    ------
    AssertionError
        Naming the first table or summary key that differs (and ``what``).
    """
    import pandas as pd

    tables = [("trace", a.trace, b.trace), ("metrics", a.metrics, b.metrics)]
    tables += [("agents", a.agents, b.agents), ("positions", a.positions, b.positions)]
    for name, x, y in tables:
        if x is None or y is None:
            assert x is None and y is None, f"{what}: {name} missing in one result"
            continue
        try:
            pd.testing.assert_frame_equal(x, y)
        except AssertionError as exc:
            raise AssertionError(f"{what}: {name} differ: {exc}") from None
    assert list(a.summary) == list(b.summary), f"{what}: summary keys differ"
    for key, x in a.summary.items():
        y = b.summary[key]
        same = x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y))
        assert type(x) is type(y) and same, f"{what}: summary {key!r}: {x!r} != {y!r}"
    assert a.n_agents == b.n_agents, f"{what}: n_agents {a.n_agents} != {b.n_agents}"


def form_graphs(seed: int = 0) -> list[nx.Graph]:
    """Small graphs that tell engines apart: a ring, a swarm with positions, one with
    one-way links and one with lossy links (all with node positions)."""
    from wospp_des.testing.graphs import directed_graph, lossy_graph, random_disc_graph, small_graph

    return [
        small_graph("ring", 8),
        random_disc_graph(n=18, radius=1.8, seed=seed),
        directed_graph(n=15, radius=1.8, one_way=0.3, seed=seed + 1),
        lossy_graph(n=15, radius=1.8, p_loss=(0.0, 0.4), seed=seed + 2),
    ]


def _agent_by_agent(primitive: Primitive) -> Primitive:
    """The same primitive, of a subclass that asks the vector engine for its blocks."""
    cls = type(primitive)
    sub = type(cls.__name__, (cls,), {"vector_agents": True, "__module__": cls.__module__})
    twin = copy.copy(primitive)
    twin.__class__ = sub
    twin.opts = dict(primitive.opts)
    return twin


def assert_forms_agree(
    primitive: Primitive | type[Primitive],
    *,
    graphs: Iterable[nx.Graph] | None = None,
    seeds: Iterable[int] = (0, 1),
    horizon: float | str = "5 tp_max",
    params: Mapping[str, Any] | None = None,
    channel: Mapping[str, Any] | None = None,
    options: Mapping[str, Any] | None = None,
    trace: bool = True,
) -> int:
    """Check that ``primitive`` gives the same results in every form, on both engines.

    Parameters
    ----------
    primitive
        A :class:`~wospp_des.engine.primitive.Primitive` subclass (built with
        ``options``) or an instance.
    graphs
        The graphs to run on (default :func:`form_graphs`).
    seeds
        The seeds of the runs on each graph.
    horizon
        Horizon of each run (steps, or e.g. ``"5 tp_max"``).
    params, channel
        Keyword arguments of :class:`~wospp_des.engine.params.Params` and
        :class:`~wospp_des.engine.channel.ChannelSpec` (integer timing and delays:
        what the vector engine models).
    options
        The primitive's options, when it is given as a class.
    trace
        Compare the event traces too (the strictest check).

    Returns
    -------
    int
        The number of runs compared (each in two or three forms).

    Raises
    ------
    AssertionError
        A form differs from the SimPy engine's result, naming the graph, the seed, the
        form and the first table or summary key that differs.
    ConfigError
        The vector engine does not model the primitive or the inputs (named).
    """
    from wospp_des.engine.channel import ChannelSpec
    from wospp_des.engine.params import Params
    from wospp_des.engine.result import primitive_instance
    from wospp_des.engine.simulation import Simulation
    from wospp_des.engine.vector.support import runs_per_agent

    proto = primitive_instance(primitive, dict(options or {}))
    forms = {"agent by agent": _agent_by_agent(proto)}
    if not runs_per_agent(proto):
        forms["vector form"] = proto
    kw: dict[str, Any] = {
        "params": Params(**dict(params or {})),
        "channel": ChannelSpec(**dict(channel or {})),
        "trace": trace,
    }
    runs = 0
    for g_index, graph in enumerate(graphs if graphs is not None else form_graphs()):
        for seed in seeds:
            ref = Simulation(graph, proto, seed=seed, **kw).run(horizon)
            for form, prim in forms.items():
                got = Simulation(graph, prim, seed=seed, engine="vector", **kw).run(horizon)
                assert_same_result(ref, got, what=f"graph {g_index}, seed {seed}, {form}")
            runs += 1
    return runs
