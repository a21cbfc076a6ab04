"""Log-normal shadowing links: expected PRR by distance, asymmetry, determinism, errors.

Statistical checks place many node pairs at one distance, far from each other, so each
ordered pair is one independent link; tolerances are 4 standard errors.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from scipy.special import ndtr, ndtri

from wospp_des.errors import ConfigError
from wospp_des.topology.kinds import build_topology
from wospp_des.topology.link_models import LogNormal, log_normal_links

D50 = 10.0


def pairs_at(d: float, count: int) -> nx.Graph:
    """``count`` node pairs at distance ``d``, every pair 10 km from the next."""
    g = nx.Graph()
    for k in range(count):
        g.add_node(2 * k, pos=(0.0, 1e4 * k))
        g.add_node(2 * k + 1, pos=(d, 1e4 * k))
    return g


def prr_both_ways(g: nx.DiGraph, count: int) -> np.ndarray:
    """PRR of u -> v and v -> u for every pair (0 where the link was dropped)."""
    out = np.zeros((count, 2))
    for k in range(count):
        for col, (u, v) in enumerate(((2 * k, 2 * k + 1), (2 * k + 1, 2 * k))):
            if g.has_edge(u, v):
                out[k, col] = g.edges[u, v]["prr"]
    return out


@pytest.mark.parametrize("ratio", [0.5, 0.8, 1.0, 1.3, 2.0])
@pytest.mark.parametrize(("sigma", "fading"), [(4.0, 2.0), (6.0, 0.0)])
def test_mean_prr_by_distance(ratio, sigma, fading):
    """Mean PRR at d = ratio * d50 is Q(10 eta log10(ratio) / sqrt(sigma^2 + sigma_f^2)).

    4000 independent ordered links per case (prr_min = 1e-9, so dropping biases the mean
    by < 1e-9); standard error = std of the links' PRR / sqrt(4000).
    """
    model = LogNormal(d50=D50, sigma_db=sigma, fading_db=fading, prr_min=1e-9)
    count = 2000
    g = log_normal_links(pairs_at(ratio * D50, count), model, np.random.default_rng(5))
    prr = prr_both_ways(g, count).ravel()
    want = float(model.expected_prr(ratio * D50))
    assert want == pytest.approx(ndtr(-30 * math.log10(ratio) / math.hypot(sigma, fading)))
    se = max(prr.std(ddof=1), 1e-3) / math.sqrt(prr.size)
    assert abs(prr.mean() - want) < 4 * se, (prr.mean(), want, se)
    if fading == 0:
        assert set(np.unique(prr)) <= {0.0, 1.0}


def test_asymmetric_links_one_way_share():
    """Independent draws per direction: a pair is one-way with probability 2 p (1 - p),
    p = P(PRR >= prr_min) = Q((10 eta log10(d/d50) - sigma_f Qinv(prr_min)) / sigma);
    binomial standard error over 3000 pairs, 4 standard errors. Kept pairs in both
    directions have unequal PRR."""
    model = LogNormal(d50=D50)
    count, d = 3000, 1.5 * D50
    prr = prr_both_ways(
        log_normal_links(pairs_at(d, count), model, np.random.default_rng(2)), count
    )
    kept = prr > 0
    one_way = (kept[:, 0] != kept[:, 1]).mean()
    margin = 30 * math.log10(d / D50) - model.fading_db * ndtri(1 - model.prr_min)
    p = ndtr(-margin / model.sigma_db)
    want = 2 * p * (1 - p)
    assert abs(one_way - want) < 4 * math.sqrt(want * (1 - want) / count), (one_way, want)
    both = kept.all(axis=1)
    assert both.sum() > 100 and (prr[both, 0] != prr[both, 1]).all()


def test_symmetric_links_are_exactly_symmetric():
    model = LogNormal(d50=D50, symmetric=True)
    g = build_topology(
        {
            "kind": "random_disc",
            "n": 120,
            "radius": 40,
            "link_model": "log_normal",
            "d50": D50,
            "symmetric": True,
            "on_disconnected": "keep",
        },
        rng=np.random.default_rng(3),
    )
    assert g.is_directed() and g.number_of_edges() > 200
    for u, v, data in g.edges(data=True):
        assert g.has_edge(v, u) and g.edges[v, u]["prr"] == data["prr"]
        assert data["prr"] >= model.prr_min and data["p_loss"] == 1.0 - data["prr"]


def test_log_normal_topology_is_deterministic_and_carries_its_range():
    spec = {
        "kind": "random_disc",
        "n": 80,
        "radius": 30,
        "link_model": "log_normal",
        "d50": D50,
        "on_disconnected": "keep",
    }

    def edges(seed):
        g = build_topology(spec, rng=np.random.default_rng(seed))
        return g, sorted((u, v, d["prr"]) for u, v, d in g.edges(data=True))

    g, first = edges(4)
    assert edges(4)[1] == first and edges(5)[1] != first
    assert g.graph["range"] == D50 and g.graph["link_model"] == "log_normal"
    assert any(not g.has_edge(v, u) for u, v in g.edges)  # some one-way links
    g2 = build_topology({**spec, "r": 7.0}, rng=np.random.default_rng(4))
    assert g2.graph["range"] == 7.0


def test_log_normal_on_imported_positions(tmp_path):
    path = tmp_path / "pos.csv"
    path.write_text("id,x,y\n" + "".join(f"{i},{3.0 * i},0\n" for i in range(10)))
    g = build_topology(
        {
            "kind": "positions_csv",
            "path": str(path),
            "link_model": "log_normal",
            "d50": 4.0,
            "on_disconnected": "keep",
        },
        rng=np.random.default_rng(0),
    )
    assert g.graph["range"] == 4.0 and (g.has_edge(0, 1) or g.has_edge(1, 0))
    assert all(abs(u - v) <= 5 for u, v in g.edges)  # PRR at 6 d50 is far below prr_min


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ({"d50": 0}, "d50"),
        ({"d50": -1.0}, "d50"),
        ({"d50": 1.0, "sigma_db": -1}, "sigma_db"),
        ({"d50": 1.0, "fading_db": -0.5}, "fading_db"),
        ({"d50": 1.0, "prr_min": 1.5}, "prr_min"),
        ({"d50": 1.0, "path_loss_exponent": 0}, "path_loss_exponent"),
        ({}, "d50"),
    ],
)
def test_bad_log_normal_parameters(extra, key):
    spec = {"kind": "random_disc", "n": 10, "radius": 1.0, "link_model": "log_normal", **extra}
    with pytest.raises(ConfigError, match=rf"topology\.{key}"):
        build_topology(spec, rng=np.random.default_rng(0))


def test_link_model_needs_positions_and_its_keys_need_it(tmp_path):
    path = tmp_path / "net.edgelist"
    path.write_text("1 2\n2 3\n")
    with pytest.raises(ConfigError, match="needs node positions"):
        build_topology(
            {"kind": "edgelist", "path": str(path), "link_model": "log_normal", "d50": 1.0},
            rng=np.random.default_rng(0),
        )
    with pytest.raises(ConfigError, match=r"topology\.d50 belongs to link_model"):
        build_topology(
            {"kind": "random_disc", "n": 10, "radius": 1.0, "d50": 1.0},
            rng=np.random.default_rng(0),
        )
    with pytest.raises(ConfigError, match=r"topology\.link_model must be one of"):
        build_topology(
            {"kind": "random_disc", "n": 10, "radius": 1.0, "link_model": "disc"},
            rng=np.random.default_rng(0),
        )


# ------------------------------------------------------------------ units of deployments


def test_position_only_graphml_needs_a_range(tmp_path):
    g = nx.Graph()
    g.add_nodes_from((i, {"x": 4.0 * i, "y": 0.0}) for i in range(4))
    path = tmp_path / "lab.graphml"
    nx.write_graphml(g, path)
    with pytest.raises(ConfigError, match=r"no edges: give topology\.r.*d50"):
        build_topology({"kind": "graphml", "path": str(path)}, rng=np.random.default_rng(0))
    h = build_topology(
        {"kind": "graphml", "path": str(path), "r": 5.0}, rng=np.random.default_rng(0)
    )
    assert sorted(h.edges) == [(0, 1), (1, 2), (2, 3)] and h.graph["range"] == 5.0
    ln = build_topology(
        {
            "kind": "graphml",
            "path": str(path),
            "link_model": "log_normal",
            "d50": 4.0,
            "on_disconnected": "keep",
        },
        rng=np.random.default_rng(0),
    )
    assert ln.is_directed() and ln.graph["range"] == 4.0


def test_disconnected_error_suggests_the_connecting_range(tmp_path):
    """The hint is the longest edge of the positions' minimum spanning tree."""
    pts = [(x, y) for x in range(5) for y in range(5)] + [(4.0, 7.5)]  # 3.5 from (4, 4)
    path = tmp_path / "pos.csv"
    path.write_text("id,x,y\n" + "".join(f"{i},{x},{y}\n" for i, (x, y) in enumerate(pts)))
    with pytest.raises(ConfigError, match=r"disconnected.*range r >= 3\.5 "):
        build_topology(
            {"kind": "positions_csv", "path": str(path), "r": 1.5}, rng=np.random.default_rng(0)
        )
    line = tmp_path / "line.csv"  # collinear: no Delaunay triangulation
    line.write_text("id,x,y\n1,0,0\n2,2,0\n3,5,0\n")
    with pytest.raises(ConfigError, match=r"range r >= 3 "):
        build_topology(
            {"kind": "positions_csv", "path": str(line), "r": 2.5}, rng=np.random.default_rng(0)
        )
    build_topology(
        {"kind": "positions_csv", "path": str(line), "r": 3.0}, rng=np.random.default_rng(0)
    )


