"""Topology importers (round trips, bad input) and the shipped deployments."""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from wospp_des.errors import TopologyError
from wospp_des.topology import (
    DATASETS,
    build_topology,
    load_dataset,
    read_edgelist,
    read_gml,
    read_graphml,
    read_link_table,
    read_positions_csv,
)
from wospp_des.topology.datasets import dataset_files


def sample_graph(directed: bool = False) -> nx.Graph:
    g = nx.DiGraph() if directed else nx.Graph()
    for i, (x, y) in enumerate([(0.0, 0.0), (1.0, 0.5), (2.0, 0.0), (1.5, -1.25)]):
        g.add_node(i, x=x, y=y)
    g.add_edge(0, 1, p_loss=0.1, delay=2.0)
    g.add_edge(1, 2, prr=0.75)
    g.add_edge(2, 3, p_loss=0.0)
    g.add_edge(3, 0)
    return g


def check_sample(g: nx.Graph) -> None:
    assert sorted(g.nodes) == [0, 1, 2, 3]  # integer ids restored
    assert g.nodes[3]["pos"] == (1.5, -1.25)
    assert g.edges[0, 1]["p_loss"] == pytest.approx(0.1)
    assert g.edges[0, 1]["delay"] == 2.0
    assert g.edges[1, 2]["p_loss"] == pytest.approx(0.25)  # prr -> p_loss
    assert g.edges[1, 2]["prr"] == 0.75  # kept as read (an export writes it back)
    assert "p_loss" not in g.edges[3, 0]


@pytest.mark.parametrize("directed", [False, True])
def test_graphml_round_trip(tmp_path, directed):
    path = tmp_path / "net.graphml"
    nx.write_graphml(sample_graph(directed), path)
    g = read_graphml(path)
    assert g.is_directed() == directed
    check_sample(g)
    if directed:
        assert not g.has_edge(1, 0)


def test_graphml_pos_string_and_string_ids(tmp_path):
    g = nx.Graph()
    g.add_node("a", pos="1.5,2")
    g.add_node("b", pos="(3, 4.5)")
    g.add_edge("a", "b", pdr=0.9)
    path = tmp_path / "s.graphml"
    nx.write_graphml(g, path)
    h = read_graphml(path)
    assert h.nodes["a"]["pos"] == (1.5, 2.0) and h.nodes["b"]["pos"] == (3.0, 4.5)
    assert h.edges["a", "b"]["p_loss"] == pytest.approx(0.1)


def test_gml_round_trip(tmp_path):
    path = tmp_path / "net.gml"
    nx.write_gml(sample_graph(), path)
    check_sample(read_gml(path))
    g = nx.Graph()
    g.add_node(7, pos=[1.0, 2.0])
    g.add_node(8, pos=[2.0, 2.0])
    g.add_edge(7, 8)
    nx.write_gml(g, tmp_path / "p.gml")
    assert read_gml(tmp_path / "p.gml").nodes[7]["pos"] == (1.0, 2.0)


def test_edgelist_round_trip_and_formats(tmp_path):
    path = tmp_path / "net.edgelist"
    nx.write_edgelist(sample_graph(), path)  # "0 1 {'p_loss': 0.1, 'delay': 2.0}"
    g = read_edgelist(path)
    assert g.edges[1, 2]["p_loss"] == pytest.approx(0.25) and g.edges[0, 1]["delay"] == 2.0
    kv = tmp_path / "kv.txt"
    kv.write_text("# comment\na b p_loss=0.2 delay=1\nb c\n")
    g = read_edgelist(kv, directed=True)
    assert g.is_directed() and g.edges["a", "b"]["p_loss"] == 0.2 and sorted(g) == ["a", "b", "c"]
    csv = tmp_path / "h.csv"
    csv.write_text("source,target,prr\n1,2,0.5\n2,3,1.0\n")
    g = read_edgelist(csv)
    assert g.edges[1, 2]["p_loss"] == 0.5 and g.edges[2, 3]["p_loss"] == 0.0
    pos = tmp_path / "pos.csv"
    pos.write_text("id,x,y\n1,0,0\n2,1,0\n3,2,0\n")
    assert read_edgelist(csv, positions=pos).nodes[3]["pos"] == (2.0, 0.0)


