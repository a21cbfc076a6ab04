"""What a channel is: the validated description of loss, delay and direction sensing.

:class:`ChannelSpec` (the ``[channel]`` table of a config) with its delay
distributions (:class:`DelayDistribution`) and bursty-loss chains
(:class:`GilbertElliott`), and :class:`Ping`, what a code block learns from one heard
ping. Pure values, checked when built; :mod:`wospp_des.engine.channel` runs them over
a graph.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wospp_des.errors import ConfigError

__all__ = [
    "BLANK_PING",
    "DELAY_DISTRIBUTIONS",
    "EDGE_LOSS_RULES",
    "GE_KEYS",
    "LOSS_MODELS",
    "ChannelSpec",
    "DelayDistribution",
    "GilbertElliott",
    "Ping",
]

DELAY_DISTRIBUTIONS = ("uniform", "uniform_int", "exponential")
#: How a link's own ``p_loss`` attribute and the global ``p_loss`` combine.
EDGE_LOSS_RULES = ("combine", "override", "ignore")
#: Values of ``channel.loss_model``.
LOSS_MODELS = ("bernoulli", "gilbert_elliott")
#: Keys of a ``[channel.gilbert_elliott]`` table (the first two are required).
GE_KEYS = ("p_good_bad", "p_bad_good", "loss_good", "loss_bad")


@dataclass(frozen=True)
class DelayDistribution:
    """A per-link, per-ping random delay, sampled by inverse transform of a keyed uniform.

    Parameters
    ----------
    dist
        ``"uniform"`` (continuous on [low, high]), ``"uniform_int"`` (integers
        low..high inclusive) or ``"exponential"`` (``low`` plus an exponential of mean
        ``mean``).
    low, high, mean
        The distribution's parameters (steps).
    """

    dist: str
    low: float = 0.0
    high: float = 0.0
    mean: float = 1.0

    def __post_init__(self) -> None:
        if self.dist not in DELAY_DISTRIBUTIONS:
            raise ConfigError(
                f"channel.delay.dist must be one of {', '.join(DELAY_DISTRIBUTIONS)}, "
                f"got {self.dist!r}",
                key="channel.delay.dist",
            )
        for name in ("low", "high", "mean"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
                raise ConfigError(
                    f"channel.delay.{name} must be a finite number, got {v!r}",
                    key=f"channel.delay.{name}",
                )
        if self.low < 0:
            raise ConfigError(
                f"channel.delay.low must be >= 0, got {self.low!r}", key="channel.delay.low"
            )
        if self.dist != "exponential" and self.high < self.low:
            raise ConfigError(
                f"channel.delay.high must be >= channel.delay.low, got {self.high!r} < {self.low!r}",
                key="channel.delay.high",
            )
        if self.dist == "uniform_int" and (
            self.low != int(self.low) or self.high != int(self.high)
        ):
            raise ConfigError(
                "channel.delay.low and .high must be integers for uniform_int",
                key="channel.delay.low",
            )
        if self.dist == "exponential" and self.mean <= 0:
            raise ConfigError(
                f"channel.delay.mean must be > 0, got {self.mean!r}", key="channel.delay.mean"
            )

    def sample(self, u: np.ndarray) -> np.ndarray:
        """Delays for uniforms ``u`` in [0, 1)."""
        if self.dist == "uniform":
            return self.low + u * (self.high - self.low)
        if self.dist == "uniform_int":  # whole numbers: integers, as a whole edge delay
            return self.low + np.floor(u * (self.high - self.low + 1)).astype(np.int64)
        return self.low - self.mean * np.log1p(-u)


def _parse_delay(delay: Any) -> float | DelayDistribution:
    if isinstance(delay, DelayDistribution):
        return delay
    if isinstance(delay, Mapping):
        extra = set(delay) - {"dist", "low", "high", "mean"}
        if extra or "dist" not in delay:
            raise ConfigError(
                "channel.delay as a table needs 'dist' and may have 'low', 'high', 'mean'; "
                f"got keys {sorted(delay)}",
                key="channel.delay",
            )
        return DelayDistribution(**dict(delay))
    if not isinstance(delay, int | float) or isinstance(delay, bool) or not math.isfinite(delay):
        raise ConfigError(
            f"channel.delay must be a number of steps or a table, got {delay!r}",
            key="channel.delay",
        )
    if delay < 0:
        raise ConfigError(f"channel.delay must be >= 0, got {delay!r}", key="channel.delay")
    return delay


@dataclass(frozen=True)
class GilbertElliott:
    """Bursty loss: a two-state (good/bad) Markov chain per directed link.

    The chain moves once per step: good -> bad with probability ``p_good_bad``, bad ->
    good with ``p_bad_good``. A ping is lost with ``loss_good`` in the good state and
    ``loss_bad`` in the bad state. The stationary share of bad steps is
    ``pi_bad = p_good_bad / (p_good_bad + p_bad_good)``, so the long-run loss is
    ``pi_bad * loss_bad + (1 - pi_bad) * loss_good`` and a bad spell lasts
    ``1 / p_bad_good`` steps on average.

    Parameters
    ----------
    p_good_bad, p_bad_good
        Transition probabilities per step, in [0, 1]; ``p_bad_good > 0`` (otherwise the
        bad state never ends).
    loss_good, loss_bad
        Loss probability of a ping in each state, in [0, 1] (default 0 and 1).
    """

    p_good_bad: float
    p_bad_good: float
    loss_good: float = 0.0
    loss_bad: float = 1.0

    def __post_init__(self) -> None:
        for name in GE_KEYS:
            v = getattr(self, name)
            if not isinstance(v, int | float) or isinstance(v, bool) or not (0.0 <= v <= 1.0):
                raise ConfigError(
                    f"channel.gilbert_elliott.{name} must be a probability in [0, 1], got {v!r}"
                )
        if self.p_bad_good == 0:
            raise ConfigError(
                "channel.gilbert_elliott.p_bad_good must be > 0: with 0 the bad state never ends"
            )

    @property
    def pi_bad(self) -> float:
        """Stationary probability of the bad state."""
        return self.p_good_bad / (self.p_good_bad + self.p_bad_good)

    @property
    def mean_loss(self) -> float:
        """Long-run loss probability of a ping."""
        pb = self.pi_bad
        return pb * self.loss_bad + (1.0 - pb) * self.loss_good

    def p_bad_after(self, bad: bool, k: int) -> float:
        """Probability that the chain is bad ``k`` steps after being bad (or good).

        The closed form of a two-state chain: ``pi_bad + (1 - pi_bad) * lam**k`` from
        bad and ``pi_bad * (1 - lam**k)`` from good, with ``lam = 1 - p_good_bad -
        p_bad_good``.
        """
        pb = self.pi_bad
        lk = (1.0 - self.p_good_bad - self.p_bad_good) ** k
        return pb + (1.0 - pb) * lk if bad else pb * (1.0 - lk)


def _parse_gilbert_elliott(table: Any) -> GilbertElliott:
    if isinstance(table, GilbertElliott):
        return table
    if not isinstance(table, Mapping):
        raise ConfigError(
            f"channel.gilbert_elliott must be a table with {', '.join(GE_KEYS)}, got {table!r}"
        )
    for key in table:
        if key not in GE_KEYS:
            raise ConfigError(
                f"channel.gilbert_elliott.{key}: unknown key (keys: {', '.join(GE_KEYS)})"
            )
    for key in GE_KEYS[:2]:
        if key not in table:
            raise ConfigError(f"channel.gilbert_elliott.{key} is required")
    return GilbertElliott(**dict(table))


@dataclass(frozen=True, kw_only=True)
class ChannelSpec:
    """How pings travel: loss, delay and direction sensing.

    Parameters
    ----------
    p_loss
        Probability in [0, 1] that a ping is lost on a link, independently per link and
        per ping. How it meets an edge attribute ``p_loss`` is set by ``edge_loss``.
    delay
        Steps from broadcast to arrival: a number (>= 0), or a
        :class:`DelayDistribution` (or a mapping with ``dist`` and its parameters)
        sampled per link and per ping. An edge attribute ``delay`` overrides it.
    noise
        Standard deviation (radians) of Gaussian noise added to the perceived bearing.
    edge_loss
        How an edge attribute ``p_loss`` (a measured link loss) and the global
        ``p_loss`` combine: ``"combine"`` (default) -- independent losses, the link
        keeps a ping with probability ``(1 - p_edge) * (1 - p_loss)``, so the global
        value adds loss on top of measured links (equal to the edge value when the
        global one is 0); ``"override"`` -- the edge value replaces the global one;
        ``"ignore"`` -- edge attributes are ignored.
    sectors
        If > 0, the perceived bearing is quantised to the centre of one of ``sectors``
        equal sectors (sector 0 is centred on bearing 0, i.e. the +x axis).
    loss_model
        ``"bernoulli"`` (default): the independent losses above only.
        ``"gilbert_elliott"``: also bursty loss from a good/bad chain per directed link,
        described by ``gilbert_elliott``; independent of the Bernoulli losses (a ping
        gets through if neither loses it).
    gilbert_elliott
        A :class:`GilbertElliott` or a mapping of its parameters (``p_good_bad``,
        ``p_bad_good``, ``loss_good``, ``loss_bad``); only with
        ``loss_model = "gilbert_elliott"``.
    """

    p_loss: float = 0.0
    delay: Any = 0
    noise: float = 0.0
    sectors: int = 0
    edge_loss: str = "combine"
    loss_model: str = "bernoulli"
    gilbert_elliott: Any = None
    _delay: Any = field(init=False, repr=False, compare=False)
    _ge: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = self.p_loss
        if not isinstance(p, int | float) or isinstance(p, bool) or not 0.0 <= p <= 1.0:
            raise ConfigError(
                f"channel.p_loss must be a probability in [0, 1], got {p!r}", key="channel.p_loss"
            )
        object.__setattr__(self, "_delay", _parse_delay(self.delay))
        n = self.noise
        if (
            not isinstance(n, int | float)
            or isinstance(n, bool)
            or not (n >= 0 and math.isfinite(n))
        ):
            raise ConfigError(
                f"channel.noise must be a finite number >= 0, got {n!r}", key="channel.noise"
            )
        k = self.sectors
        if not isinstance(k, int) or isinstance(k, bool) or k < 0:
            raise ConfigError(
                f"channel.sectors must be an integer >= 0, got {k!r}", key="channel.sectors"
            )
        if self.edge_loss not in EDGE_LOSS_RULES:
            raise ConfigError(
                f"channel.edge_loss must be one of {', '.join(EDGE_LOSS_RULES)}, "
                f"got {self.edge_loss!r}",
                key="channel.edge_loss",
            )
        object.__setattr__(self, "_ge", self._check_loss_model())

    def _check_loss_model(self) -> GilbertElliott | None:
        if self.loss_model not in LOSS_MODELS:
            raise ConfigError(
                f"channel.loss_model must be one of {', '.join(LOSS_MODELS)}, "
                f"got {self.loss_model!r}"
            )
        if self.loss_model == "bernoulli":
            if self.gilbert_elliott is not None:
                raise ConfigError(
                    "channel.gilbert_elliott is given but channel.loss_model is 'bernoulli'; "
                    "set loss_model = 'gilbert_elliott'"
                )
            return None
        if self.gilbert_elliott is None:
            raise ConfigError(
                "channel.gilbert_elliott is missing: loss_model 'gilbert_elliott' needs a "
                "[channel.gilbert_elliott] table with p_good_bad and p_bad_good"
            )
        return _parse_gilbert_elliott(self.gilbert_elliott)

    @property
    def burst_model(self) -> GilbertElliott | None:
        """The parsed Gilbert-Elliott chain, or ``None`` under the Bernoulli model."""
        return self._ge

    @property
    def delay_model(self) -> float | DelayDistribution:
        """The parsed delay: a constant or a :class:`DelayDistribution`."""
        return self._delay


class Ping:
    """What a code block learns from one heard ping: its direction of arrival.

    The protocol is 1-bit: a ping carries no sender id and no wave tag. ``bearing`` is
    the angle (radians, counter-clockwise from +x) from the receiver to the sender at
    broadcast time, after noise and quantisation; ``None`` when the graph has no
    positions, the primitive does not use direction, or the radio superposed the ping
    with others and no sender captured it (:mod:`wospp_des.engine.radio`). A
    directional primitive must skip a ``None`` bearing for direction and still count
    the ping as heard (never NaN: a lost bearing is ``None``). ``payload`` is ``None`` for
    1-bit primitives. Treat pings as read-only: one object may be shared.
    """

    __slots__ = ("bearing", "payload")

    def __init__(self, bearing: float | None, payload: Any = None) -> None:
        self.bearing = bearing
        self.payload = payload

    def __repr__(self) -> str:
        return f"Ping(bearing={self.bearing!r}, payload={self.payload!r})"


#: The ping seen by code blocks that use neither direction nor payload (shared).
BLANK_PING = Ping(None, None)
