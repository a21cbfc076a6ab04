"""Energy accounting (``[energy]``): radio state times times currents, in joules.

Energy is accounting only: it never changes what a run does. After a run, each agent's
radio time is split into three states, as Contiki's Energest does:

* **transmit**: ``broadcasts x ping_s`` (every broadcast the agent sent, each in full);
* **sleep**: with ``sleep_refractory = true``, the time the agent spent refractory (a
  WOSPP agent ignores pings then anyway) less its transmit time, else 0;
* **listen**: the rest of the time the agent was alive (before the horizon, after it
  joined and before it failed).

Each state's time is multiplied by its current and the supply voltage:
``energy_j = voltage x (tx_ma x tx_s + rx_ma x listen_s + sleep_ma x sleep_s) / 1000``.
The active wait (``t_activate`` between hearing and broadcasting) counts as listening.

Profiles. ``"cc2420"``: TX 17.4 mA (0 dBm) and RX 18.8 mA are the CC2420 datasheet
figures; the sleep current (54.5 uA) and the supply voltage (3.6 V) are the Tmote Sky
low-power-mode figures published with them (the mote built on the CC2420). Any value
of a profile can be overridden by its key.

:func:`account` is the one pure function both engines feed with per-agent counts
(:class:`EnergyCounts`): :func:`simpy_counts` and :func:`vector_counts` gather them from
a finished simulation, :func:`add_energy` puts the columns in its result.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from wospp_des.engine.agent import Agent
from wospp_des.engine.primitive import did_you_mean
from wospp_des.engine.result import Result
from wospp_des.engine.time_unit import require_time_unit
from wospp_des.errors import ConfigError

__all__ = [
    "AGENT_COLUMNS",
    "ENERGY_KEYS",
    "PROFILES",
    "SUMMARY_COLUMNS",
    "CountingAgent",
    "EnergyCounts",
    "EnergySpec",
    "account",
    "add_energy",
    "simpy_counts",
    "start_counting",
    "vector_counts",
]

#: Radio profiles: currents in mA, supply in V (sources in the module docstring).
PROFILES: Mapping[str, Mapping[str, float]] = {
    "cc2420": {"tx_ma": 17.4, "rx_ma": 18.8, "sleep_ma": 0.0545, "voltage": 3.6},
}
#: Keys of ``[energy]``.
ENERGY_KEYS = ("profile", "tx_ma", "rx_ma", "sleep_ma", "voltage", "ping_s", "sleep_refractory")
#: Columns the agent table gets.
AGENT_COLUMNS = ("energy_j", "tx_s", "listen_s", "sleep_s")
#: Columns the runs table (the summary) gets.
SUMMARY_COLUMNS = ("energy_j_mean", "energy_j_max", "energy_j_total")

_CURRENTS = ("tx_ma", "rx_ma", "sleep_ma")


def _number(table: Mapping[str, Any], key: str, *, positive: bool = False) -> float:
    value = table[key]
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if ok and math.isfinite(value) and (value > 0 if positive else value >= 0):
        return float(value)
    bound = "> 0" if positive else ">= 0"
    raise ConfigError(
        f"energy.{key} must be a finite number {bound}, got {value!r}", key=f"energy.{key}"
    )


@dataclass(frozen=True)
class EnergySpec:
    """A checked ``[energy]`` section.

    Attributes
    ----------
    tx_ma, rx_ma, sleep_ma
        Currents (mA) while transmitting, listening and sleeping.
    voltage
        Supply voltage (V).
    ping_s
        Time on the air of one broadcast (s).
    sleep_refractory
        Whether the radio sleeps while the agent is refractory.
    """

    tx_ma: float
    rx_ma: float
    sleep_ma: float
    voltage: float
    ping_s: float
    sleep_refractory: bool = False

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], time_unit_s: float | None) -> EnergySpec:
        """Check an ``[energy]`` table (``time_unit_s``: ``experiment.time_unit`` in s).

        Raises
        ------
        ConfigError
            An unknown key or profile, a missing value, a negative or non-finite current,
            a voltage <= 0, or no ``experiment.time_unit`` (energy is physical).
        """
        for key in table:
            if key not in ENERGY_KEYS:
                raise ConfigError(
                    f"energy.{key}: unknown key{did_you_mean(str(key), ENERGY_KEYS)}; "
                    f"keys of [energy]: {', '.join(ENERGY_KEYS)}",
                    key=f"energy.{key}",
                )
        values: dict[str, Any] = {}
        if "profile" in table:
            name = table["profile"]
            if not isinstance(name, str) or name not in PROFILES:
                raise ConfigError(
                    f"energy.profile must be one of {', '.join(PROFILES)}, got {name!r}"
                    + (did_you_mean(name, tuple(PROFILES)) if isinstance(name, str) else ""),
                    key="energy.profile",
                )
            values.update(PROFILES[name])
        values.update({k: v for k, v in table.items() if k != "profile"})
        for key in (*_CURRENTS, "voltage", "ping_s"):
            if key not in values:
                raise ConfigError(
                    f"energy.{key} is missing: give it, or a profile ({', '.join(PROFILES)})"
                    if key != "ping_s"
                    else "energy.ping_s is missing: the time on the air of one broadcast (s)",
                    key=f"energy.{key}",
                )
        require_time_unit(time_unit_s, "energy.ping_s" if "ping_s" in table else "energy")
        sleep = values.get("sleep_refractory", False)
        if not isinstance(sleep, bool):
            raise ConfigError(
                f"energy.sleep_refractory must be true or false, got {sleep!r}",
                key="energy.sleep_refractory",
            )
        return cls(
            tx_ma=_number(values, "tx_ma"),
            rx_ma=_number(values, "rx_ma"),
            sleep_ma=_number(values, "sleep_ma"),
            voltage=_number(values, "voltage", positive=True),
            ping_s=_number(values, "ping_s"),
            sleep_refractory=sleep,
        )


@dataclass(frozen=True)
class EnergyCounts:
    """What energy accounting needs of a finished run, per agent (agent-index order).

    Attributes
    ----------
    broadcasts
        Broadcasts sent.
    refractory
        Time spent refractory before the horizon or the agent's failure (model units).
    alive
        Time alive before the horizon (model units).
    """

    broadcasts: np.ndarray
    refractory: np.ndarray
    alive: np.ndarray


def account(spec: EnergySpec, counts: EnergyCounts, time_unit_s: float) -> dict[str, np.ndarray]:
    """Per-agent state times (s) and energy (J): the columns of :data:`AGENT_COLUMNS`."""
    tx = counts.broadcasts.astype(float) * spec.ping_s
    alive = counts.alive.astype(float) * time_unit_s
    if spec.sleep_refractory:
        sleep = np.maximum(counts.refractory.astype(float) * time_unit_s - tx, 0.0)
    else:
        sleep = np.zeros_like(tx)
    listen = np.maximum(alive - tx - sleep, 0.0)
    charge_mas = spec.tx_ma * tx + spec.rx_ma * listen + spec.sleep_ma * sleep
    energy = spec.voltage * charge_mas / 1000.0
    return {"energy_j": energy, "tx_s": tx, "listen_s": listen, "sleep_s": sleep}


class CountingAgent(Agent):
    """An :class:`~wospp_des.engine.agent.Agent` that counts its broadcasts.

    :func:`start_counting` turns a SimPy simulation's agents into these (the class adds
    no state, so the change is in place); runs without energy accounting keep the plain
    agent and pay nothing per broadcast.
    """

    __slots__ = ()

    def broadcast_due(self, now: float) -> None:
        """As :meth:`Agent.broadcast_due`, counting a broadcast that is sent."""
        kernel = self._kernel
        sent = kernel.n_broadcasts
        Agent.broadcast_due(self, now)
        self.broadcasts += kernel.n_broadcasts - sent


def start_counting(sim: Any) -> None:
    """Make a simulation count broadcasts per agent (before it runs).

    A vector simulation gets a count array; a SimPy simulation's plain agents become
    :class:`CountingAgent` (agents on local clocks count anyway).

    Raises
    ------
    RuntimeError
        If the simulation has started.
    """
    if getattr(sim, "engine", "simpy") == "vector":
        sim.sent = np.zeros(sim.n, dtype=np.int64)
        return
    if sim.started:
        raise RuntimeError("start_counting() must come before the run starts")
    for agent in sim.agents:
        if type(agent) is Agent:
            agent.__class__ = CountingAgent
    sim.counts_broadcasts = True


def simpy_counts(sim: Any) -> EnergyCounts:
    """The counts of a finished SimPy simulation (at its horizon).

    Raises
    ------
    RuntimeError
        If the simulation did not count (:func:`start_counting` before the run).
    """
    if not getattr(sim, "counts_broadcasts", False):
        raise RuntimeError("simpy_counts() needs start_counting(sim) before the run")
    horizon = sim.horizon
    busy = sim.busy_until
    agents = sim.agents
    refractory = np.array([a.refractory_time for a in agents], dtype=float)
    alive = np.array([a.alive_time for a in agents], dtype=float)
    for a in agents:
        if a.alive:
            alive[a.index] += horizon - a.alive_since
            if a.phase == "refractory" and busy[a.index] > horizon:
                refractory[a.index] -= busy[a.index] - horizon
    sent = np.array([a.broadcasts for a in agents], dtype=np.int64)
    return EnergyCounts(broadcasts=sent, refractory=refractory, alive=alive)


def vector_counts(sim: Any) -> EnergyCounts:
    """The counts of a finished vector simulation (after :func:`start_counting`).

    The vector engine has no faults (every agent alive throughout) and one ``t_ref``;
    only the last refractory period of an agent can reach past the horizon.

    Raises
    ------
    RuntimeError
        If the simulation did not count (:func:`start_counting` before the run).
    """
    if getattr(sim, "sent", None) is None:
        raise RuntimeError("vector_counts() needs start_counting(sim) before the run")
    horizon = sim.horizon
    sent = sim.sent.copy()
    refractory = sent * float(sim.params.t_ref)
    late = ~sim.active & (sim.busy > horizon)
    refractory[late] -= sim.busy[late] - horizon
    alive = np.full(sim.n, float(horizon))
    return EnergyCounts(broadcasts=sent, refractory=refractory, alive=alive)


def add_energy(result: Result, sim: Any, spec: EnergySpec, time_unit_s: float) -> Result:
    """Add the energy columns of a finished ``sim`` to its ``result`` (changed in place).

    The agent table gets :data:`AGENT_COLUMNS`, the summary :data:`SUMMARY_COLUMNS`.
    """
    vector = getattr(sim, "engine", "simpy") == "vector"
    counts = vector_counts(sim) if vector else simpy_counts(sim)
    table = account(spec, counts, time_unit_s)
    for name in AGENT_COLUMNS:
        result.agents[name] = table[name]
    energy = table["energy_j"]
    result.summary["energy_j_mean"] = float(energy.mean()) if energy.size else 0.0
    result.summary["energy_j_max"] = float(energy.max()) if energy.size else 0.0
    result.summary["energy_j_total"] = float(energy.sum())
    return result
