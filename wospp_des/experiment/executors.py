"""Where the runs of a sweep are done: in this process, a process pool, or Dask.

Each executor takes the runs still to do in groups (:mod:`wospp_des.experiment.batches`;
a group is one task, :func:`~wospp_des.experiment.one_run.run_group`) and yields their
:class:`~wospp_des.experiment.one_run.RunOutput` one run at a time as the groups finish,
with a bounded number of groups in flight, so that the driver
(:func:`wospp_des.experiment.runner.run_experiment`) stores each output as soon as it
arrives and never holds more than a few groups' results.
In-process runs are followed by bounded garbage collections (:class:`_Collector`); pool
workers write their runs' metrics and trace parts themselves, and a pool whose worker
died is replaced (see :func:`_pooled`); Dask runs on a local or a remote cluster.
"""

from __future__ import annotations

import concurrent.futures as cf
import gc
import itertools
import multiprocessing
import os
import pickle
import signal
import tempfile
import time
from collections import deque
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import pandas as pd

from wospp_des.errors import ConfigError
from wospp_des.experiment.one_run import RunOutput, run_group, run_row
from wospp_des.experiment.parts import TMP_PREFIX, frame_table, stage_part
from wospp_des.experiment.spec import RunSpec
from wospp_des.experiment.watchdog import Heartbeats, Kill, limited, start_worker, task_running

__all__ = ["GC_SHARE", "POLL_EVERY", "Group", "run_dask", "run_local", "run_timeout"]


#: A group of runs done as one task.
Group = tuple[RunSpec, ...]

#: Largest pickled result a pool task sends through the pool's result pipe (a pipe's
#: buffer holds 64 KiB on Linux); a larger one goes through a staged file.
PIPE_BYTES = 32 * 1024
#: Seconds the driver of a pool waits for a result before it looks at the heartbeats.
POLL_EVERY = 0.25


def _staged_group(
    specs: Group, folders: Mapping[str, str], number: int = 0
) -> list[RunOutput] | str:
    """Pool task: do a group of runs, write their metrics and trace parts, return the rows.

    The parts are staged under hidden names in the table folders (``folders``: table ->
    folder) and the driver moves them into place; only the ``runs`` rows and two paths
    per run travel back through the pool's result pipe. Should those outputs pickle to
    more than :data:`PIPE_BYTES` (a large group of wide rows), they are staged as a file
    too and only its path travels (see :func:`_pooled` for why; :func:`_received`).
    """
    with task_running(number):
        outputs = [_staged(out, folders) for out in run_group(specs, folders.get("traces"))]
    data = pickle.dumps(outputs, protocol=pickle.HIGHEST_PROTOCOL)
    if len(data) <= PIPE_BYTES:
        return outputs
    suffix = f"-rows-{specs[0].run_id}.pickle"
    fd, path = tempfile.mkstemp(dir=folders["metrics"], prefix=TMP_PREFIX, suffix=suffix)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
    except BaseException:
        Path(path).unlink(missing_ok=True)
        raise
    return path


def _received(result: list[RunOutput] | str) -> list[RunOutput]:
    """The outputs a pool task returned: as they came, or read from their staged file."""
    if isinstance(result, list):
        return result
    staged = Path(result)
    try:
        outputs: list[RunOutput] = pickle.loads(staged.read_bytes())
    finally:
        staged.unlink(missing_ok=True)
    return outputs


def _staged(out: RunOutput, folders: Mapping[str, str]) -> RunOutput:
    """``out`` with its metrics and trace frames written as staged parts, their paths."""
    metrics = None
    trace = out.trace if isinstance(out.trace, str) else None  # streamed, staged already
    if isinstance(out.metrics, pd.DataFrame):
        metrics = stage_part(folders["metrics"], out.run_id, frame_table(out.metrics))
    if isinstance(out.trace, pd.DataFrame) and "traces" in folders:
        trace = stage_part(folders["traces"], out.run_id, frame_table(out.trace))
    return RunOutput(out.run_id, out.row, metrics, trace)


def _new_pool(workers: int) -> tuple[cf.ProcessPoolExecutor, Heartbeats]:
    """A pool of ``workers`` spawned processes that beat (:mod:`~wospp_des.experiment.watchdog`)."""
    context = multiprocessing.get_context("spawn")
    beats = Heartbeats(workers, context)
    pool = cf.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=context,
        initializer=start_worker,
        initargs=(os.getpid(), beats),
    )
    return pool, beats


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


def _kill_all(processes: Mapping[int, Any], wait: float) -> None:
    """Join ``processes`` for up to ``wait`` seconds in all, then SIGKILL those still alive.

    A stopped process ignores the SIGTERM a broken pool sends its workers and would
    block the pool's shutdown for ever.
    """
    deadline = time.monotonic() + wait
    for process in processes.values():
        process.join(max(0.0, deadline - time.monotonic()))
        if process.exitcode is None:
            process.kill()
            process.join(5.0)


