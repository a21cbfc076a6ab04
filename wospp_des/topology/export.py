"""Write a topology to GraphML so that others can rerun exactly it.

The file keeps what the engine reads: node positions as ``x`` and ``y`` (numbers, in
the topology's own unit), and per edge the reception probability ``prr`` or ``p_loss``
and ``delay``, each where the topology has it (a lossless unit-disc link stays without
``p_loss``, so the channel treats it exactly as before). Values are written as they
were read, none computed: a ``p_loss`` that is ``1 - prr`` is left to the reader to
compute again from ``prr`` (to the same bits), and delays that are all whole numbers
are written as integers. A DiGraph
stays directed, one-way links included. Other scalar node and edge attributes and the
scalar graph attributes (``range``, ``name``, ``link_model``, ...) are kept; attributes
that GraphML cannot hold (lists, tables) are left out. :func:`read_graphml` reads the
file back to the same graph.
"""

from __future__ import annotations

import os

import networkx as nx

from wospp_des.errors import TopologyError

__all__ = ["export_graphml"]

_SCALARS = (str, int, float, bool)
#: Graph attributes that describe where a graph was read from, not the graph.
_SKIP_GRAPH = ("source",)


def _scalars(data: dict) -> dict:
    return {k: v for k, v in data.items() if isinstance(v, _SCALARS)}


def export_graphml(g: nx.Graph, path: str | os.PathLike[str]) -> nx.Graph:
    """Write ``g`` to ``path`` as GraphML and return the graph that was written.

    Parameters
    ----------
    g
        A topology (:class:`networkx.Graph` or :class:`networkx.DiGraph`).
    path
        The output file.

    Returns
    -------
    networkx.Graph
        The written graph: ``pos`` replaced by ``x``/``y``, ``prr`` added next to
        every ``p_loss``, non-scalar attributes dropped.

    Raises
    ------
    TopologyError
        If a node position is not two numbers.
    """
    out = nx.DiGraph() if g.is_directed() else nx.Graph()
    out.graph.update({k: v for k, v in _scalars(g.graph).items() if k not in _SKIP_GRAPH})
    for node, data in g.nodes(data=True):
        attrs = _scalars({k: v for k, v in data.items() if k != "pos"})
        if "pos" in data:
            try:
                x, y = (float(c) for c in data["pos"][:2])
            except (TypeError, ValueError):
                raise TopologyError(
                    f"node {node!r}: pos must be two numbers, got {data['pos']!r}"
                ) from None
            attrs["x"], attrs["y"] = x, y
        out.add_node(node, **attrs)
    edges = [(u, v, _scalars(data)) for u, v, data in g.edges(data=True)]
    delays = [a["delay"] for _, _, a in edges if "delay" in a]
    whole = all(isinstance(d, int | float) and float(d).is_integer() for d in delays)
    for u, v, attrs in edges:
        if "p_loss" in attrs:
            attrs["p_loss"] = float(attrs["p_loss"])
            if "prr" in attrs and 1.0 - float(attrs["prr"]) == attrs["p_loss"]:
                # p_loss was computed from prr: the prr alone reads back to it exactly,
                # and the computed value would show its rounding (0.09399999999999997)
                del attrs["p_loss"]
        if "delay" in attrs and whole:
            attrs["delay"] = int(attrs["delay"])
        out.add_edge(u, v, **attrs)
    nx.write_graphml(out, path)
    return out
