"""Agent views of the vector engine: pings, counters, the channel and single agents.

What primitives' code blocks read from a vector simulation: the pings a batch
of relaying agents heard (:class:`PingBatch`), the event counts ``Primitive.counters``
reads, the channel's positions and ping counts, and
:class:`AgentView`, one agent with the API of :class:`~wospp_des.engine.agent.Agent`
for primitives whose blocks run agent by agent.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from wospp_des.engine.agent import ACTIVE, INACTIVE, REFRACTORY
from wospp_des.engine.bearings import Bearings
from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.engine.rng import Keys
from wospp_des.engine.vector.waves import WaveTable
from wospp_des.errors import ConfigError, TopologyError

if TYPE_CHECKING:
    from wospp_des.engine.vector.core import ArraySimulation

__all__ = ["AgentView", "ChannelReadout", "PingBatch", "RunCounts"]


class PingBatch:
    """The pings the agents of one vector Relay call heard, grouped by agent.

    Built from the ping arrays of the instant; the grouping (a sort of the pings by
    receiver) is done only when a vector form asks for :attr:`count` or
    :attr:`senders`, so primitives that only count relays do not pay for it.
    """

    __slots__ = (
        "_agents",
        "_by_sender",
        "_count",
        "_order",
        "_recv",
        "_snd",
        "_source",
        "_starts",
    )

    def __init__(
        self,
        recv: np.ndarray | None,
        snd: np.ndarray | None,
        agents: np.ndarray,
        *,
        by_sender: bool,
        source: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None,
    ) -> None:
        # by_sender: the pings are not in sender order already (several send phases)
        # source: builds (recv, snd) when they are None, on first use
        self._by_sender = by_sender
        self._recv = recv
        self._snd = snd
        self._source = source
        self._agents = agents
        self._count: np.ndarray | None = None
        self._starts = self._order = np.zeros(0, dtype=np.int64)

    def _pings(self) -> tuple[np.ndarray, np.ndarray]:
        if self._recv is None or self._snd is None:
            assert self._source is not None
            self._recv, self._snd = self._source()
        return self._recv, self._snd

    def _group(self) -> np.ndarray:
        if self._count is None:
            recv, snd = self._pings()
            if self._by_sender:
                order = np.lexsort((snd, recv))
            else:
                order = np.argsort(recv, kind="stable")
            r_sorted = recv[order]
            self._starts = np.searchsorted(r_sorted, self._agents, side="left")
            self._count = np.searchsorted(r_sorted, self._agents, side="right") - self._starts
            self._order = order
        return self._count

    @property
    def count(self) -> np.ndarray:
        """Pings heard per agent (same order as the call's ``agents``)."""
        return self._group()

    @property
    def offsets(self) -> np.ndarray:
        """Start of each agent's pings in :attr:`senders` (length ``len(agents) + 1``)."""
        return np.concatenate(([0], np.cumsum(self.count)))

    @property
    def senders(self) -> np.ndarray:
        """Sender of each ping, agent by agent, in sender order (the order the SimPy
        engine hands pings to the Relay block)."""
        cnt = self.count
        off = self.offsets
        idx = np.repeat(self._starts, cnt) + (np.arange(off[-1]) - np.repeat(off[:-1], cnt))
        return self._pings()[1][self._order[idx]]


class RunCounts:
    """The kernel's and channel's event counts of a vector run (an
    :class:`~wospp_des.engine.blocks.EventCounts`: what ``Primitive.counters`` reads)."""

    def __init__(self, n: int) -> None:
        self.n_instants = 0
        self.n_initiations = 0
        self.n_relays = 0
        self.n_broadcasts = 0
        self.waves = WaveTable(n, 0)


class ChannelReadout:
    """What primitives read from ``sim.channel`` on the vector engine: positions, ping
    counts and the direction-of-arrival rule (a
    :class:`~wospp_des.engine.blocks.ChannelReadings`)."""

    def __init__(
        self, x: list[float] | None, y: list[float] | None, spec: ChannelSpec, keys: Keys
    ) -> None:
        self.x = x
        self.y = y
        self.bearings = Bearings(spec, keys.noise)
        self.has_positions = x is not None
        self.n_sent = 0
        self.n_lost = 0

    def positions(self) -> tuple[list[float], list[float]]:
        """The agents' coordinates ``(x, y)``.

        Raises
        ------
        TopologyError
            If the graph has no ``pos`` for its nodes (the SimPy channel's message).
        """
        x, y = self.x, self.y
        if x is None or y is None:
            raise TopologyError("this needs a topology with node positions ('pos')")
        return x, y


class AgentView:
    """One agent of a vector simulation, with the API of :class:`~wospp_des.engine.agent.Agent`.

    For primitives that declare ``vector_agents = True``: the engine runs their own
    code blocks agent by agent (in the SimPy engine's order) on these views of its
    arrays, so per-ping float work (directions of arrival) is the same code, bit for bit.
    """

    __slots__ = ("_vs", "index", "label", "mem")

    def __init__(self, vs: ArraySimulation, index: int, label: Any) -> None:
        self._vs = vs
        self.index = index
        self.label = label
        self.mem: Any = None

    @property
    def alive(self) -> bool:
        """Whether the agent takes part (faults: :mod:`.membership`)."""
        return bool(self._vs.alive[self.index])

    @alive.setter
    def alive(self, value: bool) -> None:
        self._vs.alive[self.index] = value

    @property
    def payload(self) -> None:
        """Always ``None``: pings carry no payload on the vector engine."""
        return None

    @payload.setter
    def payload(self, value: Any) -> None:
        if value is not None:
            raise ConfigError(
                "experiment.engine: a code block gives its broadcasts a payload "
                "(agent.payload); pings with payloads need engine 'simpy'"
            )

    @property
    def phase(self) -> str:
        """``"active"``, ``"refractory"`` or ``"inactive"`` right now (``Agent.phase``)."""
        vs = self._vs
        if vs.active[self.index]:
            return ACTIVE
        return REFRACTORY if vs.busy[self.index] > vs.now else INACTIVE

    @property
    def now(self) -> int | float:
        """Current simulation time (steps)."""
        return self._vs.now

    @property
    def params(self) -> Params:
        """The run's timing parameters."""
        return self._vs.params

    @property
    def timer_at(self) -> int | None:
        """Expiry time of the timer, ``None`` if deactivated."""
        t = int(self._vs.timer_at[self.index])
        return None if t < 0 else t

    @property
    def timer_remaining(self) -> int | float | None:
        """Steps until the timer expires, or ``None`` if it is deactivated."""
        t = self.timer_at
        return None if t is None else t - self._vs.now

    @property
    def pos(self) -> tuple[float, float] | None:
        """The agent's position, or ``None`` on graphs without positions."""
        ch = self._vs.channel
        if ch.x is None or ch.y is None:
            return None
        return (ch.x[self.index], ch.y[self.index])

    def set_timer(self, steps: int) -> None:
        """``Agent.set_timer``."""
        self._vs.set_timer(np.array([self.index]), steps)

    def random_timer(self) -> None:
        """``Agent.random_timer``."""
        self._vs.random_timer(np.array([self.index]))

    def deactivate_timer(self) -> None:
        """``Agent.deactivate_timer``."""
        self._vs.deactivate_timer(np.array([self.index]))

    def uniform(self) -> float:
        """``Agent.uniform``: a keyed draw of (seed, agent, draw counter)."""
        return float(self._vs.uniform(np.array([self.index]))[0])

    def randint(self, low: int, high: int) -> int:
        """``Agent.randint``."""
        return low + int(self.uniform() * (high - low + 1))

    def go_silent(self) -> None:
        """``Agent.go_silent``."""
        self._vs.go_silent(np.array([self.index]))
