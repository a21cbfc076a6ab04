"""Property-based fuzzing of every graph importer: a graph or an error naming the file.

Each file kind a topology may name (GraphML, GML, edge list, positions CSV, link table)
gets random bytes and mutations of a valid file (bytes cut, replaced, inserted, lines
repeated or dropped), and fixed hostile files: truncated, garbled, nested a hundred
thousand levels deep, and huge. Read through :func:`build_topology`, each gives a graph
or a ``ConfigError`` (``TopologyError``) whose message names the file, never another
exception; given to ``wospp run --dry-run`` in a config, each exits 0 or 2 without a
traceback. Example counts are small (the module takes some seconds).
"""

from __future__ import annotations

import os
import random
from pathlib import Path

import networkx as nx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wospp_des.api import topology_rng
from wospp_des.cli.main import main
from wospp_des.errors import ConfigError
from wospp_des.topology import build_topology

VALID = {
    "graphml": (
        "net.graphml",
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<graphml xmlns="http://graphml.graphdrawing.org/xmlns">\n'
        '  <key id="p" for="edge" attr.name="p_loss" attr.type="double"/>\n'
        '  <graph id="G" edgedefault="undirected">\n'
        '    <node id="a"/>\n    <node id="b"/>\n    <node id="c"/>\n'
        '    <edge source="a" target="b"><data key="p">0.1</data></edge>\n'
        '    <edge source="b" target="c"/>\n'
        "  </graph>\n</graphml>\n",
    ),
    "gml": (
        "net.gml",
        "graph [\n  directed 0\n"
        '  node [ id 0 label "a" x 0.0 y 0.0 ]\n'
        '  node [ id 1 label "b" x 1.0 y 0.0 ]\n'
        '  node [ id 2 label "c" ]\n'
        "  edge [ source 0 target 1 p_loss 0.2 ]\n"
        "  edge [ source 1 target 2 ]\n]\n",
    ),
    "edgelist": ("net.txt", "# a comment\n0 1\n1 2 {'p_loss': 0.2}\n2 3 {'delay': 1}\n"),
    "positions_csv": ("pos.csv", "id,x,y\n0,0.0,0.0\n1,0.5,0.0\n2,1.0,0.2\n3,0.2,0.9\n"),
    "link_table": ("links.csv", "src,dst,prr\n0,1,0.9\n1,0,0.8\n1,2,0.7\n2,1,0.95\n"),
}
EXTRA = {"positions_csv": {"r": 0.8}}
KINDS = list(VALID)


def _read(tmp_path: Path, kind: str, data: bytes) -> None:
    """Write ``data`` as a file of ``kind`` and build it: a graph or a ConfigError."""
    name = VALID[kind][0]
    path = tmp_path / name
    path.write_bytes(data)
    spec = {"kind": kind, "path": str(path), "on_disconnected": "keep", **EXTRA.get(kind, {})}
    try:
        graph = build_topology(spec, rng=topology_rng(0))
    except ConfigError as exc:
        assert name in str(exc), f"{kind}: the error does not name the file: {exc}"
    else:
        assert isinstance(graph, nx.Graph)


@st.composite
def mutated(draw, kind: str) -> bytes:
    """A valid file of ``kind`` with a few random edits."""
    data = bytearray(VALID[kind][1].encode("utf-8"))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["cut", "replace", "insert", "repeat_line", "drop_line"]))
        i = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "cut":
            del data[i:]
        elif op == "replace" and data:
            data[i] = draw(st.integers(0, 255))
        elif op == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=8))
        else:
            lines = bytes(data).split(b"\n")
            j = draw(st.integers(0, len(lines) - 1))
            if op == "repeat_line":
                lines.insert(j, lines[j])
            else:
                del lines[j]
            data = bytearray(b"\n".join(lines))
    return bytes(data)


FUZZ = settings(
    max_examples=int(os.environ.get("WOSPP_FUZZ_N", "25")),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@pytest.mark.parametrize("kind", KINDS)
def test_the_valid_files_read(tmp_path, kind):
    _read(tmp_path, kind, VALID[kind][1].encode("utf-8"))
    path = tmp_path / VALID[kind][0]
    spec = {"kind": kind, "path": str(path), "on_disconnected": "keep", **EXTRA.get(kind, {})}
    assert build_topology(spec, rng=topology_rng(0)).number_of_nodes() >= 3


@pytest.mark.parametrize("kind", KINDS)
def test_random_bytes_give_a_graph_or_an_error_naming_the_file(tmp_path, kind):
    @FUZZ
    @given(st.binary(max_size=300))
    def check(data: bytes) -> None:
        _read(tmp_path, kind, data)

    check()


@pytest.mark.parametrize("kind", KINDS)
def test_mutated_files_give_a_graph_or_an_error_naming_the_file(tmp_path, kind):
    @FUZZ
    @given(mutated(kind))
    def check(data: bytes) -> None:
        _read(tmp_path, kind, data)

    check()


def _deep(kind: str, depth: int = 100_000) -> bytes:
    """A file of ``kind`` nested ``depth`` levels deep where the format nests."""
    if kind == "graphml":
        head, _ = VALID[kind][1].split('    <node id="a"/>', 1)
        body = "<x>" * depth + "</x>" * depth
        return (head + body + "  </graph>\n</graphml>\n").encode()
    if kind == "gml":
        return ('graph [\n  node [ id 0 label "a" ]\n  x ' + "[ y " * depth + "]" * depth).encode()
    # tables: a Python dict tail of the edge list, nested
    return ("0 1 " + "{'a': " * depth + "1" + "}" * depth + "\n").encode()


def _hostile(kind: str) -> dict[str, bytes]:
    valid = VALID[kind][1].encode("utf-8")
    rng = random.Random(f"garble-{kind}")
    garbled = bytearray(valid)
    for i in rng.sample(range(len(garbled)), len(garbled) // 5):
        garbled[i] = rng.randrange(256)
    return {
        "truncated": valid[: len(valid) // 2],
        "garbled": bytes(garbled),
        "deep": _deep(kind),
        "huge line": valid + b"9" * 2_000_000 + b"\n",
        "huge": valid.split(b"\n", 1)[0] + b"\n" + b"x,y,z\n" * 300_000,
        "empty": b"",
        "nul": valid.replace(b"\n", b"\n\x00", 1),
    }


HOSTILE = ["truncated", "garbled", "deep", "huge line", "huge", "empty", "nul"]


@pytest.mark.parametrize("which", HOSTILE)
@pytest.mark.parametrize("kind", KINDS)
def test_hostile_files_give_a_graph_or_an_error_naming_the_file(tmp_path, kind, which):
    _read(tmp_path, kind, _hostile(kind)[which])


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
on_disconnected = "keep"
{extra}
"""


@pytest.mark.parametrize("which", ["truncated", "garbled", "deep"])
@pytest.mark.parametrize("kind", KINDS)
def test_hostile_files_in_a_config_exit_0_or_2_without_traceback(tmp_path, capsys, kind, which):
    name = VALID[kind][0]
    (tmp_path / name).write_bytes(_hostile(kind)[which])
    extra = "".join(f"{k} = {v}\n" for k, v in EXTRA.get(kind, {}).items())
    config = tmp_path / "exp.toml"
    config.write_text(CONFIG.format(kind=kind, path=name, extra=extra), encoding="utf-8")
    status = main(["run", str(config), "--dry-run"])
    err = capsys.readouterr().err
    assert status in (0, 2), err
    assert "Traceback" not in err and "internal error" not in err, err
    assert status == 0 or name in err, err
