"""Estimating the number of swarm members (paper section 5.5, Algorithm 6).

Each agent counts the pings it relays. When its timer fires it stores the count as one
cycle's estimate, resets the count and draws a new random timer. Its opinion ``N_est``
is the mean of its stored counts. Waves that collide are missed, so the estimate is
below the true N (the paper reports N_est ≈ 34 for N = 50).

Metrics: ``n_est_mean`` and ``n_est_std`` over agents, sampled; an agent with no
stored count yet contributes 0, as in the paper's figure 8 (with ``correct``, also
``n_est_corr_mean`` over the agents that have a corrected estimate, NaN while none has,
and ``n_est_corr_valid``, their share). Summary: ``n_est_mean``,
``n_est_std``, ``n_true``, ``n_est_dev`` (``(n_est_mean - n_true) / n_true``) and
``n_err_pct`` (the paper's percentage deviation, ``100 * (n_true - n_est_mean) /
n_true``).

Option ``window``: the estimate is the mean of the last ``window`` stored counts
instead of all of them, so it follows a swarm that loses or gains members within about
``window`` cycles (the paper's full mean, the default ``None``, adapts ever more
slowly as counts accumulate).

Option ``correct``: each agent also keeps a collision-corrected estimate ``n_est_corr``
(:mod:`wospp_des.primitives.size_correction`). From its own activation times it keeps the
gaps longer than the quiet threshold ``t_activate + t_ref + quiet_margin``: after such
a quiet spell the wait for the next wave is the wait for the next timer to expire
anywhere, which collisions do not change, and its law (uniform timers in
``1..tp_max``) gives N by maximum likelihood (:func:`~wospp_des.primitives.size_correction.quiet_size`).
An agent with fewer than ``min_quiet`` quiet gaps (a saturated swarm) has no corrected
estimate (NaN); the default of 100 makes the estimate's relative standard error
(about ``1 / sqrt(quiet gaps)``, per agent in the agent table as ``n_est_corr_se``)
at most about 10 %. Summary, with the option: ``n_est_corr_mean`` and
``n_est_corr_std`` over agents that have one, ``n_est_corr_valid`` (their fraction),
``quiet_gaps_mean`` (quiet gaps per agent) and ``n_corr_err_pct``
(``100 * (n_true - n_est_corr_mean) / n_true``). The default (``correct = false``)
leaves the primitive exactly as it was.
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np

from wospp_des.engine.params import Params
from wospp_des.engine.primitive import Metric, Option, Primitive
from wospp_des.errors import ConfigError
from wospp_des.primitives.size_correction import (
    DEFAULT_MARGIN,
    DEFAULT_MIN_QUIET,
    quiet_size,
    quiet_size_se,
    residual_hazard_one,
)

if TYPE_CHECKING:
    import pandas as pd

    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import SwarmAPI
    from wospp_des.engine.channel import Ping

__all__ = ["CorrectedSizeState", "SizeEstimation", "SizeState"]


class SizeState:
    """Per-agent memory: the running count and the stored cycle counts (as sum, n)."""

    __slots__ = ("count", "n_cycles", "recent", "started", "total")

    def __init__(self, window: int | None = None) -> None:
        self.started = False
        self.count = 0
        self.total = 0
        self.n_cycles = 0
        self.recent: deque[int] | None = deque(maxlen=window) if window else None

    def store(self, count: int) -> None:
        """Store one cycle's count."""
        self.total += count
        self.n_cycles += 1
        if self.recent is not None:
            self.recent.append(count)

    @property
    def n_est(self) -> float:
        """The agent's estimate: the mean of its stored counts (0 before the first).

        With a window, the mean of the last ``window`` stored counts.
        """
        if self.recent is not None:
            return sum(self.recent) / len(self.recent) if self.recent else 0.0
        return self.total / self.n_cycles if self.n_cycles else 0.0


