"""Importers: GraphML, GML, edge lists, node-position CSV and link-quality tables.

All readers return a graph following the package conventions (see
:mod:`wospp_des.topology`): node ids as in the file (strings that all look like
integers become ints), ``pos = (x, y)`` floats, edge ``p_loss``/``delay`` floats, and
``G.graph["name"]``. Reception probabilities (``prr``, ``pdr``, ``probability``,
``reception``) become ``p_loss = 1 - prr``. Problems raise
:class:`~wospp_des.errors.TopologyError` naming the file and the line, node or edge;
connectivity is left to the caller (see :func:`~wospp_des.topology.validate_graph`).
"""

from __future__ import annotations

import ast
import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Hashable, Iterator, Mapping, Sequence
from pathlib import Path

import networkx as nx
import numpy as np

from wospp_des.errors import TopologyError
from wospp_des.topology.generators import geometric_pairs
from wospp_des.topology.validate import parse_pos, validate_graph

__all__ = [
    "DEFAULT_THRESHOLD",
    "PRR_NAMES",
    "read_edgelist",
    "read_gml",
    "read_graphml",
    "read_link_table",
    "read_positions",
    "read_positions_csv",
]

PathLike = str | os.PathLike[str]

#: Default minimum reception probability for a measured link to count as a link.
#: Links heard less than 10 % of the time are treated as absent; the remaining ones
#: keep their measured loss ``p_loss = 1 - prr``.
DEFAULT_THRESHOLD = 0.1

#: Attribute / column names read as a reception probability (``p_loss = 1 - value``).
PRR_NAMES = ("prr", "pdr", "pdr_mean", "probability", "prob", "reception")

_SENDER_NAMES = ("sender", "src", "source", "from", "tx", "u", "src_eui64", "node1")
_RECEIVER_NAMES = ("receiver", "dst", "target", "to", "rx", "v", "dst_eui64", "node2")
_ID_NAMES = ("id", "node", "mote", "moteid", "mote_id", "name", "label", "mac", "eui64")
_X_NAMES = ("x", "x_m", "pos_x")
_Y_NAMES = ("y", "y_m", "pos_y")
_Z_NAMES = ("z", "z_m", "pos_z")
_INT_RE = re.compile(r"-?(0|[1-9][0-9]*)")


# ----------------------------------------------------------------------------- helpers


def _open_lines(path: PathLike) -> list[str]:
    """Read a text file, raising TopologyError if it is missing or unreadable."""
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read().splitlines()
    except FileNotFoundError:
        raise TopologyError("file not found", source=str(path)) from None
    except UnicodeDecodeError as exc:
        raise TopologyError(f"not a UTF-8 text file ({exc.reason})", source=str(path)) from None
    except OSError as exc:
        raise TopologyError(f"cannot read file: {exc.strerror}", source=str(path)) from None


def _split(text: str, delimiter: str | None) -> list[str]:
    """Split one line into fields: ``delimiter``, else comma, semicolon or whitespace."""
    if not text:
        return []
    if delimiter is None:
        delimiter = "," if "," in text else ";" if ";" in text else None
    if delimiter is None:
        return text.split()
    return [f.strip() for f in text.split(delimiter)]


def _rows(
    path: PathLike, delimiter: str | None, *, dict_tail: bool = False
) -> Iterator[tuple[int, list[str]]]:
    """Yield ``(line number, fields)`` for non-blank, non-comment lines.

    With ``dict_tail``, a ``{...}`` at the end of a line stays one field.
    """
    for lineno, raw in enumerate(_open_lines(path), start=1):
        text = raw.strip()
        if not text or text.startswith("#"):
            continue
        if dict_tail and "{" in text:
            head, _, tail = text.partition("{")
            yield lineno, [*_split(head.strip().rstrip(",;"), delimiter), "{" + tail]
        else:
            yield lineno, _split(text, delimiter)


