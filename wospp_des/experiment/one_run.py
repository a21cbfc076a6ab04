"""One run as a pure function: a :class:`~wospp_des.experiment.spec.RunSpec` in, its results out.

:func:`run_one` turns a run spec into a :class:`RunOutput` (the ``runs`` row, the metric
series and the trace); it depends on nothing but its argument, so results are identical
bit for bit whatever executes it (:mod:`wospp_des.experiment.executors`). An exception
inside the run becomes a ``failed`` row with the error text; it never stops a sweep.

Given a folder for the trace, a run of the SimPy engine streams its trace there while it
goes (:class:`TraceWriter`, chunks of :data:`~wospp_des.engine.trace.CHUNK_ROWS` rows),
so that a trace of millions of events needs no more memory than a chunk; the output
then holds the path of the staged part instead of the frame.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from wospp_des.experiment.build import build_simulation
from wospp_des.experiment.parts import ENVIRONMENT_ERRNOS, FILE_MODE, TMP_PREFIX, frame_table
from wospp_des.experiment.spec import RunSpec

__all__ = ["RunOutput", "TraceWriter", "run_one", "run_row"]

_NODE_COLUMNS = ("agent", "sender", "wave_initiator")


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


class TraceWriter:
    """A trace sink writing a run's trace part in chunks (a :mod:`pyarrow.parquet` writer).

    Each chunk (a trace frame from the recorder, :meth:`Simulation.stream_trace`) gets
    the ``run_id`` column and the types :func:`~wospp_des.experiment.parts.frame_table`
    gives a whole trace, and goes out as a row group of a file staged under a hidden
    name in ``folder``: the part equals, as a table, the one the kept trace would make.

    Parameters
    ----------
    folder
        The ``traces`` folder (the driver moves the staged file into place).
    run_id
        The run's id.
    """

    def __init__(self, folder: str | Path, run_id: str) -> None:
        fd, path = tempfile.mkstemp(dir=folder, prefix=TMP_PREFIX, suffix=f"-part-{run_id}.parquet")
        os.fchmod(fd, FILE_MODE)
        self.path = path
        self.run_id = run_id
        self.rows = 0
        self.failed: BaseException | None = None
        self._handle = os.fdopen(fd, "wb")
        self._writer: pq.ParquetWriter | None = None

    def __call__(self, chunk: pd.DataFrame) -> None:
        """Write one chunk (consecutive trace rows, sorted by time)."""
        try:
            chunk = chunk.copy(deep=False)
            chunk.insert(0, "run_id", self.run_id)
            table = frame_table(chunk)
            if self._writer is None:
                self._writer = pq.ParquetWriter(self._handle, _node_types(table.schema))
            self._writer.write_table(table.cast(self._writer.schema))
            self.rows += len(chunk)
        except BaseException as exc:
            self.failed = exc
            raise

    def close(self) -> str:
        """Finish the file; returns its path (to move into place)."""
        if self._writer is not None:
            self._writer.close()
        self._handle.close()
        return self.path

    def discard(self) -> None:
        """Close and remove the staged file (the run failed)."""
        with contextlib.suppress(Exception):  # a failed writer may not close cleanly
            self.close()
        Path(self.path).unlink(missing_ok=True)


def _node_types(schema: pa.Schema) -> pa.Schema:
    """``schema`` with every node column of the type of ``agent`` (never missing)."""
    agent = schema.field("agent").type
    if pa.types.is_null(agent):
        return schema
    return pa.schema([pa.field(f.name, agent) if f.name in _NODE_COLUMNS else f for f in schema])


def run_one(spec: RunSpec, trace_folder: str | None = None) -> RunOutput:
    """Do one run: build its topology and simulation, run to the horizon, tabulate.

    Parameters
    ----------
    spec
        The run (from :meth:`Experiment.runs`).
    trace_folder
        Where to stream the run's trace (:class:`TraceWriter`), if it keeps one and
        its engine streams (SimPy); the output's ``trace`` is then the staged file's
        path. Otherwise the trace is kept in memory and returned as a frame.

    Returns
    -------
    RunOutput
        Status ``ok`` with the summary metrics, or ``failed`` with the error text if
        anything raised inside the run. ``wall_s`` is the run's wall time (topology
        included); everything else is a pure function of ``spec``.

    Raises
    ------
    OSError
        Writing the trace failed for want of space or access
        (:data:`~wospp_des.experiment.parts.ENVIRONMENT_ERRNOS`): the sweep cannot go on.
    """
    t0 = time.perf_counter()
    row = run_row(spec)
    base_dir = Path(spec.base_dir) if spec.base_dir is not None else None
    writer = None
    try:
        sim, horizon = build_simulation(spec.config, spec.seed, base_dir=base_dir)
        if trace_folder is not None and getattr(sim, "recorder", None) is not None:
            writer = TraceWriter(trace_folder, spec.run_id)
            sim.stream_trace(writer)
        result = sim.run(horizon)
        staged = writer.close() if writer is not None else None
    except Exception as exc:
        if writer is not None:
            writer.discard()
            failed = writer.failed
            if isinstance(failed, OSError) and failed.errno in ENVIRONMENT_ERRNOS:
                raise failed from None
        row.update(status="failed", error=_describe(exc), wall_s=time.perf_counter() - t0)
        return RunOutput(spec.run_id, row, None, None)
    for key, value in result.summary.items():
        row.setdefault(key, value)
    metrics = result.metrics.astype({"time": "float64", "value": "float64"})
    metrics.insert(0, "run_id", spec.run_id)
    trace: pd.DataFrame | str | None = staged
    if result.trace is not None:
        trace = result.trace.copy()
        trace.insert(0, "run_id", spec.run_id)
    row["wall_s"] = time.perf_counter() - t0
    return RunOutput(spec.run_id, row, metrics, trace)