# ------------------------------------------------------------------ export


def _assert_same_graph(g: nx.Graph, h: nx.Graph) -> None:
    """Same nodes (in order), edges, positions and edge attributes, none added."""
    assert h.is_directed() == g.is_directed()
    assert list(h.nodes) == list(g.nodes)
    assert sorted(h.edges) == sorted(g.edges)
    for v, data in g.nodes(data=True):
        got = h.nodes[v]
        if "pos" in data:
            assert got["pos"] == tuple(float(c) for c in data["pos"])
        for key, value in data.items():
            if key != "pos" and isinstance(value, str | int | float):
                assert got[key] == value, (v, key)
    for u, v, data in g.edges(data=True):
        got = h.edges[u, v]
        for key, value in data.items():
            assert got[key] == value, (u, v, key)
        assert set(got) == set(data), (u, v)
    assert h.graph.get("range") == g.graph.get("range")


@pytest.mark.parametrize(
    "source",
    [
        "intel_lab",
        "intel_lab:link_model=log_normal,d50=6",
        "random_disc:n=40,radius=2.5,seed=3",
        "grid:rows=3,cols=4",
    ],
)
def test_export_round_trip(tmp_path, source):
    from wospp_des.cli.main import main
    from wospp_des.cli.topology import load_source
    from wospp_des.topology.io import read_graphml

    out = tmp_path / "net.graphml"
    assert main(["topology", "export", source, "-o", str(out)]) == 0
    g = load_source(source)
    h = read_graphml(out)
    _assert_same_graph(g, h)
    again = tmp_path / "again.graphml"
    assert main(["topology", "export", str(out), "-o", str(again)]) == 0
    _assert_same_graph(g, read_graphml(again))


