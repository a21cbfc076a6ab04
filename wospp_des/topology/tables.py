"""Readers of tables: node positions (``id, x, y``) and link qualities.

:func:`read_positions` reads a position table, :func:`read_positions_csv` makes a
geometric graph of one, :func:`read_link_table` a directed graph of measured links
(``sender receiver probability``). Problems raise
:class:`~wospp_des.errors.TopologyError` naming the file and the line or node.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping, Sequence
from pathlib import Path

import networkx as nx
import numpy as np

from wospp_des.errors import TopologyError
from wospp_des.topology.file_limits import NodeCount
from wospp_des.topology.generators import geometric_pairs
from wospp_des.topology.parsing import (
    PRR_NAMES,
    RECEIVER_NAMES,
    SENDER_NAMES,
    PathLike,
    int_ids,
    parse_float,
    pick_column,
    read_rows,
)
from wospp_des.topology.validate import parse_pos, validate_graph

__all__ = [
    "DEFAULT_THRESHOLD",
    "geometric_with_ids",
    "positions_mapping",
    "read_link_table",
    "read_positions",
    "read_positions_csv",
]

#: Default minimum reception probability for a measured link to count as a link.
#: Links heard less than 10 % of the time are treated as absent; the remaining ones
#: keep their measured loss ``p_loss = 1 - prr``.
DEFAULT_THRESHOLD = 0.1

_ID_NAMES = ("id", "node", "mote", "moteid", "mote_id", "name", "label", "mac", "eui64")
_X_NAMES = ("x", "x_m", "pos_x")
_Y_NAMES = ("y", "y_m", "pos_y")
_Z_NAMES = ("z", "z_m", "pos_z")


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
        Shape ``(N, 3)``: x, y, z (z NaN when the file has no z column).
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
    count = NodeCount(source)
    first = True
    for lineno, fields in read_rows(path, delimiter):
        if first:
            first = False
            names = {f.lower() for f in fields}
            known = {*_ID_NAMES, *_X_NAMES, *_Y_NAMES, *_Z_NAMES}
            wordy = (
                len(fields) >= 3
                and parse_float(fields[1]) is None
                and parse_float(fields[2]) is None
            )
            if names & known or wordy:
                ix, iy = pick_column(fields, _X_NAMES), pick_column(fields, _Y_NAMES)
                if ix is None or iy is None:
                    raise TopologyError(
                        f"line {lineno}: header {fields} has no x and y columns", source=source
                    )
                iid = pick_column(fields, _ID_NAMES)
                cols = (0 if iid is None else iid, ix, iy, pick_column(fields, _Z_NAMES))
                continue
            if len(fields) >= 4 and parse_float(fields[3]) is not None:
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
        count.add(lineno)
        raw = [fields[ix], fields[iy]] + ([fields[iz]] if iz is not None else [])
        if missing == "drop" and all(not f for f in raw):
            dropped.append(node)
            continue
        values = [parse_float(f) for f in raw]
        for name, text, value in zip("xyz", raw, values, strict=False):
            if value is None:
                what = "is empty" if not text else f"is not a number: {text!r}"
                raise TopologyError(f"line {lineno}: node {node!r}: {name} {what}", source=source)
        ids.append(node)
        coords.append((values[0], values[1], values[2] if iz is not None else math.nan))  # type: ignore[arg-type]
    if not ids:
        raise TopologyError("no node positions in the file (empty?)", source=source)
    mapping = int_ids(ids + dropped)
    return [mapping[i] for i in ids], np.array(coords, dtype=float), [mapping[i] for i in dropped]


def positions_mapping(
    positions: PathLike | Mapping[Hashable, Sequence[float]],
) -> dict[Hashable, tuple[float, float]]:
    """Node -> ``(x, y)`` from a mapping of positions or a positions file.

    Raises
    ------
    TopologyError
        A position that is not two (or three) finite numbers.
    """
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
    r: float | None = None,
    use_z: bool = False,
    delimiter: str | None = None,
) -> nx.Graph:
    """Geometric graph from a node-position table: an edge between nodes within ``r``.

    Parameters
    ----------
    path
        Position table, read with :func:`read_positions`.
    r
        Range, in the file's units (metres for the shipped deployments). Required: a
        position file has no unit of its own, so no default range fits it (in a
        config, ``link_model = "log_normal"`` with ``d50`` supplies it instead).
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
    ids, coords, _ = read_positions(path, delimiter=delimiter)
    if r is None:
        raise TopologyError(
            "topology.r is required: a position file has positions only, so give the range "
            "in the file's units (for 5 m: r = 5.0 in a config's [topology], FILE:r=5.0 on "
            "the command line), or link_model = 'log_normal' with d50",
            source=source,
        )
    if isinstance(r, bool) or not isinstance(r, int | float) or not r > 0 or not math.isfinite(r):
        raise TopologyError(
            f"topology.r must be a positive number, got {r!r}", source=source, key="topology.r"
        )
    g = geometric_with_ids(ids, coords, float(r), use_z=use_z)
    g.graph["name"] = f"{Path(source).stem} (r={r:g})"
    g.graph["source"] = source
    return validate_graph(g, on_disconnected="keep", source=source)


