"""One run as a pure function: a :class:`~wospp_des.experiment.spec.RunSpec` in, its results out.

:func:`run_one` turns a run spec into a :class:`RunOutput` (the ``runs`` row, the metric
series and the trace); it depends on nothing but its argument, so results are identical
bit for bit whatever executes it (:mod:`wospp_des.experiment.executors`). An exception
inside the run becomes a ``failed`` row with the error text; it never stops a sweep.
:func:`run_group` does a group of runs (:mod:`wospp_des.experiment.batches`) as one
vector-engine batch and gives each run the output :func:`run_one` gives it.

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
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from wospp_des.engine.result import ReentryWarning, Result
from wospp_des.errors import ConfigError
from wospp_des.experiment.build import build_simulation
from wospp_des.experiment.parts import ENVIRONMENT_ERRNOS, FILE_MODE, TMP_PREFIX, frame_table
from wospp_des.experiment.physical import complete
from wospp_des.experiment.spec import RunSpec

__all__ = ["RunOutput", "TraceWriter", "run_group", "run_one", "run_row", "tabulate"]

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
    try:
        sim, horizon = _build(spec)
    except Exception as exc:
        return _failed(spec, exc, t0)
    return _run_built(spec, sim, horizon, trace_folder, t0)


@contextlib.contextmanager
def _quiet_reentries() -> Iterator[None]:
    """No :class:`ReentryWarning` per run: a sweep's ``reentries`` column says it, and
    ``wospp run`` and :func:`wospp_des.run_config` warn once for the whole sweep.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ReentryWarning)
        yield


def _build(spec: RunSpec, engine: str | None = None) -> tuple[Any, float]:
    """The run's simulation (built, not run) and its horizon (on ``engine``, if given)."""
    base_dir = Path(spec.base_dir) if spec.base_dir is not None else None
    config = spec.config
    if engine is not None:
        config = {**config, "experiment": {**config["experiment"], "engine": engine}}
    return build_simulation(config, spec.seed, base_dir=base_dir)


def _build_in_group(spec: RunSpec) -> tuple[Any, float]:
    """A run of a group: an ``"auto"`` run on the vector engine if it models the run
    (a batch is the vector engine's gain on small swarms), else as :func:`_build`."""
    if spec.config["experiment"].get("engine") == "auto":
        with contextlib.suppress(ConfigError):
            return _build(spec, engine="vector")
    return _build(spec)


def _failed(spec: RunSpec, exc: BaseException, t0: float) -> RunOutput:
    """The output of a run that raised ``exc``: a ``failed`` row with the error text."""
    row = run_row(spec)
    row.update(status="failed", error=_describe(exc), wall_s=time.perf_counter() - t0)
    return RunOutput(spec.run_id, row, None, None)


def _run_built(
    spec: RunSpec, sim: Any, horizon: float, trace_folder: str | None, t0: float
) -> RunOutput:
    """Run a built simulation alone to ``horizon`` and tabulate (the rest of :func:`run_one`)."""
    writer = None
    try:
        if trace_folder is not None and getattr(sim, "recorder", None) is not None:
            writer = TraceWriter(trace_folder, spec.run_id)
            sim.stream_trace(writer)
        with _quiet_reentries():
            result = complete(spec.config, sim, sim.run(horizon))
        staged = writer.close() if writer is not None else None
    except Exception as exc:
        if writer is not None:
            writer.discard()
            failed = writer.failed
            if isinstance(failed, OSError) and failed.errno in ENVIRONMENT_ERRNOS:
                raise failed from None
        return _failed(spec, exc, t0)
    return _with_engine(tabulate(spec, result, staged, time.perf_counter() - t0), sim)


def _with_engine(output: RunOutput, sim: Any) -> RunOutput:
    """The row records the engine the run used (``engine``: ``"simpy"`` or ``"vector"``)."""
    output.row["engine"] = getattr(sim, "engine", "simpy")
    return output


