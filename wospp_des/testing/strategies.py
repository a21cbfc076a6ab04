"""Hypothesis strategies for graphs, parameters and channels, for property tests of primitives.

Needs hypothesis (in the ``test`` extra: ``pip install 'wospp-des[test]'``); the rest of
:mod:`wospp_des.testing` does not. Every graph is built by the seeded builders of
:mod:`wospp_des.testing.graphs` from drawn sizes and seeds, so hypothesis shrinks
towards small graphs and seed 0, and a failure prints the arguments that rebuild it.

Example::

    from hypothesis import given, settings
    from wospp_des.testing import assert_no_hearing_while_busy, run_traced
    from wospp_des.testing.strategies import graphs, params, seeds

    @settings(max_examples=20, deadline=None)
    @given(g=graphs(max_nodes=10), p=params(), seed=seeds())
    def test_no_hearing_while_busy(g, p, seed):
        res = run_traced(g, "size_estimation", "3 tp_max", seed=seed, **p.to_dict())
        assert_no_hearing_while_busy(res)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

try:
    from hypothesis import strategies as st
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise ImportError(
        "wospp_des.testing.strategies needs hypothesis: pip install 'wospp-des[test]'"
    ) from exc

from wospp_des.testing.graphs import (
    SMALL_KINDS,
    directed_graph,
    lossy_graph,
    random_disc_graph,
    small_graph,
)

if TYPE_CHECKING:
    import networkx as nx

    from wospp_des.engine.channel import ChannelSpec
    from wospp_des.engine.params import Params

__all__ = ["GRAPH_KINDS", "channels", "graphs", "params", "seeds"]

#: The kinds :func:`graphs` draws from: the small named graphs and the random swarms.
GRAPH_KINDS = (*SMALL_KINDS, "disc", "directed", "lossy")


def seeds() -> st.SearchStrategy[int]:
    """Seeds of a run or a graph: integers in ``0 .. 2**32 - 1``, shrinking to 0."""
    return st.integers(0, 2**32 - 1)


@st.composite
def _graph(draw: Any, kinds: Sequence[str], min_nodes: int, max_nodes: int) -> nx.Graph:
    kind = draw(st.sampled_from(list(kinds)))
    if kind == "grid":  # n by n agents
        side = draw(st.integers(max(2, int(min_nodes**0.5)), max(2, int(max_nodes**0.5))))
        return small_graph("grid", side)
    low = max(min_nodes, 3 if kind == "ring" else 2 if kind == "star" else 1)
    n = draw(st.integers(low, max(low, max_nodes)))
    if kind in SMALL_KINDS:
        return small_graph(kind, n)
    # a disc whose area grows with n: mean degree about 6 to 16, so that connected
    # draws are common
    radius = draw(st.floats(0.6, 1.0)) * max(0.5, (n / 6) ** 0.5)
    seed = draw(seeds())
    if kind == "disc":
        return random_disc_graph(n, radius, seed=seed)
    if kind == "lossy":
        return lossy_graph(n, radius, seed=seed)
    return directed_graph(n, radius, one_way=draw(st.sampled_from([0.1, 0.3])), seed=seed)


def graphs(
    *, kinds: Sequence[str] = GRAPH_KINDS, min_nodes: int = 2, max_nodes: int = 12
) -> st.SearchStrategy[nx.Graph]:
    """Connected graphs with positions: the small named graphs and seeded random swarms.

    Parameters
    ----------
    kinds
        Drawn from :data:`GRAPH_KINDS`: ``line``, ``ring``, ``star``, ``complete``,
        ``grid`` (side drawn so that it has about ``min_nodes..max_nodes`` agents),
        ``disc`` (random disc), ``directed`` (some links one-way, strongly connected),
        ``lossy`` (edge attribute ``p_loss``).
    min_nodes, max_nodes
        Range of the number of agents.
    """
    unknown = [k for k in kinds if k not in GRAPH_KINDS]
    if unknown or not kinds:
        raise ValueError(f"unknown graph kinds {unknown}; choose from {', '.join(GRAPH_KINDS)}")
    if not 1 <= min_nodes <= max_nodes:
        raise ValueError(f"need 1 <= min_nodes <= max_nodes, got {min_nodes}, {max_nodes}")
    return _graph(kinds, min_nodes, max_nodes)


@st.composite
def _params(
    draw: Any, t_ref: tuple[int, int], tp_max: tuple[int, int], expiry: Sequence[str]
) -> Params:
    from wospp_des.engine.params import Params

    return Params(
        t_ref=draw(st.integers(*t_ref)),
        tp_max=draw(st.integers(*tp_max)),
        expiry=draw(st.sampled_from(list(expiry))),
    )


def params(
    *,
    t_ref: tuple[int, int] = (0, 20),
    tp_max: tuple[int, int] = (5, 200),
    expiry: Sequence[str] = ("defer",),
) -> st.SearchStrategy[Params]:
    """:class:`~wospp_des.engine.params.Params` with integer ``t_ref`` and ``tp_max``.

    Ranges are inclusive; ``expiry`` is drawn from the rules given (all three:
    ``("defer", "literal", "skip")``). ``t_activate`` keeps its default, 1.
    """
    return _params(t_ref, tp_max, expiry)


@st.composite
def _channels(draw: Any, p_loss: tuple[float, float], delay: tuple[int, int]) -> ChannelSpec:
    from wospp_des.engine.channel import ChannelSpec

    loss = draw(st.sampled_from([p_loss[0]]) | st.floats(*p_loss))
    return ChannelSpec(p_loss=loss, delay=draw(st.integers(*delay)))


def channels(
    *, p_loss: tuple[float, float] = (0.0, 0.5), delay: tuple[int, int] = (0, 0)
) -> st.SearchStrategy[ChannelSpec]:
    """:class:`~wospp_des.engine.channel.ChannelSpec` with a global loss and integer delay.

    ``p_loss`` is drawn from the closed range (its lower end often, to test lossless
    runs), ``delay`` (steps) from the inclusive integer range.
    """
    return _channels(p_loss, delay)
