"""One run as a pure function: a :class:`~wospp_des.experiment.spec.RunSpec` in, its results out.

:func:`run_one` turns a run spec into a :class:`RunOutput` (the ``runs`` row, the metric
series and the trace); it depends on nothing but its argument, so results are identical
bit for bit whatever executes it (:mod:`wospp_des.experiment.executors`). An exception
inside the run becomes a ``failed`` row with the error text; it never stops a sweep.
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from wospp_des.experiment.build import build_simulation
from wospp_des.experiment.spec import RunSpec

__all__ = ["RunOutput", "run_one", "run_row"]


@dataclass
class RunOutput:
    """What one run gives back to the driver.

    Attributes
    ----------
    run_id
        The run's id.
    row
        Its ``runs`` row: bookkeeping, parameters and summary metrics.
    metrics
        ``run_id, time, metric, value`` (None for a failed run); from a pool worker, the
        path of the part it staged instead (see :mod:`~wospp_des.experiment.executors`).
    trace
        The trace with a leading ``run_id`` column (None if off or failed); from a pool
        worker, the path of the staged part.
    """

    run_id: str
    row: dict[str, Any]
    metrics: pd.DataFrame | str | None
    trace: pd.DataFrame | str | None

    @property
    def ok(self) -> bool:
        """True if the run finished without an exception."""
        return self.row["status"] == "ok"


def _describe(exc: BaseException) -> str:
    """``Type: message (at file:line in function)`` for a run's error column."""
    text = f"{type(exc).__name__}: {exc}"
    frames = traceback.extract_tb(exc.__traceback__)
    if frames:
        last = frames[-1]
        text += f" (at {Path(last.filename).name}:{last.lineno} in {last.name})"
    return text


def run_row(spec: RunSpec) -> dict[str, Any]:
    """The bookkeeping and parameter columns of a run's ``runs`` row (status ``ok``)."""
    from wospp_des.version import __version__

    return {
        "run_id": spec.run_id,
        "replicate": spec.replicate,
        "seed": spec.seed,
        "status": "ok",
        "error": None,
        "wall_s": 0.0,
        "version": __version__,
        "config_hash": spec.config_hash,
        **spec.columns,
    }


def run_one(spec: RunSpec) -> RunOutput:
    """Do one run: build its topology and simulation, run to the horizon, tabulate.

    Parameters
    ----------
    spec
        The run (from :meth:`Experiment.runs`).

    Returns
    -------
    RunOutput
        Status ``ok`` with the summary metrics, or ``failed`` with the error text if
        anything raised inside the run. ``wall_s`` is the run's wall time (topology
        included); everything else is a pure function of ``spec``.
    """
    t0 = time.perf_counter()
    row = run_row(spec)
    base_dir = Path(spec.base_dir) if spec.base_dir is not None else None
    try:
        sim, horizon = build_simulation(spec.config, spec.seed, base_dir=base_dir)
        result = sim.run(horizon)
    except Exception as exc:
        row.update(status="failed", error=_describe(exc), wall_s=time.perf_counter() - t0)
        return RunOutput(spec.run_id, row, None, None)
    for key, value in result.summary.items():
        row.setdefault(key, value)
    metrics = result.metrics.astype({"time": "float64", "value": "float64"})
    metrics.insert(0, "run_id", spec.run_id)
    trace = None
    if result.trace is not None:
        trace = result.trace.copy()
        trace.insert(0, "run_id", spec.run_id)
    row["wall_s"] = time.perf_counter() - t0
    return RunOutput(spec.run_id, row, metrics, trace)
