"""Run an experiment: skip what is done, hand the rest to an executor, store each output.

:func:`run_experiment` skips the runs already in the results directory, hands the rest
to an executor -- in-process (one worker), a :class:`~concurrent.futures.ProcessPoolExecutor`
(spawned processes) or a Dask distributed cluster (:mod:`wospp_des.experiment.executors`)
-- and writes each output as soon as it arrives, then drops it: the driver never holds
more than a few runs' results. One run is :func:`run_one`
(:mod:`wospp_des.experiment.one_run`), a pure function of its spec; runs of the vector
engine that differ only in topology and seed are handed over in groups
(:func:`~wospp_des.experiment.batches.group_runs`), each done as one batch with the
same outputs.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa

from wospp_des.errors import ConfigError
from wospp_des.experiment.batches import group_runs, runs_alone
from wospp_des.experiment.executors import run_dask, run_local
from wospp_des.experiment.inputs import input_files, input_records, run_inputs
from wospp_des.experiment.one_run import RunOutput, run_one
from wospp_des.experiment.parts import BOOKKEEPING_TYPES, ENVIRONMENT_ERRNOS, column_types
from wospp_des.experiment.spec import Experiment
from wospp_des.experiment.store import ResultStore

__all__ = [
    "EXECUTORS",
    "WORKER_TIMEOUT",
    "RunOutput",
    "SweepReport",
    "default_workers",
    "input_files",
    "input_records",
    "run_experiment",
    "run_one",
]

#: Executors :func:`run_experiment` knows.
EXECUTORS = ("local", "dask")
#: Default seconds a pool worker may stay silent before it is killed (``--worker-timeout``).
WORKER_TIMEOUT = 60.0


@dataclass
class SweepReport:
    """What :func:`run_experiment` did.

    Attributes
    ----------
    out
        The results directory.
    total
        Runs in the experiment.
    skipped
        Runs already in the directory (not redone).
    done
        Runs done now.
    failed
        Runs done now whose status is not ``ok`` (``failed``, ``timeout``).
    single
        The ``runs`` row when the experiment is a single run, else None.
    failed_ids
        Ids of the runs done now that did not end ``ok``.
    runs
        Every ``runs`` row of the directory at the end, as the dataset reads it
        (:meth:`ResultStore.runs_table`: found when it was opened or written since), so
        that an overview needs no second read of the parts.
    """

    out: Path
    total: int
    skipped: int = 0
    done: int = 0
    failed: int = 0
    single: dict[str, Any] | None = None
    failed_ids: list[str] = field(default_factory=list)
    runs: pa.Table | None = None


def default_workers() -> int:
    """Number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _progress(total: int, initial: int, desc: str, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        desc=desc,
        unit="run",
        file=sys.stderr,
        disable=not enabled,
        dynamic_ncols=True,
    )


def run_experiment(
    experiment: Experiment,
    out: str | Path,
    *,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    force: bool = False,
    retry_failed: bool = False,
    progress: bool = True,
    on_output: Callable[[RunOutput], None] | None = None,
    batch: bool = True,
    worker_timeout: float = WORKER_TIMEOUT,
) -> SweepReport:
    """Run the runs of ``experiment`` that ``out`` does not hold yet; store each one.

    Parameters
    ----------
    experiment
        A validated experiment (:func:`wospp_des.experiment.validate.load_config`).
    out
        The results directory (see :mod:`wospp_des.experiment.store`).
    workers
        Parallel runs (default: all cores). 1 runs in this process.
    executor
        ``"local"`` (processes on this machine) or ``"dask"``.
    scheduler
        Address of a running Dask scheduler; without it ``"dask"`` starts a local
        cluster of ``workers`` single-threaded processes.
    force
        Replace results of another config in ``out`` (see :meth:`ResultStore.open`).
    retry_failed
        Redo runs stored with status ``failed`` or ``timeout``.
    progress
        Show a progress bar on standard error.
    on_output
        Called with each output after it is stored (for tests and tools).
    batch
        Do vector-engine runs that differ only in topology and seed in groups, each as
        one batch (:func:`~wospp_des.experiment.batches.group_runs`); the results are
        the same either way. False does every run alone (for tests and benchmarks).
    worker_timeout
        Seconds a pool worker may stay silent (stopped, deadlocked) before it is killed
        and its runs retried as a dead worker's
        (:mod:`~wospp_des.experiment.watchdog`); on a local Dask cluster, the
        scheduler's ``worker-ttl``.

    Returns
    -------
    SweepReport
        Counts of runs skipped, done and failed.

    Raises
    ------
    ConfigError
        Bad executor, workers, scheduler or worker timeout, or ``out`` holds another
        config's results.
    """
    if executor not in EXECUTORS:
        raise ConfigError(f"--executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if scheduler is not None and executor != "dask":
        raise ConfigError("--scheduler needs --executor dask")
    if workers is None:
        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"--workers must be an integer >= 1, got {workers!r}")
    if (
        isinstance(worker_timeout, bool)
        or not isinstance(worker_timeout, int | float)
        or not math.isfinite(worker_timeout)
        or worker_timeout < 1
    ):
        raise ConfigError(
            f"--worker-timeout must be a number of seconds >= 1, got {worker_timeout!r}"
        )
    types = column_types(p.columns for p in experiment.points)
    ordered = {k: types[k] for k in experiment.sweep_keys if k in types}
    ordered.update({k: v for k, v in types.items() if k not in ordered})
    for key in BOOKKEEPING_TYPES:
        ordered.pop(key, None)
    manifest = experiment.manifest()
    records = input_records(experiment)
    if records:
        manifest["inputs"] = {written: record["sha256"] for written, record in records.items()}
    store = ResultStore.open(
        out,
        manifest=manifest,
        config_text=experiment.text,
        run_types=ordered,
        traces=any(p.config["output"].get("traces", False) for p in experiment.points),
        force=force,
    )
    with store:
        return _sweep(
            experiment,
            store,
            Path(out),
            workers,
            executor,
            scheduler,
            retry_failed,
            progress,
            on_output,
            batch,
            float(worker_timeout),
            records,
        )


