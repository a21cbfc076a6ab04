"""The fixed agent loop of Algorithm 1, as a SimPy process.

Every agent runs the same loop; primitives only supply the Initiate and Relay code
blocks (:class:`wospp_des.primitives.Primitive`). An agent is *inactive*, *active* or
*refractory*:

* it becomes **active** when, inactive, it hears a ping (Relay block runs) or when its
  timer expires (Initiate block runs);
* ``t_activate`` later it **broadcasts** once and is **refractory** for ``t_ref``;
* then it is **inactive** again. Only inactive agents hear pings.

Refractory is a timestamp (``busy_until``), not an event: the end of a refractory
period costs nothing. The process waits on one wake-up event, which the kernel
triggers when the agent hears or its timer fires, and then runs the code block. The
kernel's phase order (see :mod:`wospp_des.engine.kernel`) makes "refractory ends, then pings
are heard, then timers fire" hold at every instant.

Where an agent adopts a wave (a relay in :meth:`Agent.hear`, an initiation in
:meth:`Agent.expire`) it also enters itself in the wave's member set, which the pings
of the wave carry; the kernel's :class:`~wospp_des.engine.kernel.WaveLedger` counts
re-entries: activations for a wave the agent had already taken part in (a wave that
came back after the refractory period, ``docs/waves.md``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from wospp_des.engine import rng as keyed
from wospp_des.engine.channel import BLANK_PING
from wospp_des.engine.kernel import PhaseEvent
from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    from wospp_des.engine.simulation import Simulation

__all__ = ["ACTIVE", "INACTIVE", "REFRACTORY", "Agent"]

INACTIVE = "inactive"
ACTIVE = "active"
REFRACTORY = "refractory"

_RELAY = 1
_INITIATE = 2


class Agent:
    """One swarm member: its place in the loop, its timer, and the primitive's state.

    Code blocks receive the agent and use its public API: :attr:`mem` (the primitive's
    per-agent state), :attr:`now`, the timer methods (:meth:`set_timer`,
    :meth:`random_timer`, :meth:`deactivate_timer`), keyed random draws
    (:meth:`uniform`, :meth:`randint`), :meth:`go_silent`, :attr:`pos` and
    :meth:`move` (mobile channels), and :attr:`payload` for multi-bit variants.

    The kernel drives the loop through :meth:`hear`, :meth:`expire` and
    :meth:`broadcast_due`, and a simulation switches timing with :meth:`set_timing`;
    code blocks do not call these.
    """

    __slots__ = (
        "_active",
        "_bc_done",
        "_bpending",
        "_busy",
        "_channel",
        "_draws",
        "_gen",
        "_inactive_row",
        "_kernel",
        "_ledger",
        "_members",
        "_raw",
        "_rec",
        "_ref_done",
        "_t_act",
        "_t_ref",
        "_wake",
        "_wave",
        "alive",
        "alive_since",
        "alive_time",
        "broadcasts",
        "env",
        "index",
        "label",
        "mem",
        "payload",
        "primitive",
        "sim",
        "timer_at",
    )

    def __init__(self, sim: Simulation, index: int, label: Any) -> None:
        self.sim = sim
        self.env = sim.env
        self.index = index
        self.label = label
        self.primitive = sim.primitive
        self._kernel = sim.kernel
        self._ledger = sim.kernel.waves
        self._members: set | None = None  # member set of the wave while active for it
        self._channel = sim.channel
        self._busy = sim.busy_until
        self._rec = sim.recorder
        self._t_act = sim.params.t_activate
        self._t_ref = sim.params.t_ref
        self._active = False
        self._bpending: float | None = None  # time of the scheduled broadcast
        self._gen = 0
        self._draws = 0
        self._wave: tuple | None = None
        self._raw: list | None = None
        self._inactive_row = -1
        self.timer_at: float | None = None
        self.alive = True
        # energy accounting (wospp_des.engine.energy): counts, never read by the loop;
        # broadcasts are counted by the agents of a run that accounts for energy
        self.broadcasts = 0
        self._ref_done = 0.0  # refractory of the broadcasts up to _bc_done, and cuts
        self._bc_done = 0  # broadcasts before the last switch of t_ref
        self.alive_time = 0.0  # time alive up to the last failure
        self.alive_since = 0.0  # when the agent last became alive
        self.payload: Any = None
        self.mem: Any = None
        self._wake = PhaseEvent(self.env)
        self.env.process(self._loop())

    # -- the loop ----------------------------------------------------------------
    def _loop(self):
        """Wait to be woken, run the matching code block, schedule the broadcast."""
        env = self.env
        prim = self.primitive
        channel = self._channel
        direction = prim.needs_direction
        file_broadcast = self._file_broadcast  # bound once: the hook subclasses change
        while True:
            cause = yield self._wake
            self._wake = PhaseEvent(env)
            if cause == _RELAY:
                raw = self._raw
                self._raw = None
                if direction or channel.carries_payloads:
                    prim.relay(self, channel.pings(self.index, raw, env.now, direction))
                else:
                    prim.relay(self, [BLANK_PING] * len(raw))
            else:
                prim.initiate(self)
            if self._active and self._bpending is None:
                file_broadcast(env.now)

    def _file_broadcast(self, now: float) -> None:
        """Schedule the broadcast of the activation that began at ``now``."""
        t = now + self._t_act
        self._bpending = t
        self._kernel.schedule_broadcast(t, self)

    def _activate(self, now: float) -> None:
        self._active = True
        self._busy[self.index] = now + self._t_act + self._t_ref

    # -- called by the kernel and the simulation -------------------------------------
    def set_timing(self, t_activate: float, t_ref: float) -> None:
        """Use ``t_activate`` and ``t_ref`` for activations from now on.

        Called by :meth:`~wospp_des.engine.simulation.Simulation.set_params`; an
        activation already under way keeps its broadcast time and refractory end.
        """
        self._ref_done = self.refractory_time  # broadcasts so far keep their t_ref
        self._bc_done = self.broadcasts
        self._t_act = t_activate
        self._t_ref = t_ref

    def hear(self, raw: list[tuple], now: float, ordered: bool) -> None:
        """Pings arrive now. Inactive: hear them all and relay. Busy: hear nothing.

        Called by the kernel's deliver phase once per receiver and instant. ``raw``
        holds the kernel's ping tuples ``(sender, wave, x, y, payload, members)``; ``ordered``
        tells whether it is already in sender order (the kernel guarantees it when
        every ping of the instant was sent at one time).
        """
        rec = self._rec
        i = self.index
        if self._active or self._busy[i] > now or not self.alive:
            if rec is not None:
                for p in raw:
                    rec.ping_event(now, i, "busy", p[0], p[1])
            return
        if not ordered and len(raw) > 1:
            raw.sort(key=_sender)
        self._active = True
        self._busy[i] = now + self._t_act + self._t_ref
        self._kernel.n_relays += 1
        first = raw[0]
        self._wave = first[1]
        # Re-entry bookkeeping (see WaveLedger): the ping carries its wave's member set.
        members = self._members = first[5]
        if i in members:
            self._ledger.reenter(members)
        else:
            members.add(i)
        if rec is not None:
            for p in raw:
                rec.ping_event(now, i, "hear", p[0], p[1])
            rec.event(now, i, "relay", self._wave, raw[0][0])
        self._raw = raw
        self._wake.fire(_RELAY)

    def expire(self, gen: int) -> None:
        """The timer of generation ``gen`` expires now (stale generations are ignored).

        Called by the kernel's timer phase for every timer registered for now.
        """
        if gen != self._gen or not self.alive:
            return
        now = self.env.now
        rec = self._rec
        if not self._active and self._busy[self.index] <= now:
            self.timer_at = None
            self._activate(now)
            self._kernel.n_initiations += 1
            self._wave = (self.index, now)
            self._members = {self.index}
            if rec is not None:
                rec.event(now, self.index, "initiate", self._wave)
            self._wake.fire(_INITIATE)
            return
        rule = self.sim.params.expiry
        if rule == "defer":
            t = self._busy[self.index]
            self.timer_at = t
            self._kernel.add_timer(t, self, gen)
            if rec is not None:
                rec.event(now, self.index, "deferred", self._wave)
            return
        self.timer_at = None
        if rule == "skip":
            if rec is not None:
                rec.event(now, self.index, "skipped", self._wave)
            self._wake.fire(_INITIATE)
            return
        # literal: initiate anyway. Active already: both blocks run, one broadcast.
        self._kernel.n_initiations += 1
        if not self._active:
            if rec is not None and self._inactive_row >= 0:
                rec.withdraw(self._inactive_row)
            self._activate(now)
            self._wave = (self.index, now)
            self._members = {self.index}
        if rec is not None:
            rec.event(now, self.index, "initiate", (self.index, now))
        self._wake.fire(_INITIATE)

    def broadcast_due(self, now: float) -> None:
        """The broadcast scheduled for ``now`` is due: send the ping, become refractory.

        Called by the kernel's deliver phase for every broadcast queued for now; a
        broadcast withdrawn since (:meth:`go_silent`, a failure) or superseded sends
        nothing.
        """
        if self._bpending != now:  # withdrawn (go_silent, a fault) or superseded
            return
        self._active = False
        self._bpending = None
        if not self.alive:
            self._members = None
            return
        self._busy[self.index] = now + self._t_ref
        self._kernel.n_broadcasts += 1
        rec = self._rec
        if rec is not None:
            rec.event(now, self.index, "broadcast", self._wave)
            self._inactive_row = rec.event(now + self._t_ref, self.index, "inactive", self._wave)
        members = self._members
        self._members = None  # from now on only the wave's pings hold its member set
        # a pending broadcast always has its wave (set when the agent became active)
        self._channel.transmit(self.index, now, self._wave, self.payload, members)  # type: ignore[arg-type]

    @property
    def refractory_time(self) -> float:
        """Refractory time begun by the agent's broadcasts, less what failures cut (steps).

        Energy accounting (:mod:`wospp_des.engine.energy`) reads it after a run.
        """
        return self._ref_done + (self.broadcasts - self._bc_done) * self._t_ref

    # -- public API for code blocks --------------------------------------------------
    @property
    def now(self) -> float:
        """Current simulation time (steps)."""
        return self.env.now

    @property
    def phase(self) -> str:
        """``"active"``, ``"refractory"`` or ``"inactive"`` right now."""
        if self._active:
            return ACTIVE
        return REFRACTORY if self._busy[self.index] > self.env.now else INACTIVE

    @property
    def params(self):
        """The run's :class:`~wospp_des.engine.params.Params`."""
        return self.sim.params

    @property
    def timer_remaining(self) -> float | None:
        """Steps until the timer expires, or ``None`` if it is deactivated."""
        return None if self.timer_at is None else self.timer_at - self.env.now

    def set_timer(self, steps: float) -> None:
        """Set the timer to expire ``steps`` from now (replacing any running timer)."""
        if not steps > 0:
            raise ConfigError(f"timer must be set to a positive number of steps, got {steps!r}")
        self._gen += 1
        t = self.env.now + steps
        self.timer_at = t
        self._kernel.add_timer(t, self, self._gen)

    def random_timer(self) -> None:
        """Set the timer to a uniform integer in 1..tp_max (the paper's fresh timer)."""
        self.set_timer(self.randint(1, self.sim.params.tp_max))

    def deactivate_timer(self) -> None:
        """Stop the timer: no expiry until a code block sets it again."""
        self._gen += 1
        self.timer_at = None

    def uniform(self) -> float:
        """A keyed uniform draw in [0, 1): a function of (seed, agent, draw counter)."""
        u = keyed.uniform(self.sim.keys.timer, self.index, self._draws)
        self._draws += 1
        return u

    def randint(self, low: int, high: int) -> int:
        """A keyed uniform integer in ``low..high`` inclusive."""
        return low + int(self.uniform() * (high - low + 1))

    def go_silent(self) -> None:
        """Leave the active state without broadcasting (Algorithm 4's "state <- inactive").

        Only effective inside a code block, before the broadcast has been scheduled.
        """
        if self._active and self._bpending is None:
            self._active = False
            self._members = None
            self._busy[self.index] = self.env.now
            if self._rec is not None:
                self._rec.event(self.env.now, self.index, "silent", self._wave)

    @property
    def pos(self) -> tuple[float, float] | None:
        """The agent's position, or ``None`` on graphs without positions."""
        ch = self._channel
        x, y = ch.x, ch.y
        if x is None or y is None:
            return None
        return (x[self.index], y[self.index])

    def move(self, dx: float, dy: float) -> None:
        """Move by ``(dx, dy)`` (needs a mobile channel)."""
        xs, ys = self._channel.positions()
        self._channel.move(self.index, xs[self.index] + dx, ys[self.index] + dy)

    def move_towards(self, bearing: float, step: float) -> None:
        """Move ``step`` along ``bearing`` (radians); negative ``step`` moves away."""
        self.move(step * math.cos(bearing), step * math.sin(bearing))

    def fail(self) -> None:
        """Stop taking part: no sending, no hearing, no timer."""
        now = self.env.now
        if self.alive:  # energy accounting: the time alive ends, refractory is cut
            self.alive_time += now - self.alive_since
            if not self._active and self._busy[self.index] > now:
                self._ref_done -= self._busy[self.index] - now
        self.alive = False
        self._bpending = None
        self._members = None
        self._active = False
        self._gen += 1
        self.timer_at = None
        self._busy[self.index] = math.inf
        rec = self._rec
        if rec is not None:
            row = self._inactive_row
            recorded = rec.time_of(row) if row >= 0 else None
            if recorded is not None and recorded > self.env.now:
                rec.withdraw(row)  # the refractory end recorded in advance never comes
            rec.event(self.env.now, self.index, "fail", None)
        self.primitive.leave(self)

    def join(self) -> None:
        """Start (or resume) taking part; the primitive's ``setup`` runs again."""
        if not self.alive:
            self.alive_since = self.env.now
        self.alive = True
        self._busy[self.index] = self.env.now
        if self._rec is not None:
            self._rec.event(self.env.now, self.index, "join", None)
        self.primitive.setup(self)

    def __repr__(self) -> str:
        return f"Agent({self.label!r}, {self.phase})"


def _sender(ping: tuple) -> int:
    return ping[0]
