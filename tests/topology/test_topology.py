"""Topology generators, validation, the config builder and the inspection helpers."""

from __future__ import annotations

import argparse
import inspect
import math
import random

import networkx as nx
import numpy as np
import pytest

from wospp_des.cli.topology import register_cli
from wospp_des.errors import ConfigError, TopologyError
from wospp_des.topology import (
    COMMON_KEYS,
    KINDS,
    build_topology,
    describe,
    format_description,
    grid,
    kind_parameters,
    line,
    random_disc,
    random_geometric,
    ring,
    two_clusters,
    validate_graph,
)
from wospp_des.topology.kinds import parse_source


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def same_graph(a: nx.Graph, b: nx.Graph) -> bool:
    return (
        list(a.nodes(data=True)) == list(b.nodes(data=True))
        and sorted(a.edges(data=True)) == sorted(b.edges(data=True))
        and a.graph == b.graph
    )


# ------------------------------------------------------------------------- generators


def test_random_disc_is_connected_with_positions_in_disc():
    for seed in range(5):
        g = random_disc(50, 3.34, rng=rng(seed))
        assert nx.is_connected(g)
        assert g.number_of_nodes() == 50
        assert g.graph["range"] == 1.0
        assert all(math.hypot(*p) <= 3.34 for _, p in g.nodes(data="pos"))
        for u, v in g.edges:
            assert math.dist(g.nodes[u]["pos"], g.nodes[v]["pos"]) <= 1.0


def test_random_disc_reproducible_and_seed_dependent():
    a = random_disc(40, 3.0, rng=rng(7))
    b = random_disc(40, 3.0, rng=rng(7))
    c = random_disc(40, 3.0, rng=rng(8))
    assert same_graph(a, b)
    assert not same_graph(a, c)


def test_generators_do_not_touch_global_rng():
    # The legacy global state is exactly what must stay untouched.
    np.random.seed(123)  # noqa: NPY002
    state = np.random.get_state()[1].copy()  # noqa: NPY002
    py_state = random.getstate()
    random_geometric(200, mean_degree=8, rng=rng(1))
    two_clusters(10, 10, 1.5, 6.0, rng=rng(1))
    random_disc(20, 2.0, rng=rng(1))
    assert np.array_equal(np.random.get_state()[1], state)  # noqa: NPY002
    assert random.getstate() == py_state


@pytest.mark.parametrize("torus", [False, True])
def test_random_geometric_reproducible(torus):
    a = random_geometric(300, mean_degree=6, torus=torus, rng=rng(3))
    b = random_geometric(300, mean_degree=6, torus=torus, rng=rng(3))
    assert same_graph(a, b)


def test_random_geometric_torus_mean_degree_matches_theory():
    # On the torus the expected degree is (n - 1) * pi r^2 / side^2 exactly.
    n, k = 2000, 10.0
    degrees = [
        2 * random_geometric(n, mean_degree=k, torus=True, rng=rng(s)).number_of_edges() / n
        for s in range(5)
    ]
    assert abs(np.mean(degrees) - k) < 0.3
    # In the square, border agents have fewer neighbours: the mean is a bit lower.
    sq = [
        2 * random_geometric(n, mean_degree=k, rng=rng(s)).number_of_edges() / n for s in range(5)
    ]
    assert 0.85 * k < np.mean(sq) < k


def test_random_geometric_torus_wraps_around():
    g = random_geometric(400, side=10.0, torus=True, rng=rng(2))
    wrapped = [(u, v) for u, v in g.edges if math.dist(g.nodes[u]["pos"], g.nodes[v]["pos"]) > 1.0]
    assert wrapped  # some links cross the boundary
    for u, v in wrapped:
        (x1, y1), (x2, y2) = g.nodes[u]["pos"], g.nodes[v]["pos"]
        dx = min(abs(x1 - x2), 10 - abs(x1 - x2))
        dy = min(abs(y1 - y2), 10 - abs(y1 - y2))
        assert math.hypot(dx, dy) <= 1.0


def test_random_geometric_sizes():
    g = random_geometric(100, density=4.0, rng=rng(0))
    assert g.graph["side"] == pytest.approx(5.0)
    with pytest.raises(TopologyError, match="exactly one of"):
        random_geometric(100, side=3.0, density=4.0, rng=rng(0))
    with pytest.raises(TopologyError, match="exactly one of"):
        random_geometric(100, rng=rng(0))
    with pytest.raises(TopologyError, match=r"topology\.mean_degree"):
        random_geometric(100, mean_degree=-1, rng=rng(0))