def test_positions_csv_geometric(tmp_path):
    path = tmp_path / "pos.csv"
    path.write_text("node,x,y\n10,0,0\n11,0.9,0\n12,2.5,0\n")
    g = read_positions_csv(path, r=1.0)
    assert sorted(g.edges) == [(10, 11)] and g.graph["range"] == 1.0
    assert read_positions_csv(path, r=2.0).has_edge(11, 12)
    bare = tmp_path / "bare.txt"
    bare.write_text("a 0 0\nb 0 0.5\n")  # no header, whitespace
    assert list(read_positions_csv(bare, r=1.0).edges) == [("a", "b")]
    with pytest.raises(TopologyError, match=r"bare\.txt: topology\.r is required"):
        read_positions_csv(bare)  # a position file has no unit: no default range
    z = tmp_path / "z.csv"
    z.write_text("mac,x,y,z\nm1,0,0,0\nm2,0,0,1.5\n")
    assert read_positions_csv(z, r=1.0).has_edge("m1", "m2")  # plane distance 0
    assert not read_positions_csv(z, r=1.0, use_z=True).has_edge("m1", "m2")


def test_link_table(tmp_path):
    path = tmp_path / "links.txt"
    path.write_text(" 1 2 0.9\n 2 1 0.05\n 1 1 0.0\n 2 3 0.5\n 3 1 0.3\n")
    g = read_link_table(path)
    assert g.is_directed() and sorted(g.edges) == [(1, 2), (2, 3), (3, 1)]
    assert g.edges[1, 2]["p_loss"] == pytest.approx(0.1)
    assert sorted(read_link_table(path, threshold=0.4).edges) == [(1, 2), (2, 3)]
    hdr = tmp_path / "h.csv"
    hdr.write_text("src,dst,pdr_mean,rssi\na,b,1.02,-50\nb,a,0.8,-70\n")
    with pytest.raises(TopologyError, match=r"h\.csv: line 2: link a -> b: probability .* 1\.02"):
        read_link_table(hdr)
    g = read_link_table(hdr, clip=True)
    assert g.edges["a", "b"]["p_loss"] == 0.0 and g.edges["b", "a"]["rssi"] == -70.0


# ---------------------------------------------------------------------- bad input


def write(tmp_path, name: str, text: str):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(TopologyError, match=r"nope\.graphml: file not found"):
        read_graphml(tmp_path / "nope.graphml")
    path = tmp_path / "bin.txt"
    path.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(TopologyError, match=r"bin\.txt: not a UTF-8 text file"):
        read_edgelist(path)


def test_truncated_graphml_names_line(tmp_path):
    path = tmp_path / "t.graphml"
    nx.write_graphml(sample_graph(), path)
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(TopologyError, match=r"t\.graphml: line \d+: not valid GraphML"):
        read_graphml(path)


def test_duplicate_node_id_graphml(tmp_path):
    path = tmp_path / "d.graphml"
    nx.write_graphml(nx.path_graph(3), path)
    text = path.read_text().replace('<node id="2"', '<node id="1"')
    path.write_text(text)
    with pytest.raises(TopologyError, match=r"d\.graphml: line \d+: duplicate node id '1'"):
        read_graphml(path)


def test_bad_attributes_in_graph_files(tmp_path):
    g = nx.Graph()
    g.add_edge(0, 1, prr=1.7)
    nx.write_graphml(g, tmp_path / "prr.graphml")
    with pytest.raises(TopologyError, match=r"prr\.graphml: edge 0 - 1: prr .* got 1\.7"):
        read_graphml(tmp_path / "prr.graphml")
    g = nx.Graph()
    g.add_edge(0, 1, delay=-2.0)
    nx.write_gml(g, tmp_path / "delay.gml")
    with pytest.raises(TopologyError, match=r"delay\.gml: edge 0 - 1: delay .* got -2\.0"):
        read_gml(tmp_path / "delay.gml")
    g = nx.Graph()
    g.add_node(0, x=1.0, y="north")
    g.add_edge(0, 1)
    nx.write_graphml(g, tmp_path / "pos.graphml")
    with pytest.raises(TopologyError, match=r"pos\.graphml: node 0: x and y .* y='north'"):
        read_graphml(tmp_path / "pos.graphml")
    g = nx.Graph([(0, 0)])
    nx.write_graphml(g, tmp_path / "loop.graphml")
    with pytest.raises(TopologyError, match=r"loop\.graphml: self-loop on node 0"):
        read_graphml(tmp_path / "loop.graphml")


def test_malformed_gml(tmp_path):
    path = write(tmp_path, "m.gml", 'graph [\n  node [ id 0 label "a" ]\n  edge [ source 0 ')
    with pytest.raises(TopologyError, match=r"m\.gml: not valid GML"):
        read_gml(path)