class CorrectedSizeState(SizeState):
    """:class:`SizeState` plus what the corrected estimate needs.

    The time of the last activation (relay or initiation) and two running sums over the
    quiet gaps (activation gaps longer than the quiet threshold): their number and
    their summed residual hazard (:func:`~wospp_des.primitives.size_correction.residual_hazard`).
    """

    __slots__ = ("last_activation", "quiet_h", "quiet_n")

    def __init__(self, window: int | None = None) -> None:
        super().__init__(window)
        self.last_activation: float | None = None
        self.quiet_n = 0
        self.quiet_h = 0.0

    def activated(self, now: float, threshold: float, tp_max: float, discrete: bool) -> None:
        """Record an activation at ``now``; a gap above ``threshold`` is a quiet gap."""
        if self.last_activation is not None:
            excess = now - self.last_activation - threshold
            if excess > 0:
                self.quiet_n += 1
                self.quiet_h += residual_hazard_one(excess, tp_max - threshold, discrete)
        self.last_activation = now

    def n_est_corr(self, min_quiet: int) -> float:
        """The corrected estimate (NaN with fewer than ``min_quiet`` quiet gaps)."""
        return float(quiet_size(self.quiet_n, self.quiet_h, min_quiet=min_quiet))


def _whole_steps(sim, threshold: float) -> bool:
    """True if every activation falls on a whole step (quiet gaps are then geometric)."""
    p = sim.params
    if not all(float(v).is_integer() for v in (p.t_activate, p.t_ref, threshold)):
        return False
    delay = sim.channel_spec.delay
    if isinstance(delay, int | float):
        whole = float(delay).is_integer()
    else:
        dist = delay.get("dist") if isinstance(delay, dict) else getattr(delay, "dist", None)
        whole = dist == "uniform_int"
    if not whole:
        return False
    return all(float(d).is_integer() for _, _, d in sim.graph.edges(data="delay", default=0))


