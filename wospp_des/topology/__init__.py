"""Topologies: generators, importers and validation of the graphs agents live on.

Graph conventions used throughout the package:

* nodes keep the ids they were given (ints or strings);
* node attribute ``pos``: ``(x, y)`` floats, in units of the perception range ``r``
  for generated swarms and in the file's own units for imported deployments;
* edge attributes ``p_loss`` (probability that a ping on that link is lost, in [0, 1])
  and ``delay`` (steps, >= 0), per link: ``delay`` overrides the channel's delay and
  ``p_loss`` combines with the channel's loss (``ChannelSpec.edge_loss``);
* a :class:`networkx.DiGraph` carries pings along out-edges only;
* ``G.graph["range"]``: the perception range the graph was built with, if geometric;
  ``G.graph["name"]``: a human-readable name; ``G.graph["dropped"]``: nodes a loader or
  :func:`validate_graph` removed, if any.

Entry points: :func:`build_topology` (from a config's ``[topology]`` table; the kinds
are the keys of :data:`KINDS`), :func:`load_dataset` (shipped deployments, see
:data:`DATASETS`), :func:`describe` / :func:`plot_topology` (inspection),
:func:`export_graphml` (write a topology so others can rerun it) and
:func:`log_normal_links` (log-normal shadowing links, ``link_model = "log_normal"``).
"""

from wospp_des.topology.datasets import DATASETS, load_dataset
from wospp_des.topology.export import export_graphml
from wospp_des.topology.generators import (
    geometric_graph,
    grid,
    line,
    random_disc,
    random_geometric,
    ring,
    two_clusters,
)
from wospp_des.topology.io import (
    DEFAULT_THRESHOLD,
    read_edgelist,
    read_gml,
    read_graphml,
    read_link_table,
    read_positions,
    read_positions_csv,
)
from wospp_des.topology.kinds import COMMON_KEYS, KINDS, build_topology, kind_parameters
from wospp_des.topology.link_models import LINK_MODELS, LogNormal, log_normal_links
from wospp_des.topology.summary import describe, format_description, plot_topology
from wospp_des.topology.validate import validate_graph

__all__ = [
    "COMMON_KEYS",
    "DATASETS",
    "DEFAULT_THRESHOLD",
    "KINDS",
    "LINK_MODELS",
    "LogNormal",
    "build_topology",
    "describe",
    "export_graphml",
    "format_description",
    "geometric_graph",
    "grid",
    "kind_parameters",
    "line",
    "load_dataset",
    "log_normal_links",
    "plot_topology",
    "random_disc",
    "random_geometric",
    "read_edgelist",
    "read_gml",
    "read_graphml",
    "read_link_table",
    "read_positions",
    "read_positions_csv",
    "ring",
    "two_clusters",
    "validate_graph",
]