def run_timeout(group: Group) -> float | None:
    """The wall-clock limit of a task: the sum of its runs' ``experiment.run_timeout``.

    None when a run of the group has none.
    """
    total = 0.0
    for spec in group:
        limit = spec.config["experiment"].get("run_timeout")
        if limit is None:
            return None
        total += float(limit)
    return total


def _timed_out(spec: RunSpec, limit: float, seconds: float) -> RunOutput:
    """The output of a run stopped at its wall-clock limit: status ``timeout``."""
    row = run_row(spec)
    row.update(
        status="timeout",
        error=f"stopped after {seconds:.3g} s: longer than experiment.run_timeout = {limit:g} s",
        wall_s=seconds,
    )
    return RunOutput(spec.run_id, row, None, None)


def _pooled(
    groups: Sequence[Group], workers: int, folders: Mapping[str, str], worker_timeout: float
) -> Iterator[RunOutput]:
    """Outputs of a process pool as they finish; survives workers that die or stop.

    A task is a group of runs (:func:`_staged_group`); at most ``2 * workers`` tasks are
    in flight. When a worker dies (killed, out of memory, a crash in native code) the
    pool breaks and every task in flight fails with
    :class:`~concurrent.futures.process.BrokenProcessPool`: the pool is replaced and the
    runs of those tasks are retried, each run alone in the pool, so that a second death
    is surely the run's own; a run whose worker died twice is recorded ``failed`` with
    the cause (``worker process died: signal 9``). The other runs go on.

    The driver waits for results a fraction of a second at a time and, in between, asks
    the workers' heartbeats (:mod:`~wospp_des.experiment.watchdog`) whom to kill: a
    worker silent for ``worker_timeout`` seconds (stopped, deadlocked, swapping) is
    killed and its task counts as a death, retried as above; a task that runs past its
    wall-clock limit (:func:`run_timeout`) has its worker killed too, and its run is
    recorded with status ``timeout`` and not retried (a group's runs are retried alone,
    each with its own limit). The tasks the pool broke under because of such a kill are
    not to blame: they are redone without counting a death.

    Workers write their metrics and trace parts themselves (:func:`_staged_group`) and
    send back only the ``runs`` rows. Large results pickled through the pool's shared
    result pipe could hang the driver: a worker killed in the middle of sending one
    leaves the pool's reader waiting forever for the rest of the message (and the
    pipe's write lock taken from every other worker). A task's rows, at most
    :data:`PIPE_BYTES` pickled (a larger group's rows go through a staged file), fit in
    the pipe's buffer and go in one write, so a worker is all but never killed in the
    middle of one; the pool then sees the dead worker and breaks instead of hanging.
    """
    todo = deque(groups)
    suspects: deque[Group] = deque()
    deaths: dict[str, int] = {}
    window = 2 * workers
    pool, beats = _new_pool(workers)
    pending: dict[cf.Future, tuple[Group, float, int]] = {}
    limits: dict[int, float] = {}
    blamed: dict[int, Kill] = {}  # task number -> why the watchdog killed its worker
    processes: dict[int, Any] = {}
    numbers = itertools.count(1)
    looked = time.monotonic()  # when the heartbeats were last looked at

    def submit(group: Group) -> None:
        # The pool may have broken since the last wait (a worker died while the caller
        # stored an output): the task then fails as the tasks in flight do, and is retried.
        number = next(numbers)
        limit = run_timeout(group)
        if limit is not None:
            limits[number] = limit
        try:
            fut = pool.submit(_staged_group, group, folders, number)
        except BrokenProcessPool as exc:
            fut = cf.Future()
            fut.set_exception(exc)
        pending[fut] = (group, time.perf_counter(), number)
        processes.update(getattr(pool, "_processes", None) or {})

    try:
        while todo or suspects or pending:
            if suspects:
                if not pending:
                    submit(suspects.popleft())
            else:
                while todo and len(pending) < window:
                    submit(todo.popleft())
            done, _ = cf.wait(pending, timeout=POLL_EVERY, return_when=cf.FIRST_COMPLETED)
            if time.monotonic() - looked >= POLL_EVERY:  # also while other tasks finish
                looked = time.monotonic()
                for overdue in beats.overdue(worker_timeout, limits):
                    if overdue.pid in {p.pid for p in processes.values()}:
                        blamed[overdue.task] = overdue
                        os.kill(overdue.pid, signal.SIGKILL)
            if not done:
                continue
            broken: list[tuple[Group, float, int]] = []
            for fut in done:
                entry = pending.pop(fut)
                limits.pop(entry[2], None)
                try:
                    outputs = _received(fut.result())
                except BrokenProcessPool:
                    broken.append(entry)
                    continue
                yield from outputs
            if not broken:
                continue
            cf.wait(pending)
            for fut, entry in list(pending.items()):
                try:
                    outputs = _received(fut.result())
                except BrokenProcessPool:
                    broken.append(entry)
                else:
                    yield from outputs
            pending.clear()
            _kill_all(processes, 0.0 if blamed else 5.0)
            pool.shutdown(wait=True, cancel_futures=True)
            cause = _death_cause(processes)
            processes.clear()
            pool, beats = _new_pool(workers)
            for group, started, number in broken:
                kill = blamed.get(number)
                if blamed and kill is None:  # the pool broke under it: not its fault
                    todo.appendleft(group)
                elif kill is not None and kill.reason == "timeout":
                    if len(group) == 1:
                        yield _timed_out(group[0], run_timeout(group) or 0.0, kill.seconds)
                    else:
                        suspects.extend((spec,) for spec in group)
                else:
                    why = cause
                    if kill is not None:
                        why = f"worker process stopped responding for {kill.seconds:.3g} s (killed)"
                    yield from _deaths(group, deaths, suspects, why, started)
            blamed.clear()
    finally:
        # closed early (the driver stopped): no waiting; else the workers exit on their own
        pool.shutdown(wait=False, cancel_futures=True)
        _kill_all(processes, 0.0 if pending else worker_timeout)


