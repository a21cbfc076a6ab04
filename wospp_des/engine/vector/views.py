"""Agent views of the vector engine: pings, counters, the channel and single agents.

What primitives' code blocks read from a :class:`VectorSimulation`: the pings a batch
of relaying agents heard (:class:`PingBatch`), the event counts and re-entry ledger
``Primitive.counters`` reads, the channel's positions and ping counts, and
:class:`AgentView`, one agent with the API of :class:`~wospp_des.engine.agent.Agent`
for primitives whose blocks run agent by agent.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from wospp_des.engine.channel import Channel, ChannelSpec
from wospp_des.engine.params import Params

if TYPE_CHECKING:
    from wospp_des.engine.vector.simulation import VectorSimulation

__all__ = ["AgentView", "PingBatch"]


class PingBatch:
    """The pings the agents of one vector Relay call heard, grouped by agent.

    Attributes
    ----------
    count
        Pings heard per agent (same order as the call's ``agents``).
    """

    __slots__ = ("_order", "_snd", "_starts", "count")

    def __init__(
        self, count: np.ndarray, starts: np.ndarray, order: np.ndarray, snd: np.ndarray
    ) -> None:
        self.count = count
        self._starts = starts
        self._order = order
        self._snd = snd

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
        return self._snd[self._order[idx]]


class _WaveMembers:
    """Re-entry bookkeeping of :class:`~wospp_des.engine.kernel.WaveLedger` on arrays.

    A wave is its initiator and start time; its members are the agents that became
    active for it. Each membership is one integer key ``(start * n + initiator) * n +
    agent`` in a set, so a batch of relays is tested and recorded with one set
    operation each. A relay whose key is already there is a re-entry; the wave keys
    that re-entered are kept to count distinct waves. Memory grows with the run's
    activations (the SimPy engine frees a wave's set when the wave dies out).
    """

    __slots__ = ("_members", "_n", "_reentered", "_small", "reentries", "waves_reentrant")

    def __init__(self, n: int, horizon_bound: int) -> None:
        self.reentries = 0
        self.waves_reentrant = 0
        self._n = n
        self._members: set[int] = set()
        self._reentered: set[int] = set()
        # int64 keys when they cannot overflow, Python integers otherwise
        self._small = (horizon_bound + 1) * n * n < 2**62

    def _keys(self, agents: np.ndarray, w0: np.ndarray, w1: np.ndarray) -> list[int]:
        n = self._n
        if self._small:
            return ((w1 * n + w0) * n + agents).tolist()
        return [
            (t * n + i) * n + a
            for a, i, t in zip(agents.tolist(), w0.tolist(), w1.tolist(), strict=True)
        ]

    def initiate(self, agents: np.ndarray, t: int) -> None:
        """``agents`` (distinct) start waves of their own at time ``t``."""
        if agents.size:
            self._members.update(self._keys(agents, agents, np.full(agents.size, t)))

    def relay(self, agents: np.ndarray, w0: np.ndarray, w1: np.ndarray) -> None:
        """``agents`` (distinct) become active for the waves ``(w0, w1)``."""
        members = self._members
        keys = self._keys(agents, w0, w1)
        again = [j for j, k in enumerate(keys) if k in members]
        members.update(keys)
        if not again:
            return
        self.reentries += len(again)
        n = self._n
        for j in again:
            wk = keys[j] // n
            if wk not in self._reentered:
                self._reentered.add(wk)
                self.waves_reentrant += 1


class _Counters:
    """The kernel's and channel's event counts (what ``Primitive.counters`` reads)."""

    def __init__(self, n: int) -> None:
        self.n_instants = 0
        self.n_initiations = 0
        self.n_relays = 0
        self.n_broadcasts = 0
        self.waves = _WaveMembers(n, 0)


class _ChannelView:
    """What primitives read from ``sim.channel``: positions and the ping counts."""

    #: The SimPy channel's own accessor, so both engines refuse a graph without positions alike.
    positions = Channel.positions

    def __init__(
        self, x: list[float] | None, y: list[float] | None, spec: ChannelSpec, keys: Any
    ) -> None:
        self.x = x
        self.y = y
        # what Channel.bearing reads, so directions come from the SimPy engine's code
        self.spec = spec
        self.keys = keys
        self._sector = 2.0 * math.pi / spec.sectors if spec.sectors else 0.0
        self.has_positions = x is not None
        self.n_sent = 0
        self.n_lost = 0


class AgentView:
    """One agent of a :class:`VectorSimulation`, with the API of :class:`~wospp_des.engine.agent.Agent`.

    For primitives that declare ``vector_agents = True``: the engine runs their own
    code blocks agent by agent (in the SimPy engine's order) on these views of its
    arrays, so per-ping float work (directions of arrival) is the same code, bit for bit.
    """

    __slots__ = ("_vs", "index", "label", "mem")

    def __init__(self, vs: VectorSimulation, index: int, label: Any) -> None:
        self._vs = vs
        self.index = index
        self.label = label
        self.mem: Any = None

    alive = True
    payload = None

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
        return None if ch.x is None else (ch.x[self.index], ch.y[self.index])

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