def geometric_with_ids(
    ids: Sequence[Hashable], coords: np.ndarray, r: float, *, use_z: bool
) -> nx.Graph:
    """Unit-disc graph of range ``r`` over the nodes ``ids`` at ``coords`` (rows x, y, z).

    Nodes get ``pos = (x, y)`` and, where ``coords`` has z values (not NaN), ``z``;
    ``use_z`` measures distances in 3-D (in 2-D without z values).
    """
    has_z = coords.shape[1] > 2 and not np.isnan(coords[:, 2]).any()
    pts = coords if use_z and has_z else coords[:, :2]
    pairs = geometric_pairs(pts, r)
    g = nx.Graph(range=r)
    for node, (x, y, z) in zip(ids, coords.tolist(), strict=True):
        g.add_node(node, pos=(x, y), **({"z": z} if has_z else {}))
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
            f"topology.threshold must be a number in [0, 1], got {threshold!r}",
            source=source,
            key="topology.threshold",
        )
    if unplaced not in ("fail", "drop"):
        raise TopologyError(
            f"topology.unplaced must be 'fail' or 'drop', got {unplaced!r}", key="topology.unplaced"
        )
    isrc, idst, iprob, is_loss = 0, 1, 2, False
    extra: list[tuple[int, str]] = []
    skipped: list[int] = []
    rows: list[tuple[str, str, float, dict[str, float], int]] = []
    nodes_seen: dict[str, None] = {}
    count = NodeCount(source)
    seen: dict[tuple[str, str], int] = {}
    first = True
    for lineno, fields in read_rows(path, delimiter):
        if first:
            first = False
            names = {f.lower() for f in fields}
            known = {*SENDER_NAMES, *RECEIVER_NAMES, *PRR_NAMES, "p_loss", "loss"}
            if len(fields) >= 3 and parse_float(fields[2]) is None and names & known:
                s, d = pick_column(fields, SENDER_NAMES), pick_column(fields, RECEIVER_NAMES)
                p = pick_column(fields, (prob_column.lower(),) if prob_column else PRR_NAMES)
                if p is None and prob_column is None:
                    p = pick_column(fields, ("p_loss", "loss"))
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
        prob = parse_float(fields[iprob])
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
        count.add(lineno, (u not in nodes_seen) + (v not in nodes_seen))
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
            value = parse_float(fields[i]) if i < len(fields) else None
            if value is not None:
                attrs[name] = value
        rows.append((u, v, prob, attrs, lineno))
    if not seen:
        raise TopologyError("no links in the table (empty file?)", source=source)
    mapping = int_ids(list(nodes_seen))
    g = nx.DiGraph()
    dropped: list[Hashable] = []
    if positions is not None:
        placed = positions_mapping(positions)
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
        read = {} if is_loss else {"prr": prob}  # the probability as read, for an export
        g.add_edge(mu, mv, p_loss=1.0 - prob, **read, **attrs)
    g.graph["name"] = Path(source).stem
    g.graph["source"] = source
    g.graph["threshold"] = float(threshold)
    if dropped:
        g.graph["dropped"] = dropped
    if skipped:
        g.graph["skipped_lines"] = skipped
    return validate_graph(g, on_disconnected="keep", source=source)