def _deaths(
    group: Group, deaths: dict[str, int], suspects: deque[Group], cause: str, started: float
) -> Iterator[RunOutput]:
    """Count a death for each run of ``group``: retry it alone once, then record it failed."""
    for spec in group:
        deaths[spec.run_id] = deaths.get(spec.run_id, 0) + 1
        if deaths[spec.run_id] < 2:
            suspects.append((spec,))
            continue
        row = run_row(spec)
        row.update(status="failed", error=cause, wall_s=time.perf_counter() - started)
        yield RunOutput(spec.run_id, row, None, None)


def run_local(
    groups: Sequence[Group],
    workers: int,
    folders: Mapping[str, str],
    worker_timeout: float = 60.0,
) -> Iterator[RunOutput]:
    """Outputs of the runs of ``groups`` done on this machine: in this process, or a pool.

    Each group is one task (:func:`~wospp_des.experiment.one_run.run_group`) for one of
    ``workers`` processes, or in this process for one worker -- unless a run has a
    wall-clock limit (``experiment.run_timeout``): only a pool's watchdog can stop a
    run, so such runs always go to a pool (of one worker, then). ``folders`` (table ->
    folder) is where pool workers stage their parts; a pool worker silent for
    ``worker_timeout`` seconds is killed and replaced (:func:`_pooled`).
    """
    if workers > 1 or any(run_timeout(g) is not None for g in groups):
        yield from _pooled(groups, workers, folders, worker_timeout)
        return
    collect = _Collector()
    try:
        for group in groups:
            yield from run_group(group, folders.get("traces"))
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


def _dask_group(group: Group) -> list[RunOutput]:
    """Dask task: a group of runs, kept to its wall-clock limit inside the task.

    The limit (:func:`run_timeout`) is kept by :func:`~wospp_des.experiment.watchdog.limited`
    (the driver cannot kill a Dask worker's process): a run past it gets status
    ``timeout``; a group past it is redone run by run, each with its own limit.
    """
    limit = run_timeout(group)
    if limit is None:
        return run_group(group)
    t0 = time.perf_counter()
    outputs = limited(lambda: run_group(group), limit)
    if outputs is not None:
        return outputs
    if len(group) == 1:
        return [_timed_out(group[0], limit, time.perf_counter() - t0)]
    return [out for spec in group for out in _dask_group((spec,))]


def run_dask(
    groups: Sequence[Group], workers: int, scheduler: str | None, worker_timeout: float = 60.0
) -> Iterator[RunOutput]:
    """Outputs of the runs of ``groups`` done on a Dask cluster: ``scheduler``'s, or a local one.

    Each group is one task (:func:`_dask_group`), kept to its runs' wall-clock limit
    inside the task: a run stuck in compiled code or a blocking call is stopped only
    once it returns (see :mod:`~wospp_des.experiment.watchdog`). A silent worker is the
    scheduler's to find (``distributed.scheduler.worker-ttl``): a local cluster gets
    ``worker_timeout`` seconds, a remote one keeps its own setting.
    """
    try:
        import distributed
    except ImportError:
        raise ConfigError(
            "--executor dask needs the 'distributed' package (pip install 'wospp-des[dask]')"
        ) from None
    cluster = None
    if scheduler is None:
        import dask

        with dask.config.set({"distributed.scheduler.worker-ttl": f"{worker_timeout}s"}):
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
        todo = iter(groups)
        queue = distributed.as_completed()

        def submit(group: Group) -> None:
            key = f"wospp-run-{group[0].run_id}"
            queue.add(client.submit(_dask_group, group, key=key, pure=False))

        for group in todo:
            submit(group)
            if queue.count() >= window:
                break
        for fut in queue:
            outputs = fut.result()
            fut.release()
            yield from outputs
            nxt = next(todo, None)
            if nxt is not None:
                submit(nxt)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