@pytest.mark.parametrize(
    ("text", "kwargs", "pattern"),
    [
        ("1 2\n3\n", {}, r"line 2: expected two node ids"),
        ("1 2\n2 1\n", {}, r"line 2: duplicate edge 2 - 1 \(first on line 1\)"),
        ("1 2\n1 1\n", {}, r"line 2: self-loop on node '1'"),
        ("1 2 0.3\n", {}, r"line 1: unnamed value '0.3'"),
        ("1 2 p_loss=2\n", {}, r"line 1: p_loss must be a number in \[0, 1\], got 2"),
        ("1 2 delay=-1\n", {}, r"line 1: delay must be .* got -1"),
        ("1 2 {'p_loss': 0.1\n", {}, r"line 1: cannot read attributes"),
        ("", {}, r"no edges"),
    ],
)
def test_bad_edgelists(tmp_path, text, kwargs, pattern):
    path = write(tmp_path, "bad.edgelist", text)
    with pytest.raises(TopologyError, match=r"bad\.edgelist: " + pattern):
        read_edgelist(path, **kwargs)


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("id,x,y\n1,0,0\n1,1,1\n", r"line 3: duplicate node id '1' \(first on line 2\)"),
        ("id,x,y\n1,0,zero\n", r"line 2: node '1': y is not a number: 'zero'"),
        ("id,x,y\n1,0,\n", r"line 2: node '1': y is empty"),
        ("id,x,y\n1,0\n", r"line 2: expected 3 fields"),
        ("id,lat,lon\n1,0,0\n", r"line 1: header .* has no x and y columns"),
        ("# nothing\n", r"no node positions"),
    ],
)
def test_bad_positions(tmp_path, text, pattern):
    path = write(tmp_path, "pos.csv", text)
    with pytest.raises(TopologyError, match=r"pos\.csv: " + pattern):
        read_positions_csv(path)


@pytest.mark.parametrize(
    ("text", "kwargs", "pattern"),
    [
        ("1 2 0.5\n1 3\n", {}, r"line 2: expected 3 fields .* \(truncated row\?\)"),
        ("1 2 0.5\n1 2 0.6\n", {}, r"line 2: duplicate link 1 -> 2 \(first on line 1\)"),
        ("1 2 high\n", {}, r"line 1: probability is not a number: 'high'"),
        ("1 2 -0.1\n", {}, r"line 1: link 1 -> 2: probability must be in \[0, 1\]"),
        ("1 1 0.5\n", {}, r"line 1: self-link 1 -> 1"),
        ("1 2 0.5\n", {"threshold": 2}, r"topology\.threshold must be a number in \[0, 1\]"),
    ],
)
def test_bad_link_tables(tmp_path, text, kwargs, pattern):
    path = write(tmp_path, "links.txt", text)
    with pytest.raises(TopologyError, match=r"links\.txt: " + pattern):
        read_link_table(path, **kwargs)


def test_link_table_unplaced_node(tmp_path):
    links = write(tmp_path, "links.txt", "1 2 0.5\n2 1 0.5\n0 1 0.9\n")
    pos = write(tmp_path, "pos.txt", "1 0 0\n2 1 0\n")
    with pytest.raises(TopologyError, match=r"links\.txt: node 0 appears .* has no position"):
        read_link_table(links, positions=pos)
    g = read_link_table(links, positions=pos, unplaced="drop")
    assert sorted(g) == [1, 2] and g.graph["dropped"] == [0]


def test_build_file_kinds_relative_to_base_dir(tmp_path):
    nx.write_graphml(sample_graph(), tmp_path / "net.graphml")
    g = build_topology(
        {"kind": "graphml", "path": "net.graphml"}, rng=np.random.default_rng(), base_dir=tmp_path
    )
    check_sample(g)
    write(tmp_path, "pos.csv", "id,x,y\n1,0,0\n2,5,0\n")
    with pytest.raises(TopologyError, match=r"pos\.csv: graph is disconnected: 2 connected"):
        build_topology(
            {"kind": "positions_csv", "path": "pos.csv", "r": 1.0},
            rng=np.random.default_rng(),
            base_dir=tmp_path,
        )


# ------------------------------------------------------------------ shipped datasets


def intel_counts() -> dict[float, int]:
    return {
        t: load_dataset("intel_lab", threshold=t, keep_unreachable=True).number_of_edges()
        for t in (0.1, 0.3, 0.5, 0.7)
    }


def test_intel_lab_default():
    g = build_topology({"kind": "intel_lab"}, rng=np.random.default_rng())
    assert g.is_directed()
    assert sorted(g) == [i for i in range(1, 55) if i != 5]  # 53 motes
    assert g.graph["dropped"] == [0, 5]
    assert "base station" in g.graph["dropped_reasons"][0]
    assert "strongly connected" in g.graph["dropped_reasons"][5]
    assert g.graph["skipped_lines"] == [2918]  # "0 31" without probability
    assert nx.is_strongly_connected(g)
    assert g.nodes[1]["pos"] == (21.5, 23.0)
    assert g.edges[1, 2]["p_loss"] == pytest.approx(1 - 0.25790529076045041)
    assert not g.has_edge(2, 1) or g.edges[2, 1]["p_loss"] != g.edges[1, 2]["p_loss"]


