"""Readers of graph files: GraphML, GML and edge lists.

They return graphs following the package conventions (see :mod:`wospp_des.topology`
and :mod:`wospp_des.topology.io`); problems raise
:class:`~wospp_des.errors.TopologyError` naming the file and the line, node or edge.
"""

from __future__ import annotations

import ast
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Hashable, Mapping, Sequence
from pathlib import Path
from xml.parsers import expat

import networkx as nx
import numpy as np

from wospp_des.errors import TopologyError
from wospp_des.topology.file_limits import NodeCount
from wospp_des.topology.generators import geometric_pairs
from wospp_des.topology.parsing import (
    RECEIVER_NAMES,
    SENDER_NAMES,
    PathLike,
    as_number,
    edge_attrs,
    int_ids,
    open_lines,
    parse_float,
    read_rows,
)
from wospp_des.topology.tables import positions_mapping
from wospp_des.topology.validate import parse_pos, validate_graph

__all__ = ["read_edgelist", "read_gml", "read_graphml"]


def _normalise(g: nx.Graph, source: str) -> nx.Graph:
    """Apply the conventions to a graph read by networkx (ids, pos, edge attributes)."""
    g = nx.relabel_nodes(g, int_ids(list(g.nodes), source), copy=True)
    for node, data in g.nodes(data=True):
        if "pos" in data:
            pos = parse_pos(data["pos"])
            if pos is None:
                raise TopologyError(
                    f"node {node!r}: pos must be two numbers 'x,y', got {data['pos']!r}",
                    source=source,
                )
            data["pos"] = pos
        elif "x" in data or "y" in data:
            x, y = as_number(data.get("x")), as_number(data.get("y"))
            if x is None or y is None:
                raise TopologyError(
                    f"node {node!r}: x and y must both be numbers, got x={data.get('x')!r}, "
                    f"y={data.get('y')!r}",
                    source=source,
                )
            data["pos"] = (x, y)
    arrow = "->" if g.is_directed() else "-"
    for u, v, data in g.edges(data=True):
        new = edge_attrs(data, f"edge {u!r} {arrow} {v!r}", source)
        data.clear()
        data.update(new)
    for key in ("node_default", "edge_default"):
        g.graph.pop(key, None)
    if "range" in g.graph:
        value = as_number(g.graph["range"])
        if value is None or value <= 0:
            raise TopologyError(
                f"graph attribute range must be a positive number, got {g.graph['range']!r}",
                source=source,
            )
        g.graph["range"] = value
    g.graph.setdefault("name", Path(source).stem)
    g.graph["source"] = source
    return g


def _duplicate_xml_ids(lines: Sequence[str], source: str) -> None:
    seen: dict[str, int] = {}
    count = NodeCount(source)
    for lineno, text in enumerate(lines, start=1):
        for match in re.finditer(r"<node\b[^>]*?\bid\s*=\s*[\"']([^\"']*)[\"']", text):
            count.add(lineno)
            node = match.group(1)
            if node in seen:
                raise TopologyError(
                    f"line {lineno}: duplicate node id {node!r} (first on line {seen[node]})",
                    source=source,
                )
            seen[node] = lineno


#: Deepest element nesting a GraphML file may have (a flat graph needs 4 or 5 levels).
MAX_XML_DEPTH = 64


def _check_graphml_structure(text: str, source: str) -> None:
    """Refuse what networkx would silently drop or choke on, naming the line.

    A ``<graph>`` inside a node (a nested graph: networkx flattens or drops it), an
    edge naming a node no ``<node>`` declares (networkx adds it, losing the typo), and
    elements nested deeper than :data:`MAX_XML_DEPTH`. Malformed XML is left to the
    parse that follows, which reports it.
    """
    parser = expat.ParserCreate(namespace_separator="}")
    stack: list[str] = []
    nodes: set[str] = set()
    edges: list[tuple[str, str, int]] = []
    count = NodeCount(source)

    def start(tag: str, attrs: dict[str, str]) -> None:
        name = tag.rsplit("}", 1)[-1]
        line = parser.CurrentLineNumber
        if len(stack) >= MAX_XML_DEPTH:
            raise TopologyError(
                f"line {line}: elements nested more than {MAX_XML_DEPTH} levels deep",
                source=source,
            )
        if name == "graph" and "graph" in stack:
            raise TopologyError(
                f"line {line}: a <graph> nested inside <{stack[-1]}> (nested graphs are not "
                "supported: write one flat graph)",
                source=source,
            )
        if name == "node" and "graph" in stack:
            count.add(line)
            nodes.add(attrs.get("id", ""))
        elif name == "edge" and "graph" in stack:
            edges.append((attrs.get("source", ""), attrs.get("target", ""), line))
        stack.append(name)

    def end(tag: str) -> None:
        stack.pop()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(text, True)
    except expat.ExpatError:
        return
    for u, v, line in edges:
        for end_ in (u, v):
            if end_ not in nodes:
                raise TopologyError(
                    f"line {line}: edge {u!r} -> {v!r} names the node {end_!r}, which no "
                    "<node> declares",
                    source=source,
                )


