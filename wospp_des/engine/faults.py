"""Faults and membership: agents that fail, agents that join, swarms that merge.

A :class:`Faults` spec says who leaves and who joins the swarm, and when. Applied to
a built :class:`~wospp_des.engine.simulation.Simulation` (before ``run``), it schedules
``agent.fail()`` and ``agent.join()`` on the kernel::

    sim = Simulation(graph, SizeEstimation, params=Params(tp_max=200), seed=3)
    faults = Faults.from_dict({"fail_at": {"time": "10 tp_max", "fraction": 0.5}})
    schedule = faults.apply(sim)
    result = sim.run("30 tp_max")
    schedule.alive_table()        # time, alive: the membership over time

A failed agent neither sends nor hears and its timer stops; a joining agent starts
afresh (the primitive's ``setup`` runs again). Membership changes at an instant happen
first, before refractory ends, pings are heard and timers fire (phase
:attr:`~wospp_des.engine.kernel.Phase.BEFORE`, ahead of the kernel's other phases): an
agent failing at T hears and sends nothing at T; an agent joining at T can hear pings
arriving at T.

Config form (a ``[faults]`` section; every key optional)::

    [faults]
    absent = {attr = "cluster", value = 1}   # outside the swarm at t = 0
    fail_at = [{time = 5000, fraction = 0.3}]  # a list of tables, or one table
    join_at = [{time = "10 tp_max", attr = "cluster", value = 1}]
    fail_rate = 1e-5      # per alive agent and step
    join_rate = 0.0       # per failed agent and step

Selectors (``absent`` and every ``fail_at`` / ``join_at`` entry) pick among the
eligible agents (alive ones for failures, failed or absent ones for joins):
``agents = [ids]`` and/or ``attr = "name", value = v`` (node attribute) narrow the
pool, then ``fraction = f`` (``round(f * pool)`` agents) or ``count = k`` picks a
random subset; without ``fraction`` or ``count`` the whole pool is taken. At least
one selector key is required. Times are steps or ``"<k> tp_max"``.

``fail_rate`` gives every alive agent a random lifetime (geometric: each step it
fails with that probability; at least one step), drawn again whenever it (re)joins;
``join_rate`` likewise brings failed and absent agents back.

Random choices are keyed draws (:mod:`wospp_des.engine.rng`, purpose ``"fault"``) of the
event and the agent index, so they do not depend on processing order: a run stays a
pure function of (config, seed).

A second swarm merging in: build both swarms in one graph (e.g. the ``two_clusters``
topology, node attribute ``cluster``), mark the second one ``absent`` and let it join
at time T with ``join_at = {time = T, attr = "cluster", value = 1}``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import pandas as pd

from wospp_des.engine import rng as keyed
from wospp_des.engine.kernel import Phase
from wospp_des.engine.simulation import parse_horizon
from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    from wospp_des.engine.agent import Agent
    from wospp_des.engine.simulation import Simulation

__all__ = ["FaultEvent", "FaultSchedule", "Faults", "Selector", "apply_faults", "rate_steps"]

_SELECT = 1
_FAIL_LIFE = 2
_JOIN_WAIT = 3
#: Event numbers of ``join_at`` entries start here (``fail_at`` ones at 1).
JOIN_EVENT_BASE = 1_000_000
_JOIN_EVENT_BASE = JOIN_EVENT_BASE

_FAULT_KEYS = {"absent", "fail_at", "join_at", "fail_rate", "join_rate"}
_SELECT_KEYS = {"fraction", "count", "agents", "attr", "value"}


def _key(where: str) -> str:
    """The config key of ``where`` without list indices (``faults.fail_at[0]`` -> ``faults.fail_at``)."""
    return re.sub(r"\[\d+\]", "", where)


def _error(where: str, message: str) -> ConfigError:
    return ConfigError(message, key=_key(where))


def _number(where: str, v: Any) -> float:
    if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
        raise _error(where, f"{where} must be a finite number, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class Selector:
    """Which agents an event acts on (see the module docstring).

    Parameters
    ----------
    fraction
        Fraction of the pool, in [0, 1] (``round(fraction * len(pool))`` agents).
    count
        Number of agents from the pool (at most the pool).
    agents
        Node ids the pool is restricted to.
    attr, value
        Node attribute and value the pool is restricted to.
    """

    fraction: float | None = None
    count: int | None = None
    agents: tuple | None = None
    attr: str | None = None
    value: Any = None

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str) -> Selector:
        """Validate a config table (``where`` names it in error messages)."""
        if not isinstance(d, Mapping):
            raise _error(where, f"{where} must be a table, got {d!r}")
        extra = set(d) - _SELECT_KEYS - {"time"}
        if extra:
            raise _error(
                where, f"{where}: unknown key(s) {sorted(extra)}; allowed: {sorted(_SELECT_KEYS)}"
            )
        if not (set(d) & {"fraction", "count", "agents", "attr"}):
            raise _error(where, f"{where} needs one of fraction, count, agents, attr")
        fraction = d.get("fraction")
        if fraction is not None:
            fraction = _number(f"{where}.fraction", fraction)
            if not 0.0 <= fraction <= 1.0:
                raise _error(where, f"{where}.fraction must be in [0, 1], got {fraction!r}")
        count = d.get("count")
        if count is not None and (
            not isinstance(count, int) or isinstance(count, bool) or count < 0
        ):
            raise _error(where, f"{where}.count must be an integer >= 0, got {count!r}")
        if fraction is not None and count is not None:
            raise _error(where, f"{where}: give fraction or count, not both")
        agents = d.get("agents")
        if agents is not None:
            if (
                isinstance(agents, str)
                or not isinstance(agents, Sequence)
                or not all(isinstance(a, int | str) for a in agents)
            ):
                raise _error(where, f"{where}.agents must be a list of node ids, got {agents!r}")
            agents = tuple(agents)
        attr = d.get("attr")
        if attr is not None and not isinstance(attr, str):
            raise _error(where, f"{where}.attr must be a node attribute name, got {attr!r}")
        if (attr is None) != ("value" not in d):
            raise _error(where, f"{where}: attr and value go together")
        return cls(fraction=fraction, count=count, agents=agents, attr=attr, value=d.get("value"))

    def pick(self, sim: Simulation, pool: list[Agent], event: int) -> list[Agent]:
        """The agents of ``pool`` this selector picks, for event number ``event``."""
        by_index = {a.index: a for a in pool}
        labels = [a.label for a in sim.agents]
        chosen = self.choose(sorted(by_index), labels, sim.graph.nodes, sim.keys.fault, event)
        return [by_index[i] for i in chosen]

    def choose(
        self, pool: Sequence[int], labels: Sequence[Any], nodes: Any, key: int, event: int
    ) -> list[int]:
        """The agent indices of ``pool`` (ascending) this selector picks for event
        number ``event``: the rule every engine applies, whatever holds its agents.

        ``labels[i]`` is agent ``i``'s node id, ``nodes[label]`` its node attributes,
        ``key`` the run's fault key (``Keys.fault``). A random subset is the ``k``
        agents of smallest keyed draw ``uniform(key, SELECT, event, agent)``; the
        result is in ascending order.
        """
        if self.agents is not None:
            wanted = set(self.agents)
            pool = [i for i in pool if labels[i] in wanted]
        if self.attr is not None:
            pool = [i for i in pool if nodes[labels[i]].get(self.attr) == self.value]
        if self.fraction is not None:
            k = round(self.fraction * len(pool))
        elif self.count is not None:
            k = self.count
        else:
            return list(pool)
        k = min(k, len(pool))
        ranked = sorted(pool, key=lambda i: (keyed.uniform(key, _SELECT, event, i), i))
        return sorted(ranked[:k])


@dataclass(frozen=True)
class FaultEvent:
    """Fail or join the selected agents at ``time`` (steps or ``"<k> tp_max"``)."""

    time: float | str
    select: Selector


@dataclass(frozen=True)
class Faults:
    """Who leaves and who joins, and when (see the module docstring).

    Parameters
    ----------
    absent
        Agents outside the swarm from the start (failed at time 0, before anything).
    fail_at, join_at
        Scheduled failures and joins.
    fail_rate
        Per-step failure probability of every alive agent (0: none).
    join_rate
        Per-step join probability of every failed or absent agent (0: none).
    """

    absent: Selector | None = None
    fail_at: tuple[FaultEvent, ...] = ()
    join_at: tuple[FaultEvent, ...] = ()
    fail_rate: float = 0.0
    join_rate: float = 0.0

    def __post_init__(self) -> None:
        for name in ("fail_rate", "join_rate"):
            v = _number(f"faults.{name}", getattr(self, name))
            if not 0.0 <= v <= 1.0:
                raise _error(
                    f"faults.{name}", f"faults.{name} must be a probability per step, got {v!r}"
                )

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> Faults:
        """A validated spec from the ``[faults]`` config table (``None``: no faults)."""
        if d is None:
            return cls()
        if not isinstance(d, Mapping):
            raise _error("faults", f"faults must be a table, got {d!r}")
        extra = set(d) - _FAULT_KEYS
        if extra:
            raise _error(
                "faults", f"faults: unknown key(s) {sorted(extra)}; allowed: {sorted(_FAULT_KEYS)}"
            )
        absent = d.get("absent")
        if absent is not None:
            if isinstance(absent, Mapping) and "time" in absent:
                raise _error("faults.absent", "faults.absent takes no time (it applies at t = 0)")
            absent = Selector.from_dict(absent, "faults.absent")
        return cls(
            absent=absent,
            fail_at=_events(d.get("fail_at"), "faults.fail_at"),
            join_at=_events(d.get("join_at"), "faults.join_at"),
            fail_rate=d.get("fail_rate", 0.0),
            join_rate=d.get("join_rate", 0.0),
        )

    @property
    def empty(self) -> bool:
        """True if the spec changes nothing."""
        return (
            self.absent is None
            and not self.fail_at
            and not self.join_at
            and self.fail_rate == 0.0
            and self.join_rate == 0.0
        )

    def apply(self, sim: Simulation) -> FaultSchedule:
        """Schedule the faults on ``sim`` (before ``sim.run``); returns the schedule.

        Raises
        ------
        RuntimeError
            If ``sim`` has already started running.
        """
        return FaultSchedule(sim, self)


def _events(v: Any, where: str) -> tuple[FaultEvent, ...]:
    if v is None:
        return ()
    items = [v] if isinstance(v, Mapping) else v
    if isinstance(items, str) or not isinstance(items, Sequence):
        raise _error(where, f"{where} must be a table or a list of tables, got {v!r}")
    out = []
    for i, item in enumerate(items):
        w = f"{where}[{i}]"
        if not isinstance(item, Mapping) or "time" not in item:
            raise _error(w, f"{w} must be a table with a time, got {item!r}")
        t = item["time"]
        if isinstance(t, str):
            try:
                parse_horizon(t, 1)  # validates the form; tp_max is applied later
            except ConfigError as exc:
                raise _error(f"{w}.time", str(exc)) from None
        else:
            t = _number(f"{w}.time", t)
            if t < 0:
                raise _error(w, f"{w}.time must be >= 0, got {t!r}")
        out.append(FaultEvent(time=t, select=Selector.from_dict(item, w)))
    return tuple(out)


@dataclass
class FaultSchedule:
    """The faults of one simulation, scheduled; records what happened.

    Attributes
    ----------
    log
        Rows ``(time, agent, event, cause)``: ``event`` is ``"fail"`` or ``"join"``,
        ``cause`` one of ``"absent"``, ``"fail_at"``, ``"join_at"``, ``"fail_rate"``,
        ``"join_rate"``.
    """

    sim: Simulation
    faults: Faults
    log: list[tuple[float, Any, str, str]] = field(default_factory=list)

    def __post_init__(self) -> None:
        sim = self.sim
        if sim.now != 0 or sim.started:
            raise RuntimeError("faults must be applied to a simulation before it runs")
        n = len(sim.agents)
        self._gen = [0] * n
        self._draws = [0] * n
        self._alive0 = n
        f = self.faults
        tp_max = sim.params.tp_max
        if f.absent is not None:
            for agent in f.absent.pick(sim, list(sim.agents), 0):
                self._change(agent, False, "absent")
        self._alive0 = sum(1 for a in sim.agents if a.alive)
        for i, ev in enumerate(f.fail_at):
            self._at(self._time(ev.time, tp_max), self._bulk(ev.select, 1 + i, False, "fail_at"))
        for i, ev in enumerate(f.join_at):
            t = self._time(ev.time, tp_max)
            self._at(t, self._bulk(ev.select, _JOIN_EVENT_BASE + i, True, "join_at"))
        for agent in sim.agents:
            self._arm(agent)

    @staticmethod
    def event_time(t: float | str, tp_max: int) -> int | float:
        """An event's time in steps (``"<k> tp_max"`` resolved with ``tp_max``); a
        whole number is an ``int``, as the clock of a run without faults keeps."""
        steps = parse_horizon(t, tp_max) if isinstance(t, str) else float(t)
        return int(steps) if steps == int(steps) else steps

    _time = event_time

    def _at(self, time: float, callback: Any) -> None:
        """Membership changes come first at their instant."""
        self.sim.call_at(time, callback, Phase.BEFORE)

    def _bulk(self, select: Selector, event: int, join: bool, cause: str) -> Any:
        def run() -> None:
            pool = [a for a in self.sim.agents if a.alive != join]
            for agent in select.pick(self.sim, pool, event):
                self._change(agent, join, cause)

        return run

    def _change(self, agent: Agent, join: bool, cause: str) -> None:
        if agent.alive == join:
            return
        if join:
            agent.join()
        else:
            agent.fail()
        self.log.append((self.sim.now, agent.label, "join" if join else "fail", cause))
        self._gen[agent.index] += 1
        self._arm(agent)

    def _arm(self, agent: Agent) -> None:
        """Schedule the agent's next rate-driven change, if a rate applies."""
        rate = self.faults.fail_rate if agent.alive else self.faults.join_rate
        if rate <= 0.0:
            return
        i = agent.index
        steps = rate_steps(rate, self.sim.keys.fault, agent.alive, i, self._draws[i])
        self._draws[i] += 1
        gen = self._gen[i]
        join = not agent.alive
        cause = "join_rate" if join else "fail_rate"

        def fire() -> None:
            if self._gen[i] == gen:
                self._change(agent, join, cause)

        self._at(self.sim.now + steps, fire)

    def table(self) -> pd.DataFrame:
        """The log as a DataFrame ``time, agent, event, cause``."""
        return pd.DataFrame(self.log, columns=["time", "agent", "event", "cause"])

    def alive_table(self) -> pd.DataFrame:
        """Number of alive agents after each change: ``time, alive`` (from t = 0)."""
        return self.alive_rows(self._alive0, self.log)

    @staticmethod
    def alive_rows(alive0: int, log: list[tuple[float, Any, str, str]]) -> pd.DataFrame:
        """``time, alive`` from ``alive0`` agents at t = 0 and a schedule's ``log``."""
        rows = [(0.0, alive0)]
        n = alive0
        for t, _agent, event, cause in log:
            if cause == "absent":
                continue
            n += 1 if event == "join" else -1
            rows.append((t, n))
        return pd.DataFrame(rows, columns=["time", "alive"])


def rate_steps(rate: float, key: int, alive: bool, agent: int, draw: int) -> int:
    """Steps until ``agent``'s next rate-driven change: the rule every engine applies.

    A geometric number of steps (at least one) at per-step probability ``rate``
    (``fail_rate`` for an alive agent, ``join_rate`` for a failed or absent one), from
    the keyed draw ``uniform(key, purpose, agent, draw)``, ``draw`` counting the
    agent's earlier rate draws and ``purpose`` telling lifetimes from waits.
    """
    u = keyed.uniform(key, _FAIL_LIFE if alive else _JOIN_WAIT, agent, draw)
    return 1 if rate >= 1.0 else max(1, math.ceil(-math.log1p(-u) / -math.log1p(-rate)))


def apply_faults(sim: Simulation, faults: Faults | Mapping[str, Any] | None) -> FaultSchedule:
    """Schedule ``faults`` (a :class:`Faults` or a ``[faults]`` table) on ``sim``.

    Call after building the simulation and before ``run``.
    """
    spec = faults if isinstance(faults, Faults) else Faults.from_dict(faults)
    return spec.apply(sim)