def test_intel_lab_edge_counts_match_source():
    # Directed edges among motes 1-54 with probability >= threshold (SOURCE.md).
    assert intel_counts() == {0.1: 969, 0.3: 429, 0.5: 187, 0.7: 47}


def test_intel_lab_keep_unreachable_keeps_dead_mote():
    g = load_dataset("intel_lab", keep_unreachable=True)
    assert 5 in g and g.degree(5) == 0 and g.number_of_nodes() == 54
    assert g.graph["dropped"] == [0]


def test_iotlab_m3_sites():
    s = load_dataset("iotlab_strasbourg")
    assert s.number_of_nodes() == 62 and s.number_of_edges() == 62 * 61
    assert sorted(s.graph["dropped"]) == ["m3-96", "m3-97"] or len(s.graph["dropped"]) == 2
    assert all(0.0 <= d["p_loss"] <= 0.3 for _, _, d in s.edges(data=True))  # PDR >= 0.7, clipped
    assert all(str(v).startswith("m3-") for v in s)
    thin = load_dataset("iotlab_strasbourg", min_rssi=-60.0, keep_unreachable=True)
    assert thin.number_of_edges() < s.number_of_edges()
    ch = load_dataset("iotlab_strasbourg", channel=13, threshold=0.9, keep_unreachable=True)
    assert ch.number_of_edges() < s.number_of_edges()
    with pytest.raises(TopologyError, match=r"topology\.channel"):
        load_dataset("iotlab_strasbourg", channel=5)
    kept = load_dataset("iotlab_strasbourg", missing_positions="keep")
    assert kept.number_of_nodes() == 64
    assert sum(1 for _, p in kept.nodes(data="pos") if p is None) == 2


@pytest.mark.parametrize(
    ("name", "nodes"),
    [
        ("iotlab_grenoble", 250),
        ("iotlab_rennes", 222),
        ("iotlab_strasbourg_positions", 240),
        ("iotlab_euratech", 221),
    ],
)
def test_iotlab_position_sites_connected_by_default(name, nodes):
    g = build_topology({"kind": name}, rng=np.random.default_rng())
    assert g.number_of_nodes() == nodes and nx.is_connected(g) and g.graph["range"] > 0
    assert "SOURCE.md" in dataset_files(name)


def test_every_dataset_ships_provenance():
    for name in DATASETS:
        assert "SOURCE.md" in dataset_files(name)
    with pytest.raises(TopologyError, match="did you mean 'intel_lab'"):
        load_dataset("intel_lap")


def test_iotlab_lille():
    g = load_dataset("iotlab_lille")
    assert g.number_of_nodes() == 221 and g.number_of_edges() == 221 * 220
    assert len(g.graph["dropped"]) == 3
    assert all(0.0 <= d["p_loss"] <= 0.2 for _, _, d in g.edges(data=True))


EXAMPLES = Path(__file__).resolve().parents[2] / "topologies"


@pytest.mark.skipif(not EXAMPLES.is_dir(), reason="example folder not present")
def test_example_files_load():
    rng = np.random.default_rng()
    disc = build_topology(
        {"kind": "graphml", "path": "random_disc_n50.graphml"}, rng=rng, base_dir=EXAMPLES
    )
    assert disc.number_of_nodes() == 50 and disc.graph["range"] == 1.0
    assert all(p is not None for _, p in disc.nodes(data="pos"))
    lossy = build_topology(
        {"kind": "edgelist", "path": "grid_5x5_lossy.edgelist"}, rng=rng, base_dir=EXAMPLES
    )
    assert lossy.number_of_edges() == 40 and all(
        "p_loss" in d for _, _, d in lossy.edges(data=True)
    )
    rooms = build_topology(
        {"kind": "positions_csv", "path": "two_rooms_positions.csv", "r": 1.0},
        rng=rng,
        base_dir=EXAMPLES,
    )
    assert rooms.number_of_nodes() == 40


def test_duplicate_node_id_gml(tmp_path):
    text = 'graph [\n  node [ id 0 label "a" ]\n  node [ id 0 label "b" ]\n]\n'
    with pytest.raises(TopologyError, match=r"d\.gml: not valid GML .*duplicated"):
        read_gml(write(tmp_path, "d.gml", text))
