"""Importers: GraphML, GML, edge lists, node-position CSV and link-quality tables.

All readers return a graph following the package conventions (see
:mod:`wospp_des.topology`): node ids as in the file (strings that all look like
integers become ints), ``pos = (x, y)`` floats, edge ``p_loss``/``delay`` floats, and
``G.graph["name"]``. Reception probabilities (``prr``, ``pdr``, ``probability``,
``reception``) become ``p_loss = 1 - prr``. Problems raise
:class:`~wospp_des.errors.TopologyError` naming the file and the line, node or edge;
connectivity is left to the caller (see :func:`~wospp_des.topology.validate_graph`).

This module gathers the readers: graph files (GraphML, GML, edge lists) are read by
:mod:`wospp_des.topology.graph_files`, tables (node positions, link qualities) by
:mod:`wospp_des.topology.tables`; both share :mod:`wospp_des.topology.parsing`.
"""

from wospp_des.topology.graph_files import read_edgelist, read_gml, read_graphml
from wospp_des.topology.parsing import PRR_NAMES
from wospp_des.topology.tables import (
    DEFAULT_THRESHOLD,
    read_link_table,
    read_positions,
    read_positions_csv,
)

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
