"""Placements in a disc: the expected number of isolated agents, and when to redraw.

``on_disconnected = "largest"`` or ``"keep"`` takes the first placement; ``"fail"``
redraws, but refuses at once, saying the density is too low, when the expected number
of isolated agents makes a connected placement hopeless.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from wospp_des.engine.csr import is_connected
from wospp_des.errors import TopologyError
from wospp_des.topology.density import expected_isolated_disc, hopeless
from wospp_des.topology.generators import _disc_points, geometric_graph, random_disc
from wospp_des.topology.kinds import build_topology


def _isolated(g) -> int:
    return sum(1 for v in g.nodes if g.degree(v) == 0)


@pytest.mark.parametrize(("n", "radius"), [(60, 3.34), (200, 8.0), (12, 1.5)])
def test_expected_isolated_agents_match_placements(n, radius):
    rng = np.random.default_rng(7)
    counts = [_isolated(geometric_graph(_disc_points(n, radius, rng), 1.0)) for _ in range(600)]
    mean, se = np.mean(counts), np.std(counts, ddof=1) / math.sqrt(len(counts))
    assert abs(expected_isolated_disc(n, radius, 1.0) - mean) < 4 * se + 1e-9


def test_expected_isolated_agents_limits():
    assert expected_isolated_disc(50, 1.0, 2.0) == 0.0  # every range covers the disc
    assert expected_isolated_disc(50, 1e4, 1.0) == pytest.approx(50, rel=1e-3)
    # the rim: more isolated agents than the interior's n exp(-mean degree)
    n, radius = 10_000, math.sqrt(10_000 / 10)
    assert expected_isolated_disc(n, radius, 1.0) > 1.05 * n * math.exp(-10)


def test_largest_and_keep_take_the_first_placement():
    spec = {"kind": "random_disc", "n": 3000, "radius": math.sqrt(3000 / 3), "seed": 5}
    first = random_disc(3000, spec["radius"], rng=np.random.default_rng(5), connected=False)
    assert not is_connected(first)  # mean degree 3: a connected placement never comes
    t0 = time.perf_counter()
    kept = build_topology({**spec, "on_disconnected": "keep"}, rng=np.random.default_rng(0))
    largest = build_topology({**spec, "on_disconnected": "largest"}, rng=np.random.default_rng(0))
    assert time.perf_counter() - t0 < 10
    assert sorted(kept.edges) == sorted(first.edges)
    assert 0 < largest.number_of_nodes() < 3000
    placed = {tuple(p) for _, p in first.nodes(data="pos")}
    assert {tuple(p) for _, p in largest.nodes(data="pos")} <= placed


def test_fail_refuses_a_hopeless_density_at_once_with_the_expected_number():
    n, radius = 20_000, math.sqrt(20_000 / 3)
    expected = expected_isolated_disc(n, radius, 1.0)
    assert hopeless(expected, 10**6)
    t0 = time.perf_counter()
    with pytest.raises(TopologyError, match="density is too low") as err:
        random_disc(n, radius, rng=np.random.default_rng(0), max_tries=10**6)
    assert time.perf_counter() - t0 < 5
    assert f"{expected:.3g} agents isolated" in str(err.value)


def test_fail_after_max_tries_names_the_expected_number():
    with pytest.raises(TopologyError, match=r"after max_tries=2 draws.*agents isolated"):
        random_disc(40, 4.0, rng=np.random.default_rng(0), max_tries=2)


def test_a_connected_placement_is_still_drawn_under_fail():
    g = random_disc(50, 3.34, rng=np.random.default_rng(1))
    assert is_connected(g) and g.number_of_nodes() == 50
    assert not hopeless(expected_isolated_disc(50, 3.34, 1.0), 1000)


def test_validation_refuses_a_hopeless_disc_by_name(tmp_path):
    from wospp_des.errors import ConfigError
    from wospp_des.experiment.validate import load_config

    cfg = tmp_path / "c.toml"
    head = (
        '[experiment]\nname = "d"\nseeds = 1\nhorizon = 10\n[primitive]\nname = "synchronization"\n'
    )
    cfg.write_text(head + '[topology]\nkind = "random_disc"\nn = 100000\nradius = 170.0\n')
    with pytest.raises(ConfigError, match="density is too low") as err:
        load_config(cfg)
    assert err.value.key == "topology.radius"
    cfg.write_text(
        head + '[topology]\nkind = "random_disc"\nn = 100000\nradius = 170.0\n'
        'on_disconnected = "largest"\n'
    )
    load_config(cfg)