def read_graphml(path: PathLike, *, r: float | None = None) -> nx.Graph:
    """Read a GraphML file.

    Parameters
    ----------
    path
        The file. ``edgedefault="directed"`` gives a DiGraph (pings along out-edges).
        Positions come from a node attribute ``pos`` (``"x,y"``) or ``x``/``y``; edge
        attributes ``p_loss``, ``prr`` (or another name in :data:`PRR_NAMES`) and
        ``delay`` are read; other attributes are kept as they are.
    r
        Range in the file's units: ``G.graph["range"]`` (the perception range of
        direction and locomotion). A file with positions but no edges needs it (or a
        config's ``link_model = "log_normal"`` with ``d50``): its links are then the
        pairs within ``r``.

    Returns
    -------
    networkx.Graph or networkx.DiGraph

    Raises
    ------
    TopologyError
        Unreadable or truncated XML (with the line), duplicate node ids (with the
        line), parallel edges, self-loops or bad attribute values.
    """
    source = str(path)
    lines = open_lines(path)
    _duplicate_xml_ids(lines, source)
    text = "\n".join(lines)
    _check_graphml_structure(text, source)
    try:
        g = nx.parse_graphml(text)
    except ET.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else "?"
        raise TopologyError(
            f"line {line}: not valid GraphML (truncated or malformed XML): {exc}", source=source
        ) from None
    except (nx.NetworkXError, KeyError, ValueError) as exc:
        raise TopologyError(f"not valid GraphML: {exc}", source=source) from None
    except RecursionError:
        raise TopologyError("not readable GraphML: nested too deeply", source=source) from None
    g = _normalise(g, source)
    g = _with_range(g, r, source)
    return validate_graph(g, on_disconnected="keep", source=source)


def _with_range(g: nx.Graph, r: float | None, source: str) -> nx.Graph:
    """Apply a given range ``r``; position-only graphs get their links from it."""
    placed = g.number_of_nodes() > 1 and all("pos" in d for _, d in g.nodes(data=True))
    if r is None:
        if placed and g.number_of_edges() == 0:
            raise TopologyError(
                "the file has node positions but no edges: give topology.r, the range in "
                "the file's units (for 5 m: r = 5.0 in a config's [topology], FILE:r=5.0 "
                "on the command line), or link_model = 'log_normal' with d50",
                source=source,
            )
        return g
    if isinstance(r, bool) or not isinstance(r, int | float) or not r > 0 or not math.isfinite(r):
        raise TopologyError(f"topology.r must be a positive number, got {r!r}", source=source)
    if placed and g.number_of_edges() == 0:
        nodes = list(g.nodes)
        pts = np.array([g.nodes[v]["pos"] for v in nodes], dtype=float)
        pairs = geometric_pairs(pts, float(r)).tolist()
        g.add_edges_from((nodes[i], nodes[j]) for i, j in pairs)
    g.graph["range"] = float(r)
    return g


#: A GML node record's start (``node [``), counted against the node limit.
_GML_NODE = re.compile(r"\bnode\s*\[")


def read_gml(path: PathLike) -> nx.Graph:
    """Read a GML file.

    Parameters
    ----------
    path
        The file. Node ids are the ``label`` fields (or the ``id`` fields when there
        are no labels); ``directed 1`` gives a DiGraph. Positions and edge attributes
        as for :func:`read_graphml` (a ``pos`` may also be a GML list of numbers).

    Returns
    -------
    networkx.Graph or networkx.DiGraph

    Raises
    ------
    TopologyError
        Malformed or truncated GML, duplicate node ids or labels, parallel edges,
        self-loops or bad attribute values.
    """
    source = str(path)
    lines = open_lines(path)
    count = NodeCount(source)
    for lineno, line in enumerate(lines, start=1):
        if "node" in line:
            count.add(lineno, len(_GML_NODE.findall(line)))
    text = "\n".join(lines)
    try:
        try:
            g = nx.parse_gml(text, label="label")
        except nx.NetworkXError as exc:
            if "no 'label' attribute" not in str(exc):
                raise
            g = nx.parse_gml(text, label="id")
    except (nx.NetworkXError, ValueError, KeyError) as exc:
        raise TopologyError(
            f"not valid GML (truncated or malformed?): {exc}", source=source
        ) from None
    except RecursionError:
        raise TopologyError(
            "not readable GML: lists nested too deeply (a graph needs 3 levels)", source=source
        ) from None
    g = _normalise(g, source)
    return validate_graph(g, on_disconnected="keep", source=source)


