"""Order-independent random numbers: counter-based draws keyed by what they are for.

A discrete-event run processes simultaneous events in some order. If random draws came
from one shared stream, that order would leak into the results. Instead every draw is a
pure function of a *key*: the run's seed, the purpose of the draw (initial timer, loss
on a link, delay on a link, angular noise, ...) and integers that identify it (an agent
and that agent's draw counter; a sender, receiver and broadcast time). The same key
gives the same number in any processing order, and a vectorised engine can reproduce
a run bit for bit.

The mixing function is SplitMix64's finaliser applied to a running 64-bit state; it is
implemented twice, once on Python integers (:func:`uniform`) and once on numpy uint64
arrays (:func:`uniform_array`). The two agree exactly (tested). Per-purpose 64-bit keys
come from :class:`numpy.random.SeedSequence`, so user seeds of any size are accepted.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np

__all__ = [
    "PURPOSES",
    "Keys",
    "mix",
    "mix_array",
    "normal",
    "time_key",
    "topology_rng",
    "uniform",
    "uniform_array",
    "uniform_arrays",
    "uniform_next",
]

_MASK = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15
_M1 = 0xBF58476D1CE4E5B9
_M2 = 0x94D049BB133111EB
_INV53 = 1.0 / (1 << 53)

#: Named purposes of draws; each gets its own key derived from the run seed.
PURPOSES = (
    "timer",  # timer draws by code blocks: (agent, draw counter)
    "loss",  # per-link, per-ping loss: (sender, receiver, broadcast time)
    "delay",  # per-link, per-ping delay: (sender, receiver, broadcast time)
    "noise",  # angular noise of direction of arrival: (receiver, sender, time)
    "primitive",  # primitive-specific draws: (agent, draw counter)
    "fault",  # agent faults and joins
    "burst",  # Gilbert-Elliott link states and their losses: (sender, receiver, step, tag)
    "clock",  # local clocks: drift (agent, 0), walk (agent, 1, step), jitter (agent, 2, n)
)


def _fmix(z: int) -> int:
    z = ((z ^ (z >> 30)) * _M1) & _MASK
    z = ((z ^ (z >> 27)) * _M2) & _MASK
    return z ^ (z >> 31)


def mix(key: int, *ints: int) -> int:
    """Hash a key and a tuple of non-negative integers to a 64-bit integer."""
    z = key
    for i in ints:
        z = _fmix((z + _GOLDEN + (i & _MASK)) & _MASK)
    return z


def uniform(key: int, *ints: int) -> float:
    """A uniform number in [0, 1) that is a pure function of ``key`` and ``ints``."""
    return (mix(key, *ints) >> 11) * _INV53


def uniform_next(key: int, i: int) -> float:
    """``uniform(key, i)`` for one integer, without the tuple: for keys prefixed by :func:`mix`.

    ``uniform_next(mix(key, a, b), i) == uniform(key, a, b, i)`` exactly.
    """
    return (_fmix((key + _GOLDEN + (i & _MASK)) & _MASK) >> 11) * _INV53


def normal(key: int, *ints: int) -> float:
    """A standard normal number keyed like :func:`uniform` (Box-Muller on two draws)."""
    u1 = uniform(key, *ints, 0)
    u2 = uniform(key, *ints, 1)
    return math.sqrt(-2.0 * math.log1p(-u1)) * math.cos(2.0 * math.pi * u2)


def _fmix_array(z: np.ndarray) -> np.ndarray:
    z = (z ^ (z >> np.uint64(30))) * np.uint64(_M1)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(_M2)
    return z ^ (z >> np.uint64(31))


def uniform_array(key: int, head: tuple[int, ...], last: np.ndarray) -> np.ndarray:
    """Vectorised :func:`uniform`: ``uniform(key, *head, x)`` for every ``x`` in ``last``.

    ``uniform_array(k, (a, b), xs)[j] == uniform(k, a, b, xs[j])`` exactly.
    """
    z = mix(key, *head)
    with np.errstate(over="ignore"):
        zz = np.uint64((z + _GOLDEN) & _MASK) + np.asarray(last, dtype=np.uint64)
        zz = _fmix_array(zz)
    return (zz >> np.uint64(11)).astype(np.float64) * _INV53


def mix_array(key: int | np.ndarray, ints: np.ndarray) -> np.ndarray:
    """Vectorised :func:`mix` of one position: ``mix(key, ints[j])`` (per-element keys too).

    The 64-bit state a compiled loop continues from (:mod:`wospp_des.engine.vector.compiled`).
    """
    with np.errstate(over="ignore"):
        zz = np.asarray(key, dtype=np.uint64) + np.uint64(_GOLDEN)
        return _fmix_array(zz + np.asarray(ints).astype(np.uint64))


def uniform_arrays(key: int | np.ndarray, *ints: int | np.ndarray) -> np.ndarray:
    """Vectorised :func:`uniform` over several positions at once (for the vector engine).

    Each of ``ints`` is a non-negative integer or an integer array; arrays broadcast
    against each other. ``uniform_arrays(k, a, b, c)[j] == uniform(k, a[j], b, c[j])``
    exactly, whichever positions are arrays. ``key`` may be an array of per-element
    keys too (e.g. a per-agent state from :func:`mix_array`: ``uniform_arrays(
    mix_array(k, a), d)[j] == uniform(k, a[j], d[j])``).
    """
    z: int | np.ndarray = key
    with np.errstate(over="ignore"):
        for i in ints:
            if isinstance(z, int) and not isinstance(i, np.ndarray):
                z = _fmix((z + _GOLDEN + (int(i) & _MASK)) & _MASK)
                continue
            zz = np.asarray(z, dtype=np.uint64) + np.uint64(_GOLDEN)
            z = _fmix_array(zz + np.asarray(i).astype(np.uint64))
    z = np.asarray(z, dtype=np.uint64)
    return (z >> np.uint64(11)).astype(np.float64) * _INV53


def time_key(t: float) -> int:
    """Map a simulation time to a non-negative integer for keying draws.

    Integer times map to themselves; other times to their IEEE-754 bit pattern with
    the top bit set, so they never collide with integer times.
    """
    if t == int(t) and t >= 0:
        return int(t)
    return int(np.float64(t).view(np.uint64)) | (1 << 63)


@dataclass(slots=True, eq=False, init=False)
class Keys:
    """The per-purpose 64-bit keys of one run, derived from its seed.

    One attribute per entry of :data:`PURPOSES` (``timer``, ``loss``, ...): the key of
    that purpose, from the seed's :class:`~numpy.random.SeedSequence` spawned with
    ``1000 + i`` for the ``i``-th purpose.

    Parameters
    ----------
    seed
        Any non-negative integer or a :class:`numpy.random.SeedSequence`.

    Attributes
    ----------
    seed
        The seed as a :class:`~numpy.random.SeedSequence`.

    Examples
    --------
    >>> keys = Keys(7)
    >>> 0.0 <= uniform(keys.timer, 3, 0) < 1.0
    True
    """

    seed: np.random.SeedSequence
    timer: int
    loss: int
    delay: int
    noise: int
    primitive: int
    fault: int
    burst: int
    clock: int

    def __init__(self, seed: int | np.random.SeedSequence) -> None:
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        self.seed = ss
        self.timer = _purpose_key(ss, "timer")
        self.loss = _purpose_key(ss, "loss")
        self.delay = _purpose_key(ss, "delay")
        self.noise = _purpose_key(ss, "noise")
        self.primitive = _purpose_key(ss, "primitive")
        self.fault = _purpose_key(ss, "fault")
        self.burst = _purpose_key(ss, "burst")
        self.clock = _purpose_key(ss, "clock")

    def generator(self, purpose: str) -> np.random.Generator:
        """A numpy Generator for bulk draws made once, up front (e.g. building a topology)."""
        ss = self.seed
        idx = zlib.crc32(purpose.encode())
        return np.random.default_rng(
            np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, idx))
        )


def _purpose_key(ss: np.random.SeedSequence, purpose: str) -> int:
    """The 64-bit key of ``purpose`` (an entry of :data:`PURPOSES`) under seed ``ss``."""
    i = PURPOSES.index(purpose)
    child = np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, 1000 + i))
    return int(child.generate_state(1, dtype=np.uint64)[0])


def topology_rng(seed: int | np.random.SeedSequence) -> np.random.Generator:
    """The Generator a run with ``seed`` uses to build its random topology."""
    return Keys(seed).generator("topology")
