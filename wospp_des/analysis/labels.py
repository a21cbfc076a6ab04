"""Names of result columns: which are bookkeeping, parameters or metrics, and their labels.

The result contract (design brief, section 5) fixes a few column names; everything else in
the ``runs`` table is either a parameter (a dotted path such as ``channel.p_loss``, plus
``primitive``) or a summary metric (snake_case, such as ``time_to_sync``). This module
classifies columns and turns names into axis labels with units. It holds no state.
"""

from __future__ import annotations

from collections.abc import Iterable

import pandas as pd

from wospp_des.experiment.columns import BOOKKEEPING_COLUMNS, IDENTIFIER_COLUMNS

__all__ = [
    "BOOKKEEPING_COLUMNS",
    "GROUND_TRUTH_COLUMNS",
    "axis_label",
    "is_identifier_column",
    "is_parameter_column",
    "summary_metric_columns",
]


#: Summary columns that are ground truth, not something a primitive estimates.
GROUND_TRUTH_COLUMNS: frozenset[str] = frozenset({"n_true"})

_LABELS: dict[str, str] = {
    "time": "time (steps)",
    "channel.p_loss": "signal loss probability p_loss",
    "channel.delay": "link delay (steps)",
    "topology.n": "swarm size N (agents)",
    "topology.radius": "swarm radius R_s (r)",
    "params.tp_max": "timer maximum tp_max (steps)",
    "params.t_ref": "refractory time t_ref (steps)",
    "params.t_activate": "active phase t_activate (steps)",
    "n_est": "N_est (agents)",
    "n_est_mean": "mean N_est over agents (agents)",
    "n_est_std": "std of N_est over agents (agents)",
    "n_true": "N (agents)",
    "n_est_deviation_pct": "deviation of N_est from N (%)",
    "candidates": "candidates left",
    "candidates_final": "candidates left at the horizon",
    "time_to_one_leader": "time to one leader (steps)",
    "leader_found": "share of runs ending with one leader",
    "dphi_max": "order parameter Δφ_max (rad)",
    "dphi_max_final": "Δφ_max at the horizon (rad)",
    "time_to_sync": "time to sync (steps)",
    "synced": "share of runs synchronised at the horizon",
    "reentries": "wave re-entries per run (count)",
    "waves_reentrant": "waves that re-entered per run (count)",
    "r_rms": "R_rms (r)",
    "wall_s": "wall time (s)",
    "energy_j_mean": "mean energy per agent (J)",
    "energy_j_max": "largest energy of an agent (J)",
    "energy_j_total": "energy of the swarm (J)",
}


def axis_label(name: str) -> str:
    """Return a human-readable axis label with units for a column or metric name.

    Parameters
    ----------
    name
        A column of ``runs`` (``channel.p_loss``, ``time_to_sync``) or a metric name of
        the long ``metrics`` table (``n_est``, ``dphi_max``).

    Returns
    -------
    str
        A known label (for instance ``"time to sync (steps)"``); for unknown names the
        name itself, with ``" (steps)"`` appended when it starts with ``time_to_``.
    """
    if name in _LABELS:
        return _LABELS[name]
    if name.startswith("time_to_"):
        return f"{name} (steps)"
    return name


def is_parameter_column(name: str) -> bool:
    """Tell whether a ``runs`` column holds a parameter (a dotted path or ``primitive``).

    Parameters
    ----------
    name
        Column name.

    Returns
    -------
    bool
        True for dotted paths such as ``params.t_ref`` and for ``primitive``.
    """
    return "." in name or name == "primitive"


def is_identifier_column(name: str) -> bool:
    """Tell whether a column holds a node id (``leader``, a layer's ``<label>_leader``).

    Node ids are labels, not quantities: no means or intervals of them are shown.
    """
    for identifier in IDENTIFIER_COLUMNS:
        if name == identifier:
            return True
        if name.endswith("_" + identifier) and "time_to_" not in name:
            return True
    return False


def summary_metric_columns(runs: pd.DataFrame, exclude: Iterable[str] = ()) -> list[str]:
    """List the numeric summary-metric columns of a ``runs`` table, in column order.

    A summary metric is a numeric (not boolean) column that is neither bookkeeping
    (:data:`BOOKKEEPING_COLUMNS`), a parameter (:func:`is_parameter_column`) nor a node
    id (:func:`is_identifier_column`).
    Columns whose values are all missing are left out.

    Parameters
    ----------
    runs
        The ``runs`` table.
    exclude
        Further column names to leave out.

    Returns
    -------
    list of str
        Column names such as ``["n_est_mean", "n_est_std", "n_true"]``.
    """
    excluded = set(exclude) | set(BOOKKEEPING_COLUMNS)
    columns = []
    for name in runs.columns:
        if name in excluded or is_parameter_column(str(name)) or is_identifier_column(str(name)):
            continue
        column = runs[name]
        if pd.api.types.is_bool_dtype(column) or not pd.api.types.is_numeric_dtype(column):
            continue
        if column.isna().all():
            continue
        columns.append(str(name))
    return columns
