"""What a primitive's code blocks and measurements may read and call, as typed protocols.

Both engines hand a primitive the same things: agents for its code blocks
(:class:`AgentAPI`: the SimPy engine's :class:`~wospp_des.engine.agent.Agent`, the
vector engine's :class:`~wospp_des.engine.vector.views.AgentView`) and a simulation for
its measurements (:class:`SwarmAPI`), whose event counts (:class:`EventCounts`) and
channel readings (:class:`ChannelReadings`) :meth:`Primitive.counters
<wospp_des.engine.primitive.Primitive.counters>` reads. A primitive that uses only
what these protocols name runs on either engine; the vector engine's own stand-ins
(:class:`~wospp_des.engine.vector.views.RunCounts`,
:class:`~wospp_des.engine.vector.views.ChannelReadout`) are checked against them by
the type checker.

The pings a Relay block gets. ``relay(agent, pings)`` receives one
:class:`~wospp_des.engine.channel_spec.Ping` per heard ping (at least one). A ping's
``bearing`` is a float (radians) or ``None``: ``None`` on graphs without positions, for
primitives that do not use direction, and, with a ``[radio]`` whose collision rule is
``"superpose"``, for a group of concurrent pings that no sender captured
(:mod:`wospp_des.engine.radio`). A lost bearing is always ``None``, never NaN. A
directional primitive ignores such a ping for direction and counts it for detection
(it was heard: the relay runs and the ping counts among those heard).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    import networkx as nx

    from wospp_des.engine.agent import Agent
    from wospp_des.engine.channel import Channel
    from wospp_des.engine.kernel import Kernel
    from wospp_des.engine.params import Params
    from wospp_des.engine.rng import Keys
    from wospp_des.engine.vector.views import AgentView, ChannelReadout, RunCounts

__all__ = ["AgentAPI", "ChannelReadings", "EventCounts", "SwarmAPI", "WaveCounts"]


class WaveCounts(Protocol):
    """The wave diagnostics of a run (DESIGN section 7)."""

    reentries: int
    waves_reentrant: int


class EventCounts(Protocol):
    """The kernel's event counts of a run (``sim.kernel``)."""

    n_initiations: int
    n_relays: int
    n_broadcasts: int

    @property
    def waves(self) -> WaveCounts:
        """The wave diagnostics."""
        ...


class ChannelReadings(Protocol):
    """What measurements read of the channel (``sim.channel``): positions, ping counts."""

    n_sent: int
    n_lost: int
    has_positions: bool

    @property
    def x(self) -> list[float] | None:
        """The agents' x coordinates (``None``: the graph has no positions)."""
        ...

    @property
    def y(self) -> list[float] | None:
        """The agents' y coordinates (``None``: the graph has no positions)."""
        ...

    def positions(self) -> tuple[list[float], list[float]]:
        """``(x, y)``; raises :class:`~wospp_des.errors.TopologyError` without positions."""
        ...


class AgentAPI(Protocol):
    """One agent, as a code block sees it (``Agent`` and ``AgentView`` both are one)."""

    index: int
    label: Any
    mem: Any
    alive: bool

    @property
    def timer_at(self) -> int | float | None:
        """Expiry time of the timer, ``None`` if deactivated."""
        ...

    @property
    def now(self) -> int | float:
        """Current simulation time (steps)."""
        ...

    @property
    def params(self) -> Params:
        """The run's timing parameters."""
        ...

    @property
    def phase(self) -> str:
        """``"active"``, ``"refractory"`` or ``"inactive"`` right now."""
        ...

    @property
    def timer_remaining(self) -> int | float | None:
        """Steps until the timer expires, or ``None`` if it is deactivated."""
        ...

    @property
    def pos(self) -> tuple[float, float] | None:
        """The agent's position, or ``None`` on graphs without positions."""
        ...

    def set_timer(self, steps: int) -> None:
        """Set the timer to expire ``steps`` from now."""
        ...

    def random_timer(self) -> None:
        """A fresh timer, uniform in 1..tp_max."""
        ...

    def deactivate_timer(self) -> None:
        """Stop the timer."""
        ...

    def uniform(self) -> float:
        """A keyed uniform draw in [0, 1)."""
        ...

    def randint(self, low: int, high: int) -> int:
        """A keyed uniform integer in ``low..high``."""
        ...

    def go_silent(self) -> None:
        """Leave the active state without broadcasting."""
        ...


class SwarmAPI(Protocol):
    """A simulation, as a primitive's measurements (``sample``, ``summarize``,
    ``agent_table``, ``counters``) and ``begin`` see it, on either engine."""

    graph: nx.Graph
    params: Params
    keys: Keys

    @property
    def now(self) -> int | float:
        """Current simulation time (steps)."""
        ...

    @property
    def agents(self) -> Sequence[AgentAPI]:
        """The agents, in index order (on the vector engine: agent views, when the
        primitive's code blocks run agent by agent)."""
        ...

    @property
    def kernel(self) -> EventCounts:
        """The run's event counts."""
        ...

    @property
    def channel(self) -> ChannelReadings:
        """The channel's positions and ping counts."""
        ...


if TYPE_CHECKING:  # the type checker checks that both engines' objects are what they say

    def _agents(agent: Agent, view: AgentView) -> list[AgentAPI]:
        return [agent, view]

    def _counts(kernel: Kernel, counts: RunCounts) -> list[EventCounts]:
        return [kernel, counts]

    def _channels(channel: Channel, readout: ChannelReadout) -> list[ChannelReadings]:
        return [channel, readout]
