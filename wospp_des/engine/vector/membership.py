"""Faults and membership on the vector engine: the SimPy schedule's rule, on arrays.

:class:`VectorFaults` applies a :class:`~wospp_des.engine.faults.Faults` spec to a
built :class:`~wospp_des.engine.vector.simulation.VectorSimulation` (before ``run``),
as :class:`~wospp_des.engine.faults.FaultSchedule` does to a SimPy simulation: the
same choices (``Selector.choose``), the same keyed lifetimes
(:func:`~wospp_des.engine.faults.rate_steps`), the same order of events and draws, so
each agent fails and joins at the same instants on both engines. Membership changes
come first at their instant; a failed agent neither sends nor hears and its timer
stops; a joining agent starts afresh with the primitive's ``setup`` for it, so the
primitive runs its code blocks agent by agent (a vector form sets up every agent at
once). Event times must be whole numbers of steps; traces and energy accounting with
faults need the SimPy engine (refused at validation).
"""

from __future__ import annotations

import heapq
from typing import TYPE_CHECKING, Any

import pandas as pd

from wospp_des.engine.faults import JOIN_EVENT_BASE, Faults, FaultSchedule, Selector, rate_steps
from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    from wospp_des.engine.vector.simulation import VectorSimulation

__all__ = ["VectorFaults"]


class VectorFaults:
    """The faults of one vector simulation, scheduled; records what happened.

    Attributes
    ----------
    log
        Rows ``(time, agent, event, cause)``, as
        :attr:`~wospp_des.engine.faults.FaultSchedule.log`.
    """

    def __init__(self, vs: VectorSimulation, faults: Faults) -> None:
        if vs.has_run:
            raise RuntimeError("faults must be applied to a simulation before it runs")
        if vs.keeps_trace:
            raise ConfigError(
                "faults: a trace of a run with faults needs engine 'simpy'", key="faults"
            )
        vs.run_agent_by_agent()
        self.vs = vs
        self.faults = faults
        self.log: list[tuple[float, Any, str, str]] = []
        n = vs.n
        self._gen = [0] * n
        self._draws = [0] * n
        self._heap: list[tuple[int, int, Any]] = []
        self._seq = 0
        self._nodes = vs.graph.nodes
        tp_max = vs.params.tp_max
        if faults.absent is not None:
            for i in self._choose(faults.absent, list(range(n)), 0):
                self._change(i, False, "absent")
        self._alive0 = int(vs.alive.sum())
        for k, ev in enumerate(faults.fail_at):
            self._at(_steps(ev.time, tp_max), (ev.select, 1 + k, False, "fail_at"))
        for k, ev in enumerate(faults.join_at):
            self._at(_steps(ev.time, tp_max), (ev.select, JOIN_EVENT_BASE + k, True, "join_at"))
        for i in range(n):
            self._arm(i)
        vs.use_membership(self)

    def next_time(self) -> int | None:
        """The next instant with a membership change due, or ``None``."""
        return self._heap[0][0] if self._heap else None

    def apply(self, t: int) -> None:
        """The membership changes due at ``t``, in the order they were scheduled."""
        heap = self._heap
        while heap and heap[0][0] == t:
            _, _, what = heapq.heappop(heap)
            if isinstance(what[0], Selector):
                select, event, join, cause = what
                alive = self.vs.alive
                pool = [i for i in range(self.vs.n) if bool(alive[i]) != join]
                for i in self._choose(select, pool, event):
                    self._change(i, join, cause)
            else:
                i, gen, join, cause = what
                if self._gen[i] == gen:
                    self._change(i, join, cause)

    def _choose(self, select: Selector, pool: list[int], event: int) -> list[int]:
        return select.choose(pool, self.vs.labels, self._nodes, self.vs.keys.fault, event)

    def _at(self, t: int, what: Any) -> None:
        heapq.heappush(self._heap, (t, self._seq, what))
        self._seq += 1

    def _change(self, i: int, join: bool, cause: str) -> None:
        vs = self.vs
        if bool(vs.alive[i]) == join:
            return
        if join:
            vs.join_agent(i)
        else:
            vs.fail_agent(i)
        self.log.append((vs.now, vs.labels[i], "join" if join else "fail", cause))
        self._gen[i] += 1
        self._arm(i)

    def _arm(self, i: int) -> None:
        """Schedule agent ``i``'s next rate-driven change, if a rate applies."""
        alive = bool(self.vs.alive[i])
        rate = self.faults.fail_rate if alive else self.faults.join_rate
        if rate <= 0.0:
            return
        steps = rate_steps(rate, self.vs.keys.fault, alive, i, self._draws[i])
        self._draws[i] += 1
        join = not alive
        cause = "join_rate" if join else "fail_rate"
        self._at(int(self.vs.now) + int(steps), (i, self._gen[i], join, cause))

    def table(self) -> pd.DataFrame:
        """The log as a DataFrame ``time, agent, event, cause``."""
        return pd.DataFrame(self.log, columns=["time", "agent", "event", "cause"])

    def alive_table(self) -> pd.DataFrame:
        """Number of alive agents after each change: ``time, alive`` (from t = 0)."""
        return FaultSchedule.alive_rows(self._alive0, self.log)


def _steps(t: float | str, tp_max: int) -> int:
    """An event time in whole steps (refused otherwise: the vector engine's clock)."""
    steps = FaultSchedule.event_time(t, tp_max)
    if steps != int(steps):
        raise ConfigError(
            f"faults: event time {t!r} is {steps} steps, not a whole number; the vector "
            "engine needs whole steps (use engine 'simpy')",
            key="faults",
        )
    return int(steps)


def check_faults_supported(faults: Faults, tp_max: int, *, trace: bool, energy: bool) -> None:
    """Refuse, naming the field, faults the vector engine does not model: with a trace,
    with energy accounting, or an event time that is not a whole number of steps."""
    if trace:
        raise ConfigError(
            "faults: a trace of a run with faults (output.traces) needs engine 'simpy'; "
            "the vector engine does not model it",
            key="faults",
        )
    if energy:
        raise ConfigError(
            "faults: energy accounting of a run with faults ([energy]) needs engine "
            "'simpy'; the vector engine does not model it",
            key="faults",
        )
    for ev in (*faults.fail_at, *faults.join_at):
        _steps(ev.time, tp_max)
