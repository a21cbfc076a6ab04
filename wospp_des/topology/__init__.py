"""Topologies: generators, importers and validation of the graphs agents live on.

Graph conventions used throughout the package:

* nodes keep the ids they were given (ints or strings);
* node attribute ``pos``: ``(x, y)`` floats, in units of the perception range ``r``
  for generated swarms and in the file's own units for imported deployments;
* edge attributes ``p_loss`` (probability that a ping on that link is lost, in [0, 1])
  and ``delay`` (steps, >= 0) override the channel's defaults per link;
* a :class:`networkx.DiGraph` carries pings along out-edges only;
* ``G.graph["range"]``: the perception range the graph was built with, if geometric.
"""

from wospp_des.topology.generators import random_disc

__all__ = ["random_disc"]
