"""Inspection helpers: summary statistics and a plot of a topology."""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import networkx as nx
import numpy as np
from scipy.sparse.csgraph import connected_components

from wospp_des.metrics import hop_diameter
from wospp_des.topology.validate import parse_pos

__all__ = ["EXACT_DIAMETER_MAX_NODES", "describe", "format_description", "plot_topology"]

#: Largest component size for which the diameter is computed exactly (all-pairs BFS);
#: above it, a double-sweep lower bound is reported (see
#: :func:`wospp_des.metrics.hop_diameter`).
EXACT_DIAMETER_MAX_NODES = 5000


def _stats(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    arr = np.asarray(values, dtype=float)
    return {
        "min": float(arr.min()),
        "mean": float(arr.mean()),
        "median": float(np.median(arr)),
        "max": float(arr.max()),
    }


def describe(g: nx.Graph) -> dict[str, Any]:
    """Summary statistics of a topology.

    Parameters
    ----------
    g
        The graph.

    Returns
    -------
    dict
        ``name``, ``nodes``, ``edges``, ``directed``, ``components`` (count; strongly
        connected for a DiGraph), ``component_sizes`` (largest first, at most 20),
        ``degree`` (min/mean/max; out-degree for a DiGraph), ``diameter`` of the largest
        component with ``diameter_exact`` (False for a double-sweep estimate above
        :data:`EXACT_DIAMETER_MAX_NODES` nodes), ``positions`` (nodes with a ``pos``),
        ``range``, ``p_loss`` (stats over edges that set it, or None),
        ``edges_with_p_loss``, ``delay`` (stats or None), ``dropped`` (if recorded).
    """
    n, m = g.number_of_nodes(), g.number_of_edges()
    directed = g.is_directed()
    sizes: list[int] = []
    diameter, exact = 0, True
    degrees = np.zeros(0)
    if n:
        adj = nx.to_scipy_sparse_array(g, nodelist=list(g.nodes), weight=None, format="csr")
        degrees = np.diff(adj.indptr)  # out-degree for a DiGraph
        count, labels = connected_components(adj, directed=directed, connection="strong")
        sizes_by_label = np.bincount(labels, minlength=count)
        first = np.full(count, n)
        np.minimum.at(first, labels, np.arange(n))
        order = sorted(range(count), key=lambda c: (-sizes_by_label[c], first[c]))
        sizes = [int(sizes_by_label[c]) for c in order]
        nodes = list(g.nodes)
        largest = g.subgraph([nodes[i] for i in np.flatnonzero(labels == order[0])])
        diameter = hop_diameter(largest, exact_up_to=EXACT_DIAMETER_MAX_NODES)
        exact = sizes[0] <= EXACT_DIAMETER_MAX_NODES
    losses = [float(d["p_loss"]) for _, _, d in g.edges(data=True) if "p_loss" in d]
    delays = [float(d["delay"]) for _, _, d in g.edges(data=True) if "delay" in d]
    info: dict[str, Any] = {
        "name": g.graph.get("name", ""),
        "nodes": n,
        "edges": m,
        "directed": directed,
        "components": len(sizes),
        "component_sizes": sizes[:20],
        "degree": {
            "min": int(degrees.min()) if n else 0,
            "mean": float(degrees.mean()) if n else 0.0,
            "max": int(degrees.max()) if n else 0,
        },
        "diameter": diameter,
        "diameter_exact": exact,
        "positions": sum(1 for _, p in g.nodes(data="pos") if p is not None),
        "range": g.graph.get("range"),
        "p_loss": _stats(losses),
        "edges_with_p_loss": len(losses),
        "delay": _stats(delays),
    }
    if g.graph.get("dropped"):
        info["dropped"] = list(g.graph["dropped"])
    return info


def format_description(info: Mapping[str, Any]) -> str:
    """Human-readable text of a :func:`describe` result.

    Parameters
    ----------
    info
        Output of :func:`describe`.

    Returns
    -------
    str
        Several lines, no trailing newline.
    """
    kind = "directed edges (pings along out-edges)" if info["directed"] else "undirected edges"
    sizes = ", ".join(map(str, info["component_sizes"]))
    if info["components"] > len(info["component_sizes"]):
        sizes += ", ..."
    what = "strongly connected components" if info["directed"] else "connected components"
    deg = info["degree"]
    deg_kind = "out-degree" if info["directed"] else "degree"
    approx = "" if info["diameter_exact"] else " (double-sweep estimate, lower bound)"
    lines = [
        f"name:        {info['name']}" if info.get("name") else None,
        f"nodes:       {info['nodes']}",
        f"edges:       {info['edges']} {kind}",
        f"components:  {info['components']} {what}" + (f" of sizes {sizes}" if sizes else ""),
        f"{deg_kind + ':':<12} min {deg['min']}, mean {deg['mean']:.2f}, max {deg['max']}",
        f"diameter:    {info['diameter']} hops{approx}"
        + (" (largest component)" if info["components"] > 1 else ""),
        f"positions:   {info['positions']} of {info['nodes']} nodes",
        f"range:       {info['range']:g}" if info.get("range") is not None else None,
    ]
    loss = info.get("p_loss")
    if loss:
        lines.append(
            f"p_loss:      {info['edges_with_p_loss']} edges, min {loss['min']:.3f}, "
            f"mean {loss['mean']:.3f}, median {loss['median']:.3f}, max {loss['max']:.3f}"
        )
    else:
        lines.append("p_loss:      none set per edge (channel default applies)")
    delay = info.get("delay")
    if delay:
        lines.append(
            f"delay:       min {delay['min']:g}, mean {delay['mean']:.3g}, max {delay['max']:g}"
        )
    if info.get("dropped"):
        dropped = info["dropped"]
        shown = ", ".join(map(repr, dropped[:10])) + (", ..." if len(dropped) > 10 else "")
        lines.append(f"dropped:     {len(dropped)} node(s): {shown}")
    return "\n".join(line for line in lines if line is not None)


def plot_topology(g: nx.Graph, path: str | os.PathLike[str], *, title: str | None = None) -> None:
    """Draw a topology to an image file (needs matplotlib, the ``plot`` extra).

    Nodes are drawn at their ``pos`` (a spring layout, seed 0, when some node has
    none); edges are shaded by reception probability ``1 - p_loss`` (grey when no edge
    sets ``p_loss``), with arrows on a DiGraph; there, one-way links (no reverse edge)
    are drawn as red arrows, so asymmetry shows at a glance.

    Parameters
    ----------
    g
        The graph.
    path
        Output file; the format follows the extension (``.png``, ``.pdf``, ``.svg``).
    title
        Figure title; defaults to ``G.graph["name"]``.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    nodes = list(g.nodes)
    pos = {v: parse_pos(g.nodes[v].get("pos")) for v in nodes}
    layout_note = ""
    if any(p is None for p in pos.values()):
        pos = {v: tuple(p) for v, p in nx.spring_layout(g, seed=0).items()}
        layout_note = " (spring layout: no positions)"
    index = {v: i for i, v in enumerate(nodes)}
    xy = np.array([pos[v] for v in nodes], dtype=float).reshape(-1, 2)
    edges = list(g.edges(data="p_loss"))
    src = np.array([index[u] for u, _, _ in edges], dtype=int)
    dst = np.array([index[v] for _, v, _ in edges], dtype=int)
    shaded = any(p is not None for _, _, p in edges)
    prr = np.array([1.0 - (p if p is not None else 0.0) for _, _, p in edges], dtype=float)

    fig = Figure(figsize=(7, 6), layout="constrained")
    ax = fig.subplots()
    cmap = "viridis"
    if len(edges):
        if g.is_directed():
            vec = (xy[dst] - xy[src]) * 0.92  # stop short of the head node
            style = {"angles": "xy", "scale_units": "xy", "scale": 1, "width": 0.002}
            x0, y0, du, dv = xy[src, 0], xy[src, 1], vec[:, 0], vec[:, 1]
            one = np.array([not g.has_edge(v, u) for u, v, _ in edges], dtype=bool)
            two = ~one
            if shaded:
                art = ax.quiver(
                    x0[two],
                    y0[two],
                    du[two],
                    dv[two],
                    prr[two],
                    cmap=cmap,
                    clim=(0, 1),
                    alpha=0.7,
                    **style,
                )
            else:
                art = ax.quiver(x0[two], y0[two], du[two], dv[two], color="0.6", alpha=0.7, **style)
            if one.any():
                ax.quiver(
                    x0[one],
                    y0[one],
                    du[one],
                    dv[one],
                    color="tab:red",
                    alpha=0.9,
                    label=f"one-way links ({int(one.sum())})",
                    **style,
                )
                ax.legend(loc="lower right", fontsize="small")
        else:
            segs = np.stack([xy[src], xy[dst]], axis=1)
            art = LineCollection(segs, linewidths=0.8, alpha=0.8)
            if shaded:
                art.set_array(prr)
                art.set_cmap(cmap)
                art.set_clim(0, 1)
            else:
                art.set_color("0.6")
            ax.add_collection(art)
        if shaded:
            fig.colorbar(art, ax=ax, label="reception probability 1 - p_loss")
    ax.scatter(xy[:, 0], xy[:, 1], s=12, c="black", zorder=3)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    kind = "directed" if g.is_directed() else "undirected"
    label = title if title is not None else str(g.graph.get("name", "topology"))
    ax.set_title(f"{label}\n{len(nodes)} nodes, {len(edges)} {kind} edges{layout_note}")
    units = g.graph.get("units")
    if units and not layout_note:
        ax.set_xlabel(f"x ({units})")
        ax.set_ylabel(f"y ({units})")
    fig.savefig(path, dpi=150)
