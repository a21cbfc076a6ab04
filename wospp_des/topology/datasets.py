"""Real deployments shipped with the package, loadable by name.

The data files live in the package folder ``wospp_des/datasets/<name>/`` together with
their provenance (``SOURCE.md``: publisher, origin, licence terms, quirks). Every
loader runs with no arguments; its keyword arguments change the documented defaults.

========================== ===== ======================================================
name                       nodes what
========================== ===== ======================================================
intel_lab                  53    Intel Berkeley lab 2004, 54 Mica2Dot motes, measured
                                 asymmetric reception probabilities (DiGraph)
iotlab_strasbourg          62    FIT IoT-LAB Strasbourg, 64 M3 nodes, per-link PDR
                                 (DiGraph, nearly complete)
iotlab_lille               221   FIT IoT-LAB Lille, 224 M3 nodes, per-link PDR
                                 (DiGraph, nearly complete)
iotlab_grenoble            250   FIT IoT-LAB Grenoble WSN430 positions, range 1.5 m
iotlab_rennes              222   FIT IoT-LAB Rennes WSN430 positions, range 2.0 m
iotlab_strasbourg_positions 240  FIT IoT-LAB Strasbourg WSN430 positions, range 1.5 m
iotlab_euratech            221   FIT IoT-LAB Euratech (Lille) WSN430 positions,
                                 range 0.75 m
========================== ===== ======================================================

Positions are metres in each site's frame; z is dropped from ``pos`` (kept as node
attribute ``z`` where the file has it).
"""

from __future__ import annotations

import contextlib
import csv
from collections.abc import Callable, Hashable, Iterator, Mapping
from importlib import resources
from pathlib import Path

import networkx as nx

from wospp_des.errors import TopologyError
from wospp_des.topology.tables import (
    DEFAULT_THRESHOLD,
    geometric_with_ids,
    read_link_table,
    read_positions,
)
from wospp_des.topology.validate import validate_graph

__all__ = [
    "DATASETS",
    "POSITION_RANGES",
    "dataset_files",
    "intel_lab",
    "iotlab_euratech",
    "iotlab_grenoble",
    "iotlab_lille",
    "iotlab_rennes",
    "iotlab_strasbourg",
    "iotlab_strasbourg_positions",
    "load_dataset",
]

#: Default range (metres) of the position-only IoT-LAB sites: the smallest round value
#: that makes the unit-disc graph connected, so the graphs are multi-hop.
POSITION_RANGES = {
    "iotlab_grenoble": 1.5,
    "iotlab_rennes": 2.0,
    "iotlab_strasbourg_positions": 1.5,
    "iotlab_euratech": 0.75,
}

_POSITION_FILES = {
    "iotlab_grenoble": "grenoble.csv",
    "iotlab_rennes": "rennes.csv",
    "iotlab_strasbourg_positions": "strasbourg.csv",
    "iotlab_euratech": "euratech.csv",
}


@contextlib.contextmanager
def _data_file(name: str, filename: str) -> Iterator[Path]:
    """A real file path for a packaged data file (works from wheels and zips)."""
    ref = resources.files("wospp_des").joinpath("datasets", name, filename)
    if not ref.is_file():
        raise TopologyError(f"dataset {name!r}: packaged file {filename} is missing")
    with resources.as_file(ref) as path:
        yield Path(path)


def dataset_files(name: str) -> list[str]:
    """Names of the files shipped for a dataset, including its ``SOURCE.md``.

    Parameters
    ----------
    name
        A key of :data:`DATASETS`.

    Returns
    -------
    list of str
    """
    _check_name(name)
    folder = resources.files("wospp_des").joinpath("datasets", name)
    return sorted(entry.name for entry in folder.iterdir() if entry.is_file())