def _store(
    store: ResultStore, output: RunOutput, records: dict[str, dict[str, str]] | None = None
) -> bool:
    """Store one run; a failure of that run's own data records it as failed instead.

    A full disk, a read-only or vanished folder (:data:`ENVIRONMENT_ERRNOS`) stops the
    sweep: the error propagates and the runs stored so far stay readable (parts are
    written atomically). Any other write error (a part too large for the file system,
    a value Arrow cannot store) concerns that run alone: it is stored with status
    ``failed`` and the error, and the sweep goes on. Returns whether it was stored whole.
    The runs part records the run's input files (``records``: :func:`input_records`).
    """
    inputs = run_inputs(output.row, records) if records else None
    try:
        store.write(output.run_id, output.row, output.metrics, output.trace, inputs)
        return True
    except OSError as exc:
        if exc.errno in ENVIRONMENT_ERRNOS:
            raise
        error = f"cannot store its results: {type(exc).__name__}: {exc}"
    except (pa.ArrowException, ValueError, TypeError) as exc:
        error = f"cannot store its results: {type(exc).__name__}: {exc}"
    row = {**output.row, "status": "failed", "error": error[:1000]}
    store.write(output.run_id, row, None, None, inputs)
    return False


def _sweep(
    experiment: Experiment,
    store: ResultStore,
    out: Path,
    workers: int,
    executor: str,
    scheduler: str | None,
    retry_failed: bool,
    progress: bool,
    on_output: Callable[[RunOutput], None] | None,
    batch: bool,
    worker_timeout: float,
    records: dict[str, dict[str, str]],
) -> SweepReport:
    """The body of :func:`run_experiment`, with the results directory open and locked."""
    done_ids = store.completed(retry_failed=retry_failed)
    specs = [s for s in experiment.runs() if s.run_id not in done_ids]
    report = SweepReport(out=out, total=experiment.n_runs)
    report.skipped = report.total - len(specs)
    if specs:
        n = min(workers, len(specs))
        # a pool even for a single group: a run that kills its process kills a worker,
        # not the driver (one worker, in-process, is only for a single run or workers=1)
        groups = group_runs(specs, n) if batch else runs_alone(specs)
        if executor == "dask":
            outputs = run_dask(groups, n, scheduler, worker_timeout)
        else:
            folders = {"metrics": str(store.metrics.folder)}
            if store.traces is not None:
                folders["traces"] = str(store.traces.folder)
            outputs = run_local(groups, n, folders, worker_timeout)
        bar = _progress(report.total, report.skipped, experiment.name, progress)
        try:
            for output in outputs:
                ok = _store(store, output, records)
                report.done += 1
                if not (output.ok and ok):
                    report.failed += 1
                    report.failed_ids.append(output.run_id)
                    bar.set_postfix(failed=report.failed, refresh=False)
                if on_output is not None:
                    on_output(output)
                if experiment.n_runs == 1:
                    report.single = output.row
                del output
                bar.update(1)
        finally:
            bar.close()
            if hasattr(outputs, "close"):
                outputs.close()
    if experiment.n_runs == 1 and report.single is None:
        report.single = store.read_run(next(experiment.runs()).run_id)
    report.runs = store.runs_table()
    return report