def test_lattices():
    g = grid(3, 4)
    assert g.number_of_nodes() == 12 and g.number_of_edges() == 3 * 3 + 2 * 4
    assert g.nodes[5]["pos"] == (1.0, 1.0)
    assert nx.is_connected(g)
    assert line(5).number_of_edges() == 4 and line(5).nodes[4]["pos"] == (4.0, 0.0)
    r = ring(8)
    assert all(d == 2 for _, d in r.degree)
    # unit spacing: neighbours 1 apart, every other pair further (unit-disc graph)
    for u in r:
        for v in r:
            if u < v:
                d = math.dist(r.nodes[u]["pos"], r.nodes[v]["pos"])
                assert (d <= 1.0 + 1e-9) == r.has_edge(u, v)
    with pytest.raises(TopologyError, match=r"topology\.n"):
        ring(2)


def test_two_clusters_joined_and_split():
    split = two_clusters(15, 20, 1.5, 8.0, rng=rng(1))
    assert not split.graph["joined"]
    comps = sorted(map(len, nx.connected_components(split)))
    assert comps == [15, 20]
    assert {split.nodes[v]["cluster"] for v in range(15)} == {0}
    assert {split.nodes[v]["cluster"] for v in range(15, 35)} == {1}
    joined = two_clusters(15, 20, 1.5, 3.0, rng=rng(1), require="joined")
    assert joined.graph["joined"] and nx.is_connected(joined)
    with pytest.raises(TopologyError, match="impossible"):
        two_clusters(5, 5, 1.0, 0.5, rng=rng(1), require="split")


# ------------------------------------------------------------------------- validation


def test_validate_disconnected_fail_lists_component_sizes():
    g = nx.Graph()
    g.add_edges_from([(1, 2), (2, 3), (10, 11)])
    g.add_node(20)
    with pytest.raises(TopologyError, match=r"3 connected components of sizes 3, 2, 1"):
        validate_graph(g, source="net.graphml")
    with pytest.raises(TopologyError, match=r"^net\.graphml: "):
        validate_graph(g, source="net.graphml")
    h = validate_graph(g, on_disconnected="largest")
    assert sorted(h) == [1, 2, 3] and h.graph["dropped"] == [10, 11, 20]
    assert validate_graph(g, on_disconnected="keep") is g


def test_validate_directed_uses_strong_connectivity():
    g = nx.DiGraph([(1, 2), (2, 3), (3, 1), (3, 4)])  # 4 is reachable but cannot answer
    with pytest.raises(TopologyError, match="strongly connected components of sizes 3, 1"):
        validate_graph(g)
    assert sorted(validate_graph(g, on_disconnected="largest")) == [1, 2, 3]


@pytest.mark.parametrize(
    ("mutate", "pattern"),
    [
        (lambda g: g.add_edge(1, 1), r"self-loop on node 1"),
        (lambda g: g.edges[1, 2].update(p_loss=1.5), r"edge 1 -> 2: p_loss .* got 1\.5"),
        (lambda g: g.edges[1, 2].update(p_loss="x"), r"edge 1 -> 2: p_loss .* got 'x'"),
        (lambda g: g.edges[2, 3].update(delay=-1), r"edge 2 -> 3: delay .* got -1"),
        (lambda g: g.nodes[2].update(pos=("a", 1)), r"node 2: pos must be two finite numbers"),
        (lambda g: g.nodes[3].update(pos=(1.0, float("nan"))), r"node 3: pos"),
    ],
)
def test_validate_bad_graphs(mutate, pattern):
    g = nx.Graph([(1, 2), (2, 3)])
    nx.set_node_attributes(g, {1: (0.0, 0.0), 2: (1.0, 0.0), 3: (2.0, 0.0)}, "pos")
    mutate(g)
    with pytest.raises(TopologyError, match=pattern):
        validate_graph(g)


def test_validate_empty_missing_positions_multigraph():
    with pytest.raises(TopologyError, match="empty graph"):
        validate_graph(nx.Graph())
    g = nx.Graph([(1, 2)])
    g.nodes[1]["pos"] = (0.0, 0.0)
    validate_graph(g)
    with pytest.raises(TopologyError, match=r"node 2 has no position"):
        validate_graph(g, needs_positions=True)
    with pytest.raises(TopologyError, match=r"duplicate edges .*\(1, 2\)"):
        validate_graph(nx.MultiGraph([(1, 2), (1, 2)]))
    with pytest.raises(TopologyError, match="on_disconnected"):
        validate_graph(g, on_disconnected="maybe")


# -------------------------------------------------------------------------- builder


