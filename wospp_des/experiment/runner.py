"""Run an experiment: one run as a pure function, many runs on local processes or Dask.

:func:`run_one` turns a :class:`~wospp_des.experiment.spec.RunSpec` into a :class:`RunOutput`
(the ``runs`` row, the metric series and the trace); it depends on nothing but its
argument, so results are identical bit for bit whatever executes it. An exception
inside the run becomes a ``failed`` row with the error text; it never stops a sweep.

:func:`run_experiment` skips the runs already in the results directory, hands the rest
to an executor -- in-process (one worker), a :class:`~concurrent.futures.ProcessPoolExecutor`
(spawned processes) or a Dask distributed cluster -- with a bounded number of runs in
flight, and writes each output as soon as it arrives, then drops it: the driver never
holds more than a few runs' results. Pool workers write their runs' metrics and trace
parts themselves and a pool whose worker died is replaced (see :func:`_pooled`).
"""

from __future__ import annotations

import concurrent.futures as cf
import gc
import hashlib
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from wospp_des.errors import ConfigError
from wospp_des.experiment.build import build_simulation
from wospp_des.experiment.spec import Experiment, RunSpec
from wospp_des.experiment.store import (
    BOOKKEEPING_TYPES,
    ResultStore,
    column_types,
    frame_table,
    stage_part,
)

__all__ = [
    "EXECUTORS",
    "RunOutput",
    "SweepReport",
    "default_workers",
    "input_files",
    "run_experiment",
    "run_one",
]

#: Executors :func:`run_experiment` knows.
EXECUTORS = ("local", "dask")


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
        path of the part it staged instead (see :func:`_staged_run`).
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
        Runs done now whose status is ``failed``.
    single
        The ``runs`` row when the experiment is a single run, else None.
    """

    out: Path
    total: int
    skipped: int = 0
    done: int = 0
    failed: int = 0
    single: dict[str, Any] | None = None
    failed_ids: list[str] = field(default_factory=list)


def _describe(exc: BaseException) -> str:
    """``Type: message (at file:line in function)`` for a run's error column."""
    text = f"{type(exc).__name__}: {exc}"
    frames = traceback.extract_tb(exc.__traceback__)
    if frames:
        last = frames[-1]
        text += f" (at {Path(last.filename).name}:{last.lineno} in {last.name})"
    return text


def _row(spec: RunSpec) -> dict[str, Any]:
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
    row = _row(spec)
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


#: Topology keys that name a file (as :func:`wospp_des.topology.build_topology` reads them).
INPUT_KEYS = ("path", "positions")


def input_files(experiment: Experiment) -> dict[str, str]:
    """The files ``experiment`` reads, as written in the config, and their sha256.

    They are part of a results directory's identity without being part of
    ``config_hash``: the manifest records them (``inputs``) and a resumed sweep refuses
    a directory whose inputs changed (:meth:`ResultStore.open`). Relative paths are
    resolved against the config's folder, as the topology builder does; a file that
    does not exist is left out (validation has already said so where it matters).
    """
    found: dict[str, str] = {}
    base = experiment.base_dir
    for point in experiment.points:
        topology = point.config.get("topology") or {}
        for key in INPUT_KEYS:
            value = topology.get(key)
            if not isinstance(value, str) or value in found:
                continue
            path = Path(value).expanduser()
            if not path.is_absolute() and base is not None:
                path = base / path
            if path.is_file():
                found[value] = hashlib.sha256(path.read_bytes()).hexdigest()
    return found


