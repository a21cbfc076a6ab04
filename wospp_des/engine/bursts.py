"""Bursty loss: the Gilbert-Elliott chain of every directed link, advanced lazily.

One rule for both engines (DESIGN section 6). A link's two-state chain (good/bad) is
first seen in its stationary state (a keyed draw of sender and receiver); when a ping
uses it at a later step, the chain is brought to that step with one keyed draw on the
k-step transition probability (:meth:`GilbertElliott.p_bad_after
<wospp_des.engine.channel_spec.GilbertElliott.p_bad_after>`, keyed by the link and the
step it arrives at); then the ping is lost with the state's loss probability (keyed by
the link and the broadcast time). Draws come from the ``burst`` stream, independent of
the Bernoulli ones, so results do not depend on the order of events.

:class:`BurstChains` keeps the state per link in a dictionary and decides the pings of
one broadcast (the SimPy engine); :class:`BurstArrays` keeps it per edge in arrays and
decides the pings of many broadcasts at once (the vector engine), with the same draws.
"""

from __future__ import annotations

import math

import numpy as np

from wospp_des.engine import rng as keyed
from wospp_des.engine.channel_spec import GilbertElliott

__all__ = ["BurstArrays", "BurstChains"]


class BurstChains:
    """The chains of a run's links, by link ``sender * n + receiver``.

    Parameters
    ----------
    model
        The chain's parameters.
    key
        The run's ``burst`` key (``Keys.burst``).
    n
        Number of agents.
    """

    def __init__(self, model: GilbertElliott, key: int, n: int) -> None:
        self.model = model
        self.key = key
        self.n = n
        #: link -> (bad, step of that state); a link enters when a ping first uses it
        self.state: dict[int, tuple[bool, int]] = {}

    def lost(self, sender: int, now: float, targets: list[int]) -> list[bool]:
        """Which pings of ``sender``'s broadcast at ``now`` to ``targets`` the chains lose."""
        ge = self.model
        key = self.key
        state = self.state
        uniform = keyed.uniform
        step = math.floor(now)
        tkey = keyed.time_key(now)
        n = self.n
        lg, lb = ge.loss_good, ge.loss_bad
        pi_bad = ge.pi_bad
        out = []
        for r in targets:
            link = sender * n + r
            seen = state.get(link)
            if seen is None:
                bad = uniform(key, sender, r) < pi_bad
                state[link] = (bad, step)
            else:
                bad, k0 = seen
                if step != k0:
                    bad = uniform(key, sender, r, step, 0) < ge.p_bad_after(bad, step - k0)
                    state[link] = (bad, step)
            p = lb if bad else lg
            out.append(p >= 1.0 or (p > 0.0 and uniform(key, sender, r, tkey, 1) < p))
        return out


class BurstArrays:
    """The chains of a run's links, by edge index (CSR order), for many pings at once.

    Parameters
    ----------
    model
        The chain's parameters.
    key
        The run's ``burst`` key (``Keys.burst``).
    n_edges
        Number of directed links.
    """

    def __init__(self, model: GilbertElliott, key: int, n_edges: int) -> None:
        self.model = model
        self.key = key
        self.bad = np.zeros(n_edges, dtype=bool)
        #: step of each link's state (-1: not seen yet)
        self.step = np.full(n_edges, -1, dtype=np.int64)

    def lost(self, t: int, snd: np.ndarray, recv: np.ndarray, eidx: np.ndarray) -> np.ndarray:
        """Which pings sent at step ``t`` on edges ``eidx`` (from ``snd`` to ``recv``)
        the chains lose; each edge carries at most one of them (a sender broadcasts at
        most once an instant)."""
        ge = self.model
        key = self.key
        bad = self.bad[eidx]
        k0 = self.step[eidx]
        new = k0 < 0
        if new.any():
            bad[new] = keyed.uniform_arrays(key, snd[new], recv[new]) < ge.pi_bad
        moved = ~new & (k0 != t)
        if moved.any():
            idx = np.flatnonzero(moved)
            probs = np.array(
                [
                    ge.p_bad_after(b, t - k)
                    for b, k in zip(bad[idx].tolist(), k0[idx].tolist(), strict=True)
                ],
                dtype=np.float64,
            )
            bad[idx] = keyed.uniform_arrays(key, snd[idx], recv[idx], t, 0) < probs
        self.bad[eidx] = bad
        self.step[eidx] = t
        p = np.where(bad, ge.loss_bad, ge.loss_good)
        hit = p >= 1.0
        maybe = (p > 0.0) & ~hit
        if maybe.any():
            u = keyed.uniform_arrays(key, snd[maybe], recv[maybe], keyed.time_key(t), 1)
            hit[maybe] = u < p[maybe]
        return hit