def _float(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _int_ids(ids: Sequence[Hashable]) -> dict[Hashable, Hashable]:
    """Map string ids to ints when *all* of them are canonical integers."""
    if ids and all(isinstance(i, str) and _INT_RE.fullmatch(i) for i in ids):
        return {i: int(i) for i in ids}  # type: ignore[arg-type]
    return {i: i for i in ids}


def _pick(header: Sequence[str], names: Sequence[str]) -> int | None:
    lowered = [h.strip().lower() for h in header]
    for name in names:
        if name in lowered:
            return lowered.index(name)
    return None


def _edge_attrs(attrs: Mapping[str, object], where: str, source: str) -> dict[str, object]:
    """Normalise edge attributes: reception probability -> p_loss, numeric delay."""
    out = dict(attrs)
    prr_keys = [k for k in out if k.lower() in PRR_NAMES]
    if prr_keys and "p_loss" in out:
        raise TopologyError(
            f"{where}: give either p_loss or {prr_keys[0]}, not both", source=source
        )
    if len(prr_keys) > 1:
        raise TopologyError(
            f"{where}: several reception probabilities ({', '.join(prr_keys)})", source=source
        )
    for key in prr_keys:
        value = _as_number(out.pop(key))
        if value is None or not 0.0 <= value <= 1.0:
            raise TopologyError(
                f"{where}: {key} must be a probability in [0, 1], got {attrs[key]!r}",
                source=source,
            )
        out["p_loss"] = 1.0 - value
    if "p_loss" in out:
        value = _as_number(out["p_loss"])
        if value is None or not 0.0 <= value <= 1.0:
            raise TopologyError(
                f"{where}: p_loss must be a number in [0, 1], got {attrs['p_loss']!r}",
                source=source,
            )
        out["p_loss"] = value
    if "delay" in out:
        value = _as_number(out["delay"])
        if value is None or value < 0:
            raise TopologyError(
                f"{where}: delay must be a finite number >= 0, got {attrs['delay']!r}",
                source=source,
            )
        out["delay"] = value
    return out


def _as_number(value: object) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float | np.integer | np.floating):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, str):
        return _float(value.strip())
    return None


def _normalise(g: nx.Graph, source: str) -> nx.Graph:
    """Apply the conventions to a graph read by networkx (ids, pos, edge attributes)."""
    g = nx.relabel_nodes(g, _int_ids(list(g.nodes)), copy=True)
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
            x, y = _as_number(data.get("x")), _as_number(data.get("y"))
            if x is None or y is None:
                raise TopologyError(
                    f"node {node!r}: x and y must both be numbers, got x={data.get('x')!r}, "
                    f"y={data.get('y')!r}",
                    source=source,
                )
            data["pos"] = (x, y)
    arrow = "->" if g.is_directed() else "-"
    for u, v, data in g.edges(data=True):
        new = _edge_attrs(data, f"edge {u!r} {arrow} {v!r}", source)
        data.clear()
        data.update(new)
    for key in ("node_default", "edge_default"):
        g.graph.pop(key, None)
    if "range" in g.graph:
        value = _as_number(g.graph["range"])
        if value is None or value <= 0:
            raise TopologyError(
                f"graph attribute range must be a positive number, got {g.graph['range']!r}",
                source=source,
            )
        g.graph["range"] = value
    g.graph.setdefault("name", Path(source).stem)
    g.graph["source"] = source
    return g


# ------------------------------------------------------------------------ graph files


def _duplicate_xml_ids(lines: Sequence[str], source: str) -> None:
    seen: dict[str, int] = {}
    for lineno, text in enumerate(lines, start=1):
        for match in re.finditer(r"<node\b[^>]*?\bid\s*=\s*[\"']([^\"']*)[\"']", text):
            node = match.group(1)
            if node in seen:
                raise TopologyError(
                    f"line {lineno}: duplicate node id {node!r} (first on line {seen[node]})",
                    source=source,
                )
            seen[node] = lineno


