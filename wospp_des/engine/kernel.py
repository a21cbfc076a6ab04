"""The event kernel: a SimPy environment plus one bucket of work per instant.

Pings are delivered in bulk. A broadcast does not schedule one SimPy event per
neighbour; it appends its ping to the *instant* at which it arrives, and each instant
that has work costs one SimPy event per phase. Within one instant the phases run in the
order the model prescribes (DESIGN section 2), enforced with SimPy event priorities
(events at equal times run in priority order, then first-in first-out). The phases of
one instant, in order (:class:`Phase`):

0. ``Phase.BEFORE`` -- work that must precede everything else at that time:
   membership changes (:mod:`~wospp_des.engine.faults`) and the phase switches of a
   sequential composition, in the order they were scheduled.
1. ``Phase.DELIVER`` -- refractory ends (implicit: refractory is a timestamp), due
   broadcasts are sent, and the pings arriving now are heard. Agents that hear are
   woken and run their Relay block (SimPy process resumptions at this priority too,
   scheduled during the phase, so they run right after it).
2. ``Phase.TIMER`` -- expired timers fire; agents run their Initiate block. Work a
   primitive schedules here (moves taken at a broadcast, a leader's step) sees the
   broadcasts of the instant already sent.
3. ``Phase.SAMPLE`` -- metrics are sampled, seeing the state at the end of the instant.
4. ``Phase.STOP`` -- the horizon: an instant at the horizon is simulated in full.

Primitives and faults schedule their own work with
:meth:`~wospp_des.engine.simulation.Simulation.call_at` and a :class:`Phase`; the raw
priorities (``PRIO_*``) and :func:`at` are the kernel's own.

An idle agent costs nothing: it sits in its process waiting on one pending
:class:`PhaseEvent`, which the kernel's phases fire when it hears or its timer expires.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from enum import IntEnum
from typing import Any

import simpy
from simpy.core import NORMAL, URGENT

__all__ = [
    "PRIO_DELIVER",
    "PRIO_SAMPLE",
    "PRIO_STOP",
    "PRIO_TIMER",
    "Instant",
    "Kernel",
    "Phase",
    "PhaseEvent",
    "WaveLedger",
]


class Phase(IntEnum):
    """The phases of one instant, in the order they run (see the module docstring).

    The values are the SimPy priorities of the phases: at equal times SimPy processes
    events of lower value first, and events of one phase in the order they were
    scheduled.
    """

    #: Before everything else: membership changes, composition phase switches.
    BEFORE = URGENT
    #: Due broadcasts go out, arriving pings are heard, hearers run their Relay block.
    DELIVER = NORMAL
    #: Expired timers fire (Initiate blocks); primitive work after the broadcasts.
    TIMER = NORMAL + 1
    #: Metrics are sampled: the state at the end of the instant.
    SAMPLE = NORMAL + 2
    #: The horizon (the kernel's own): the last instant has been simulated in full.
    STOP = NORMAL + 3


PRIO_DELIVER = Phase.DELIVER.value
PRIO_TIMER = Phase.TIMER.value
PRIO_SAMPLE = Phase.SAMPLE.value
PRIO_STOP = Phase.STOP.value


class PhaseEvent(simpy.Event):
    """The kernel's events: phase events, triggered when created, and agent wake-ups.

    ``PhaseEvent(env, delay, priority, callback)`` is the equivalent of
    :class:`simpy.Timeout` with an explicit priority (a timeout is always processed
    at normal priority): like it, the event sets its own state as triggered in its
    constructor and schedules itself ``delay`` from now. ``PhaseEvent(env)`` is
    pending, like a plain :class:`simpy.Event`: an agent's process waits on it and
    :meth:`fire` triggers it. One class for both keeps SimPy's event loop, which
    reads every processed event's state, on one event type.

    Parameters
    ----------
    env
        The SimPy environment.
    delay
        Time from now until the event is processed (>= 0); ``None``: a pending event.
    priority
        SimPy priority (a :class:`Phase` value).
    callback
        Called with the event when it is processed, if given.
    """

    def __init__(
        self,
        env: simpy.Environment,
        delay: float | None = None,
        priority: int = NORMAL,
        callback: Callable[[simpy.Event], None] | None = None,
    ) -> None:
        # Inlined from simpy.Event.__init__, as simpy.Timeout does, for speed.
        self.env = env
        if delay is None:
            self.callbacks = []
            return
        self.callbacks = [callback] if callback is not None else []
        self._ok = True  # the same attribute order as fire(), one dict layout
        self._value = None
        # simpy types priority as its NewType EventPriority (an int); a Phase is that int
        env.schedule(self, priority, delay)  # type: ignore[arg-type]

    def fire(self, cause: int) -> None:
        """Trigger a pending event now with value ``cause`` (the deliver phase's priority).

        ``succeed(cause)`` without the check that the event is still pending: an agent
        fires its own wake-up at most once, since it is active from then until its
        process resumes and waits on a fresh one.
        """
        self._ok = True
        self._value = cause
        self.env.schedule(self, PRIO_DELIVER)


class Instant:
    """Work due at one simulation time: broadcasts to send and pings arriving.

    ``deliveries`` maps a receiver index to the pings arriving for it, in the order they
    were sent. Each ping is a tuple ``(sender, wave, x, y, payload, members)`` (``members``:
    the wave's member set, see :class:`WaveLedger`) created once per
    broadcast and shared by all its receivers.

    An instant is its own deliver-phase event: SimPy's event loop reads only an event's
    ``callbacks`` and ``_ok``, so the kernel schedules the bucket itself rather than a
    :class:`PhaseEvent` beside it. With drifting clocks almost every broadcast has an
    instant of its own, and this halves what one costs.
    """

    __slots__ = ("_ok", "broadcasts", "callbacks", "deliveries", "mixed", "time")

    def __init__(self, time: float, callbacks: list) -> None:
        self.time = time
        self.broadcasts: list[Any] = []
        self.deliveries: dict[int, list[tuple]] = {}
        #: True once pings sent at different times (or out of sender order) arrive here.
        self.mixed = False
        #: The deliver phase (a list the kernel shares among its instants; SimPy sets
        #: the attribute to ``None`` once the instant has been processed).
        self.callbacks: list | None = callbacks
        self._ok = True


class _TimerBucket(list):
    """The timers ``(agent, generation)`` expiring at one time; its own timer-phase event.

    As :class:`Instant`, a bucket SimPy schedules and processes like an event.
    """

    __slots__ = ("_ok", "callbacks")

    def __init__(self, callbacks: list) -> None:
        super().__init__()
        self.callbacks: list | None = callbacks
        self._ok = True


def at(env: simpy.Environment, delay: float, priority: int, callback: Callable) -> simpy.Event:
    """Schedule ``callback(event)`` after ``delay`` with an explicit SimPy priority.

    The kernel's own scheduling primitive (a :class:`PhaseEvent`); primitives and
    faults use :meth:`~wospp_des.engine.simulation.Simulation.call_at` instead.
    """
    return PhaseEvent(env, delay, priority, callback)


def _index(agent: Any) -> int:
    return agent.index


class WaveLedger:
    """Counts re-entries: activations for a wave the agent had already taken part in.

    A *re-entry* is an agent becoming active (relay, or initiation) for a wave it has
    already relayed or initiated: the wave came back after the agent's refractory
    period (see ``docs/waves.md``). A wave is the simulator's tag ``(initiator index,
    start time)``; an initiation always starts a new wave, so in practice re-entries are
    relays.

    Who took part. Every wave has one *member set*: the indices of the agents that
    became active for it (plus :data:`REENTERED`, once it has re-entered). The set is
    created at the initiation and travels with the wave: an active agent holds it until
    it broadcasts, and every ping of the wave carries it (the last element of the ping
    tuple), so a relay finds the set of the wave it adopts in the first ping it heard,
    without any look-up. A re-entry is a relay whose agent is already in the set.

    Memory. Nothing else refers to a member set: once the wave has died out (no agent
    active for it, no ping of it in flight) the set is unreachable and reference
    counting frees it at once. Memory is therefore at most the agents taking part in
    the waves alive at one time, however long the run; a circulating wave never dies
    and keeps its one set. The cost is one set test and one set insertion per relay.
    """

    __slots__ = ("reentries", "waves_reentrant")

    #: Marker element of a member set whose wave has re-entered (agent indices are >= 0).
    REENTERED = -1

    def __init__(self) -> None:
        #: Activations for a wave the agent had already taken part in.
        self.reentries = 0
        #: Distinct waves with at least one re-entry.
        self.waves_reentrant = 0

    def reenter(self, members: set) -> None:
        """Count one re-entry of the wave whose member set is ``members``."""
        self.reentries += 1
        if self.REENTERED not in members:
            members.add(self.REENTERED)
            self.waves_reentrant += 1


class Kernel:
    """Owns the clock and the per-instant buckets of one simulation.

    Parameters
    ----------
    env
        The SimPy environment (one per simulation; no state is shared between runs).
    """

    def __init__(self, env: simpy.Environment) -> None:
        self.env = env
        self._instants: dict[float, Instant] = {}
        self._timers: dict[float, _TimerBucket] = {}
        # the callbacks of every instant and timer bucket (never changed by SimPy)
        self._deliver_callbacks = [self._deliver_phase]
        self._timer_callbacks = [self._timer_phase]
        self.current: Instant | None = None
        #: Test hook: a numpy Generator that shuffles simultaneous broadcasts, receivers
        #: and timer expiries, to check that results do not depend on that order.
        self.tie_shuffle: Any = None
        self._bc_time = -1.0
        self._bc_list: list[Any] = []
        self.agents: list[Any] = []
        self.n_initiations = 0
        self.n_relays = 0
        self.n_broadcasts = 0
        self.waves = WaveLedger()
        #: The run's radio (:class:`~wospp_des.engine.radio.Radio`), or ``None``: with
        #: one, the pings arriving at an instant go to it instead of to the agents.
        self.radio: Any = None

    # -- scheduling -------------------------------------------------------------
    def instant(self, time: float) -> Instant:
        """The bucket for ``time`` (now or later), created and scheduled if new."""
        cur = self.current  # while it is delivered, no other bucket has its time
        if cur is not None and cur.time == time:
            return cur
        inst = self._instants.get(time)
        if inst is None:
            env = self.env
            delay = time - env.now
            if env.now + delay != time:  # float rounding: the bucket of when it runs
                return self.instant(env.now + delay)
            inst = self._instants[time] = Instant(time, self._deliver_callbacks)
            # the bucket is its own event (see Instant); simpy types it as an Event
            env.schedule(inst, PRIO_DELIVER, delay)  # type: ignore[arg-type]
        return inst

    def schedule_broadcast(self, time: float, agent: Any) -> None:
        """Queue ``agent``'s broadcast for ``time`` (the bucket of the last call is cached)."""
        if time != self._bc_time:
            self._bc_time = time
            self._bc_list = self.instant(time).broadcasts
        self._bc_list.append(agent)

    def add_timer(self, time: float, agent: Any, gen: int) -> None:
        """Register that ``agent``'s timer (generation ``gen``) expires at ``time``."""
        lst = self._timers.get(time)
        if lst is None:
            env = self.env
            delay = time - env.now
            if env.now + delay != time:  # float rounding: the list of when it runs
                self.add_timer(env.now + delay, agent, gen)
                return
            lst = self._timers[time] = _TimerBucket(self._timer_callbacks)
            # the bucket is its own event (see _TimerBucket)
            env.schedule(lst, PRIO_TIMER, delay)  # type: ignore[arg-type]
        lst.append((agent, gen))

    # -- phases -----------------------------------------------------------------
    def _deliver_phase(self, inst: Instant) -> None:
        now = self.env.now  # the time SimPy computed (inst.time may be an int)
        del self._instants[now]
        self.current = inst
        # Broadcasts go out in agent-index order, so each receiver's pings of this
        # instant arrive sorted by sender: the canonical order, whatever the order in
        # which the agents were scheduled.
        bl = inst.broadcasts
        shuffle = self.tie_shuffle
        if shuffle is not None:
            shuffle.shuffle(bl)
            inst.mixed = True
        elif len(bl) > 1:
            bl.sort(key=_index)
        for agent in bl:
            agent.broadcast_due(now)
        deliveries = inst.deliveries
        radio = self.radio
        if deliveries or radio is not None:
            agents = self.agents
            ordered = not inst.mixed
            items: Iterable[tuple[int, list[tuple]]] = deliveries.items()
            if shuffle is not None:
                items = list(items)
                shuffle.shuffle(items)
            if radio is not None:
                radio.deliver(now, items)  # also the groups that end now, with no arrival
            else:
                for receiver, pings in items:
                    agents[receiver].hear(pings, now, ordered)
        self.current = None

    def _timer_phase(self, due: _TimerBucket) -> None:
        del self._timers[self.env.now]
        if self.tie_shuffle is not None:
            self.tie_shuffle.shuffle(due)
        for agent, gen in due:
            agent.expire(gen)

    def every(self, interval: float, until: float, callback: Callable[[float], None]) -> None:
        """Call ``callback(now)`` at 0, interval, 2*interval, ... <= until, after all else."""

        def tick(_event: simpy.Event) -> None:
            now = self.env.now
            callback(now)
            if now + interval <= until:
                PhaseEvent(self.env, interval, PRIO_SAMPLE, tick)

        PhaseEvent(self.env, 0, PRIO_SAMPLE, tick)

    def call_at(self, time: float, fn: Callable[[], Any], phase: Phase) -> None:
        """Call ``fn()`` at simulation time ``time`` (now or later), in ``phase``.

        Calls for one time and phase run in the order they were scheduled. ``STOP`` is
        the kernel's own: work scheduled there at the horizon would not run.

        Raises
        ------
        ValueError
            If ``time`` is in the past, or ``phase`` is not a :class:`Phase` other than
            ``STOP``.
        """
        delay = time - self.env.now
        if not delay >= 0:
            raise ValueError(f"call_at: time {time!r} is before now ({self.env.now!r})")
        phase = Phase(phase)
        if phase is Phase.STOP:
            raise ValueError("call_at: Phase.STOP is the kernel's own; use SAMPLE or earlier")
        PhaseEvent(self.env, delay, phase.value, lambda _event: fn())

    def stop_at(self, until: float) -> simpy.Event:
        """The event that ends the run at ``until``, after everything else at that time."""
        return PhaseEvent(self.env, until - self.env.now, PRIO_STOP)
