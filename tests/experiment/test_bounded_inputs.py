"""Bounded inputs: sizes that cannot fit, runaway numbers, unprintable names, huge files.

Each is refused when the config is validated (also by ``--dry-run``), with exit status
2 and a message naming the file and the field.
"""

from __future__ import annotations

import time
from pathlib import Path

import networkx as nx
import pytest

from wospp_des.cli.main import main
from wospp_des.errors import ConfigError, TopologyError
from wospp_des.experiment.limits import BYTES_PER_AGENT, run_memory
from wospp_des.experiment.validate import parse_config
from wospp_des.topology.io import read_edgelist, read_gml, read_graphml, read_link_table
from wospp_des.topology.tables import read_positions_csv

BASE = """\
[experiment]
name = "bounded"
seeds = 2
horizon = 30

[primitive]
name = "synchronization"

[params]
t_ref = 2
tp_max = 10

[topology]
kind = "random_disc"
n = 4
radius = 1.0

[channel]
p_loss = 0.0
"""


def dry(tmp_path: Path, capsys, text: str) -> tuple[int, str, Path]:
    """Exit status and stderr of ``wospp run --dry-run`` of ``text`` (no traceback)."""
    path = tmp_path / "exp.toml"
    path.write_text(text, encoding="utf-8")
    status = main(["run", str(path), "--dry-run"])
    err = capsys.readouterr().err
    assert "Traceback" not in err and "internal error" not in err
    return status, err, path


def test_the_base_config_is_accepted(tmp_path, capsys):
    status, err, _ = dry(tmp_path, capsys, BASE)
    assert status == 0, err


# -- topology.max_tries ------------------------------------------------------------------
@pytest.mark.parametrize("tries", [-1, 0])
def test_max_tries_below_one_is_refused(tmp_path, capsys, tries):
    status, err, path = dry(tmp_path, capsys, BASE.replace("n = 4", f"n = 4\nmax_tries = {tries}"))
    assert status == 2
    assert str(path) in err and "topology.max_tries" in err and ">= 1" in err


def test_two_clusters_max_tries_below_one_is_refused():
    text = BASE.replace(
        'kind = "random_disc"\nn = 4\nradius = 1.0',
        'kind = "two_clusters"\nn1 = 3\nn2 = 3\nradius = 1.0\ndistance = 1.0\nmax_tries = 0',
    )
    with pytest.raises(ConfigError, match=r"topology\.max_tries"):
        parse_config(text)


# -- numbers finite and bounded ----------------------------------------------------------
@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("radius = 1.0", "radius = 1e308", "topology.radius"),
        ("radius = 1.0", "radius = 1.0\nr = 1e308", "topology.r"),
        ("radius = 1.0", "radius = inf", "topology.radius"),
        ("radius = 1.0", "radius = nan", "topology.radius"),
        ("horizon = 30", "horizon = 30\nsample_every = 1e308", "experiment.sample_every"),
        ("horizon = 30", "horizon = 1e308", "experiment.horizon"),
        ("p_loss = 0.0", "p_loss = 0.0\ndelay = 1e308", "channel.delay"),
        ("p_loss = 0.0", "p_loss = 0.0\nnoise = 1e308", "channel.noise"),
        ("p_loss = 0.0", "p_loss = 0.0\ndelay = -inf", "channel.delay"),
        ("t_ref = 2", "t_ref = 2\nt_activate = 1e308", "params.t_activate"),
        ("t_ref = 2", "t_ref = 1e308", "params.t_ref"),
        ("p_loss = 0.0", 'p_loss = 0.0\n[sweep]\n"channel.delay" = [0, 1e300]', "channel.delay"),
    ],
)
def test_huge_or_infinite_numbers_are_refused(tmp_path, capsys, old, new, key):
    status, err, path = dry(tmp_path, capsys, BASE.replace(old, new))
    assert status == 2
    assert str(path) in err and key in err


def test_an_option_of_a_primitive_is_bounded_too():
    text = BASE.replace('"synchronization"', '"follow_leader"').replace(
        "tp_max = 10", "tp_max = 10\nheading = 1e300"
    )
    text = text.replace('kind = "random_disc"\nn = 4\nradius = 1.0', 'kind = "line"\nn = 4')
    with pytest.raises(ConfigError, match=r"params\.heading must be a finite number"):
        parse_config(text)
    assert parse_config(text.replace("1e300", "1e6")).n_runs == 2  # within the range


# -- names printable -----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ('name = "bounded"', 'name = "evil\\u202etxt.exe"', "experiment.name"),
        ('name = "bounded"', 'name = "two\\nlines"', "experiment.name"),
        ('name = "bounded"', 'name = "bell\\u0007"', "experiment.name"),
        ('name = "synchronization"', 'name = "sync\\u2066hronization"', "primitive.name"),
        ("t_ref = 2", 't_ref = 2\n"t\\u202eref" = 1', "params.t"),
        ("p_loss = 0.0", 'p_loss = 0.0\n[sweep]\n"primitive.name" = ["a\\u200fb"]', "sweep"),
    ],
)
def test_control_and_bidi_characters_are_refused(tmp_path, capsys, old, new, key):
    status, err, path = dry(tmp_path, capsys, BASE.replace(old, new))
    assert status == 2
    assert str(path) in err and key in err and "U+" in err
    assert not any(c in err for c in "\u202e\u2066\u200f\u0007")  # shown as code points


# -- a swarm that cannot fit in memory -------------------------------------------------------
def test_a_trillion_agents_are_refused_with_the_estimate(tmp_path, capsys):
    start = time.perf_counter()
    status, err, path = dry(tmp_path, capsys, BASE.replace("n = 4", "n = 1000000000000"))
    assert time.perf_counter() - start < 10
    assert status == 2
    assert str(path) in err and "topology.n" in err
    assert "bytes per agent" in err and "TB of memory" in err


