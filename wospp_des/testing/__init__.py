"""Testing helpers for primitives: pytest fixtures, graphs, and assertions on event traces.

Installed as a pytest plugin (entry point ``pytest11``), so in any project that has
wospp-des installed these fixtures are available without imports:

``wospp_run``
    a factory ``wospp_run(graph, primitive, horizon, **kwargs) -> Result`` that runs with
    the trace on (:func:`~wospp_des.testing.graphs.run_traced`).
``wospp_graph``
    small named graphs with unit-spaced positions: ``wospp_graph("line", 3)``,
    ``("ring", 8)``, ``("star", 6)``, ``("complete", 4)``, ``("grid", 3)``.
``wospp_random_graph``
    seeded random geometric swarms: ``wospp_random_graph(n=20, radius=2.0, seed=0)``.
``wospp_directed_graph``
    the same with a fraction of one-way links, strongly connected:
    ``wospp_directed_graph(n=20, radius=2.0, one_way=0.3, seed=0)``.
``wospp_lossy_graph``
    the same with a loss probability per link (edge attribute ``p_loss``):
    ``wospp_lossy_graph(n=20, radius=2.0, p_loss=(0.0, 0.5), seed=0)``.

A user's test reads in a few lines::

    def test_my_primitive(wospp_run, wospp_graph):
        res = wospp_run(wospp_graph("ring", 8), MyPrimitive, 300, t_ref=6, tp_max=100)
        assert_every_wave_complete(res)
        assert_no_hearing_while_busy(res)

The assertions (:mod:`wospp_des.testing.assertions`) take a Result, a trace DataFrame
or the path of a stored ``traces.parquet``, and raise ``AssertionError`` with a message
that names the first offending agent, time and event in plain numbers.
:func:`assert_forms_agree` checks that a primitive gives the same results on both
engines and in both of its forms (its code blocks agent by agent, its vector form if it
has one) on generated graphs (:mod:`wospp_des.testing.forms`).
:func:`state_intervals` gives each agent's states as a table ``agent, state, start,
end``. Hypothesis strategies for graphs and parameters are in
:mod:`wospp_des.testing.strategies` (it needs hypothesis, in the ``test`` extra).

pytest loads this module into every session of every project where wospp-des is
installed, so importing it stays light: the engine, pandas, networkx and hypothesis are
imported by the functions that use them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import pytest

from wospp_des.testing.assertions import (
    assert_every_wave_complete,
    assert_hears_follow_broadcasts,
    assert_no_hearing_while_busy,
    assert_relays_follow_broadcasts,
    assert_relays_follow_hears,
    assert_sequence,
)
from wospp_des.testing.forms import assert_forms_agree, assert_same_result, form_graphs
from wospp_des.testing.graphs import (
    directed_graph,
    lossy_graph,
    random_disc_graph,
    run_traced,
    small_graph,
)
from wospp_des.testing.traces import events, load_trace, state_intervals

if TYPE_CHECKING:
    import networkx as nx

    from wospp_des.engine.simulation import Result

__all__ = [
    "assert_every_wave_complete",
    "assert_forms_agree",
    "assert_hears_follow_broadcasts",
    "assert_no_hearing_while_busy",
    "assert_relays_follow_broadcasts",
    "assert_relays_follow_hears",
    "assert_same_result",
    "assert_sequence",
    "directed_graph",
    "events",
    "form_graphs",
    "load_trace",
    "lossy_graph",
    "random_disc_graph",
    "run_traced",
    "small_graph",
    "state_intervals",
    "wospp_directed_graph",
    "wospp_graph",
    "wospp_lossy_graph",
    "wospp_random_graph",
    "wospp_run",
]


@pytest.fixture
def wospp_run() -> Callable[..., Result]:
    """Factory running one traced simulation: ``wospp_run(graph, primitive, horizon, **kw)``."""
    return run_traced


@pytest.fixture
def wospp_graph() -> Callable[[str, int], nx.Graph]:
    """Factory of small named graphs: ``wospp_graph("line", 3)``."""
    return small_graph


@pytest.fixture
def wospp_random_graph() -> Callable[..., nx.Graph]:
    """Factory of seeded random disc swarms: ``wospp_random_graph(n=20, radius=2.0, seed=0)``."""
    return random_disc_graph


@pytest.fixture
def wospp_directed_graph() -> Callable[..., nx.DiGraph]:
    """Factory of seeded swarms with one-way links: ``wospp_directed_graph(one_way=0.3)``."""
    return directed_graph


@pytest.fixture
def wospp_lossy_graph() -> Callable[..., nx.Graph]:
    """Factory of seeded swarms with per-link loss: ``wospp_lossy_graph(p_loss=(0, 0.5))``."""
    return lossy_graph
