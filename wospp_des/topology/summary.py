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

__all__ = [
    "EXACT_DIAMETER_MAX_NODES",
    "describe",
    "format_description",
    "format_reentry",
    "plot_topology",
    "position_unit",
    "reentry_bound",
]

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


def reentry_bound(
    g: nx.Graph, *, t_activate: float = 1.0, delay: float = 0.0
) -> dict[str, Any] | None:
    """The refractory length above which no lossless wave can re-enter (``docs/waves.md``).

    A wave from initiator ``s`` first reaches agent ``v`` after ``D(s, v)``, the
    shortest path with hop weight ``w(u, v) = t_activate + delay(u, v)``; ``v`` is deaf
    until ``t_activate + t_ref`` after that. The ping its in-neighbour ``u`` relays
    arrives ``sigma = D(s, u) + w(u, v) - D(s, v)`` after ``v``'s first arrival, so a
    single wave on a lossless channel re-enters if and only if
    ``t_activate + t_ref <= sigma_max``, the largest ``sigma`` over initiators and
    edges: re-entry is impossible if and only if ``t_ref > sigma_max - t_activate``.
    Loss, and other waves keeping agents busy, can make a wave arrive over longer
    paths than the shortest; this bound does not cover those. Whatever the loss and
    the other waves, an agent's activations for a wave before its first re-entry form
    a tree of simple paths, so a re-entering ping arrives at most ``sigma_any`` after
    the agent's own activation: the weight of a simple cycle (at most ``n_scc * w_max``
    for the largest strongly connected component) or the difference of two simple paths
    (at most ``(n - 1) * w_max - w_min``); ``t_ref > sigma_any - t_activate``
    rules re-entry out for any loss.

    Parameters
    ----------
    g
        The graph (a DiGraph's pings travel along out-edges).
    t_activate
        Active phase before the broadcast (steps, > 0).
    delay
        Link delay for edges without a ``delay`` attribute (steps, >= 0).

    Returns
    -------
    dict or None
        ``sigma_max``; ``bound`` (``sigma_max - t_activate``: re-entry is impossible iff
        ``t_ref > bound``); ``t_ref_min`` (the smallest safe integer ``t_ref``,
        ``floor(bound) + 1``); ``initiator`` and ``edge`` (node ids of a wave and link
        attaining ``sigma_max``); ``sigma_any``, ``bound_any`` and ``t_ref_min_any``,
        the same for any loss and any other waves; ``lossy`` (some edge sets a
        ``p_loss`` > 0). ``None`` for a graph without edges or with more than
        :data:`EXACT_DIAMETER_MAX_NODES` nodes (all-pairs shortest paths).
    """
    import math

    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import dijkstra

    nodes = list(g.nodes)
    n = len(nodes)
    if n == 0 or g.number_of_edges() == 0 or n > EXACT_DIAMETER_MAX_NODES:
        return None
    index = {v: i for i, v in enumerate(nodes)}
    src, dst, w = [], [], []
    for u, v, d in g.edges(data=True):
        dl = d.get("delay")
        wt = t_activate + (delay if dl is None else float(dl))
        src.append(index[u])
        dst.append(index[v])
        w.append(wt)
        if not g.is_directed():
            src.append(index[v])
            dst.append(index[u])
            w.append(wt)
    src_a, dst_a, w_a = np.asarray(src), np.asarray(dst), np.asarray(w, dtype=float)
    adj = csr_array((w_a, (src_a, dst_a)), shape=(n, n))  # weights > 0: no lost zeros
    best, arg = -math.inf, (0, 0)
    for start in range(0, n, 256):
        idx = np.arange(start, min(start + 256, n))
        dist = dijkstra(adj, directed=True, indices=idx)
        du, dv = dist[:, src_a], dist[:, dst_a]
        sig = np.where(np.isfinite(du), du + w_a - dv, -math.inf)
        k = np.unravel_index(int(np.argmax(sig)), sig.shape)
        if sig[k] > best:
            best, arg = float(sig[k]), (int(idx[k[0]]), int(k[1]))
    bound = best - t_activate
    s_i, e_i = arg
    count, labels = connected_components(adj, directed=True, connection="strong")
    n_scc = int(np.bincount(labels, minlength=count).max())
    w_max, w_min = float(w_a.max()), float(w_a.min())
    cycle = n_scc * w_max if n_scc > 1 else 0.0
    sigma_any = max(best, cycle, (n - 1) * w_max - w_min)
    bound_any = sigma_any - t_activate
    lossy = any(float(d.get("p_loss") or 0.0) > 0.0 for _, _, d in g.edges(data=True))
    return {
        "sigma_max": best,
        "bound": bound,
        "t_ref_min": math.floor(bound) + 1,
        "initiator": nodes[s_i],
        "edge": (nodes[int(src_a[e_i])], nodes[int(dst_a[e_i])]),
        "sigma_any": sigma_any,
        "bound_any": bound_any,
        "t_ref_min_any": math.floor(bound_any) + 1,
        "lossy": lossy,
        "t_activate": t_activate,
        "delay": delay,
    }


