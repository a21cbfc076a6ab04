"""Column names of the result tables (the result contract, DESIGN section 5).

One source of truth for the names the store writes and the command line and the
analysis read: the bookkeeping columns of ``runs``, the run facts every primitive
reports, and the columns of ``metrics`` and ``traces``. Plain tuples only, so that
importing this module loads nothing else (``wospp --help`` stays fast).
"""

from __future__ import annotations

__all__ = [
    "BOOKKEEPING_COLUMNS",
    "IDENTIFIER_COLUMNS",
    "METRICS_COLUMNS",
    "RUN_FACTS",
    "TRACES_COLUMNS",
]

#: Columns of ``runs`` that describe a run rather than a parameter or a result, in order.
BOOKKEEPING_COLUMNS = (
    "run_id",
    "replicate",
    "seed",
    "status",
    "error",
    "wall_s",
    "version",
    "config_hash",
)

#: Summary columns every primitive reports about the run itself (sizes and event counts).
RUN_FACTS = (
    "n_agents",
    "n_edges",
    "horizon",
    "initiations",
    "relays",
    "broadcasts",
    "pings_sent",
    "pings_lost",
    "reentries",
    "waves_reentrant",
)

#: Summary columns holding a node id (for interleaved layers, ``<label>_<name>``): labels,
#: not quantities, so no statistics of them are shown.
IDENTIFIER_COLUMNS = ("leader",)

#: Columns of ``metrics`` (long format).
METRICS_COLUMNS = ("run_id", "time", "metric", "value")

#: Columns of ``traces``: the run id, then the engine's trace schema
#: (:data:`wospp_des.engine.trace.TRACE_COLUMNS`, checked equal by the tests).
TRACES_COLUMNS = ("run_id", "time", "agent", "event", "sender", "wave_initiator", "wave_start")
