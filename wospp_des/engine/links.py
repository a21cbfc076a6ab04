"""The link table: what the channel applies to a ping on each directed edge.

Both engines read a graph's links through this module, so a link means the same on
both: its loss probability (an edge ``p_loss`` combined with the global
``channel.p_loss`` under ``channel.edge_loss``), its delay (an edge ``delay``, else the
global one) and, where the graph gives one, its received power (an edge ``rssi``, in
dBm). Values are listed sender by sender, each sender's links in the graph's adjacency
order (the order of ``graph.succ[v]``, or ``graph.adj[v]`` when undirected): the
order both engines deliver a broadcast in.

A per-edge delay that is a whole number is the integer it equals, whatever type the
file stored it as (GraphML and the other loaders store ``1.0``): :func:`whole_delay`.
So a graph read from a file gives the same times on both engines, and the vector
engine, which counts time in whole steps, runs it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import networkx as nx
import numpy as np

from wospp_des.engine.channel_spec import ChannelSpec
from wospp_des.errors import TopologyError

__all__ = [
    "LinkTable",
    "edge_values",
    "is_whole",
    "link_delays",
    "link_loss",
    "whole_delay",
]


def is_whole(value: Any) -> bool:
    """Whether ``value`` is a finite whole number (an int, or a float like ``1.0``)."""
    if isinstance(value, bool):
        return False
    if isinstance(value, int | np.integer):
        return True
    return bool(
        isinstance(value, float | np.floating) and math.isfinite(value) and value == int(value)
    )


def whole_delay(value: Any) -> Any:
    """A delay as the model uses it: a whole number becomes an ``int``, others stay.

    ``None`` (no edge delay: the global one applies) stays ``None``.
    """
    if value is None or isinstance(value, bool):
        return value
    return int(value) if is_whole(value) else value


def edge_values(graph: nx.Graph, nodes: list, adj: Any, attr: str, default: Any) -> Any:
    """Per-sender lists of an edge attribute, or ``None`` when no edge has it.

    ``p_loss`` rows are float arrays (a probability in [0, 1] each); ``rssi`` rows lists
    of numbers; other attributes lists of numbers >= 0; ``default`` where an edge lacks
    the attribute.

    Raises
    ------
    TopologyError
        An edge's value is out of range, naming the edge.
    """
    if not any(attr in d for _, _, d in graph.edges(data=True)):
        return None
    out = []
    for v in nodes:
        row = []
        for u, d in adj[v].items():
            val = d.get(attr, default)
            number = isinstance(val, int | float) and not isinstance(val, bool)
            if attr == "p_loss":
                ok, want = number and 0.0 <= val <= 1.0, "a probability in [0, 1]"
            elif attr == "rssi":
                ok, want = val is None or number, "a number (dBm)"
            else:
                ok, want = val is None or (number and val >= 0), "a number >= 0"
            if not ok:
                raise TopologyError(f"edge {v!r}->{u!r}: {attr} must be {want}, got {val!r}")
            row.append(val)
        out.append(np.array(row, dtype=float) if attr == "p_loss" else row)
    return out


def link_loss(graph: nx.Graph, nodes: list, adj: Any, spec: ChannelSpec) -> Any:
    """Per-sender loss arrays under ``spec.edge_loss``, or ``None`` for "global only"."""
    if spec.edge_loss == "ignore":
        return None
    if spec.edge_loss == "override":
        return edge_values(graph, nodes, adj, "p_loss", spec.p_loss)
    edge = edge_values(graph, nodes, adj, "p_loss", 0.0)
    if edge is None or spec.p_loss == 0.0:
        return edge
    keep = 1.0 - spec.p_loss
    return [1.0 - (1.0 - row) * keep for row in edge]


def link_delays(graph: nx.Graph, nodes: list, adj: Any) -> list[list[Any]] | None:
    """Per-sender edge delays (:func:`whole_delay` of each; ``None``: the global delay)."""
    rows = edge_values(graph, nodes, adj, "delay", None)
    if rows is None:
        return None
    return [[whole_delay(d) for d in row] for row in rows]


@dataclasses.dataclass(frozen=True)
class LinkTable:
    """The links of one graph, sender by sender in adjacency order.

    Attributes
    ----------
    p_loss
        Per-sender arrays of loss probabilities, or ``None`` when every link has the
        global ``channel.p_loss``.
    delay
        Per-sender lists of delays (``None`` entries: the global delay), or ``None``
        when no edge has a delay.
    rssi
        Per-sender lists of received powers in dBm (``None`` entries: not known), or
        ``None`` when no edge has one or the table was built without powers.
    """

    p_loss: list[np.ndarray] | None
    delay: list[list[Any]] | None
    rssi: list[list[Any]] | None

    @classmethod
    def of(
        cls,
        graph: nx.Graph,
        spec: ChannelSpec,
        nodes: list | None = None,
        *,
        with_power: bool = False,
    ) -> LinkTable:
        """The link table of ``graph`` under ``spec`` (agents in ``nodes`` order).

        Received powers are read (and checked) only ``with_power``: a model that uses
        them asks for them, and a graph's ``rssi`` is otherwise not the channel's.
        """
        nodes = list(graph.nodes) if nodes is None else nodes
        adj = graph.succ if graph.is_directed() else graph.adj
        return cls(
            p_loss=link_loss(graph, nodes, adj, spec),
            delay=link_delays(graph, nodes, adj),
            rssi=edge_values(graph, nodes, adj, "rssi", None) if with_power else None,
        )

    def flat_loss(self) -> np.ndarray | None:
        """Loss probabilities of all links in CSR order, or ``None`` (global only)."""
        if self.p_loss is None:
            return None
        return np.concatenate([np.asarray(r, dtype=float) for r in self.p_loss] + [[]])

    def flat_delay(self, default: Any) -> list[Any] | None:
        """Delays of all links in CSR order (``default`` where an edge has none)."""
        if self.delay is None:
            return None
        return [default if d is None else d for row in self.delay for d in row]