def test_build_random_disc_from_config_spec():
    spec = {"kind": "random_disc", "n": 50, "radius": 3.34}
    a = build_topology(spec, rng=rng(1))
    b = build_topology(spec, rng=rng(1))
    assert same_graph(a, b) and a.graph["kind"] == "random_disc"
    assert nx.is_connected(a)


def test_build_seed_key_fixes_the_graph():
    spec = {"kind": "geometric", "n": 100, "side": 6.0, "seed": 4, "on_disconnected": "keep"}
    assert same_graph(build_topology(spec, rng=rng(1)), build_topology(spec, rng=rng(2)))


def test_build_all_generator_kinds():
    specs = [
        {
            "kind": "geometric",
            "n": 500,
            "mean_degree": 12,
            "torus": True,
            "on_disconnected": "largest",
        },
        {"kind": "random_geometric", "n": 50, "side": 3.0, "on_disconnected": "keep"},
        {"kind": "grid", "rows": 2, "cols": 3},
        {"kind": "line", "n": 4},
        {"kind": "ring", "n": 5},
        {
            "kind": "two_clusters",
            "n1": 5,
            "n2": 5,
            "radius": 1.0,
            "distance": 1.5,
            "require": "joined",
        },
    ]
    for spec in specs:
        assert build_topology(spec, rng=rng(0)).number_of_nodes() > 0


def test_build_errors_name_the_key_with_suggestion():
    with pytest.raises(
        TopologyError, match=r"topology\.kind: unknown kind 'random_dsic'.*'random_disc'"
    ):
        build_topology({"kind": "random_dsic", "n": 5}, rng=rng())
    with pytest.raises(
        TopologyError, match=r"topology\.radiuss: unknown parameter .*did you mean 'radius'"
    ):
        build_topology({"kind": "random_disc", "n": 5, "radiuss": 2}, rng=rng())
    with pytest.raises(TopologyError, match=r"topology\.radius is required for kind 'random_disc'"):
        build_topology({"kind": "random_disc", "n": 5}, rng=rng())
    with pytest.raises(TopologyError, match=r"topology\.kind is missing"):
        build_topology({"n": 5}, rng=rng())
    with pytest.raises(TopologyError, match=r"topology\.n must be an integer"):
        build_topology({"kind": "random_disc", "n": 5.5, "radius": 1.0}, rng=rng())
    with pytest.raises(TopologyError, match=r"topology\.path: file not found"):
        build_topology({"kind": "graphml", "path": "nope.graphml"}, rng=rng())
    with pytest.raises(TopologyError, match="disconnected"):
        build_topology({"kind": "geometric", "n": 100, "side": 30.0}, rng=rng())
    assert issubclass(TopologyError, ConfigError)


def test_kinds_and_parameters():
    for kind in (
        "random_disc",
        "geometric",
        "grid",
        "line",
        "ring",
        "two_clusters",
        "graphml",
        "gml",
        "edgelist",
        "positions_csv",
        "link_table",
        "intel_lab",
        "iotlab_grenoble",
        "iotlab_rennes",
        "iotlab_strasbourg_positions",
        "iotlab_euratech",
        "iotlab_strasbourg",
        "iotlab_lille",
    ):
        assert kind in KINDS
    optional, required = kind_parameters("random_disc")
    assert required == ["n", "radius"] and optional["r"] == 1.0 and "rng" not in optional
    assert kind_parameters("graphml")[1] == ["path"]
    assert kind_parameters("intel_lab")[1] == []
    assert set(COMMON_KEYS) == {"kind", "on_disconnected", "seed"}


def test_parse_source():
    assert parse_source("random_disc:n=50,radius=3.34,seed=1") == {
        "kind": "random_disc",
        "n": 50,
        "radius": 3.34,
        "seed": 1,
        "on_disconnected": "keep",
    }
    assert parse_source("intel_lab")["kind"] == "intel_lab"
    assert parse_source("geometric:n=10,side=2,torus=true")["torus"] is True
    with pytest.raises(TopologyError, match="not a file, a dataset name or a generator spec"):
        parse_source("intel_lb")
    with pytest.raises(TopologyError, match="expected key=value"):
        parse_source("grid:rows")


def test_a_file_source_takes_keys_after_a_colon(tmp_path, capsys):
    from wospp_des.cli.main import main

    path = tmp_path / "positions.csv"
    path.write_text("id,x,y\n0,0,0\n1,5,0\n2,10,0\n")
    spec = parse_source(f"{path}:r=9,link_model=unit_disc")
    assert spec == {
        "kind": "positions_csv",
        "path": str(path),
        "r": 9,
        "link_model": "unit_disc",
        "on_disconnected": "keep",
    }
    assert main(["topology", "info", f"{path}:r=9"]) == 0
    assert "edges:       2 undirected" in capsys.readouterr().out
    # without r the hint gives the command line's form, not only the config's
    assert main(["topology", "info", str(path)]) == 2
    assert "FILE:r=5.0 on the command line" in capsys.readouterr().err
    with pytest.raises(TopologyError, match="file not found"):
        parse_source(f"{tmp_path / 'missing.csv'}:r=9")
    with pytest.raises(TopologyError, match="before the colon"):
        parse_source(f"{path}:path=other.csv")


