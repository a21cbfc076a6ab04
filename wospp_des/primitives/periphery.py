"""Estimating one's position in the swarm (paper section 5.6, Algorithm 7).

Every agent keeps a random timer. When it relays, it bins the directions of the pings
it hears into ``bins`` sectors (four of 90 degrees in the paper) and counts them. At
each initiation it decides: at least one bin empty -> it is on the periphery. Until its
first initiation an agent believes it is not (the paper's figure 10a).

Bins are fixed in the agent's frame. With ``orientation = "fixed"`` every agent's
frame is the global one and bin 0 is centred on ``bin_offset`` (default 0: bins centred
on +x, +y, -x, -y, so bearings quantised by ``channel.sectors = 4`` fall in bin
centres). With ``orientation = "random"`` each agent's frame is turned by a keyed
random heading (robots that do not share a compass).

The paper's second approach, distance from the centre: the bins are merged into two
halves, the split that makes them most unequal, and ``distance_score = 1 - min/max``
(:func:`~wospp_des.primitives.spatial.distance_score`; 0 at the centre, 1 at the
edge). It is computed from the same counts, for every agent, in every run.

Ground truth (:func:`~wospp_des.primitives.spatial.periphery_truth`): option
``truth = "hull"`` (default; distance to the convex hull boundary below
``truth_depth``, default 1 r: one perception range) or ``"empty_disc"`` (an empty
disc of radius ``truth_alpha`` touches the agent). Only alive agents count.

In the paper's sparse swarm (figure 10: N = 100, R_s = 4 r, mean degree about 6)
many interior agents, too, have a 90-degree sector without neighbours, so about 70 %
of agents end up believing they are on the periphery: measured precision about 0.65
and recall about 0.75 against the default truth. That is little better than chance:
58 % of the agents are truly peripheral (the base rate), so calling every agent
peripheral gets precision 0.58 and recall 1. Against the base rate, Algorithm 7's
Matthews correlation (MCC) is 0.14-0.15 (sd 0.12-0.15 over seeds; 20-30 seeds, at 3
and at 10 tp_max).

Beyond the paper (1-bit variants, figure-10 swarm, 10 tp_max; MCC mean over 20 seeds,
fixed rules on seeds 0-19, rules with a tuned threshold re-measured on fresh seeds
100-119; none is an option here, none reaches MCC 0.5):

* the half-bins variant (one 180-degree half, two adjacent bins, empty): 0.19
  (24-35 % called peripheral; with 8-16 bins 0.21-0.23); ``bins = 2``: 0.17;
* largest angular gap between the directions heard above 180-200 degrees: 0.20-0.22;
* the paper's distance score above a threshold (0.7): 0.31;
* the length of the mean direction of all pings heard (the swarm-centre estimate's
  resultant) above 0.65: 0.44 (tuning seeds) / 0.40 (fresh);
* the same over waves, one unit vector per relay (more waves weigh equally, not more
  neighbours), above 0.7: 0.49 / 0.45 (sd 0.21 over seeds), the best found;
* no wave from the half facing away from the swarm-centre estimate (share below 0.1):
  0.42 / 0.45; each wave's direction replaced by the mean of its neighbour's angular
  sector: 0.52 / 0.45; combinations with the angular gap: no gain.

The limit is the 1-bit wave itself: a wave arrives from the upstream neighbour, so the
agent's few (about 6) neighbour directions dominate what it hears. The same resultant
computed from the true directions to every other agent reaches MCC 0.89, so the truth
is not the limit.

Metrics (sampled): ``periphery_precision``, ``periphery_recall`` (NaN when nothing is
predicted / true), ``periphery_frac`` (fraction of agents that believe they are on the
periphery) and ``distance_spearman`` (Spearman correlation of ``distance_score`` with
the true distance to the centroid, agents with at least one ping). Summary: the last
sample of each plus ``periphery_f1`` and ``n_periphery_true``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from wospp_des.engine import rng as keyed
from wospp_des.engine.primitive import Metric, Option, Primitive
from wospp_des.errors import ConfigError
from wospp_des.primitives.spatial import (
    distance_score,
    periphery_truth,
    precision_recall,
    spearman,
)

if TYPE_CHECKING:
    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import SwarmAPI
    from wospp_des.engine.channel import Ping

__all__ = ["Periphery", "PeripheryState", "bin_index"]


def bin_index(bearing: float, bins: int, offset: float) -> int:
    """Bin of ``bearing`` among ``bins`` equal sectors, bin 0 centred on ``offset``."""
    width = 2.0 * math.pi / bins
    a = math.fmod(bearing - offset + width / 2.0, 2.0 * math.pi)
    if a < 0.0:
        a += 2.0 * math.pi
    return min(int(a / width), bins - 1)


class PeripheryState:
    """Per-agent memory: ping counts per bin, the frame's heading, the decision."""

    __slots__ = ("counts", "heading", "periphery")

    def __init__(self, bins: int, heading: float) -> None:
        self.counts = [0] * bins
        self.heading = heading
        self.periphery = False