def tabulate(spec: RunSpec, result: Result, staged: str | None, wall_s: float) -> RunOutput:
    """The output of a finished run: its row with the summary, its metrics and trace.

    Parameters
    ----------
    spec
        The run.
    result
        What its simulation gave.
    staged
        The path of its streamed trace part, if it streamed one.
    wall_s
        The run's wall time, for its row.
    """
    row = run_row(spec)
    for key, value in result.summary.items():
        row.setdefault(key, value)
    metrics = result.metrics.astype({"time": "float64", "value": "float64"})
    metrics.insert(0, "run_id", spec.run_id)
    trace: pd.DataFrame | str | None = staged
    if result.trace is not None:
        trace = result.trace.copy()
        trace.insert(0, "run_id", spec.run_id)
    row["wall_s"] = wall_s
    return RunOutput(spec.run_id, row, metrics, trace)


def run_group(specs: Sequence[RunSpec], trace_folder: str | None = None) -> list[RunOutput]:
    """Do a group of runs (:func:`~wospp_des.experiment.batches.group_runs`) as one task.

    The runs are built one by one and run together as one vector-engine batch
    (:func:`~wospp_des.engine.vector.batch.run_batch`), whose results are, run for run,
    those of the runs done alone: each output is the one :func:`run_one` gives, bar
    ``wall_s``, which is the run's own build time plus its share of the batch. A run
    whose build raises gets its ``failed`` row (the same error text as alone) and the
    others go on; a group the engine refuses (``batch_problem``) is run one by one, and
    a batch that raises is redone run by run with :func:`run_one`, so that an error is
    recorded for the run that raises it, exactly as without grouping.

    Parameters
    ----------
    specs
        The runs of the group.
    trace_folder
        As for :func:`run_one` (a group whose runs keep traces is not batched).

    Returns
    -------
    list of RunOutput
        One output per run, in the order of ``specs``.
    """
    if len(specs) == 1:
        return [run_one(specs[0], trace_folder)]
    outputs: list[RunOutput | None] = [None] * len(specs)
    built: list[tuple[int, Any, float, float]] = []  # index, simulation, horizon, build time
    for i, spec in enumerate(specs):
        t0 = time.perf_counter()
        try:
            sim, horizon = _build_in_group(spec)
        except Exception as exc:
            outputs[i] = _failed(spec, exc, t0)
            continue
        built.append((i, sim, horizon, time.perf_counter() - t0))
    if _batchable(built):
        from wospp_des.engine.vector.batch import run_batch

        sims = [sim for _, sim, _, _ in built]
        try:
            with _quiet_reentries():
                results = run_batch(sims, [horizon for _, _, horizon, _ in built])
            if len(results) != len(sims):
                raise RuntimeError(f"{len(results)} results for {len(sims)} runs")
        except Exception:
            for i, *_ in built:
                outputs[i] = run_one(specs[i], trace_folder)
        else:
            for (i, sim, _, spent), result in zip(built, results, strict=True):
                output = tabulate(specs[i], result, None, spent + result.wall_s)
                outputs[i] = _with_engine(output, sim)
    else:
        for i, sim, horizon, spent in built:
            started = time.perf_counter() - spent
            outputs[i] = _run_built(specs[i], sim, horizon, trace_folder, started)
    return [out for out in outputs if out is not None]


def _batchable(built: Sequence[tuple[int, Any, float, float]]) -> bool:
    """Whether built runs (index, simulation, horizon, build time) can run as one batch.

    Two or more vector simulations without a recorder (each with its own horizon) that
    the engine accepts together (``batch_problem`` says no problem; should it raise, the runs are
    done one by one, as for any objection).
    """
    if len(built) < 2:
        return False
    sims = [sim for _, sim, _, _ in built]
    if any(getattr(s, "engine", None) != "vector" or getattr(s, "recorder", None) for s in sims):
        return False
    from wospp_des.engine.vector.batch import batch_problem

    try:
        return batch_problem(sims) is None
    except Exception:
        return False