# ------------------------------------------------------------------------ inspection


def test_describe_small_and_format():
    g = grid(3, 3)
    info = describe(g)
    assert info["nodes"] == 9 and info["edges"] == 12 and info["diameter"] == 4
    assert info["diameter_exact"] and info["components"] == 1 and info["p_loss"] is None
    assert info["degree"] == {"min": 2, "mean": pytest.approx(24 / 9), "max": 4}
    text = format_description(info)
    assert "nodes:       9" in text and "diameter:    4 hops" in text
    d = nx.DiGraph([(0, 1, {"p_loss": 0.2}), (1, 0, {"p_loss": 0.4}), (1, 2, {"p_loss": 0.0})])
    info = describe(d)
    assert info["components"] == 2 and info["component_sizes"] == [2, 1]
    assert info["p_loss"]["max"] == pytest.approx(0.4)
    assert "strongly connected" in format_description(info)


def test_describe_large_uses_estimate(monkeypatch):
    import wospp_des.topology.summary as mod

    g = line(60)
    monkeypatch.setattr(mod, "EXACT_DIAMETER_MAX_NODES", 10)
    info = describe(g)
    assert info["diameter"] == 59 and not info["diameter_exact"]


def test_plot_topology(tmp_path):
    pytest.importorskip("matplotlib")
    from wospp_des.topology import plot_topology

    g = grid(3, 3)
    plot_topology(g, tmp_path / "grid.png")
    d = nx.DiGraph([(0, 1, {"p_loss": 0.2}), (1, 0, {"p_loss": 0.5})])
    d.nodes[0]["pos"], d.nodes[1]["pos"] = (0.0, 0.0), (1.0, 0.0)
    plot_topology(d, tmp_path / "di.png")
    plot_topology(nx.cycle_graph(4), tmp_path / "nopos.png")  # spring layout
    assert all((tmp_path / f).stat().st_size > 1000 for f in ("grid.png", "di.png", "nopos.png"))


def test_cli_info_and_plot(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="wospp")
    register_cli(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["topology", "info", "random_disc:n=30,radius=2.5,seed=1"])
    assert args.func(args) == 0
    assert "nodes:       30" in capsys.readouterr().out
    args = parser.parse_args(["topology", "info", "intel_lab", "--json"])
    assert args.func(args) == 0
    assert '"nodes": 53' in capsys.readouterr().out
    args = parser.parse_args(["topology", "info", "no_such_thing"])
    with pytest.raises(TopologyError):
        args.func(args)
    pytest.importorskip("matplotlib")
    out = tmp_path / "t.png"
    args = parser.parse_args(["topology", "plot", "grid:rows=3,cols=3", "-o", str(out)])
    assert args.func(args) == 0 and out.stat().st_size > 1000


def test_generator_checks_match_what_the_generators_check():
    """check_spec rejects a generator's bad value with the generator's own message."""
    from wospp_des.topology.kinds import GENERATOR_CHECKS, GENERATOR_KINDS, check_spec

    valid = {
        "random_disc": {"n": 5, "radius": 1.0},
        "geometric": {"n": 5, "side": 3.0},
        "random_geometric": {"n": 5, "side": 3.0},
        "grid": {"rows": 2, "cols": 2},
        "line": {"n": 3},
        "ring": {"n": 4},
        "two_clusters": {"n1": 3, "n2": 3, "radius": 1.0, "distance": 1.0},
    }
    assert set(GENERATOR_CHECKS) == set(GENERATOR_KINDS) == set(valid)
    for kind, checks in GENERATOR_CHECKS.items():
        optional, required = kind_parameters(kind)
        assert set(checks) <= {*optional, *required}, kind
        for key in checks:
            params = {**valid[kind], key: -1}
            if key in ("density", "mean_degree"):
                params.pop("side")
            with pytest.raises(TopologyError) as declared:
                check_spec({"kind": kind, **params})
            func = KINDS[kind]
            extra = {"rng": rng()} if "rng" in inspect.signature(func).parameters else {}
            with pytest.raises(TopologyError) as drawn:
                func(**params, **extra)
            assert str(declared.value) == str(drawn.value), (kind, key)
            assert declared.value.key == f"topology.{key}"