class Periphery(Primitive):
    """Algorithm 7: an empty direction bin at initiation means "on the periphery".

    Options
    -------
    bins
        Number of direction bins (even, >= 2; the paper uses 4).
    orientation
        ``"fixed"`` (all agents share the global frame) or ``"random"`` (keyed random
        heading per agent).
    bin_offset
        Centre of bin 0 in the agent's frame (radians; default 0).
    truth
        Ground truth: ``"hull"`` or ``"empty_disc"``.
    truth_depth
        ``"hull"``: hull-boundary distance below which an agent is peripheral (1.0).
    truth_alpha
        ``"empty_disc"``: empty disc radius (1.0).
    """

    name = "periphery"
    about = "Paper 5.6, Algorithm 7: an empty direction bin in a cycle means 'on the periphery'."
    option_specs = (
        Option(
            "bins",
            "even integer >= 2",
            "Direction bins (sectors) pings are counted in; the paper uses 4.",
            "bins",
        ),
        Option(
            "orientation",
            '"fixed" or "random"',
            "fixed: every agent's bins are in the "
            "global frame; random: turned by a keyed random heading per agent (no shared "
            "compass).",
        ),
        Option("bin_offset", "finite number", "Centre of bin 0 in the agent's frame.", "rad"),
        Option(
            "truth",
            '"hull" or "empty_disc"',
            "Ground truth of the periphery: distance to "
            "the convex hull's boundary below truth_depth, or an empty disc of radius "
            "truth_alpha touches the agent.",
        ),
        Option(
            "truth_depth",
            "number >= 0",
            'truth = "hull": depth below which an agent is on the periphery.',
            "r",
        ),
        Option("truth_alpha", "number > 0", 'truth = "empty_disc": radius of the empty disc.', "r"),
    )
    metric_specs = (
        Metric(
            "periphery_precision",
            "both",
            "Of the agents that believe they are on the periphery, the fraction that are.",
            "fraction",
            nan="no agent believes it",
        ),
        Metric(
            "periphery_recall",
            "both",
            "Of the agents on the periphery, the fraction that believe it.",
            "fraction",
            nan="no agent is on the periphery",
        ),
        Metric(
            "periphery_frac",
            "both",
            "Fraction of alive agents that believe they are on the periphery.",
            "fraction",
        ),
        Metric(
            "distance_spearman",
            "both",
            "Spearman correlation of distance_score (1 - "
            "min/max of the two most unequal half-plane counts) with the true distance to "
            "the centroid, agents with a ping.",
            nan="fewer than two agents with a ping, or no variation",
        ),
        Metric(
            "periphery_f1",
            "summary",
            "F1 score of precision and recall.",
            "fraction",
            nan="precision or recall is NaN, or both are 0",
        ),
        Metric(
            "n_periphery_true", "summary", "Alive agents on the true periphery.", "agents", "int"
        ),
    )
    #: Vector form (wospp_des.engine.vector): these code blocks run agent by agent on
    #: the vector engine's agent views, so directions and their sums are the same code.
    vector_agents = True
    needs_direction = True
    options = {
        "bins": 4,
        "orientation": "fixed",
        "bin_offset": 0.0,
        "truth": "hull",
        "truth_depth": 1.0,
        "truth_alpha": 1.0,
    }

    def validate(self) -> None:
        """Check ``bins`` (even, >= 2), ``orientation``, ``bin_offset`` and the truth options."""
        o = self.opts
        b = o["bins"]
        if not isinstance(b, int) or isinstance(b, bool) or b < 2 or b % 2:
            raise ConfigError(
                f"primitive.bins must be an even integer >= 2, got {b!r}", key="params.bins"
            )
        if o["orientation"] not in ("fixed", "random"):
            raise ConfigError(
                f"primitive.orientation must be 'fixed' or 'random', got {o['orientation']!r}",
                key="params.orientation",
            )
        if o["truth"] not in ("hull", "empty_disc"):
            raise ConfigError(
                f"primitive.truth must be 'hull' or 'empty_disc', got {o['truth']!r}",
                key="params.truth",
            )
        for key in ("bin_offset", "truth_depth", "truth_alpha"):
            v = o[key]
            if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
                raise ConfigError(
                    f"primitive.{key} must be a finite number, got {v!r}", key=f"params.{key}"
                )
        if o["truth_depth"] < 0 or o["truth_alpha"] <= 0:
            raise ConfigError(
                "primitive.truth_depth must be >= 0 and truth_alpha > 0", key="params.truth_depth"
            )

    def begin(self, sim: SwarmAPI) -> None:
        """Keys, truth cache and the periphery frames."""
        self._key = sim.keys.primitive
        self._truth_cache: tuple[tuple[int, ...], np.ndarray] | None = None
        self._frames: list[tuple[float, np.ndarray]] = []

    def setup(self, agent: Agent) -> None:
        """Fresh bin counts with a fixed or keyed random heading, and a random timer."""
        heading = 0.0
        if self.opts["orientation"] == "random":
            heading = 2.0 * math.pi * keyed.uniform(self._key, agent.index, 1)
        agent.mem = PeripheryState(self.opts["bins"], heading)
        agent.random_timer()

    def initiate(self, agent: Agent) -> None:
        """Decide from the last cycle: an empty bin means the agent is on the periphery."""
        m = agent.mem
        m.periphery = min(m.counts) == 0
        agent.random_timer()

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """Count each ping in its bearing's bin."""
        m = agent.mem
        offset = self.opts["bin_offset"] + m.heading
        bins = self.opts["bins"]
        for p in pings:
            b = p.bearing  # always set: the primitive needs direction sensing
            if b is not None:
                m.counts[bin_index(b, bins, offset)] += 1

    # -- measurement ------------------------------------------------------------
    def _alive(self, sim: SwarmAPI) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        idx = np.array([a.index for a in sim.agents if a.alive], dtype=int)
        return (
            idx,
            np.asarray(sim.channel.x, dtype=float)[idx],
            np.asarray(sim.channel.y, dtype=float)[idx],
        )

    def truth(self, sim: SwarmAPI) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the alive agents and their ground-truth periphery flags."""
        idx, x, y = self._alive(sim)
        key = tuple(idx.tolist())
        cache = self._truth_cache
        if cache is not None and cache[0] == key and not self.mobile:
            return idx, cache[1]
        o = self.opts
        t = periphery_truth(x, y, o["truth"], o["truth_depth"], o["truth_alpha"])
        self._truth_cache = (key, t)
        return idx, t

    def scores(self, sim: SwarmAPI) -> np.ndarray:
        """``distance_score`` of every agent (NaN before its first ping)."""
        return distance_score(np.array([a.mem.counts for a in sim.agents], dtype=float))

    def _measure(self, sim: SwarmAPI) -> dict[str, float]:
        idx, truth = self.truth(sim)
        if idx.size == 0:
            return {}
        pred = np.array([sim.agents[i].mem.periphery for i in idx], dtype=bool)
        precision, recall = precision_recall(pred, truth)
        _, x, y = self._alive(sim)
        dist = np.hypot(x - x.mean(), y - y.mean())
        return {
            "periphery_precision": precision,
            "periphery_recall": recall,
            "periphery_frac": float(pred.mean()),
            "distance_spearman": spearman(self.scores(sim)[idx], dist),
        }

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """Record the periphery flags and measure them against the truth."""
        self._frames.append(
            (sim.now, np.array([bool(a.mem.periphery) for a in sim.agents], dtype=bool))
        )
        return self._measure(sim)

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """Precision, recall and F1 against the true periphery."""
        out: dict[str, Any] = self._measure(sim)
        p = out.get("periphery_precision", math.nan)
        r = out.get("periphery_recall", math.nan)
        out["periphery_f1"] = 2 * p * r / (p + r) if p + r > 0 else math.nan
        out["n_periphery_true"] = int(self.truth(sim)[1].sum())
        return out

    def agent_history(self, sim: SwarmAPI) -> pd.DataFrame:
        """Per-agent decision at every sample time: ``time, agent, periphery``."""
        labels = [a.label for a in sim.agents]
        if not self._frames:
            return pd.DataFrame({"time": [], "agent": [], "periphery": []})
        return pd.DataFrame(
            {
                "time": np.repeat([t for t, _ in self._frames], len(labels)),
                "agent": labels * len(self._frames),
                "periphery": np.concatenate([f for _, f in self._frames]),
            }
        )

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """Periphery flags, truth and scores per agent."""
        idx, truth = self.truth(sim)
        true_flag = [False] * len(sim.agents)
        for i, t in zip(idx.tolist(), truth.tolist(), strict=True):
            true_flag[i] = bool(t)
        scores = self.scores(sim)
        return {
            "periphery": [bool(a.mem.periphery) for a in sim.agents],
            "periphery_true": true_flag,
            "distance_score": scores.tolist(),
            "counts": [list(a.mem.counts) for a in sim.agents],
        }
