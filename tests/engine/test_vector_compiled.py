"""The vector engine's compiled loops (numba) give the numpy path's results bit for bit.

:mod:`wospp_des.engine.vector.compiled` fans out an instant's broadcasts with their keyed
loss draws and joins agents to waves in compiled loops; with ``compiled.ENABLED`` false
the engine takes its numpy path. Both run on generated graphs (loss global and per edge,
delay 0 so that the compiled fan-out is taken, every primitive with a vector form, the
directional ones reading the pings the compiled path builds only on demand), single
runs and batches, and must agree. A draw keyed on the wrong index, a receiver that
hears while refractory or a ping lost twice shows in the counts and the series. The
fan-out by words of bit rows (lossless instants) is forced on and off in turn.
"""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.engine.simulation import Simulation
from wospp_des.engine.vector import compiled
from wospp_des.engine.vector.batch import _Batch, run_batch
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


@pytest.mark.slow
@pytest.mark.parametrize("bits", [1, -1])
@pytest.mark.parametrize("name", sorted(KINDS))
@settings(
    max_examples=20,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(g=graphs(), p=timing, c=losses, seed=st.integers(0, 2**40), horizon=st.integers(0, 250))
def test_compiled_and_numpy_paths_agree(monkeypatch, bits, name, g, p, c, seed, horizon):
    monkeypatch.setattr(compiled, "BIT_ROWS", bits)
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
    max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    gs=st.lists(graphs(max_nodes=20), min_size=2, max_size=4),
    p=timing,
    c=losses,
    seed=st.integers(0, 2**40),
)
@pytest.mark.parametrize("bits", [1, 0, -1])
def test_compiled_and_numpy_paths_agree_in_a_batch(monkeypatch, bits, gs, p, c, seed):
    monkeypatch.setattr(compiled, "BIT_ROWS", bits)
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


def _runs(sizes: list[int], rng: np.random.Generator, density: float):
    """CSR of disjoint random graphs (ascending rows) and each agent's run bounds."""
    offsets = np.concatenate(([0], np.cumsum(sizes)))
    rows = []
    for lo, hi in itertools.pairwise(offsets.tolist()):
        for a in range(lo, hi):
            nb = np.flatnonzero(rng.random(hi - lo) < density) + lo
            rows.append(nb[nb != a])
    indptr = np.concatenate(([0], np.cumsum([r.size for r in rows]))).astype(np.int64)
    indices = np.concatenate(rows).astype(np.int64)
    run = np.repeat(np.arange(len(sizes)), sizes)
    return indptr, indices, offsets[run].astype(np.int64), offsets[run + 1].astype(np.int64)