def read_graphml(path: PathLike) -> nx.Graph:
    """Read a GraphML file.

    Parameters
    ----------
    path
        The file. ``edgedefault="directed"`` gives a DiGraph (pings along out-edges).
        Positions come from a node attribute ``pos`` (``"x,y"``) or ``x``/``y``; edge
        attributes ``p_loss``, ``prr`` (or another name in :data:`PRR_NAMES`) and
        ``delay`` are read; other attributes are kept as they are.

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
    lines = _open_lines(path)
    _duplicate_xml_ids(lines, source)
    try:
        g = nx.parse_graphml("\n".join(lines))
    except ET.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else "?"
        raise TopologyError(
            f"line {line}: not valid GraphML (truncated or malformed XML): {exc}", source=source
        ) from None
    except (nx.NetworkXError, KeyError, ValueError) as exc:
        raise TopologyError(f"not valid GraphML: {exc}", source=source) from None
    g = _normalise(g, source)
    return validate_graph(g, on_disconnected="keep", source=source)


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
    text = "\n".join(_open_lines(path))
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
            attrs = ast.literal_eval(rest)
        except (ValueError, SyntaxError):
            attrs = None
        if not isinstance(attrs, dict):
            raise TopologyError(f"line {lineno}: cannot read attributes {rest!r}", source=source)
        return {str(k): v for k, v in attrs.items()}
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
    value = _float(text)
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
    first = True
    for lineno, fields in _rows(path, delimiter, dict_tail=True):
        if first:
            first = False
            if len(fields) >= 2 and (
                fields[0].lower() in _SENDER_NAMES and fields[1].lower() in _RECEIVER_NAMES
            ):
                header = fields[2:]
                continue
        if len(fields) < 2:
            raise TopologyError(
                f"line {lineno}: expected two node ids, got {' '.join(fields)!r}", source=source
            )
        u, v = fields[0], fields[1]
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
        edges.append((u, v, _edge_attrs(attrs, f"line {lineno}", source), lineno))
    if not edges:
        raise TopologyError("no edges in the edge list (empty file?)", source=source)
    ids = list(dict.fromkeys(x for u, v, _, _ in edges for x in (u, v)))
    mapping = _int_ids(ids)
    g = nx.DiGraph() if directed else nx.Graph()
    g.add_nodes_from(mapping[i] for i in ids)
    g.add_edges_from((mapping[u], mapping[v], attrs) for u, v, attrs, _ in edges)
    if positions is not None:
        placed = _positions_mapping(positions)
        for node in g.nodes:
            if node not in placed:
                raise TopologyError(f"node {node!r} has no position in {positions}", source=source)
            g.nodes[node]["pos"] = placed[node]
    g.graph["name"] = Path(source).stem
    g.graph["source"] = source
    return validate_graph(g, on_disconnected="keep", source=source)


# ------------------------------------------------------------------- positions, links


def read_positions(
    path: PathLike, *, delimiter: str | None = None, missing: str = "fail"
) -> tuple[list[Hashable], np.ndarray, list[Hashable]]:
    """Read a node-position table: ``id, x, y`` (and optionally ``z``) per line.

    A first line that names a known column, or whose 2nd and 3rd fields are both not
    numbers, is a header; its columns are found
    by name (id: ``id``, ``node``, ``mote``, ``name``, ``mac``, ``eui64``...; ``x`` or
    ``x_m``; ``y`` or ``y_m``; ``z`` or ``z_m``), else the id is the first column.
    Without a header the columns are ``id x y [z]``.

    Parameters
    ----------
    path
        The file (comma-, semicolon- or whitespace-separated).
    delimiter
        Field separator; guessed per line when None.
    missing
        ``"fail"``: a row with empty coordinates is an error; ``"drop"``: skip it and
        report its id in the third return value.

    Returns
    -------
    ids : list
        Node ids in file order (ints when all look like integers).
    coords : numpy.ndarray
        Shape ``(N, 3)``: x, y, z (z = 0 when the file has none).
    dropped : list
        Ids skipped for lack of coordinates.

    Raises
    ------
    TopologyError
        Short rows, non-numeric coordinates, duplicate ids (naming both lines), or an
        empty table.
    """
    source = str(path)
    if missing not in ("fail", "drop"):
        raise TopologyError(f"missing must be 'fail' or 'drop', got {missing!r}")
    cols: tuple[int, int, int, int | None] = (0, 1, 2, None)
    ids: list[str] = []
    coords: list[tuple[float, float, float]] = []
    dropped: list[str] = []
    seen: dict[str, int] = {}
    first = True
    for lineno, fields in _rows(path, delimiter):
        if first:
            first = False
            names = {f.lower() for f in fields}
            known = {*_ID_NAMES, *_X_NAMES, *_Y_NAMES, *_Z_NAMES}
            wordy = len(fields) >= 3 and _float(fields[1]) is None and _float(fields[2]) is None
            if names & known or wordy:
                ix, iy = _pick(fields, _X_NAMES), _pick(fields, _Y_NAMES)
                if ix is None or iy is None:
                    raise TopologyError(
                        f"line {lineno}: header {fields} has no x and y columns", source=source
                    )
                iid = _pick(fields, _ID_NAMES)
                cols = (0 if iid is None else iid, ix, iy, _pick(fields, _Z_NAMES))
                continue
            if len(fields) >= 4 and _float(fields[3]) is not None:
                cols = (0, 1, 2, 3)
        iid, ix, iy, iz = cols
        need = max(c for c in cols if c is not None) + 1
        if len(fields) < need:
            raise TopologyError(
                f"line {lineno}: expected {need} fields (id, x, y...), got {len(fields)}: {fields}",
                source=source,
            )
        node = fields[iid]
        if node in seen:
            raise TopologyError(
                f"line {lineno}: duplicate node id {node!r} (first on line {seen[node]})",
                source=source,
            )
        seen[node] = lineno
        raw = [fields[ix], fields[iy]] + ([fields[iz]] if iz is not None else [])
        if missing == "drop" and all(not f for f in raw):
            dropped.append(node)
            continue
        values = [_float(f) for f in raw]
        for name, text, value in zip("xyz", raw, values, strict=False):
            if value is None:
                what = "is empty" if not text else f"is not a number: {text!r}"
                raise TopologyError(f"line {lineno}: node {node!r}: {name} {what}", source=source)
        ids.append(node)
        coords.append((values[0], values[1], values[2] if iz is not None else 0.0))  # type: ignore[arg-type]
    if not ids:
        raise TopologyError("no node positions in the file (empty?)", source=source)
    mapping = _int_ids(ids + dropped)
    return [mapping[i] for i in ids], np.array(coords, dtype=float), [mapping[i] for i in dropped]


def _positions_mapping(
    positions: PathLike | Mapping[Hashable, Sequence[float]],
) -> dict[Hashable, tuple[float, float]]:
    if isinstance(positions, Mapping):
        out = {}
        for node, value in positions.items():
            pos = parse_pos(value)
            if pos is None:
                raise TopologyError(f"node {node!r}: bad position {value!r}")
            out[node] = pos
        return out
    ids, coords, _ = read_positions(positions)
    return {node: (float(x), float(y)) for node, (x, y, _z) in zip(ids, coords, strict=True)}


def read_positions_csv(
    path: PathLike,
    *,
    r: float = 1.0,
    use_z: bool = False,
    delimiter: str | None = None,
) -> nx.Graph:
    """Geometric graph from a node-position table: an edge between nodes within ``r``.

    Parameters
    ----------
    path
        Position table, read with :func:`read_positions`.
    r
        Range, in the file's units (metres for the shipped deployments).
    use_z
        Measure distances in 3-D when the file has a z column (``pos`` stays 2-D and z
        is kept as node attribute ``z``).
    delimiter
        Field separator; guessed per line when None.

    Returns
    -------
    networkx.Graph
        ``G.graph["range"] = r``.
    """
    source = str(path)
    if isinstance(r, bool) or not isinstance(r, int | float) or not r > 0 or not math.isfinite(r):
        raise TopologyError(f"topology.r must be a positive number, got {r!r}", source=source)
    ids, coords, _ = read_positions(path, delimiter=delimiter)
    g = _geometric_with_ids(ids, coords, float(r), use_z=use_z)
    g.graph["name"] = f"{Path(source).stem} (r={r:g})"
    g.graph["source"] = source
    return validate_graph(g, on_disconnected="keep", source=source)


def _geometric_with_ids(
    ids: Sequence[Hashable], coords: np.ndarray, r: float, *, use_z: bool
) -> nx.Graph:
    pts = coords if use_z else coords[:, :2]
    pairs = geometric_pairs(pts, r)
    g = nx.Graph(range=r)
    for node, (x, y, z) in zip(ids, coords.tolist(), strict=True):
        g.add_node(node, pos=(x, y), z=z)
    g.add_edges_from((ids[i], ids[j]) for i, j in pairs.tolist())
    return g


def read_link_table(
    path: PathLike,
    *,
    threshold: float = DEFAULT_THRESHOLD,
    positions: PathLike | Mapping[Hashable, Sequence[float]] | None = None,
    unplaced: str = "fail",
    prob_column: str | None = None,
    clip: bool = False,
    skip_incomplete: bool = False,
    delimiter: str | None = None,
) -> nx.DiGraph:
    """Directed graph from a link-quality table ``sender receiver probability``.

    Each row gives the share of the sender's packets the receiver got. A row becomes
    the edge ``sender -> receiver`` with ``p_loss = 1 - probability`` when the
    probability is at least ``threshold``. A first line whose third field is not a
    number and which names a known column is a header: columns are found by name (sender: ``sender``, ``src``,
    ``source``, ``from``...; receiver: ``receiver``, ``dst``, ``target``, ``to``...;
    probability: ``prob_column`` or one of :data:`PRR_NAMES`; a ``p_loss`` column works
    too). Other numeric header columns are kept as edge attributes (e.g. RSSI).

    Parameters
    ----------
    path
        The file.
    threshold
        Minimum reception probability of a kept link (default
        :data:`DEFAULT_THRESHOLD` = 0.1).
    positions
        Optional position table (path, see :func:`read_positions`) or mapping
        ``id -> (x, y)``. Placed nodes are the graph's nodes, in that order, even
        without any link.
    unplaced
        What to do with nodes of the link table that have no position: ``"fail"`` or
        ``"drop"`` (listed in ``G.graph["dropped"]``).
    prob_column
        Name of the probability column (with a header), e.g. one channel's PDR.
    clip
        Clip probabilities slightly above 1 (duplicate receptions) to 1 instead of
        failing.
    skip_incomplete
        Skip rows with fewer than three fields (listed in ``G.graph["skipped_lines"]``)
        instead of failing.
    delimiter
        Field separator; guessed per line when None.

    Returns
    -------
    networkx.DiGraph

    Raises
    ------
    TopologyError
        Short rows, non-numeric or out-of-range probabilities, duplicate links, kept
        self-links, unplaced nodes, each naming the line or node.
    """
    source = str(path)
    if (
        isinstance(threshold, bool)
        or not isinstance(threshold, int | float)
        or not (0.0 <= threshold <= 1.0)
    ):
        raise TopologyError(
            f"topology.threshold must be a number in [0, 1], got {threshold!r}", source=source
        )
    if unplaced not in ("fail", "drop"):
        raise TopologyError(f"topology.unplaced must be 'fail' or 'drop', got {unplaced!r}")
    isrc, idst, iprob, is_loss = 0, 1, 2, False
    extra: list[tuple[int, str]] = []
    skipped: list[int] = []
    rows: list[tuple[str, str, float, dict[str, float], int]] = []
    nodes_seen: dict[str, None] = {}
    seen: dict[tuple[str, str], int] = {}
    first = True
    for lineno, fields in _rows(path, delimiter):
        if first:
            first = False
            names = {f.lower() for f in fields}
            known = {*_SENDER_NAMES, *_RECEIVER_NAMES, *PRR_NAMES, "p_loss", "loss"}
            if len(fields) >= 3 and _float(fields[2]) is None and names & known:
                s, d = _pick(fields, _SENDER_NAMES), _pick(fields, _RECEIVER_NAMES)
                names = (prob_column.lower(),) if prob_column else PRR_NAMES
                p = _pick(fields, names)
                if p is None and prob_column is None:
                    p = _pick(fields, ("p_loss", "loss"))
                    is_loss = p is not None
                if s is None or d is None or p is None:
                    want = prob_column or "probability"
                    raise TopologyError(
                        f"line {lineno}: header {fields} lacks sender, receiver or {want} column",
                        source=source,
                    )
                isrc, idst, iprob = s, d, p
                extra = [(i, f) for i, f in enumerate(fields) if i not in (s, d, p)]
                continue
            if prob_column is not None:
                raise TopologyError(
                    f"prob_column={prob_column!r} needs a header line", source=source
                )
        need = max(isrc, idst, iprob) + 1
        if len(fields) < need:
            if skip_incomplete:
                skipped.append(lineno)
                continue
            raise TopologyError(
                f"line {lineno}: expected {need} fields (sender, receiver, probability), got "
                f"{len(fields)}: {' '.join(fields)!r} (truncated row?)",
                source=source,
            )
        u, v = fields[isrc], fields[idst]
        prob = _float(fields[iprob])
        if prob is None:
            raise TopologyError(
                f"line {lineno}: probability is not a number: {fields[iprob]!r}", source=source
            )
        if is_loss:
            prob = 1.0 - prob
        if prob > 1.0 and clip:
            prob = 1.0
        if not 0.0 <= prob <= 1.0:
            raise TopologyError(
                f"line {lineno}: link {u} -> {v}: probability must be in [0, 1], got "
                f"{fields[iprob]}" + ("" if clip else " (clip=True clips values above 1)"),
                source=source,
            )
        if (u, v) in seen:
            raise TopologyError(
                f"line {lineno}: duplicate link {u} -> {v} (first on line {seen[(u, v)]})",
                source=source,
            )
        seen[(u, v)] = lineno
        nodes_seen[u] = None
        nodes_seen[v] = None
        if prob < threshold:
            continue
        if u == v:
            raise TopologyError(
                f"line {lineno}: self-link {u} -> {v} with probability {prob}", source=source
            )
        attrs = {}
        for i, name in extra:
            value = _float(fields[i]) if i < len(fields) else None
            if value is not None:
                attrs[name] = value
        rows.append((u, v, prob, attrs, lineno))
    if not seen:
        raise TopologyError("no links in the table (empty file?)", source=source)
    mapping = _int_ids(list(nodes_seen))
    g = nx.DiGraph()
    dropped: list[Hashable] = []
    if positions is not None:
        placed = _positions_mapping(positions)
        g.add_nodes_from((node, {"pos": pos}) for node, pos in placed.items())
        for raw in nodes_seen:
            node = mapping[raw]
            if node not in placed:
                if unplaced == "fail":
                    raise TopologyError(
                        f"node {node!r} appears in the link table but has no position",
                        source=source,
                    )
                dropped.append(node)
    else:
        g.add_nodes_from(mapping[raw] for raw in nodes_seen)
    gone = set(dropped)
    for u, v, prob, attrs, _ in rows:
        mu, mv = mapping[u], mapping[v]
        if mu in gone or mv in gone:
            continue
        g.add_edge(mu, mv, p_loss=1.0 - prob, **attrs)
    g.graph["name"] = Path(source).stem
    g.graph["source"] = source
    g.graph["threshold"] = float(threshold)
    if dropped:
        g.graph["dropped"] = dropped
    if skipped:
        g.graph["skipped_lines"] = skipped
    return validate_graph(g, on_disconnected="keep", source=source)
