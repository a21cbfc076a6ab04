"""Hostile graph files: the importers refuse what they would drop or choke on.

Deep nesting, nested graphs, edges to undeclared nodes, duplicate declarations and
node ids beyond int64 each raise a TopologyError naming the file (and the line where
the reader knows it), and reach the command line as exit status 2 without a traceback.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from wospp_des.cli.main import main
from wospp_des.errors import TopologyError
from wospp_des.topology.graph_files import read_edgelist, read_gml, read_graphml

HEAD = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<graphml xmlns="http://graphml.graphdrawing.org/xmlns">\n'
    '  <graph id="G" edgedefault="undirected">\n'
)
TAIL = "  </graph>\n</graphml>\n"


def graphml(tmp_path: Path, body: str, name: str = "net.graphml") -> Path:
    path = tmp_path / name
    path.write_text(HEAD + body + TAIL, encoding="utf-8")
    return path


NODES = '    <node id="a"/>\n    <node id="b"/>\n    <node id="c"/>\n'


def test_a_well_formed_graphml_file_still_reads(tmp_path):
    body = NODES + '    <edge source="a" target="b"/>\n    <edge source="b" target="c"/>\n'
    g = read_graphml(graphml(tmp_path, body))
    assert g.number_of_nodes() == 3 and g.number_of_edges() == 2


def test_an_edge_to_an_undeclared_node_is_refused_naming_the_line(tmp_path):
    body = NODES + '    <edge source="a" target="b"/>\n    <edge source="b" target="zz"/>\n'
    path = graphml(tmp_path, body)
    with pytest.raises(TopologyError, match=r"line 8: .*'zz'.*no <node> declares") as info:
        read_graphml(path)
    assert str(path) in str(info.value)


def test_a_nested_graph_is_refused_naming_the_line(tmp_path):
    body = (
        NODES
        + '    <node id="d">\n      <graph id="inner" edgedefault="undirected">\n'
        + '        <node id="d1"/>\n      </graph>\n    </node>\n'
        + '    <edge source="a" target="b"/>\n'
    )
    path = graphml(tmp_path, body)
    with pytest.raises(TopologyError, match=r"line 8: a <graph> nested") as info:
        read_graphml(path)
    assert str(path) in str(info.value)


def test_duplicate_node_declarations_are_refused(tmp_path):
    body = NODES + '    <node id="b"/>\n    <edge source="a" target="b"/>\n'
    with pytest.raises(TopologyError, match=r"line 7: duplicate node id 'b'"):
        read_graphml(graphml(tmp_path, body))


def test_deeply_nested_graphml_is_refused(tmp_path):
    deep = "<data key='d'>" + "<x>" * 100_000 + "</x>" * 100_000 + "</data>"
    body = NODES + f'    <node id="d">{deep}</node>\n    <edge source="a" target="b"/>\n'
    with pytest.raises(TopologyError, match="nested more than"):
        read_graphml(graphml(tmp_path, body))


def test_graphml_node_ids_beyond_int64_are_refused(tmp_path):
    body = (
        '    <node id="1"/>\n    <node id="100000000000000000000"/>\n'
        '    <edge source="1" target="100000000000000000000"/>\n'
    )
    with pytest.raises(TopologyError, match="64-bit"):
        read_graphml(graphml(tmp_path, body))


def test_deeply_nested_gml_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "deep.gml"
    path.write_text(
        'graph [\n  node [ id 0 label "a" ]\n  node [ id 1 label "b" ]\n'
        "  edge [ source 0 target 1 ]\n  extra " + "[ x " * 100_000 + "]" * 100_000 + "\n]\n",
        encoding="utf-8",
    )
    with pytest.raises(TopologyError, match="nested too deeply") as info:
        read_gml(path)
    assert str(path) in str(info.value)


def test_gml_node_ids_beyond_int64_are_refused(tmp_path):
    path = tmp_path / "big.gml"
    path.write_text(
        "graph [\n  node [ id 0 ]\n  node [ id 100000000000000000000 ]\n"
        "  edge [ source 0 target 100000000000000000000 ]\n]\n",
        encoding="utf-8",
    )
    with pytest.raises(TopologyError, match="64-bit"):
        read_gml(path)


def test_edge_list_node_ids_beyond_int64_are_refused(tmp_path):
    path = tmp_path / "big.edges"
    path.write_text("0 1\n1 100000000000000000000\n", encoding="utf-8")
    with pytest.raises(TopologyError, match="64-bit") as info:
        read_edgelist(path)
    assert str(path) in str(info.value)


CONFIG = """\
[experiment]
horizon = 30

[primitive]
name = "synchronization"

[params]
tp_max = 10

[topology]
kind = "{kind}"
path = "{path}"
"""


@pytest.mark.parametrize("which", ["graphml-undeclared", "graphml-nested", "gml-deep"])
def test_hostile_files_in_a_config_exit_2_without_traceback(tmp_path, capsys, which):
    if which == "gml-deep":
        kind, name = "gml", "deep.gml"
        (tmp_path / name).write_text(
            'graph [\n  node [ id 0 label "a" ]\n  extra ' + "[ x " * 100_000 + "]" * 100_000,
            encoding="utf-8",
        )
    else:
        kind, name = "graphml", "net.graphml"
        extra = (
            '    <edge source="a" target="q"/>\n'
            if which == "graphml-undeclared"
            else '    <node id="d"><graph id="g2"/></node>\n'
        )
        graphml(tmp_path, NODES + '    <edge source="a" target="b"/>\n' + extra)
    config = tmp_path / "exp.toml"
    config.write_text(CONFIG.format(kind=kind, path=name), encoding="utf-8")
    status = main(["run", str(config), "--dry-run"])
    err = capsys.readouterr().err
    assert status == 2
    assert "Traceback" not in err and name in err
