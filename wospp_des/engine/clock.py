"""Local clocks (``[clock]``, SimPy engine): drift, a random walk of it, jitter, a tick.

Agent i keeps a local clock with L_i(0) = 0 and dL_i/dt = 1 + d_i(t)·10⁻⁶ (t the
model's global time, d_i its drift in ppm). Every timer of the agent loop -- the
timer a code block sets (``set_timer``, ``random_timer``), ``t_activate`` and
``t_ref`` -- is a duration in the agent's local time: it expires when the local clock
has advanced by it. With ``tick`` > 0 the local expiry is rounded up to the next
multiple of ``tick`` (a timer's resolution). Each broadcast then leaves after a
processing delay drawn uniformly in [0, ``jitter``] (global units).

The drift: ``drift_ppm`` is a number (every agent the same) or a distribution
(``{dist = "normal", sd = 20, mean = 0}``, ``{dist = "uniform", low = -40, high = 40}``)
drawn once per agent. With ``walk_ppm`` > 0 it walks: at every multiple of
``walk_every`` (global units) d_i changes by a uniform draw in ±``walk_ppm`` and is
clipped to ±``max_ppm`` (INET's random-drift oscillator); the starting drift is
clipped to ±``max_ppm`` too. Values are valid within ±:data:`MAX_PPM`.

Draws are keyed (:mod:`wospp_des.engine.rng`, purpose ``"clock"``): the starting drift
by (agent, 0), the walk's steps by (agent, 1, step), the jitter of an agent's n-th
broadcast by (agent, 2, n) -- the same seed gives the same clocks whatever the order
of events or the number of workers.

:class:`ClockSpec` checks a ``[clock]`` table, :class:`Clocks` keeps the clocks of a
run and :class:`ClockAgent` is the agent loop on them. With drift 0, no walk, no
jitter and no tick every time is the one an ideal clock gives, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from wospp_des.engine import rng as keyed
from wospp_des.engine.agent import Agent
from wospp_des.engine.primitive import did_you_mean
from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    from wospp_des.engine.simulation import Simulation

__all__ = ["CLOCK_KEYS", "MAX_PPM", "ClockAgent", "ClockSpec", "Clocks"]

#: Keys of ``[clock]``.
CLOCK_KEYS = ("drift_ppm", "walk_ppm", "walk_every", "max_ppm", "jitter", "tick")
#: Largest drift (ppm) a clock may have: RC oscillators of small robots drift by percents.
MAX_PPM = 100_000.0
_DISTS = {"normal": ("dist", "sd", "mean"), "uniform": ("dist", "low", "high")}
#: A local expiry within this fraction of a tick above a tick counts as on it.
_TICK_SLACK = 1e-9


def _number(value: Any, key: str, *, low: float = 0.0, high: float = math.inf) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if ok and math.isfinite(value) and low <= value <= high:
        return float(value)
    bound = f"in [{low:g}, {high:g}]" if math.isfinite(high) else f">= {low:g}"
    raise ConfigError(f"{key} must be a finite number {bound}, got {value!r}", key=key)


@dataclass(frozen=True)
class ClockSpec:
    """A checked ``[clock]`` section (meanings in the module docstring).

    Attributes
    ----------
    drift
        ``("fixed", d)``, ``("normal", sd, mean)`` or ``("uniform", low, high)``, in ppm.
    walk_ppm, walk_every, max_ppm
        The random walk of the drift (``walk_ppm = 0``: none).
    jitter
        Largest processing delay before a broadcast (global units).
    tick
        Timer resolution (local units; 0: exact).
    """

    drift: tuple[Any, ...] = ("fixed", 0.0)
    walk_ppm: float = 0.0
    walk_every: float = 0.0
    max_ppm: float = MAX_PPM
    jitter: float = 0.0
    tick: float = 0.0

    @classmethod
    def from_dict(cls, table: Mapping[str, Any]) -> ClockSpec:
        """Check a ``[clock]`` table.

        Raises
        ------
        ConfigError
            Naming the key: an unknown key or distribution, a value that is negative
            (jitter, tick, walk), not finite, or beyond ±:data:`MAX_PPM`.
        """
        for key in table:
            if key not in CLOCK_KEYS:
                raise ConfigError(
                    f"clock.{key}: unknown key{did_you_mean(str(key), CLOCK_KEYS)}; "
                    f"keys of [clock]: {', '.join(CLOCK_KEYS)}",
                    key=f"clock.{key}",
                )
        drift = _drift(table.get("drift_ppm", 0.0))
        walk = _number(table.get("walk_ppm", 0.0), "clock.walk_ppm", high=MAX_PPM)
        every, bound = 0.0, MAX_PPM
        if walk > 0:
            for key in ("walk_every", "max_ppm"):
                if key not in table:
                    raise ConfigError(
                        f"clock.{key} is missing: a random walk (walk_ppm > 0) needs "
                        "walk_every (global units) and max_ppm (its bound)",
                        key=f"clock.{key}",
                    )
            every = _number(table["walk_every"], "clock.walk_every")
            if every <= 0:
                raise ConfigError(
                    f"clock.walk_every must be > 0, got {table['walk_every']!r}",
                    key="clock.walk_every",
                )
            bound = _number(table["max_ppm"], "clock.max_ppm", high=MAX_PPM)
        elif "max_ppm" in table or "walk_every" in table:
            for key in ("walk_every", "max_ppm"):
                if key in table:
                    _number(
                        table[key], f"clock.{key}", high=MAX_PPM if key == "max_ppm" else math.inf
                    )
        return cls(
            drift=drift,
            walk_ppm=walk,
            walk_every=every,
            max_ppm=bound,
            jitter=_number(table.get("jitter", 0.0), "clock.jitter"),
            tick=_number(table.get("tick", 0.0), "clock.tick"),
        )


def _drift(value: Any) -> tuple[Any, ...]:
    """The checked ``drift_ppm``: a number or a distribution table."""
    key = "clock.drift_ppm"
    if not isinstance(value, Mapping):
        return ("fixed", _number(value, key, low=-MAX_PPM, high=MAX_PPM))
    dist = value.get("dist")
    if dist not in _DISTS:
        shown = f"{dist!r}" + (did_you_mean(dist, tuple(_DISTS)) if isinstance(dist, str) else "")
        raise ConfigError(
            f"{key}.dist must be one of {', '.join(_DISTS)}, got {shown}", key=f"{key}.dist"
        )
    allowed = _DISTS[dist]
    for k in value:
        if k not in allowed:
            raise ConfigError(
                f"{key}.{k}: unknown key for dist {dist!r}; keys: {', '.join(allowed)}",
                key=f"{key}.{k}",
            )
    if dist == "normal":
        if "sd" not in value:
            raise ConfigError(f"{key}.sd is missing (ppm)", key=f"{key}.sd")
        sd = _number(value["sd"], f"{key}.sd", high=MAX_PPM)
        mean = _number(value.get("mean", 0.0), f"{key}.mean", low=-MAX_PPM, high=MAX_PPM)
        return ("normal", sd, mean)
    for k in ("low", "high"):
        if k not in value:
            raise ConfigError(f"{key}.{k} is missing (ppm)", key=f"{key}.{k}")
    low = _number(value["low"], f"{key}.low", low=-MAX_PPM, high=MAX_PPM)
    high = _number(value["high"], f"{key}.high", low=-MAX_PPM, high=MAX_PPM)
    if high < low:
        raise ConfigError(f"{key}.high must be >= low, got {high!r} < {low!r}", key=f"{key}.high")
    return ("uniform", low, high)


class Clocks:
    """The local clocks of one run's agents.

    Parameters
    ----------
    spec
        The ``[clock]`` section.
    key
        The run's key of purpose ``"clock"`` (:class:`~wospp_des.engine.rng.Keys`).
    n
        Number of agents.
    """

    def __init__(self, spec: ClockSpec, key: int, n: int) -> None:
        self.spec = spec
        self.key = key
        self.jitter = spec.jitter
        self.tick = spec.tick
        self._walk = spec.walk_ppm > 0
        bound = spec.max_ppm if self._walk else MAX_PPM
        #: Each agent's drift at time 0 (ppm).
        self.start_ppm = [min(max(self._draw(i), -bound), bound) for i in range(n)]
        # per agent, the walk's epoch k at the last commit, its local start time and drift
        self._epoch = [0] * n
        self._l0 = [0.0] * n
        self._ppm = list(self.start_ppm)
        self._rate = [1.0 + d * 1e-6 for d in self.start_ppm]
        # an agent whose clock is the ideal one: times computed as without clocks
        exact = not self._walk and spec.tick == 0
        self._ideal = [exact and r == 1.0 for r in self._rate]

    def _draw(self, i: int) -> float:
        kind, a, *rest = self.spec.drift
        if kind == "fixed":
            return a
        if kind == "normal":
            return rest[0] + a * keyed.normal(self.key, i, 0)
        return a + (rest[0] - a) * keyed.uniform(self.key, i, 0)

    def _step(self, i: int, k: int, ppm: float) -> float:
        """The drift of epoch ``k`` from that of epoch ``k - 1``."""
        spec = self.spec
        step = spec.walk_ppm * (2.0 * keyed.uniform(self.key, i, 1, k) - 1.0)
        return min(max(ppm + step, -spec.max_ppm), spec.max_ppm)

    def constant(self, i: int) -> bool:
        """Whether agent ``i``'s clock is neither ideal nor walking: ``L = t * rate``."""
        return not self._walk and not self._ideal[i]

    def ideal(self, i: int) -> bool:
        """Whether agent ``i``'s clock is the ideal one (no drift, no walk, no tick)."""
        return self._ideal[i]

    def rate(self, i: int) -> float:
        """Agent ``i``'s starting rate ``1 + d_i·1e-6`` (its rate throughout without a walk)."""
        return self._rate[i]

    def drift_path(self, i: int, steps: int) -> list[float]:
        """Agent ``i``'s drift (ppm) in walk epochs ``0..steps`` (all the start one without a walk)."""
        path = [self.start_ppm[i]]
        for k in range(1, steps + 1):
            path.append(self._step(i, k, path[-1]) if self._walk else path[-1])
        return path

    def drift_at(self, i: int, t: float) -> float:
        """Agent ``i``'s drift (ppm) at global time ``t``."""
        if not self._walk:
            return self.start_ppm[i]
        return self.drift_path(i, int(t // self.spec.walk_every))[-1]

    def _commit(self, i: int, now: float) -> None:
        """Move agent ``i``'s walk state to the epoch holding ``now`` (times only grow)."""
        w = self.spec.walk_every
        k, l0, ppm = self._epoch[i], self._l0[i], self._ppm[i]
        while now >= (k + 1) * w:
            l0 += w * (1.0 + ppm * 1e-6)
            k += 1
            ppm = self._step(i, k, ppm)
        self._epoch[i], self._l0[i], self._ppm[i] = k, l0, ppm

    def local(self, i: int, t: float) -> float:
        """Agent ``i``'s local time at global time ``t`` (``t`` at or after the last commit)."""
        if not self._walk:
            return t * self._rate[i]
        w = self.spec.walk_every
        k, l0, ppm = self._epoch[i], self._l0[i], self._ppm[i]
        while t >= (k + 1) * w:
            l0 += w * (1.0 + ppm * 1e-6)
            k += 1
            ppm = self._step(i, k, ppm)
        return l0 + (t - k * w) * (1.0 + ppm * 1e-6)

    def _global(self, i: int, target: float) -> float:
        """The global time at which agent ``i``'s local clock reads ``target``."""
        if not self._walk:
            return target / self._rate[i]
        w = self.spec.walk_every
        k, l0, ppm = self._epoch[i], self._l0[i], self._ppm[i]
        while True:
            rate = 1.0 + ppm * 1e-6
            end = l0 + w * rate
            if target <= end:
                return k * w + (target - l0) / rate
            l0 = end
            k += 1
            ppm = self._step(i, k, ppm)

    def expiry(self, i: int, now: float, start: float, duration: float) -> float:
        """Global time a timer of ``duration`` local units started at ``start`` expires.

        ``now`` is the current time (``start >= now``); the local expiry is rounded up
        to the next ``tick``.
        """
        if self._ideal[i]:
            return start + duration  # the ideal clock's arithmetic (and number types)
        if self._walk:
            self._commit(i, now)
        target = _on_tick(self.local(i, start) + duration, self.tick)
        return self._global(i, target)


def _on_tick(target: float, tick: float) -> float:
    """A local expiry rounded up to the next multiple of ``tick`` (unchanged if 0)."""
    if tick > 0:
        x = target / tick
        n = math.floor(x)
        if x - n > _TICK_SLACK:
            n += 1
        target = n * tick
    return target


class ClockAgent(Agent):
    """The agent loop with a local clock: timers in local time, jittered broadcasts.

    The kernel drives it as it drives :class:`~wospp_des.engine.agent.Agent`; when it
    becomes active it plans its broadcast (``t_activate`` in local time, plus the
    jitter) and its refractory end (``t_ref`` in local time after the broadcast).
    """

    __slots__ = (
        "_bc_at",
        "_clock",
        "_const",
        "_ideal",
        "_jitter",
        "_jkey",
        "_rate",
        "_ref_end",
        "_sent_jitter",
        "_tick",
    )

    def __init__(self, sim: Simulation, index: int, label: Any) -> None:
        clocks = sim.clocks
        assert clocks is not None  # a simulation with [clock] builds these agents
        self._clock: Clocks = clocks
        self._bc_at = 0.0
        self._ref_end = 0.0
        self._sent_jitter = 0
        self._jitter = clocks.jitter
        # the key of this agent's jitter draws less the draw's number: uniform_next(_jkey, n)
        # is uniform(key, index, 2, n): one mixing step instead of three
        self._jkey = keyed.mix(clocks.key, index, 2)
        # an ideal clock adds durations; a constant drift (local time t * rate, then
        # the tick) is computed inline; a walking drift asks the clocks
        self._ideal = clocks.ideal(index)
        self._const = clocks.constant(index)
        self._tick = clocks.tick
        self._rate = clocks.rate(index)
        super().__init__(sim, index, label)

    def _file_broadcast(self, now: float) -> None:
        """The broadcast at the time :meth:`_plan` computed on the local clock."""
        inst = self._kernel.instant(self._bc_at)
        self._bpending = inst.time  # the time the kernel runs it
        inst.broadcasts.append(self)

    def _expiry(self, now: float, start: float, duration: float) -> float:
        """:meth:`Clocks.expiry` for this agent, its two common cases inline."""
        if self._ideal:
            return start + duration
        if self._const:
            r = self._rate
            target = start * r + duration
            tick = self._tick
            if tick > 0:
                target = _on_tick(target, tick)
            return target / r
        return self._clock.expiry(self.index, now, start, duration)

    def _plan(self, now: float) -> None:
        """Just activated: plan the broadcast and the refractory end after it."""
        t = self._expiry(now, now, self._t_act)
        jitter = self._jitter
        if jitter > 0:
            t += jitter * keyed.uniform_next(self._jkey, self._sent_jitter)
            self._sent_jitter += 1
        self._bc_at = t
        end = self._ref_end = self._expiry(now, t, self._t_ref)
        self._busy[self.index] = end

    def hear(self, raw: list[tuple], now: float, ordered: bool) -> None:
        """As :meth:`Agent.hear`; an agent that becomes active plans its broadcast."""
        was = self._active
        Agent.hear(self, raw, now, ordered)
        if self._active and not was:
            self._plan(now)

    def expire(self, gen: int) -> None:
        """As :meth:`Agent.expire`; an agent that becomes active plans its broadcast."""
        was = self._active
        Agent.expire(self, gen)
        if self._active and not was:
            self._plan(self.env.now)

    def broadcast_due(self, now: float) -> None:
        """As :meth:`Agent.broadcast_due`, refractory until the planned end."""
        kernel = self._kernel
        sent = kernel.n_broadcasts
        Agent.broadcast_due(self, now)
        if kernel.n_broadcasts == sent:
            return
        self.broadcasts += 1  # counted for energy accounting, as CountingAgent does
        end = self._ref_end
        self._ref_done += (end - now) - self._t_ref  # the local t_ref in global time
        self._busy[self.index] = end
        rec = self._rec
        if rec is not None:
            rec.withdraw(self._inactive_row)
            self._inactive_row = rec.event(end, self.index, "inactive", self._wave)

    def set_timer(self, steps: float) -> None:
        """Set the timer to expire ``steps`` local units from now."""
        if not steps > 0:
            raise ConfigError(f"timer must be set to a positive number of steps, got {steps!r}")
        self._gen += 1
        now = self.env.now
        t = self._expiry(now, now, steps)
        self.timer_at = t
        self._kernel.add_timer(t, self, self._gen)