def test_the_memory_limit_follows_the_environment(tmp_path, capsys, monkeypatch):
    text = BASE.replace('kind = "random_disc"\nn = 4\nradius = 1.0', 'kind = "line"\nn = 10000')
    status, _, _ = dry(tmp_path, capsys, text)
    assert status == 0
    monkeypatch.setenv("WOSPP_MEMORY_LIMIT", "20M")
    status, err, _ = dry(tmp_path, capsys, text)
    assert status == 2 and "topology.n" in err and "WOSPP_MEMORY_LIMIT" in err
    # The vector engine needs less per agent: the same swarm fits the same limit.
    vector = text.replace("horizon = 30", 'horizon = 30\nengine = "vector"')
    assert BYTES_PER_AGENT["vector"] * 10000 < 20 * 1024**2 < BYTES_PER_AGENT["simpy"] * 10000
    status, err, _ = dry(tmp_path, capsys, vector)
    assert status == 0, err
    monkeypatch.setenv("WOSPP_MEMORY_LIMIT", "lots")
    status, err, _ = dry(tmp_path, capsys, text)
    assert status == 2 and "WOSPP_MEMORY_LIMIT" in err


def test_the_estimate_grows_with_agents_and_links():
    sparse = run_memory({"kind": "geometric", "n": 10**5, "mean_degree": 10}, "simpy")
    dense = run_memory({"kind": "geometric", "n": 10**5, "mean_degree": 40}, "simpy")
    bigger = run_memory({"kind": "geometric", "n": 10**6, "mean_degree": 10}, "simpy")
    assert sparse is not None and dense is not None and bigger is not None
    assert sparse[2] == pytest.approx(5 * 10**5) and dense[2] == pytest.approx(2 * 10**6)
    assert sparse[3] < dense[3] < bigger[3]
    assert run_memory({"kind": "grid", "rows": 10, "cols": 20}, "vector")[:2] == (
        "topology.rows",
        200,
    )
    assert run_memory({"kind": "graphml", "path": "x.graphml"}, "simpy") is None


# -- topology files bounded while they are read --------------------------------------------
def _files(folder: Path, n: int) -> dict[str, Path]:
    """A path of ``n`` nodes in every file format (positions one apart on a line)."""
    g = nx.path_graph(n)
    for node in g:
        g.nodes[node]["pos"] = f"{node},0"
    paths = {kind: folder / f"g.{kind}" for kind in ("graphml", "gml", "edgelist")}
    nx.write_graphml(g, paths["graphml"])
    nx.write_gml(nx.path_graph(n), paths["gml"])
    nx.write_edgelist(g, paths["edgelist"], data=False)
    paths["positions"] = folder / "g.csv"
    paths["positions"].write_text("".join(f"{k} {k} 0\n" for k in range(n)))
    paths["links"] = folder / "links.txt"
    paths["links"].write_text("".join(f"{k} {k + 1} 0.9\n" for k in range(n - 1)))
    return paths


READERS = {
    "graphml": read_graphml,
    "gml": read_gml,
    "edgelist": read_edgelist,
    "positions": lambda path: read_positions_csv(path, r=1.5),
    "links": read_link_table,
}


@pytest.mark.parametrize("kind", list(READERS))
def test_a_file_with_too_many_nodes_is_refused_while_read(tmp_path, monkeypatch, kind):
    paths = _files(tmp_path, 51)
    monkeypatch.setenv("WOSPP_MAX_TOPOLOGY_NODES", "51")
    assert READERS[kind](paths[kind]).number_of_nodes() == 51  # the limit itself is fine
    monkeypatch.setenv("WOSPP_MAX_TOPOLOGY_NODES", "50")
    with pytest.raises(TopologyError, match="more than 50 nodes") as caught:
        READERS[kind](paths[kind])
    assert str(paths[kind]) in str(caught.value) and "WOSPP_MAX_TOPOLOGY_NODES" in str(caught.value)


def test_a_file_too_large_is_refused_before_it_is_read(tmp_path, monkeypatch):
    paths = _files(tmp_path, 30)
    size = paths["edgelist"].stat().st_size
    monkeypatch.setenv("WOSPP_MAX_TOPOLOGY_BYTES", str(size - 1))
    with pytest.raises(TopologyError, match=f"file of {size:,} bytes") as caught:
        read_edgelist(paths["edgelist"])
    assert str(paths["edgelist"]) in str(caught.value)
    monkeypatch.setenv("WOSPP_MAX_TOPOLOGY_BYTES", str(size))
    assert read_edgelist(paths["edgelist"]).number_of_nodes() == 30


def test_a_million_node_graphml_is_refused_within_seconds(tmp_path, capsys):
    path = tmp_path / "big.graphml"
    with path.open("w", encoding="utf-8") as out:
        out.write('<?xml version="1.0"?>\n<graphml><graph edgedefault="undirected">\n')
        out.writelines(f'<node id="n{i}"/>\n' for i in range(10**6))
        out.writelines(f'<edge source="n{i}" target="n{i + 1}"/>\n' for i in range(10**6 - 1))
        out.write("</graph></graphml>\n")
    text = BASE.replace(
        'kind = "random_disc"\nn = 4\nradius = 1.0', f'kind = "graphml"\npath = "{path.name}"'
    )
    start = time.perf_counter()
    status, err, config = dry(tmp_path, capsys, text)
    assert time.perf_counter() - start < 20
    assert status == 2 and str(config) in err and str(path) in err
    assert "more than 100,000 nodes" in err