def format_reentry(info: Mapping[str, Any], t_ref: float | None) -> str:
    """Text lines on the re-entry bound of :func:`reentry_bound` and whether ``t_ref`` meets it."""
    b = info["bound"]
    u, v = info["edge"]
    lines = [
        f"re-entry:    a lone wave on lossless links cannot re-enter iff t_ref > {b:g} "
        f"(t_activate {info['t_activate']:g}, delay {info['delay']:g}; "
        f"smallest integer t_ref {info['t_ref_min']})",
        f"             worst case: the wave of {info['initiator']!r} returns to {v!r} "
        f"over {u!r} -> {v!r}, {info['sigma_max']:g} steps after its first arrival",
    ]
    lines.append(
        f"             with any loss and other waves: cannot re-enter if t_ref > "
        f"{info['bound_any']:g} (smallest integer t_ref {info['t_ref_min_any']})"
    )
    if t_ref is not None:
        if t_ref > info["bound_any"]:
            verdict = "holds for any loss: no wave can re-enter"
        elif t_ref > b:
            verdict = "holds on lossless links for a lone wave"
            if info.get("lossy"):
                verdict += "; this graph's links are lossy, so waves can still re-enter"
            else:
                verdict += "; waves that meet others or lose pings can still re-enter"
        else:
            verdict = "fails: a lone wave re-enters even without loss"
        lines.append(f"             t_ref {t_ref:g}: the bound {verdict} (see docs/waves.md)")
    return "\n".join(lines)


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


def position_unit(g: nx.Graph) -> str:
    """The unit of a topology's positions, for axis labels.

    ``G.graph["units"]`` where a deployment says it (``"m"``); a file read without one
    is in its own units; a generated swarm is in units of the perception range r.
    """
    units = g.graph.get("units")
    if units:
        return str(units)
    if g.graph.get("source"):
        return "the file's units"
    return "r, the perception range"


def plot_topology(g: nx.Graph, path: str | os.PathLike[str], *, title: str | None = None) -> Any:
    """Draw a topology to an image file (needs matplotlib, the ``plot`` extra).

    Nodes are drawn at their ``pos`` (a spring layout, seed 0, when some node has
    none); edges are shaded by reception probability ``1 - p_loss`` (grey when no edge
    sets ``p_loss``), with arrows on a DiGraph; there, one-way links (no reverse edge)
    are drawn as red arrows, so asymmetry shows at a glance. The axes are labelled with
    the positions' unit (:func:`position_unit`).

    Parameters
    ----------
    g
        The graph.
    path
        Output file; the format follows the extension (``.png``, ``.pdf``, ``.svg``).
    title
        Figure title; defaults to ``G.graph["name"]``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure saved, for inspection (its one-way links are the quiver labelled
        ``one-way links (k)``).
    """
    from matplotlib.collections import Collection, LineCollection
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
    art: Collection
    if len(edges):
        if g.is_directed():
            vec = (xy[dst] - xy[src]) * 0.92  # stop short of the head node
            style: dict[str, Any] = {
                "angles": "xy",
                "scale_units": "xy",
                "scale": 1,
                "width": 0.002,
            }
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
            # matplotlib's stub asks for a Sequence of segments; an (n, 2, 2) array is one
            art = LineCollection(segs, linewidths=0.8, alpha=0.8)  # type: ignore[arg-type]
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
    if not layout_note:
        unit = position_unit(g)
        ax.set_xlabel(f"x ({unit})")
        ax.set_ylabel(f"y ({unit})")
    fig.savefig(path, dpi=150)
    return fig