def test_export_keeps_delays_and_reads_back_in_a_config(tmp_path):
    from wospp_des.topology.export import export_graphml

    g = nx.DiGraph(range=2.0)
    g.add_node("a", pos=(0.0, 0.0))
    g.add_node("b", pos=(1.5, 0.25))
    g.add_edge("a", "b", p_loss=0.125, delay=3)
    g.add_edge("b", "a", delay=0.5)
    export_graphml(g, tmp_path / "d.graphml")
    h = build_topology(
        {"kind": "graphml", "path": "d.graphml"}, rng=np.random.default_rng(0), base_dir=tmp_path
    )
    _assert_same_graph(g, h)


def test_export_writes_values_as_read(tmp_path):
    # prr 0.906 gives p_loss 1 - 0.906 = 0.09399999999999997 in the graph; the file says
    # 0.906 (read back, the same p_loss to the bit), whole delays stay integers, and a
    # position file without z gets no z
    from wospp_des.cli.main import main

    (tmp_path / "links.csv").write_text("source,target,prr,delay\n0,1,0.906,1\n1,2,0.5,2\n")
    (tmp_path / "pos.csv").write_text("id,x,y\n0,0,0\n1,5,0.1\n2,10,0\n")
    spec = {"kind": "link_table", "path": str(tmp_path / "links.csv"), "on_disconnected": "keep"}
    g = build_topology(spec, rng=np.random.default_rng(0))
    assert g.edges[0, 1]["p_loss"] == 1.0 - 0.906 != 0.094
    for source, name in ((spec["path"], "l.graphml"), (f"{tmp_path / 'pos.csv'}:r=6", "p.graphml")):
        assert main(["topology", "export", source, "-o", str(tmp_path / name)]) == 0
    text = (tmp_path / "l.graphml").read_text()
    assert ">0.906<" in text and "0.0939" not in text and "p_loss" not in text
    assert 'attr.name="delay" attr.type="long"' in text and ">1<" in text
    back = {"kind": "graphml", "path": str(tmp_path / "l.graphml"), "on_disconnected": "keep"}
    _assert_same_graph(g, build_topology(back))
    positions = (tmp_path / "p.graphml").read_text()
    assert 'attr.name="z"' not in positions and 'attr.name="x"' in positions


