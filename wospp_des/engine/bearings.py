"""Direction of arrival: the bearing a receiver perceives of a ping's sender.

One rule for both engines: the true bearing from the receiver to the sender's position
at broadcast time, plus Gaussian noise (``channel.noise``, a keyed draw of receiver,
sender and time), rounded to one of ``channel.sectors`` sectors, wrapped to
(-pi, pi].
"""

from __future__ import annotations

import math

from wospp_des.engine import rng as keyed
from wospp_des.engine.channel_spec import ChannelSpec

__all__ = ["Bearings"]


class Bearings:
    """The direction-of-arrival rule of one run.

    Parameters
    ----------
    spec
        The channel description (``noise``, ``sectors``).
    noise_key
        The run's keyed stream of bearing noise (``Keys.noise``).
    """

    __slots__ = ("noise", "noise_key", "sector")

    def __init__(self, spec: ChannelSpec, noise_key: int) -> None:
        self.noise = float(spec.noise)
        self.noise_key = noise_key
        #: Width of a sector (radians; 0: exact bearings).
        self.sector = 2.0 * math.pi / spec.sectors if spec.sectors else 0.0

    def perceived(
        self, receiver: int, rx: float, ry: float, sender: int, sx: float, sy: float, now: float
    ) -> float:
        """The bearing ``receiver`` at ``(rx, ry)`` perceives of ``sender`` at ``(sx, sy)``."""
        b = math.atan2(sy - ry, sx - rx)
        if self.noise > 0.0:
            b += self.noise * keyed.normal(self.noise_key, receiver, sender, keyed.time_key(now))
        if self.sector:
            b = round(b / self.sector) * self.sector
        return math.remainder(b, 2.0 * math.pi)