def _check_name(name: str) -> None:
    if name not in DATASETS:
        import difflib

        close = difflib.get_close_matches(name, list(DATASETS), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise TopologyError(f"unknown dataset {name!r}{hint} (known: {', '.join(DATASETS)})")


def _finish(
    g: nx.Graph,
    name: str,
    reasons: dict[Hashable, str],
    *,
    keep_unreachable: bool,
    units: str = "m",
) -> nx.Graph:
    """Drop nodes outside the largest (strongly) connected component; record drops."""
    g.graph.pop("dropped", None)
    if not keep_unreachable:
        before = set(g.nodes)
        g = validate_graph(g, on_disconnected="largest", source=name)
        for node in before - set(g.nodes):
            reasons[node] = "outside the largest strongly connected component"
    g.graph["dropped"] = list(reasons)
    g.graph["dropped_reasons"] = dict(reasons)
    g.graph["dataset"] = name
    g.graph["units"] = units
    g.graph.pop("source", None)
    return g


def intel_lab(
    *, threshold: float = DEFAULT_THRESHOLD, keep_unreachable: bool = False
) -> nx.DiGraph:
    """Intel Berkeley Research Lab (2004): 54 motes, measured asymmetric link quality.

    What the loader does with the file's quirks (see the dataset's ``SOURCE.md``):

    * the header-less, whitespace-separated tables are read as ``moteid x y`` and
      ``sender receiver probability``;
    * row 2918 (``0 31`` without a probability) is skipped (recorded in
      ``G.graph["skipped_lines"]``);
    * id 0, the base station, has no position and is dropped;
    * self-links (probability 0) and links below ``threshold`` are dropped;
    * mote 5 (dead: it sends nothing and hears almost nothing) has no link left, so
      the rule "keep the largest strongly connected component" drops it. With the
      default threshold the remaining 53 motes are strongly connected.

    Dropped ids are listed in ``G.graph["dropped"]`` (default: ``[0, 5]``) with a
    reason each in ``G.graph["dropped_reasons"]``.

    Parameters
    ----------
    threshold
        Minimum reception probability of a kept link (default 0.1). Directed edges
        among motes 1-54: 969 at 0.1, 429 at 0.3, 187 at 0.5 and 47 at 0.7. Up to 0.3
        all 53 live motes are strongly connected (diameter 5 at 0.1, 7 at 0.3); above,
        the largest component shrinks (52 motes at 0.31, 34 at 0.5) and the others are
        dropped unless ``keep_unreachable``.
    keep_unreachable
        Keep motes outside the largest strongly connected component (the graph may then
        be disconnected).

    Returns
    -------
    networkx.DiGraph
        Nodes: mote ids (int), ``pos`` in metres; edges ``p_loss = 1 - probability``.
    """
    with (
        _data_file("intel_lab", "mote_locs.txt") as locs,
        _data_file("intel_lab", "connectivity.txt") as links,
    ):
        g = read_link_table(
            links,
            threshold=threshold,
            positions=locs,
            unplaced="drop",
            skip_incomplete=True,
        )
    reasons: dict[Hashable, str] = dict.fromkeys(
        g.graph.get("dropped", []), "no position (base station)"
    )
    g.graph["name"] = f"Intel Berkeley lab, 54 motes (threshold {threshold:g})"
    return _finish(g, "intel_lab", reasons, keep_unreachable=keep_unreachable)


def _read_m3_nodes(
    name: str, eui_file: str
) -> tuple[dict[str, str], dict[str, tuple[float, float, float]]]:
    """EUI-64 -> hostname and EUI-64 -> (x, y, z) of the nodes with coordinates."""
    hostnames: dict[str, str] = {}
    with _data_file(name, eui_file) as path, open(path, encoding="utf-8", newline="") as fh:
        for row in csv.reader(fh):
            if len(row) >= 2 and row[0].strip():
                hostnames[row[0].strip()] = row[1].strip()
    with _data_file(name, "nodes.csv") as path:
        ids, coords, _ = read_positions(path, missing="drop")
        with open(path, encoding="utf-8", newline="") as fh:
            for record in csv.DictReader(fh):
                if record.get("hostname"):
                    hostnames.setdefault(record["eui64"], record["hostname"])
    placed = {
        str(e): (float(x), float(y), float(z))
        for e, (x, y, z) in zip(ids, coords.tolist(), strict=True)
    }
    return hostnames, placed


def _m3_site(
    name: str,
    eui_file: str,
    title: str,
    *,
    threshold: float,
    min_rssi: float | None,
    prob_column: str,
    missing_positions: str,
    keep_unreachable: bool,
) -> nx.DiGraph:
    if missing_positions not in ("drop", "keep"):
        raise TopologyError(
            f"topology.missing_positions must be 'drop' or 'keep', got {missing_positions!r}",
            key="topology.missing_positions",
        )
    if min_rssi is not None and (
        isinstance(min_rssi, bool) or not isinstance(min_rssi, int | float)
    ):
        raise TopologyError(
            f"topology.min_rssi must be a number (dBm), got {min_rssi!r}", key="topology.min_rssi"
        )
    eui_hostnames, placed = _read_m3_nodes(name, eui_file)
    hostnames: dict[Hashable, Hashable] = {}  # keyed by graph node
    hostnames.update(eui_hostnames)
    with _data_file(name, "pdr_links.csv") as links:
        g = read_link_table(links, threshold=threshold, prob_column=prob_column, clip=True)
    reasons: dict[Hashable, str] = {}
    for node in list(g.nodes):
        if node in placed:
            x, y, z = placed[node]
            g.nodes[node].update(pos=(x, y), z=z)
        elif missing_positions == "drop":
            g.remove_node(node)
            reasons[node] = "no coordinates"
    if min_rssi is not None:
        weak = [(u, v) for u, v, d in g.edges(data=True) if d.get("rssi_mean_dbm", 0.0) < min_rssi]
        g.remove_edges_from(weak)
    for _u, _v, data in g.edges(data=True):
        for key in [k for k in data if k.startswith("pdr_")]:
            del data[key]
    mapping = {node: hostnames.get(node, node) for node in g.nodes}
    for node in g.nodes:
        g.nodes[node]["eui64"] = node
    g = nx.relabel_nodes(g, mapping, copy=True)
    reasons = {hostnames.get(k, k): v for k, v in reasons.items()}
    extra = "" if min_rssi is None else f", RSSI >= {min_rssi:g} dBm"
    g.graph["name"] = f"{title} (PDR >= {threshold:g}{extra})"
    return _finish(g, name, reasons, keep_unreachable=keep_unreachable)


def _check_channel(channel: int | None) -> str:
    if channel is None:
        return "pdr_mean"
    if isinstance(channel, bool) or not isinstance(channel, int) or not 11 <= channel <= 26:
        raise TopologyError(
            f"topology.channel must be an integer 11..26, got {channel!r}", key="topology.channel"
        )
    return f"pdr_ch{channel}"


def iotlab_strasbourg(
    *,
    threshold: float = DEFAULT_THRESHOLD,
    min_rssi: float | None = None,
    channel: int | None = None,
    missing_positions: str = "drop",
    keep_unreachable: bool = False,
) -> nx.DiGraph:
    """FIT IoT-LAB Strasbourg: 64 M3 nodes with measured per-link PDR (Mercator).

    One dense room (16 m x 8 m): every pair hears each other with PDR >= 0.7, so the
    graph is nearly complete — realistic per-link loss, but single-hop. Use
    ``min_rssi`` or a per-channel PDR (``channel``) with a higher ``threshold`` to thin
    it. PDR values above 1 (duplicate receptions) are clipped to 1. Node ids are the
    IoT-LAB hostnames (``"m3-64"``), EUI-64 in node attribute ``eui64``.

    Parameters
    ----------
    threshold
        Minimum PDR of a kept link (default 0.1).
    min_rssi
        Also drop links whose mean RSSI (dBm) is below this.
    channel
        Use the PDR of one IEEE 802.15.4 channel (11..26) instead of the 16-channel mean.
    missing_positions
        ``"drop"`` (default): drop the 2 nodes without coordinates, so every node has a
        ``pos``; ``"keep"``: keep them without ``pos``.
    keep_unreachable
        Keep nodes outside the largest strongly connected component.

    Returns
    -------
    networkx.DiGraph
        Edge attributes ``p_loss = 1 - PDR``, ``rssi_mean_dbm``, ``channels_heard``.
    """
    return _m3_site(
        "iotlab_strasbourg",
        "strasbourg_eui64.csv",
        "FIT IoT-LAB Strasbourg, M3 nodes",
        threshold=threshold,
        min_rssi=min_rssi,
        prob_column=_check_channel(channel),
        missing_positions=missing_positions,
        keep_unreachable=keep_unreachable,
    )


def iotlab_lille(
    *,
    threshold: float = DEFAULT_THRESHOLD,
    min_rssi: float | None = None,
    missing_positions: str = "drop",
    keep_unreachable: bool = False,
) -> nx.DiGraph:
    """FIT IoT-LAB Lille: 224 M3 nodes with measured per-link PDR (Mercator).

    One dense 16 m x 16 m room: PDR is 0.89-1 on every pair, so the graph is nearly
    complete (about 49,000 directed edges). PDR above 1 is clipped to 1. The 3 nodes
    without coordinates (and without a hostname; their id is the EUI-64) are dropped by
    default. Node ids are hostnames (``"m3-227"``).

    Parameters
    ----------
    threshold
        Minimum PDR of a kept link (default 0.1).
    min_rssi
        Also drop links whose mean RSSI (dBm) is below this (RSSI ranges -74..-26 dBm).
    missing_positions
        ``"drop"`` (default) or ``"keep"`` the nodes without coordinates.
    keep_unreachable
        Keep nodes outside the largest strongly connected component.

    Returns
    -------
    networkx.DiGraph
    """
    return _m3_site(
        "iotlab_lille",
        "lille_eui64.csv",
        "FIT IoT-LAB Lille, M3 nodes",
        threshold=threshold,
        min_rssi=min_rssi,
        prob_column="pdr_mean",
        missing_positions=missing_positions,
        keep_unreachable=keep_unreachable,
    )


def _positions_site(name: str, r: float | None, use_z: bool, title: str) -> nx.Graph:
    if r is None:
        r = POSITION_RANGES[name]
    if isinstance(r, bool) or not isinstance(r, int | float) or not r > 0:
        raise TopologyError(
            f"topology.r must be a positive number (metres), got {r!r}", key="topology.r"
        )
    with _data_file(name, _POSITION_FILES[name]) as path:
        ids, coords, _ = read_positions(path)
    g = geometric_with_ids(ids, coords, float(r), use_z=use_z)
    g.graph["name"] = f"{title} (range {r:g} m)"
    return _finish(g, name, {}, keep_unreachable=True)


def iotlab_grenoble(*, r: float | None = None, use_z: bool = False) -> nx.Graph:
    """FIT IoT-LAB Grenoble: positions of 250 WSN430 nodes, geometric graph.

    Parameters
    ----------
    r
        Range in metres (default 1.5: connected, diameter 23 hops, mean degree 8.3).
    use_z
        Measure distances in 3-D (``pos`` stays 2-D).

    Returns
    -------
    networkx.Graph
        Node ids are the ``mac`` strings; ``G.graph["range"] = r``.
    """
    return _positions_site("iotlab_grenoble", r, use_z, "FIT IoT-LAB Grenoble, WSN430 nodes")


def iotlab_rennes(*, r: float | None = None, use_z: bool = False) -> nx.Graph:
    """FIT IoT-LAB Rennes: positions of 222 WSN430 nodes, geometric graph.

    Parameters
    ----------
    r
        Range in metres (default 2.0: connected, diameter 13, mean degree 17; at 1.5 m
        the two rooms are separate components).
    use_z
        Measure distances in 3-D (``pos`` stays 2-D).

    Returns
    -------
    networkx.Graph
    """
    return _positions_site("iotlab_rennes", r, use_z, "FIT IoT-LAB Rennes, WSN430 nodes")


def iotlab_strasbourg_positions(*, r: float | None = None, use_z: bool = False) -> nx.Graph:
    """FIT IoT-LAB Strasbourg: positions of 240 WSN430 nodes, geometric graph.

    Nodes are stacked in threes at the same (x, y) (z = 0.5, 1.5, 2.5 m), so in the
    plane 160 nodes share their position with another: they are always neighbours,
    and the bearing between them is undefined. These are not the M3 nodes of
    :func:`iotlab_strasbourg`.

    Parameters
    ----------
    r
        Range in metres (default 1.5: connected, diameter 9, mean degree 22).
    use_z
        Measure distances in 3-D (``pos`` stays 2-D).

    Returns
    -------
    networkx.Graph
    """
    return _positions_site(
        "iotlab_strasbourg_positions", r, use_z, "FIT IoT-LAB Strasbourg, WSN430 nodes"
    )


def iotlab_euratech(*, r: float | None = None, use_z: bool = False) -> nx.Graph:
    """FIT IoT-LAB Euratech (Lille): positions of 221 WSN430 nodes, geometric graph.

    A dense 4.8 m x 3.4 m layout with nodes stacked along z (0 to 3 m): 177 nodes share
    their (x, y) with another.

    Parameters
    ----------
    r
        Range in metres (default 0.75: connected, diameter 12, mean degree 48).
    use_z
        Measure distances in 3-D (``pos`` stays 2-D).

    Returns
    -------
    networkx.Graph
    """
    return _positions_site("iotlab_euratech", r, use_z, "FIT IoT-LAB Euratech, WSN430 nodes")


#: Shipped deployments: name -> loader (all keyword arguments optional).
DATASETS: Mapping[str, Callable[..., nx.Graph]] = {
    "intel_lab": intel_lab,
    "iotlab_strasbourg": iotlab_strasbourg,
    "iotlab_lille": iotlab_lille,
    "iotlab_grenoble": iotlab_grenoble,
    "iotlab_rennes": iotlab_rennes,
    "iotlab_strasbourg_positions": iotlab_strasbourg_positions,
    "iotlab_euratech": iotlab_euratech,
}


def load_dataset(name: str, **params: object) -> nx.Graph:
    """Load a shipped deployment by name.

    Parameters
    ----------
    name
        A key of :data:`DATASETS`.
    **params
        Keyword arguments of that dataset's loader.

    Returns
    -------
    networkx.Graph or networkx.DiGraph

    Raises
    ------
    TopologyError
        Unknown name (with a suggestion) or bad parameters.
    """
    _check_name(name)
    return DATASETS[name](**params)