@settings(max_examples=60, deadline=None)
@given(
    sizes=st.lists(
        st.sampled_from([1, 2, 63, 64, 65, 127, 129]) | st.integers(1, 150), min_size=1, max_size=4
    ),
    density=st.floats(0.0, 1.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_fan_out_by_words_hears_as_the_fan_out_by_pings(sizes, density, seed):
    """Same hearers, in the same order, with the same first senders and ping counts.

    Several runs of up to 150 agents (rows of one to three words, sizes at the words'
    edges) with half of the agents deaf (busy after the instant, some busy until it)
    and a random set of senders. Taking a word's bits in the wrong order, reading one
    word too few, or letting a deaf or already-served receiver hear change the hearers.
    """
    rng = np.random.default_rng(seed)
    indptr, indices, lo, hi = _runs(sizes, rng, density)
    n = indptr.size - 1
    bits, row_at = compiled.bit_rows(indptr, indices, lo, hi, 1024)
    assert bits.size == sum(s * ((s + 63) // 64) for s in sizes)
    busy = rng.choice(np.array([3, 5, 6, 9], dtype=np.int64), n)  # t = 5: hear at 3, 5
    b = np.flatnonzero(rng.random(n) < rng.random()).astype(np.int64)
    none = (np.empty(0, np.uint64), np.uint64(0), np.empty(0, np.int64), np.empty(0))
    loss = (*none, 0.0, np.empty(0, np.int64))
    free = np.zeros(3, dtype=np.uint64)
    out = {}
    for mode in (1, 0, -1):  # words, words where they pay (mixed in one call), pings
        first = np.full(n, -1, dtype=np.int64)
        args = (indptr, indices, b, busy, 5, first, *loss, bits, row_at, lo, hi, free, mode)
        got = compiled.hear_direct(*args)
        assert (first == -1).all()
        out[mode] = got
    (h0, s0, n0, l0) = out[-1]
    for mode in (1, 0):
        h1, s1, n1, l1 = out[mode]
        assert h1.tolist() == h0.tolist() and s1.tolist() == s0.tolist()
        assert (n1, l1) == (n0, l0) == (int(np.diff(indptr)[b].sum()), 0)
    assert set(h0.tolist()) == {
        int(r) for s in b for r in indices[indptr[s] : indptr[s + 1]] if busy[r] <= 5
    }


def test_the_fan_out_by_words_refuses_a_short_scratch():
    """A scratch of free receivers shorter than a row is an error, not a write past it."""
    indptr, indices, lo, hi = _runs([130], np.random.default_rng(1), 0.5)
    bits, row_at = compiled.bit_rows(indptr, indices, lo, hi, 1024)
    b = np.arange(0, 130, 7, dtype=np.int64)
    none = (np.empty(0, np.uint64), np.uint64(0), np.empty(0, np.int64), np.empty(0))
    first = np.full(130, -1, dtype=np.int64)
    busy = np.zeros(130, dtype=np.int64)
    args = (indptr, indices, b, busy, 5, first, *none, 0.0, np.empty(0, np.int64), bits, row_at)
    with pytest.raises(ValueError, match="shorter than a row"):
        compiled.hear_direct(*args, lo, hi, np.zeros(2, dtype=np.uint64), 1)


@pytest.mark.parametrize("sizes", [[700], [64, 65, 129, 300], [1000, 1]])
def test_the_bit_row_scratch_holds_the_longest_row(sizes):
    """Each simulation's scratch of free receivers has a word per 64 agents of its
    largest run (alone: all its agents), so the fan-out by words stays inside it."""
    sims = [
        Simulation(nx.path_graph(k), PRIMITIVES["size_estimation"][0], seed=k, engine="vector")
        for k in sizes
    ]
    for sim in sims:
        assert sim._bit_args()[4].size == (sim.n + 63) // 64
    batch = _Batch(sims)
    _, _, lo, hi, free, _ = batch._bit_args()
    assert free.size == (max(sizes) + 63) // 64
    assert (lo == np.repeat(batch._offsets[:-1], sizes)).all()
    assert (hi == np.repeat(batch._offsets[1:], sizes)).all()


@pytest.mark.parametrize("bits", [1, 0])
@pytest.mark.parametrize("name", ["size_estimation", "synchronization"])
def test_runs_of_hundreds_of_agents_fan_out_by_words_as_by_pings(monkeypatch, bits, name):
    """Rows of two to five words (N = 100-300, lossless, no delay): the word path against
    the numpy path and against the SimPy engine, alone and in a batch of unequal runs."""
    monkeypatch.setattr(compiled, "BIT_ROWS", bits)
    cls, options = KINDS[name]
    gs = [nx.random_geometric_graph(k, 0.25, seed=k) for k in (100, 171, 300)]
    gs = [g for g in gs if nx.is_connected(g)]
    assert len(gs) >= 2
    kw = {"params": Params(t_ref=3, tp_max=60), "seed": 5, "options": options}

    def make():
        return [Simulation(g, cls, engine="vector", **kw).run("6 tp_max") for g in gs]

    on, off = _both_paths(monkeypatch, make)
    for a, b in zip(on, off, strict=True):
        assert_same_result(a, b)
    assert_same_result(Simulation(gs[0], cls, **kw).run("6 tp_max"), on[0])
    together = run_batch([Simulation(g, cls, engine="vector", **kw) for g in gs], "6 tp_max")
    for a, b in zip(on, together, strict=True):
        assert_same_result(a, b)


def test_bit_rows_refuse_unsorted_rows_and_large_runs():
    """Rows out of ascending order, or a run above the limit, get no bit rows."""
    indptr = np.array([0, 2, 3, 4], dtype=np.int64)
    lo, hi = np.zeros(3, dtype=np.int64), np.full(3, 3, dtype=np.int64)
    bits, row_at = compiled.bit_rows(indptr, np.array([1, 2, 0, 0]), lo, hi, 3)
    assert bits.tolist() == [6, 1, 1] and row_at.tolist() == [0, 1, 2]
    assert compiled.bit_rows(indptr, np.array([2, 1, 0, 0]), lo, hi, 3)[0].size == 0
    assert compiled.bit_rows(indptr, np.array([1, 2, 0, 0]), lo, hi, 2)[0].size == 0


def test_a_batch_samples_its_due_runs_together(monkeypatch):
    """Size estimation's runs due at one instant are sampled in one compiled pass."""
    calls = []
    real = compiled.mean_std

    def counting(values, keep, lo, hi):
        calls.append(lo.size)
        return real(values, keep, lo, hi)

    monkeypatch.setattr(compiled, "mean_std", counting)
    gs = [nx.random_geometric_graph(20, 0.4, seed=s) for s in (1, 2, 3)]
    kw = {"params": Params(t_ref=2, tp_max=20)}
    sims = [
        Simulation(g, KINDS["size_estimation"][0], seed=s, engine="vector", **kw)
        for s, g in enumerate(gs)
    ]
    together = run_batch(sims, "5 tp_max")
    assert calls and set(calls) == {3}
    assert len(calls) == together[0].metrics["time"].nunique()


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


@pytest.mark.slow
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


@settings(max_examples=200, deadline=None)
@given(
    sizes=st.lists(
        st.integers(0, 700) | st.sampled_from([5000, 70_001, 250_000]), min_size=1, max_size=4
    ),
    scale=st.integers(-6, 6),
    kept=st.floats(0.5, 1.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_mean_and_deviation_by_run_are_numpys(sizes, scale, kept, seed):
    """Each run's mean and standard deviation equal ``x.mean()`` and ``x.std()``, bit for bit.

    Lengths up to 700 take every branch of numpy's pairwise summation (under 8, blocks
    of 8 up to 128, halving above), some up to 250,000 halve it a dozen times; values of mixed sign and magnitude make any other
    order of additions (a plain running sum, halves split elsewhere) differ in the last
    bits, which the batch's samples would then not share with the run alone.
    """
    rng = np.random.default_rng(seed)
    total = sum(sizes)
    values = rng.standard_normal(total) * 10.0 ** rng.integers(scale - 3, scale + 3, total)
    keep = rng.random(total) < kept
    offsets = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
    means, stds = compiled.mean_std(values, keep, offsets[:-1], offsets[1:])
    for j, (lo, hi) in enumerate(itertools.pairwise(offsets.tolist())):
        x = values[lo:hi][keep[lo:hi]]
        if x.size == 0:
            assert np.isnan(means[j]) and np.isnan(stds[j])
        else:
            assert (means[j], stds[j]) == (x.mean(), x.std())