def test_export_a_config_topology(tmp_path):
    """A config's topology is its first run's: same graph as the runner builds."""
    from wospp_des.cli.main import main
    from wospp_des.engine.rng import topology_rng
    from wospp_des.experiment.validate import load_config
    from wospp_des.topology.io import read_graphml

    cfg = tmp_path / "c.toml"
    cfg.write_text(
        '[experiment]\nname = "c"\nseeds = 2\nhorizon = 10\n[primitive]\nname = '
        '"synchronization"\n[params]\ntp_max = 20\n[topology]\nkind = "random_disc"\n'
        "n = 20\nradius = 2.0\n"
    )
    out = tmp_path / "c.graphml"
    assert main(["topology", "export", str(cfg), "-o", str(out)]) == 0
    run = next(iter(load_config(cfg).runs()))
    g = build_topology(run.config["topology"], rng=topology_rng(run.seed))
    _assert_same_graph(g, read_graphml(out))


def test_topology_help_lists_kinds_and_keys(capsys):
    from wospp_des.cli.main import main
    from wospp_des.topology.kinds import KINDS

    assert main(["topology", "--help"]) == 0
    text = capsys.readouterr().out
    for kind in KINDS:
        assert f"  {kind} " in text
    for key in ("radius", "d50", "sigma_db", "prr_min", "link_model", "on_disconnected"):
        assert key in text


def test_plot_marks_one_way_links(tmp_path, monkeypatch):
    """One-way links are drawn in their own red quiver, as many arrows as such links."""
    pytest.importorskip("matplotlib")
    from matplotlib.axes import Axes

    from wospp_des.topology.summary import plot_topology

    calls = []
    quiver = Axes.quiver

    def spy(self, *args, **kwargs):
        calls.append((kwargs.get("color"), len(args[0])))
        return quiver(self, *args, **kwargs)

    monkeypatch.setattr(Axes, "quiver", spy)
    g = nx.DiGraph()
    g.add_nodes_from((i, {"pos": (float(i), 0.0)}) for i in range(4))
    g.add_edges_from([(0, 1), (1, 0), (1, 2), (2, 3), (3, 2)])
    out = tmp_path / "g.png"
    plot_topology(g, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert ("tab:red", 1) in calls and ("0.6", 4) in calls


def test_bad_link_model_values_are_refused_when_the_config_is_validated(tmp_path):
    from wospp_des.experiment.validate import load_config

    cfg = tmp_path / "ln.toml"
    cfg.write_text(
        '[experiment]\nseeds = 1\nhorizon = 100\n[primitive]\nname = "synchronization"\n'
        '[topology]\nkind = "random_disc"\nn = 20\nradius = 2.0\nlink_model = "log_normal"\n'
        "d50 = -1\n"
    )
    with pytest.raises(ConfigError, match=r"ln\.toml:11: topology\.d50 must be > 0"):
        load_config(cfg)
    cfg.write_text(cfg.read_text().replace("d50 = -1", 'd50 = 1.0\nlink_model_x = "x"'))
    with pytest.raises(ConfigError, match="link_model_x"):
        load_config(cfg)