def default_workers() -> int:
    """Number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


# -- executors ---------------------------------------------------------------------------
def _staged_run(spec: RunSpec, folders: Mapping[str, str]) -> RunOutput:
    """Pool task: do one run, write its metrics and trace parts, return the small row.

    The parts are staged under hidden names in the table folders (``folders``: table ->
    folder) and the driver moves them into place; only the ``runs`` row and two paths
    travel back through the pool's result pipe.
    """
    out = run_one(spec)
    metrics = trace = None
    if out.metrics is not None:
        metrics = stage_part(folders["metrics"], spec.run_id, frame_table(out.metrics))
    if out.trace is not None and "traces" in folders:
        trace = stage_part(folders["traces"], spec.run_id, frame_table(out.trace))
    return RunOutput(out.run_id, out.row, metrics, trace)


def _exit_with_parent(parent: int) -> None:
    """Pool initializer: end this worker once the driver is gone (killed, not shut down).

    A killed driver never tells its pool to stop; without this its idle workers would
    linger. A daemon thread checks once a second whether the worker was re-parented.
    """

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="wospp-parent-watch", daemon=True).start()


def _new_pool(workers: int) -> cf.ProcessPoolExecutor:
    return cf.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_exit_with_parent,
        initargs=(os.getpid(),),
    )


def _death_cause(processes: Mapping[int, Any]) -> str:
    """How a broken pool's worker died, from the exit codes of its (joined) processes.

    The pool terminates its other workers (SIGTERM) once one has died, so the first exit
    code that is not SIGTERM's is the dead worker's.
    """
    codes = [p.exitcode for p in processes.values() if p.exitcode not in (None, 0)]
    codes.sort(key=lambda c: c == -signal.SIGTERM)
    if not codes:
        return "worker process died"
    code = codes[0]
    return f"worker process died: {f'signal {-code}' if code < 0 else f'exit status {code}'}"


def _pooled(
    specs: Sequence[RunSpec], workers: int, folders: Mapping[str, str]
) -> Iterator[RunOutput]:
    """Outputs of a process pool as they finish; survives workers that die.

    At most ``2 * workers`` runs are in flight. When a worker dies (killed, out of
    memory, a crash in native code) the pool breaks and every run in flight fails with
    :class:`~concurrent.futures.process.BrokenProcessPool`: the pool is replaced and
    those runs are retried, each alone in the pool, so that a second death is surely
    the run's own; a run whose worker died twice is recorded ``failed`` with the cause
    (``worker process died: signal 9``). The other runs go on.

    Workers write their metrics and trace parts themselves (:func:`_staged_run`) and
    send back only the ``runs`` row. Large results pickled through the pool's shared
    result pipe could hang the driver: a worker killed in the middle of sending one
    leaves the pool's reader waiting forever for the rest of the message (and the
    pipe's write lock taken from every other worker). A row of a few kilobytes fits in
    the pipe's buffer and goes in one write, so a worker is all but never killed in the
    middle of one; the pool then sees the dead worker and breaks instead of hanging.
    (A timeout on collecting results was the alternative; it cannot tell a long run
    from a stuck pool, and the stuck pool's reader thread would still block the exit.)
    """
    todo = deque(specs)
    suspects: deque[RunSpec] = deque()
    deaths: dict[str, int] = {}
    window = 2 * workers
    pool = _new_pool(workers)
    pending: dict[cf.Future, tuple[RunSpec, float]] = {}
    processes: dict[int, Any] = {}

    def submit(spec: RunSpec) -> None:
        pending[pool.submit(_staged_run, spec, folders)] = (spec, time.perf_counter())
        processes.update(getattr(pool, "_processes", None) or {})

    try:
        while todo or suspects or pending:
            if suspects:
                if not pending:
                    submit(suspects.popleft())
            else:
                while todo and len(pending) < window:
                    submit(todo.popleft())
            done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            broken: list[tuple[RunSpec, float]] = []
            for fut in done:
                entry = pending.pop(fut)
                try:
                    output = fut.result()
                except BrokenProcessPool:
                    broken.append(entry)
                    continue
                yield output
            if not broken:
                continue
            cf.wait(pending)
            for fut, entry in list(pending.items()):
                try:
                    output = fut.result()
                except BrokenProcessPool:
                    broken.append(entry)
                else:
                    yield output
            pending.clear()
            pool.shutdown(wait=True, cancel_futures=True)
            cause = _death_cause(processes)
            processes.clear()
            pool = _new_pool(workers)
            for spec, started in broken:
                deaths[spec.run_id] = deaths.get(spec.run_id, 0) + 1
                if deaths[spec.run_id] < 2:
                    suspects.append(spec)
                    continue
                row = _row(spec)
                row.update(status="failed", error=cause, wall_s=time.perf_counter() - started)
                yield RunOutput(spec.run_id, row, None, None)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _local(
    specs: Sequence[RunSpec], workers: int, folders: Mapping[str, str]
) -> Iterator[RunOutput]:
    if workers > 1:
        yield from _pooled(specs, workers, folders)
        return
    collect = _Collector()
    try:
        for spec in specs:
            yield run_one(spec)
            collect()
    finally:
        gc.collect()


#: Largest share of an in-process sweep's wall time spent in full garbage collections.
GC_SHARE = 0.1


class _Collector:
    """Full cyclic garbage collections between in-process runs, at a bounded cost.

    A finished simulation is a web of reference cycles (agents, their SimPy processes,
    the environment). The engine freezes the collector's objects for the duration of
    :meth:`Simulation.run`, and a simulation built before ``run`` is frozen with them;
    unfrozen afterwards, it lands in the oldest generation, which only a full
    collection reaches, and those are rare: the driver grew by some 20-60 KB per run.
    A full collection traverses every object of the process (about 0.2 s with pandas
    and the engine loaded, ten times a tiny run), so one is made after a run only once
    the time since the previous one is at least ``1 / GC_SHARE`` times what that one
    took: memory stays bounded (by the runs of a few seconds), the cost below
    ``GC_SHARE``. ``benchmarks/memory.py`` measures both.
    """

    def __init__(self) -> None:
        self.cost = 0.0
        self.last = time.perf_counter()

    def __call__(self) -> None:
        start = time.perf_counter()
        if (start - self.last) * GC_SHARE >= self.cost:
            gc.collect()
            self.last = time.perf_counter()
            self.cost = self.last - start


def _dask(specs: Sequence[RunSpec], workers: int, scheduler: str | None) -> Iterator[RunOutput]:
    try:
        import distributed
    except ImportError:
        raise ConfigError(
            "--executor dask needs the 'distributed' package (pip install 'wospp-des[dask]')"
        ) from None
    cluster = None
    if scheduler is None:
        cluster = distributed.LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = distributed.Client(cluster)
    else:
        try:
            client = distributed.Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    try:
        window = 2 * max(workers, sum(client.nthreads().values()) or 1)
        todo = iter(specs)
        queue = distributed.as_completed()

        def submit(spec: RunSpec) -> None:
            queue.add(client.submit(run_one, spec, key=f"wospp-run-{spec.run_id}", pure=False))

        for spec in todo:
            submit(spec)
            if queue.count() >= window:
                break
        for fut in queue:
            out = fut.result()
            fut.release()
            yield out
            nxt = next(todo, None)
            if nxt is not None:
                submit(nxt)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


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
        Redo runs stored with status ``failed``.
    progress
        Show a progress bar on standard error.
    on_output
        Called with each output after it is stored (for tests and tools).

    Returns
    -------
    SweepReport
        Counts of runs skipped, done and failed.

    Raises
    ------
    ConfigError
        Bad executor, workers or scheduler, or ``out`` holds another config's results.
    """
    if executor not in EXECUTORS:
        raise ConfigError(f"--executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if scheduler is not None and executor != "dask":
        raise ConfigError("--scheduler needs --executor dask")
    if workers is None:
        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"--workers must be an integer >= 1, got {workers!r}")
    first = [p.columns for p in experiment.points]
    types = column_types(first)
    ordered = {k: types[k] for k in experiment.sweep_keys if k in types}
    ordered.update({k: v for k, v in types.items() if k not in ordered})
    for key in BOOKKEEPING_TYPES:
        ordered.pop(key, None)
    manifest = experiment.manifest()
    inputs = input_files(experiment)
    if inputs:
        manifest["inputs"] = inputs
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
        )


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
) -> SweepReport:
    """The body of :func:`run_experiment`, with the results directory open and locked."""
    done_ids = store.completed(retry_failed=retry_failed)
    specs = [s for s in experiment.runs() if s.run_id not in done_ids]
    report = SweepReport(out=out, total=experiment.n_runs)
    report.skipped = report.total - len(specs)
    if specs:
        n = min(workers, len(specs))
        if executor == "dask":
            outputs = _dask(specs, n, scheduler)
        else:
            folders = {"metrics": str(store.metrics.folder)}
            if store.traces is not None:
                folders["traces"] = str(store.traces.folder)
            outputs = _local(specs, n, folders)
        bar = _progress(report.total, report.skipped, experiment.name, progress)
        try:
            for output in outputs:
                store.write(output.run_id, output.row, output.metrics, output.trace)
                report.done += 1
                if not output.ok:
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
    return report