def _parse_extra(
    fields: Sequence[str], columns: Sequence[str] | None, lineno: int, source: str
) -> dict[str, object]:
    """Edge attributes from the fields after ``u v`` on an edge-list line."""
    if not fields:
        return {}
    rest = " ".join(fields)
    if rest.startswith("{"):
        try:
            literal = ast.literal_eval(rest)
        except (ValueError, SyntaxError):
            literal = None
        if not isinstance(literal, dict):
            raise TopologyError(f"line {lineno}: cannot read attributes {rest!r}", source=source)
        return {str(k): v for k, v in literal.items()}
    if columns is not None:
        if len(fields) > len(columns):
            raise TopologyError(
                f"line {lineno}: {len(fields)} values after the two node ids but only "
                f"{len(columns)} column name(s) {list(columns)}",
                source=source,
            )
        return {name: _parse_value(value) for name, value in zip(columns, fields, strict=False)}
    attrs: dict[str, object] = {}
    for field in fields:
        key, sep, value = field.partition("=")
        if not sep or not key:
            raise TopologyError(
                f"line {lineno}: unnamed value {field!r}; write key=value (e.g. p_loss=0.1), "
                "add a header line, or pass columns",
                source=source,
            )
        attrs[key.strip()] = _parse_value(value.strip())
    return attrs


def _parse_value(text: str) -> object:
    value = parse_float(text)
    return text if value is None else value


def read_edgelist(
    path: PathLike,
    *,
    directed: bool = False,
    columns: Sequence[str] | None = None,
    delimiter: str | None = None,
    positions: PathLike | Mapping[Hashable, Sequence[float]] | None = None,
) -> nx.Graph:
    """Read an edge list: one link per line, ``u v`` and optional attributes.

    Lines starting with ``#`` are comments. Fields are separated by commas if the line
    has one, else by whitespace (or ``delimiter``). After the two node ids a line may
    carry a Python dict (``0 1 {'p_loss': 0.2}``, as :func:`networkx.write_edgelist`
    writes), ``key=value`` pairs (``0 1 p_loss=0.2 delay=2``), or plain values named by
    a header line (``source,target,prr``) or by ``columns``.

    Parameters
    ----------
    path
        The file.
    directed
        Read a DiGraph (each line is a one-way link) instead of a Graph.
    columns
        Names of the values after the node ids, when the file has no header.
    delimiter
        Field separator; guessed per line when None.
    positions
        Optional node positions: a position CSV (see :func:`read_positions`) or a
        mapping ``id -> (x, y)``. Every node of the edge list then needs a position.

    Returns
    -------
    networkx.Graph or networkx.DiGraph

    Raises
    ------
    TopologyError
        Lines with fewer than two fields, duplicate edges, self-loops, bad attribute
        values or nodes without a position, each naming the line.
    """
    source = str(path)
    header: list[str] | None = None
    edges: list[tuple[str, str, dict[str, object], int]] = []
    seen: dict[tuple[str, str], int] = {}
    nodes: set[str] = set()
    count = NodeCount(source)
    first = True
    for lineno, fields in read_rows(path, delimiter, dict_tail=True):
        if first:
            first = False
            if len(fields) >= 2 and (
                fields[0].lower() in SENDER_NAMES and fields[1].lower() in RECEIVER_NAMES
            ):
                header = fields[2:]
                continue
        if len(fields) < 2:
            raise TopologyError(
                f"line {lineno}: expected two node ids, got {' '.join(fields)!r}", source=source
            )
        u, v = fields[0], fields[1]
        count.add(lineno, (u not in nodes) + (v not in nodes))
        nodes.update((u, v))
        if u == v:
            raise TopologyError(f"line {lineno}: self-loop on node {u!r}", source=source)
        key = (u, v) if directed else (min(u, v), max(u, v))
        if key in seen:
            arrow = "->" if directed else "-"
            hint = "" if directed else "; for one-way measured links read it with directed=true"
            raise TopologyError(
                f"line {lineno}: duplicate edge {u} {arrow} {v} (first on line {seen[key]}){hint}",
                source=source,
            )
        seen[key] = lineno
        attrs = _parse_extra(fields[2:], header if header is not None else columns, lineno, source)
        edges.append((u, v, edge_attrs(attrs, f"line {lineno}", source), lineno))
    if not edges:
        raise TopologyError("no edges in the edge list (empty file?)", source=source)
    ids = list(dict.fromkeys(x for u, v, _, _ in edges for x in (u, v)))
    mapping = int_ids(ids, source)
    g = nx.DiGraph() if directed else nx.Graph()
    g.add_nodes_from(mapping[i] for i in ids)
    g.add_edges_from((mapping[u], mapping[v], attrs) for u, v, attrs, _ in edges)
    if positions is not None:
        placed = positions_mapping(positions)
        for node in g.nodes:
            if node not in placed:
                raise TopologyError(f"node {node!r} has no position in {positions}", source=source)
            g.nodes[node]["pos"] = placed[node]
    g.graph["name"] = Path(source).stem
    g.graph["source"] = source
    return validate_graph(g, on_disconnected="keep", source=source)
