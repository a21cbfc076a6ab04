"""The radio (``[radio]``, SimPy engine): airtime, concurrent pings, capture, half duplex.

Without a radio a ping is heard at the instant it arrives and pings arriving together
are heard as separate pings, each with its bearing. With a radio:

* **Airtime.** A ping occupies the channel at each receiver for ``[a, a + airtime)``
  (``a`` its arrival) and is heard at the end of that interval, ``a + airtime``: a
  receiver decodes a ping once it is over. ``airtime = 0``: heard at ``a``.
* **Concurrency.** Pings whose reception intervals overlap at a receiver are
  *concurrent* (with ``airtime = 0``: pings arriving at the same instant). A chain of
  overlapping pings is one group (the receiver's busy period); the group is decided at
  its end.
* **Collision rule** (``collisions``). ``"none"``: every ping is heard on its own, with
  its bearing, at its own end. ``"superpose"`` (on-off keying): the group is heard as
  one ping; it has the bearing of its strongest sender when that sender's received
  power exceeds every other's by at least ``capture_db`` (default 3 dB, Cooja's
  co-channel rejection), else it has no bearing. ``"destroy"`` (packet radios): the
  group is lost unless one sender captures it that way, and then only that ping is
  heard (TOSSIM's SINR capture, ns-3 LrWpanPhy's lock-on to the strongest frame).
  Received power is an edge ``rssi`` (dBm) or, under ``link_model = "log_normal"``, an
  edge's ``margin_db`` (dB above the mean power at ``d50``); a link without one has
  no power, and a group with such a link is equal: nothing captures.
* **Half duplex** (``half_duplex = true``). A group whose reception overlaps the
  receiver's own transmission ``[t, t + airtime)`` is not heard.

A ping reaches the radio only when its receiver listens at its arrival (inactive and
alive: the channel skips the others, as without a radio); the receiver hears the
decided ping only if it still listens when the group ends. Counters, in the runs
table: ``pings_concurrent`` (pings that were part of a group of two or more),
``bearings_lost`` (heard pings whose bearing superposition destroyed: one per
uncaptured ``superpose`` group) and ``pings_destroyed`` (pings a ``destroy`` group
lost). In a trace, a destroyed ping is a ``lost`` event of its receiver at the group's
end, a ping half duplex drowned a ``busy`` one.

Left out: interference from pings at receivers that do not listen, carrier sense and
back-off, the noise floor and a sensitivity threshold, fading varying within a group.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from typing import Any

import networkx as nx

from wospp_des.errors import ConfigError

__all__ = ["COLLISION_RULES", "RADIO_COUNTERS", "RADIO_KEYS", "Radio", "RadioSpec"]

#: Values of ``radio.collisions``.
COLLISION_RULES = ("none", "superpose", "destroy")
#: Keys of a ``[radio]`` table (``airtime_s`` is ``airtime`` in seconds).
RADIO_KEYS = ("airtime", "airtime_s", "collisions", "capture_db", "half_duplex")
#: The radio's columns in the runs table.
RADIO_COUNTERS = ("pings_concurrent", "bearings_lost", "pings_destroyed")


def _number(table: Mapping[str, Any], key: str, default: float) -> float:
    value = table.get(key, default)
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not math.isfinite(value)
        or value < 0
    ):
        raise ConfigError(
            f"radio.{key} must be a finite number >= 0, got {value!r}", key=f"radio.{key}"
        )
    return float(value)


@dataclasses.dataclass(frozen=True)
class RadioSpec:
    """A validated ``[radio]`` section (see the module notes).

    Parameters
    ----------
    airtime
        Time a ping occupies the channel at a receiver, model time units, >= 0.
    collisions
        One of :data:`COLLISION_RULES`.
    capture_db
        Power margin (dB, >= 0) by which the strongest ping must exceed every other.
    half_duplex
        An agent hears nothing while it transmits.
    """

    airtime: float = 0.0
    collisions: str = "none"
    capture_db: float = 3.0
    half_duplex: bool = False

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], time_unit: float | None) -> RadioSpec:
        """Check a ``[radio]`` table; ``time_unit`` (seconds) converts ``airtime_s``.

        Raises
        ------
        ConfigError
            An unknown key, a bad value, both ``airtime`` and ``airtime_s``, or
            ``airtime_s`` without ``experiment.time_unit`` (naming the key).
        """
        for key in table:
            if key not in RADIO_KEYS:
                raise ConfigError(
                    f"radio.{key}: unknown key; keys of [radio]: {', '.join(RADIO_KEYS)}",
                    key=f"radio.{key}",
                )
        if "airtime" in table and "airtime_s" in table:
            raise ConfigError(
                "radio.airtime_s: give airtime (model units) or airtime_s (seconds), not both",
                key="radio.airtime_s",
            )
        airtime = _number(table, "airtime", 0.0)
        if "airtime_s" in table:
            seconds = _number(table, "airtime_s", 0.0)
            if time_unit is None:
                raise ConfigError(
                    "radio.airtime_s is in seconds: set experiment.time_unit (e.g. '1 ms')",
                    key="radio.airtime_s",
                )
            airtime = seconds / time_unit
        rule = table.get("collisions", "none")
        if rule not in COLLISION_RULES:
            raise ConfigError(
                f"radio.collisions must be one of {', '.join(COLLISION_RULES)}, got {rule!r}",
                key="radio.collisions",
            )
        half = table.get("half_duplex", False)
        if not isinstance(half, bool):
            raise ConfigError(
                f"radio.half_duplex must be true or false, got {half!r}", key="radio.half_duplex"
            )
        return cls(airtime, rule, _number(table, "capture_db", 3.0), half)

    @property
    def ideal(self) -> bool:
        """Whether the radio is the ideal one (every value its default)."""
        return self == RadioSpec()


def link_powers(graph: nx.Graph, nodes: list) -> dict[tuple[int, int], float]:
    """Received power of each directed link that has one: ``(sender, receiver) -> dB``.

    An edge ``rssi`` (dBm) wins over a log-normal edge's ``margin_db``; powers are only
    compared with each other.
    """
    index = {v: i for i, v in enumerate(nodes)}
    directed = graph.is_directed()
    out: dict[tuple[int, int], float] = {}
    for u, v, d in graph.edges(data=True):
        p = d.get("rssi", d.get("margin_db"))
        if p is None:
            continue
        if isinstance(p, bool) or not isinstance(p, int | float) or not math.isfinite(p):
            raise ConfigError(f"edge {u!r}->{v!r}: rssi must be a number (dBm), got {p!r}")
        out[index[u], index[v]] = float(p)
        if not directed:
            out[index[v], index[u]] = float(p)
    return out


class Radio:
    """The radio of one simulation: groups concurrent pings and decides what is heard.

    The kernel's deliver phase hands it, instead of the agents, the pings arriving now
    (:meth:`deliver`); the channel tells it who transmits (:meth:`transmitted`).

    Parameters
    ----------
    spec
        The radio description.
    kernel
        The kernel whose instants it schedules group ends on.
    agents
        The agents (indexed by agent index), whose ``hear`` it calls.
    powers
        Received power per directed link (:func:`link_powers`).
    recorder
        Trace recorder or ``None``.
    """

    def __init__(
        self,
        spec: RadioSpec,
        kernel: Any,
        agents: list[Any],
        powers: dict[tuple[int, int], float],
        recorder: Any = None,
    ) -> None:
        self.spec = spec
        self.kernel = kernel
        self.agents = agents
        self.powers = powers
        self.recorder = recorder
        n = len(agents)
        self._air = spec.airtime
        self._merge = spec.collisions != "none"
        self._start = [-math.inf] * n  # start of each receiver's open group
        self._end = [-math.inf] * n  # end of each receiver's open group
        self._size = [0] * n  # pings in each receiver's open group
        self._group: list[list[tuple] | None] = [None] * n  # its pings (merging rules)
        self._tx = [-math.inf] * n  # start of each agent's last transmission
        self._due: dict[float, list[tuple[int, float, list[tuple]]]] = {}
        self.pings_concurrent = 0
        self.bearings_lost = 0
        self.pings_destroyed = 0

    def counters(self) -> dict[str, int]:
        """The runs-table counters (:data:`RADIO_COUNTERS`)."""
        return {name: getattr(self, name) for name in RADIO_COUNTERS}

    def transmitted(self, sender: int, now: float) -> None:
        """``sender`` starts a transmission at ``now`` (for half duplex)."""
        self._tx[sender] = now

    # -- the deliver phase ------------------------------------------------------------
    def deliver(self, now: float, arrivals: Iterable[tuple[int, list[tuple]]]) -> None:
        """Hear the groups that end now, then take in the pings arriving now."""
        due = self._due.pop(now, None)
        if due is not None:
            for r, start, pings in due:
                if not self._merge:
                    self._hear(r, start, pings, now)
                elif self._group[r] is pings and self._end[r] == now:  # not extended since
                    self._group[r] = None
                    self._decide(r, start, pings, now)
        for r, pings in arrivals:
            self._arrive(r, pings, now)

    def _arrive(self, r: int, pings: list[tuple], now: float) -> None:
        k = len(pings)
        joined = now < self._end[r]
        if joined:  # overlaps the open group
            if self._size[r] == 1:
                self.pings_concurrent += 1  # its first ping becomes concurrent too
            self._size[r] += k
            self.pings_concurrent += k
            start = self._start[r]
        else:
            self._size[r] = k
            if k > 1:
                self.pings_concurrent += k
            start = self._start[r] = now
        air = self._air
        if air == 0.0:
            self._end[r] = now
            if self._merge:
                self._decide(r, start, pings, now)
            else:
                self._hear(r, start, pings, now)
            return
        inst = self.kernel.instant(now + air)  # makes sure a deliver phase runs then
        end = self._end[r] = inst.time
        if self._merge:
            group = self._group[r] if joined else None
            if group is None:
                group = self._group[r] = []
            group.extend(pings)
            entry = (r, start, group)
        else:
            entry = (r, now, pings)
        lst = self._due.get(end)
        if lst is None:
            self._due[end] = [entry]
        else:
            lst.append(entry)

    def _decide(self, r: int, start: float, pings: list[tuple], now: float) -> None:
        """Decide a merging rule's group of receiver ``r`` and hear the result."""
        if len(pings) == 1:
            self._hear(r, start, pings, now)
            return
        captor = self._captor(r, pings)
        if self.spec.collisions == "destroy":
            if captor is None:
                self.pings_destroyed += len(pings)
                self._trace(now, r, pings, "lost")
                return
            self.pings_destroyed += len(pings) - 1
            self._trace(now, r, [p for p in pings if p is not captor], "lost")
            self._hear(r, start, [captor], now)
            return
        if captor is None:  # superposed without a bearing: the first sender's wave
            first = min(pings, key=_sender)
            self.bearings_lost += 1
            captor = (first[0], first[1], None, None, first[4], first[5])
        self._hear(r, start, [captor], now)

    def _captor(self, r: int, pings: list[tuple]) -> tuple | None:
        """The ping whose power exceeds every other's by ``capture_db``, if any."""
        powers = self.powers
        levels = [powers[p[0], r] for p in pings if (p[0], r) in powers]
        if len(levels) < len(pings):  # a power not known: equals, nobody captures
            return None
        order = sorted(range(len(pings)), key=lambda j: (-levels[j], pings[j][0]))
        best, second = levels[order[0]], levels[order[1]]
        if best - second >= self.spec.capture_db:
            return pings[order[0]]
        return None

    def _hear(self, r: int, start: float, pings: list[tuple], now: float) -> None:
        if self.spec.half_duplex:
            tx = self._tx[r]
            if tx == start or (tx < now and tx + self._air > start):
                self._trace(now, r, pings, "busy")
                return
        self.agents[r].hear(pings, now, False)

    def _trace(self, now: float, r: int, pings: list[tuple], what: str) -> None:
        rec = self.recorder
        if rec is not None:
            for p in pings:
                rec.ping_event(now, r, what, p[0], p[1])


def _sender(ping: tuple) -> int:
    return ping[0]