class SizeEstimation(Primitive):
    """Algorithm 6: count relays per own cycle; the estimate is their mean.

    Options (type, meaning, unit): :attr:`option_specs`; metrics: :attr:`metric_specs`
    (``wospp primitives size_estimation`` prints both).
    """

    name = "size_estimation"
    options = {
        "skip_first": False,
        "window": None,
        "correct": False,
        "quiet_margin": DEFAULT_MARGIN,
        "min_quiet": DEFAULT_MIN_QUIET,
    }
    about = "Paper 5.5, Algorithm 6: each agent counts the waves of its own cycles to estimate N."
    option_specs = (
        Option(
            "skip_first",
            "boolean",
            "Do not store the first (partial) cycle's count; the paper stores every cycle.",
        ),
        Option(
            "window",
            "integer >= 1, or absent",
            "Estimate from the last window stored "
            "counts only, so it follows a changing swarm; absent: the mean of all counts "
            "(the paper's).",
            "cycles",
        ),
        Option(
            "correct",
            "boolean",
            "Also keep the collision-corrected estimate n_est_corr "
            "(quiet-gap maximum likelihood, wospp_des.primitives.size_correction).",
        ),
        Option(
            "quiet_margin",
            "number >= 0",
            "Steps beyond t_activate + t_ref after which an "
            "activation gap counts as quiet (the corrected estimate's one calibrated "
            "parameter).",
            "steps",
        ),
        Option(
            "min_quiet",
            "integer >= 1",
            "Quiet gaps an agent needs before it gives a "
            "corrected estimate (relative standard error about 1 / sqrt(min_quiet)).",
            "gaps",
        ),
    )
    _corr = "with correct = true"
    metric_specs = (
        Metric(
            "n_est_mean",
            "both",
            "Mean estimate N_est over alive agents (an agent with no stored count yet counts 0).",
            "agents",
        ),
        Metric("n_est_std", "both", "Standard deviation of N_est over alive agents.", "agents"),
        Metric(
            "n_est_corr_mean",
            "both",
            "Mean corrected estimate over the alive agents that have one.",
            "agents",
            nan="no agent has min_quiet quiet gaps yet",
            when=_corr,
        ),
        Metric(
            "n_est_corr_valid",
            "both",
            "Fraction of alive agents that have a corrected estimate.",
            "fraction",
            nan="no alive agent",
            when=_corr,
        ),
        Metric("n_true", "summary", "Alive agents at the horizon (the true N).", "agents", "int"),
        Metric(
            "n_est_dev", "summary", "Relative deviation (n_est_mean - n_true) / n_true.", "fraction"
        ),
        Metric(
            "n_err_pct",
            "summary",
            "The paper's percentage deviation 100 (n_true - n_est_mean) / n_true.",
            "%",
        ),
        Metric(
            "n_est_corr_std",
            "summary",
            "Standard deviation of the corrected estimates.",
            "agents",
            nan="no agent has a corrected estimate",
            when=_corr,
        ),
        Metric("quiet_gaps_mean", "summary", "Quiet gaps per alive agent.", "gaps", when=_corr),
        Metric(
            "n_corr_err_pct",
            "summary",
            "100 (n_true - n_est_corr_mean) / n_true.",
            "%",
            nan="no agent has a corrected estimate",
            when=_corr,
        ),
    )
    del _corr

    def validate(self) -> None:
        """Check ``window``, ``skip_first``, ``correct``, ``quiet_margin`` and ``min_quiet``."""
        w = self.opts["window"]
        if w is not None and (not isinstance(w, int) or isinstance(w, bool) or w < 1):
            raise ConfigError(
                f"primitive.window must be an integer >= 1 or absent, got {w!r}",
                key="params.window",
            )
        if not isinstance(self.opts["correct"], bool):
            raise ConfigError(
                f"primitive.correct must be true or false, got {self.opts['correct']!r}",
                key="params.correct",
            )
        m = self.opts["quiet_margin"]
        if isinstance(m, bool) or not isinstance(m, int | float) or not m >= 0:
            raise ConfigError(
                f"primitive.quiet_margin must be a number >= 0, got {m!r}",
                key="params.quiet_margin",
            )
        k = self.opts["min_quiet"]
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ConfigError(
                f"primitive.min_quiet must be an integer >= 1, got {k!r}", key="params.min_quiet"
            )

    def check_params(self, params: Params) -> None:
        """The corrected estimate needs ``tp_max > t_activate + t_ref + quiet_margin + 1``."""
        threshold = float(params.t_activate + params.t_ref + self.opts["quiet_margin"])
        if self.opts["correct"] and threshold >= params.tp_max - 1:
            raise ConfigError(
                f"primitive.correct needs tp_max > t_activate + t_ref + quiet_margin + 1 = "
                f"{threshold + 1:g}, got tp_max = {params.tp_max}",
                key="params.correct",
            )

    def begin(self, sim: SwarmAPI) -> None:
        """Fix the quiet threshold and whether timers are discrete."""
        p = sim.params
        self._correct = bool(self.opts["correct"])
        self._threshold = float(p.t_activate + p.t_ref + self.opts["quiet_margin"])
        # only the corrected estimate uses it; scanning the edges costs seconds at 10^5
        self._discrete = self._correct and _whole_steps(sim, self._threshold)
        self.check_params(p)

    def setup(self, agent: Agent) -> None:
        """Fresh count state and a random timer."""
        agent.mem = (CorrectedSizeState if self._correct else SizeState)(self.opts["window"])
        agent.random_timer()

    def initiate(self, agent: Agent) -> None:
        """Store the cycle's wave count (not the first cycle's with ``skip_first``) and start a new
        cycle.
        """
        m = agent.mem
        if m.started or not self.opts["skip_first"]:
            m.store(m.count)
        m.started = True
        m.count = 0
        agent.random_timer()
        if self._correct:
            m.activated(agent.now, self._threshold, agent.params.tp_max, self._discrete)

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """Count the wave; the corrected estimate also notes the quiet gap before it."""
        agent.mem.count += 1
        if self._correct:
            agent.mem.activated(agent.now, self._threshold, agent.params.tp_max, self._discrete)

    def _estimates(self, sim) -> np.ndarray:
        return np.array([a.mem.n_est for a in sim.agents if a.alive], dtype=float)

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """Mean and spread of the estimates (and of the corrected ones)."""
        est = self._estimates(sim)
        out = {"n_est_mean": float(est.mean()), "n_est_std": float(est.std())}
        if self._correct:
            corr = self._corrected([a for a in sim.agents if a.alive])
            valid = corr[np.isfinite(corr)]
            out["n_est_corr_mean"] = float(valid.mean()) if valid.size else math.nan
            out["n_est_corr_valid"] = valid.size / corr.size if corr.size else math.nan
        return out

    def _corrected(self, agents) -> np.ndarray:
        return np.array(
            [a.mem.n_est_corr(self.opts["min_quiet"]) for a in agents],
            dtype=float,
        )

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """Final estimates against the number of agents alive."""
        est = self._estimates(sim)
        n = int(sum(1 for a in sim.agents if a.alive))
        mean = float(est.mean())
        out = {
            "n_est_mean": mean,
            "n_est_std": float(est.std()),
            "n_true": n,
            "n_est_dev": (mean - n) / n,
            "n_err_pct": 100.0 * (n - mean) / n,
        }
        if self._correct:
            alive = [a for a in sim.agents if a.alive]
            corr = self._corrected(alive)
            valid = corr[np.isfinite(corr)]
            corr_mean = float(valid.mean()) if valid.size else math.nan
            out.update(
                n_est_corr_mean=corr_mean,
                n_est_corr_std=float(valid.std()) if valid.size else math.nan,
                n_est_corr_valid=valid.size / corr.size if corr.size else math.nan,
                quiet_gaps_mean=float(np.mean([a.mem.quiet_n for a in alive])) if alive else 0.0,
                n_corr_err_pct=100.0 * (n - corr_mean) / n,
            )
        return out

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """Each agent's estimate and cycle count (and corrected estimate)."""
        table = {
            "n_est": [a.mem.n_est for a in sim.agents],
            "cycles": [a.mem.n_cycles for a in sim.agents],
        }
        if self._correct:
            table["n_est_corr"] = self._corrected(sim.agents).tolist()
            table["n_est_corr_se"] = [
                float(quiet_size_se(a.mem.quiet_n, a.mem.quiet_h)) for a in sim.agents
            ]
            table["quiet_gaps"] = [a.mem.quiet_n for a in sim.agents]
        return table

    # -- vector form (wospp_des.engine.vector): the same blocks on arrays of agents ----
    #: Its vector forms keep run state in per-agent arrays: runs batch (vector.batch).
    vector_batch = True
    #: tp_max is read through vs.random_timer and vs.tp_max_of only: it may vary in a batch.
    vector_batch_tp_max = True

    def vector_setup(self, vs) -> None:
        """Vector form of :meth:`setup`."""
        n = vs.n
        self.v_started = np.zeros(n, dtype=bool)
        self.v_count = np.zeros(n, dtype=np.int64)
        self.v_total = np.zeros(n, dtype=np.int64)
        self.v_cycles = np.zeros(n, dtype=np.int64)
        w = self.opts["window"]
        self.v_recent = np.zeros((n, w), dtype=np.int64) if w else None
        if self._correct:
            self.v_last = np.full(n, -1, dtype=np.int64)
            self.v_quiet_n = np.zeros(n, dtype=np.int64)
            self.v_quiet_h = np.zeros(n, dtype=float)
        vs.random_timer(np.arange(n))

    def _v_activated(self, vs, agents) -> None:
        """:meth:`CorrectedSizeState.activated` for each of ``agents`` (now)."""
        last = self.v_last[agents]
        seen = last >= 0
        excess = (vs.now - last[seen]) - self._threshold
        quiet = agents[seen][excess > 0]
        if quiet.size:
            # tp_max of each agent's run (one value outside a batch of runs)
            spans = np.broadcast_to(vs.tp_max_of(quiet) - self._threshold, quiet.shape)
            pairs = zip(excess[excess > 0].tolist(), spans.tolist(), strict=True)
            h = [residual_hazard_one(x, span, self._discrete) for x, span in pairs]
            self.v_quiet_n[quiet] += 1
            self.v_quiet_h[quiet] += np.asarray(h, dtype=float)
        self.v_last[agents] = vs.now

    def vector_initiate(self, vs, agents) -> None:
        """Vector form of :meth:`initiate`."""
        store = agents if not self.opts["skip_first"] else agents[self.v_started[agents]]
        counts = self.v_count[store]
        self.v_total[store] += counts
        if self.v_recent is not None:
            w = self.v_recent.shape[1]
            self.v_recent[store, self.v_cycles[store] % w] = counts
        self.v_cycles[store] += 1
        self.v_started[agents] = True
        self.v_count[agents] = 0
        vs.random_timer(agents)
        if self._correct:
            self._v_activated(vs, agents)

    def vector_relay(self, vs, agents, pings) -> None:
        """Vector form of :meth:`relay`."""
        self.v_count[agents] += 1
        if self._correct:
            self._v_activated(vs, agents)

    def _v_estimates(self, vs) -> np.ndarray:
        if self.v_recent is not None:  # integer sums: exact, whichever rows are summed
            k, sums = np.minimum(self.v_cycles, self.v_recent.shape[1]), self.v_recent.sum(axis=1)
        else:
            k, sums = self.v_cycles, self.v_total
        est = np.zeros(vs.n)
        ok = k > 0
        est[ok] = sums[ok] / k[ok]
        return est

    def _v_corrected(self, vs) -> np.ndarray:
        return quiet_size(self.v_quiet_n, self.v_quiet_h, min_quiet=self.opts["min_quiet"])

    def vector_sample(self, vs) -> dict[str, float]:
        """Vector form of :meth:`sample`."""
        est = self._v_estimates(vs)[vs.alive]
        out = {"n_est_mean": float(est.mean()), "n_est_std": float(est.std())}
        if self._correct:
            corr = self._v_corrected(vs)[vs.alive]
            valid = corr[np.isfinite(corr)]
            out["n_est_corr_mean"] = float(valid.mean()) if valid.size else math.nan
            out["n_est_corr_valid"] = valid.size / corr.size if corr.size else math.nan
        return out

    def vector_sample_runs(self, vs, runs) -> list[dict[str, float]] | None:
        """:meth:`vector_sample` of several ``runs`` of a batch ``vs`` at once (or None)."""
        stats = None if self._correct else vs.mean_std_by_run(self._v_estimates(vs), runs)
        pairs = zip(*stats, strict=True) if stats is not None else None
        return None if pairs is None else [{"n_est_mean": m, "n_est_std": s} for m, s in pairs]

    def vector_summarize(self, vs, metrics) -> dict[str, Any]:
        """Vector form of :meth:`summarize`."""
        est = self._v_estimates(vs)[vs.alive]
        n = int(np.count_nonzero(vs.alive))
        mean = float(est.mean())
        out = {
            "n_est_mean": mean,
            "n_est_std": float(est.std()),
            "n_true": n,
            "n_est_dev": (mean - n) / n,
            "n_err_pct": 100.0 * (n - mean) / n,
        }
        if self._correct:
            corr = self._v_corrected(vs)[vs.alive]
            valid = corr[np.isfinite(corr)]
            corr_mean = float(valid.mean()) if valid.size else math.nan
            quiet = self.v_quiet_n[vs.alive]
            out.update(
                n_est_corr_mean=corr_mean,
                n_est_corr_std=float(valid.std()) if valid.size else math.nan,
                n_est_corr_valid=valid.size / corr.size if corr.size else math.nan,
                quiet_gaps_mean=float(np.mean(quiet.tolist())) if n else 0.0,
                n_corr_err_pct=100.0 * (n - corr_mean) / n,
            )
        return out

    def vector_agent_table(self, vs) -> dict[str, list]:
        """Vector form of :meth:`agent_table`."""
        table = {"n_est": self._v_estimates(vs).tolist(), "cycles": self.v_cycles.tolist()}
        if self._correct:
            table["n_est_corr"] = self._v_corrected(vs).tolist()
            table["n_est_corr_se"] = [
                float(v) for v in quiet_size_se(self.v_quiet_n, self.v_quiet_h).tolist()
            ]
            table["quiet_gaps"] = self.v_quiet_n.tolist()
        return table
