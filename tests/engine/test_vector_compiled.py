"""The vector engine's compiled loops (numba) give the numpy path's results bit for bit.

:mod:`wospp_des.engine.vector.compiled` fans out an instant's broadcasts with their keyed
loss draws and joins agents to waves in compiled loops; with ``compiled.ENABLED`` false
the engine takes its numpy path. Both run on generated graphs (loss global and per edge,
delay 0 so that the compiled fan-out is taken, every primitive with a vector form, the
directional ones reading the pings the compiled path builds only on demand), single
runs and batches, and must agree. A draw keyed on the wrong index, a receiver that
hears while refractory or a ping lost twice shows in the counts and the series.
"""

from __future__ import annotations

import networkx as nx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.engine.vector import compiled
from wospp_des.engine.vector.batch import run_batch
from wospp_des.primitives import get

from helpers.vector import PRIMITIVES, assert_same_result, graphs, timing

pytestmark = pytest.mark.skipif(not compiled.ENABLED, reason="numba is not installed")

KINDS = {
    **PRIMITIVES,
    "swarm_center": (get("swarm_center"), {}),
    "periphery": (get("periphery"), {}),
}
losses = st.fixed_dictionaries(
    {
        "p_loss": st.sampled_from([0.0, 0.3, 0.7]),
        "edge_loss": st.sampled_from(["combine", "override", "ignore"]),
    }
)


def _positioned(g: nx.Graph, seed: int) -> nx.Graph:
    pos = nx.random_layout(g, seed=seed)
    nx.set_node_attributes(g, {v: (float(x), float(y)) for v, (x, y) in pos.items()}, "pos")
    return g


def _both_paths(monkeypatch, make):
    monkeypatch.setattr(compiled, "ENABLED", True)
    on = make()
    monkeypatch.setattr(compiled, "ENABLED", False)
    off = make()
    monkeypatch.setattr(compiled, "ENABLED", True)
    return on, off


def _without_delay(g: nx.Graph) -> nx.Graph:
    for _, _, d in g.edges(data=True):
        d.pop("delay", None)
    return g


@pytest.mark.parametrize("name", sorted(KINDS))
@settings(
    max_examples=20,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(g=graphs(), p=timing, c=losses, seed=st.integers(0, 2**40), horizon=st.integers(0, 250))
def test_compiled_and_numpy_paths_agree(monkeypatch, name, g, p, c, seed, horizon):
    cls, options = KINDS[name]
    if options.get("correct") and p["tp_max"] <= p["t_activate"] + p["t_ref"] + 5:
        p = {**p, "tp_max": p["t_activate"] + p["t_ref"] + 6}
    g = _positioned(_without_delay(g), seed % 1000)
    kw = {"params": Params(**p), "channel": ChannelSpec(**c), "seed": seed, "options": options}

    def make():
        return Simulation(g, cls, engine="vector", **kw).run(horizon)

    on, off = _both_paths(monkeypatch, make)
    assert_same_result(on, off)


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    gs=st.lists(graphs(max_nodes=20), min_size=2, max_size=4),
    p=timing,
    c=losses,
    seed=st.integers(0, 2**40),
)
def test_compiled_and_numpy_paths_agree_in_a_batch(monkeypatch, gs, p, c, seed):
    gs = [_without_delay(g) for g in gs]
    kw = {"params": Params(**p), "channel": ChannelSpec(**c)}

    def make():
        sims = [
            Simulation(g, PRIMITIVES["size_estimation"][0], seed=seed + i, engine="vector", **kw)
            for i, g in enumerate(gs)
        ]
        return run_batch(sims, "8 tp_max")

    on, off = _both_paths(monkeypatch, make)
    for a, b in zip(on, off, strict=True):
        assert_same_result(a, b)


def test_a_lossy_swarm_takes_the_compiled_path(monkeypatch):
    """The compiled fan-out runs (and loses pings) on a figure-9-like lossy swarm."""
    calls = []
    real = compiled.hear_direct

    def counting(*args):
        out = real(*args)
        calls.append(out[3])
        return out

    monkeypatch.setattr(compiled, "hear_direct", counting)
    g = nx.random_geometric_graph(60, 0.3, seed=2)
    kw = {"params": Params(t_ref=5, tp_max=100), "channel": ChannelSpec(p_loss=0.2), "seed": 4}
    on = Simulation(g, PRIMITIVES["size_estimation"][0], engine="vector", **kw).run("5 tp_max")
    assert len(calls) > 50 and sum(calls) == on.summary["pings_lost"] > 0
    off = Simulation(g, PRIMITIVES["size_estimation"][0], **kw).run("5 tp_max")
    assert_same_result(off, on)


def test_without_a_writable_cache_folder_the_loops_still_compile(monkeypatch):
    """A read-only install (no folder numba may cache in) compiles in each process."""
    import importlib

    from numba.core import caching

    def refuse(self):
        raise OSError("read-only")

    g = nx.random_geometric_graph(30, 0.35, seed=1)
    kw = {"params": Params(t_ref=3, tp_max=40), "channel": ChannelSpec(p_loss=0.2), "seed": 2}
    want = Simulation(g, PRIMITIVES["size_estimation"][0], **kw).run("4 tp_max")
    monkeypatch.setattr(caching._CacheLocator, "ensure_cache_path", refuse)
    try:
        with pytest.raises(RuntimeError, match="cannot cache"):
            compiled.numba.njit(cache=True)(lambda x: x + 1)
        importlib.reload(compiled)
        assert compiled.ENABLED
        got = Simulation(g, PRIMITIVES["size_estimation"][0], engine="vector", **kw).run("4 tp_max")
    finally:
        monkeypatch.undo()
        importlib.reload(compiled)
    assert_same_result(want, got)
