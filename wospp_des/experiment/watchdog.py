"""Heartbeats of pool workers, and the watchdog that kills a silent or overrunning one.

A pool worker that is alive but stopped -- SIGSTOP, a deadlock, a swap storm -- neither
finishes its task nor dies, so its pool never breaks and a driver waiting for results
would wait forever. Each worker therefore beats: a thread of its own, started by the
pool's initializer (:func:`start_worker`), writes the time into the worker's slot of
shared memory (:class:`Heartbeats`) a few times a second, and each task writes its
number and start time there while it runs (:func:`task_running`). The driver
(:func:`wospp_des.experiment.executors.run_local`) waits for results with a timeout and
asks :meth:`Heartbeats.overdue` which workers to kill: one silent for longer than the
worker timeout (``wospp run --worker-timeout``), and one whose task has run longer than
its wall-clock limit (``experiment.run_timeout``). A kill (SIGKILL) breaks the pool as a
crash does, and the driver retries or records the runs of the killed task.

Why the run's wall-clock limit is a kill from outside and not a check inside the run:
a SimPy run could be stopped between two events, but a run of the vector engine spends
its time in compiled loops that hold the interpreter, a primitive's code may loop or
wait on a lock, and an exception raised into a run can be caught by the code it
interrupts. A kill works whatever the run is doing, and the process it leaves behind
-- half-built caches, a half-written part -- goes with it: its staged files are hidden
temporaries, removed when the results directory is next opened.

On a Dask cluster the driver has no hold on the workers' processes, so there the limit
is kept inside the task instead (:func:`limited`): a timer raises :class:`RunTimeout`
into the thread that runs it. That stops a run of the SimPy engine or a primitive's
Python loop between two bytecodes, but not a call into compiled code or a blocking
system call before it returns; and a silent Dask worker is the scheduler's business
(its own heartbeats, ``distributed.scheduler.worker-ttl``).

A thread beats, so a process whose interpreter is held for longer than the worker
timeout by one call into compiled code is taken for a stopped one; the timeout (60 s
by default) is far above the longest such call of the engine.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

T = TypeVar("T")

__all__ = ["Heartbeats", "Kill", "RunTimeout", "limited", "start_worker", "task_running"]

#: Longest time between two beats of a worker, in seconds.
BEAT_EVERY = 0.5


@dataclass(frozen=True)
class Kill:
    """A worker the watchdog found overdue.

    Attributes
    ----------
    pid
        The worker's process id.
    task
        Number of the task it runs (0 if idle).
    reason
        ``"silent"`` (no beat for the worker timeout) or ``"timeout"`` (its task ran
        past its limit).
    seconds
        How long it has been silent, or how long its task has run.
    """

    pid: int
    task: int
    reason: str
    seconds: float


class Heartbeats:
    """Shared memory of a pool's workers: per slot a pid, the last beat, the running task.

    Made by the driver and handed to every worker of one pool through the pool's
    initializer (:func:`start_worker`), which gives each worker its slot.

    Parameters
    ----------
    slots
        Most workers of the pool.
    context
        The pool's multiprocessing context.
    """

    def __init__(self, slots: int, context: Any) -> None:
        self.taken = context.Value("i", 0)
        self.pids = context.RawArray("q", slots)
        self.beats = context.RawArray("d", slots)
        self.tasks = context.RawArray("q", slots)
        self.started = context.RawArray("d", slots)

    def overdue(
        self, worker_timeout: float, limits: Mapping[int, float], now: float | None = None
    ) -> list[Kill]:
        """The workers to kill: silent for ``worker_timeout`` s, or over their task's limit.

        Parameters
        ----------
        worker_timeout
            Longest silence, in seconds.
        limits
            Task number -> its wall-clock limit in seconds (tasks without one absent).
        now
            The time (:func:`time.monotonic`; a clock common to all processes).
        """
        now = time.monotonic() if now is None else now
        found = []
        for slot in range(min(self.taken.value, len(self.pids))):
            pid = self.pids[slot]
            if not pid:
                continue
            silent = now - self.beats[slot]
            started = self.started[slot]
            task = self.tasks[slot]
            if started != self.started[slot]:  # a new task began while reading: next time
                continue
            if silent > worker_timeout:
                found.append(Kill(pid, task, "silent", silent))
            elif task and task in limits and now - started > limits[task]:
                found.append(Kill(pid, task, "timeout", now - started))
        return found


#: This worker's heartbeats and slot (set by :func:`start_worker`; None in the driver).
_SLOT: tuple[Heartbeats, int] | None = None


def start_worker(parent: int, beats: Heartbeats) -> None:
    """Pool initializer: take a slot and beat; end this worker once the driver is gone.

    A daemon thread writes the time into the slot every :data:`BEAT_EVERY` seconds, and
    ends the process once it was re-parented: a killed driver never tells its pool to
    stop, and its idle workers would linger.
    """
    global _SLOT
    with beats.taken.get_lock():
        slot = beats.taken.value
        beats.taken.value += 1
    if slot < len(beats.pids):
        beats.beats[slot] = time.monotonic()
        beats.pids[slot] = os.getpid()
        _SLOT = (beats, slot)

    def beat() -> None:
        while True:
            if _SLOT is not None:
                _SLOT[0].beats[_SLOT[1]] = time.monotonic()
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(BEAT_EVERY)

    threading.Thread(target=beat, name="wospp-heartbeat", daemon=True).start()


@contextlib.contextmanager
def task_running(number: int) -> Iterator[None]:
    """Mark task ``number`` as running in this worker's slot while the block runs.

    Outside a pool worker (no slot) it does nothing.
    """
    if _SLOT is None:
        yield
        return
    beats, slot = _SLOT
    beats.started[slot] = time.monotonic()
    beats.tasks[slot] = number
    try:
        yield
    finally:
        beats.tasks[slot] = 0


class RunTimeout(BaseException):
    """Raised into a task's thread when it passes its wall-clock limit (:func:`limited`).

    A :class:`BaseException`, so that the ``except Exception`` of a run, which turns its
    errors into ``failed`` rows, lets it through.
    """


def _raise_in(thread: int, exc: type[BaseException] | None) -> None:
    """Have ``thread`` raise ``exc`` at its next bytecode (None: forget a pending one)."""
    ctypes.pythonapi.PyThreadState_SetAsyncExc(
        ctypes.c_ulong(thread), ctypes.py_object(exc) if exc is not None else None
    )


def limited(work: Callable[[], T], seconds: float) -> T | None:
    """``work()``, or None if it ran longer than ``seconds`` (stopped by :class:`RunTimeout`).

    A timer thread raises :class:`RunTimeout` into this thread once the time is up; it
    takes effect at the next bytecode this thread runs (see the module's docstring).
    """
    thread = threading.get_ident()
    lock = threading.Lock()
    running = [True]

    def fire() -> None:
        with lock:
            if running[0]:
                _raise_in(thread, RunTimeout)

    timer = threading.Timer(seconds, fire)
    timer.daemon = True
    result: T | None = None
    try:
        timer.start()
        try:
            result = work()
        finally:
            with lock:
                running[0] = False
            timer.cancel()
    except RunTimeout:
        result = None
    _raise_in(thread, None)
    return result
