"""Many small runs of the vector engine as one array simulation (a batch).

The vector engine pays a fixed cost per instant with work (some dozens of numpy calls
whatever their size), so a swarm of tens of agents gains nothing from arrays. A sweep
has many such runs that differ only in their topology and seed: :func:`run_batch` runs
them together, as one simulation on the disjoint union of their graphs. All the runs
share one clock (their params, hence horizon and sampling times, are equal), so an
instant of the batch is the same instant of every run, and each run's instants are
processed in the order the run alone would process them. Each agent draws with its own
run's keys and its own index within its run, so each run's result is the one it gives
alone, bit for bit; the event counts are kept per agent and added up per run.

A primitive takes part only if its class declares ``vector_batch = True``: a promise
that its vector forms keep all run state in numpy arrays with one row per agent,
updated in place, and read nothing of the simulation but ``n``, ``now``, ``params``,
``alive``, ``labels``, the timer arrays and the draw methods. Each run is then
measured (``vector_sample``, ``vector_summarize``, ``vector_agent_table``) on its own
slice of those arrays.
"""

from __future__ import annotations

import copy
import dataclasses
import heapq
import time as _time
from collections.abc import Sequence
from typing import Any, cast

import numpy as np

from wospp_des.engine import rng as keyed
from wospp_des.engine.channel_spec import DelayDistribution
from wospp_des.engine.params import Params
from wospp_des.engine.primitive import Primitive
from wospp_des.engine.result import Result, parse_horizon
from wospp_des.engine.vector import compiled
from wospp_des.engine.vector.core import ArraySimulation
from wospp_des.engine.vector.inputs import LinkArrays
from wospp_des.engine.vector.simulation import VectorSimulation
from wospp_des.engine.vector.support import runs_per_agent
from wospp_des.engine.vector.views import ChannelReadout
from wospp_des.engine.vector.waves import WaveTable
from wospp_des.errors import ConfigError

__all__ = ["batch_problem", "run_batch"]

#: Agent arrays each run of a batch sees a slice of (``wave_i`` and ``wave_t``, which
#: hold global indices and are kept only with a trace, are not among them).
_AGENT_ARRAYS = ("alive", "active", "busy", "bpending", "draws", "timer_at")
#: A refractory end no instant reaches (the agents of a run past its horizon).
_NEVER = np.iinfo(np.int64).max // 4
# rows of the per-agent event counts
_BROADCASTS, _RELAYS, _INITIATIONS, _LOST = range(4)


def batch_problem(simulations: Sequence[VectorSimulation]) -> str | None:
    """Why ``simulations`` cannot run as one batch, or ``None`` if they can.

    They can if none has run, none keeps a trace, their primitives are of one class
    that declares ``vector_batch = True`` with equal options and run-level state, and
    their params and channel are equal. Topologies, seeds and sampling intervals may
    differ, and ``params.tp_max`` too if the class declares ``vector_batch_tp_max =
    True`` (its vector forms read ``tp_max`` only through ``vs.random_timer`` and
    ``vs.tp_max_of``).
    """
    if not simulations:
        return "no simulations"
    first = simulations[0]
    cls = type(first.primitive)
    if not vars(cls).get("vector_batch", False):
        return f"primitive {first.primitive.name or cls.__name__!r} does not declare vector_batch"
    if runs_per_agent(first.primitive):
        return f"primitive {first.primitive.name or cls.__name__!r} runs its blocks agent by agent"
    varies = bool(vars(cls).get("vector_batch_tp_max", False))
    for i, sim in enumerate(simulations):
        if not isinstance(sim, VectorSimulation):
            return f"simulation {i} is not a vector simulation"
        if sim.has_run:
            return f"simulation {i} has already run"
        if sim.keeps_trace:
            return f"simulation {i} keeps a trace"
        if type(sim.primitive) is not cls or sim.primitive.opts != first.primitive.opts:
            return f"simulation {i} has another primitive or other options"
        if _shared_params(sim, varies) != _shared_params(first, varies):
            return f"simulation {i} has other params"
        if sim.channel_spec.burst_model is not None:
            return f"simulation {i} has Gilbert-Elliott links (keyed by its own run)"
        if isinstance(sim.channel_spec.delay_model, DelayDistribution):
            return f"simulation {i} draws random delays (keyed by its own run)"
        if sim.channel_spec != first.channel_spec or sim.link_arrays[2] != first.link_arrays[2]:
            return f"simulation {i} has another channel"
        if _run_state(sim.primitive) != _run_state(first.primitive):
            return f"simulation {i} has other run-level primitive state"
    return None


def run_batch(
    simulations: Sequence[VectorSimulation], until: float | str | Sequence[float | str]
) -> list[Result]:
    """Run ``simulations`` (built, not run) together; their results, in order.

    Each result equals ``simulations[i].run(until)`` (or ``run(until[i])`` for a
    sequence of horizons) bit for bit, but ``wall_s``, which is the batch's wall time
    shared out equally. The simulations are used up.

    Raises
    ------
    ConfigError
        The simulations cannot run together (:func:`batch_problem` says why).
    """
    problem = batch_problem(simulations)
    if problem is not None:
        raise ConfigError(f"cannot run as one batch: {problem}")
    ends = list(until) if isinstance(until, Sequence) and not isinstance(until, str) else None
    if ends is not None and len(ends) != len(simulations):
        raise ValueError(f"{len(ends)} horizons for {len(simulations)} simulations")
    if len(simulations) == 1:
        one = ends[0] if ends is not None else until
        assert isinstance(one, int | float | str)  # one horizon (a sequence was split above)
        return [simulations[0].run(one)]
    return _Batch(simulations).run_all(until)


def _merged_edges(values: list[Any], sizes: list[int], fill: Any, dtype: Any) -> Any:
    """One per-edge array from the members' values (None, a scalar or an array each)."""
    if all(v is None for v in values):
        return None
    parts = [
        v if isinstance(v, np.ndarray) else np.full(k, fill if v is None else v, dtype=dtype)
        for v, k in zip(values, sizes, strict=True)
    ]
    return np.concatenate([np.asarray(p, dtype=dtype) for p in parts])


def _union(members: Sequence[VectorSimulation], spec: Any, keys: keyed.Keys) -> LinkArrays:
    """The links of the disjoint union of the members' graphs (agents renumbered by run)."""
    sizes = [m.n for m in members]
    offsets = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
    e_sizes = [m.indices.size for m in members]
    e_off = np.concatenate(([0], np.cumsum(e_sizes))).astype(np.int64)
    indptr = np.concatenate(
        [m.indptr[:-1] + e_off[i] for i, m in enumerate(members)] + [e_off[-1:]]
    )
    indices = np.concatenate([m.indices + offsets[i] for i, m in enumerate(members)])
    links = [m.link_arrays for m in members]
    plosses = [loss for loss, _, _ in links]
    ploss: float | np.ndarray | None
    if all(isinstance(p, float) for p in plosses) and len(set(plosses)) == 1:
        ploss = plosses[0]
    else:
        ploss = _merged_edges(plosses, e_sizes, 0.0, np.float64)
    d0 = links[0][2]
    return LinkArrays(
        labels=list(range(int(offsets[-1]))),
        indptr=indptr,
        indices=indices,
        ploss=ploss,
        d0=d0,
        delay=_merged_edges([d for _, d, _ in links], e_sizes, d0, np.int64),
        # no random delays or Gilbert-Elliott chains in a batch (batch_problem)
        dist=None,
        edge_delay=None,
        bursts=None,
        # no directional primitive batches: positions stay with the members
        channel=ChannelReadout(None, None, spec, keys),
        n_edges=sum(m.n_edges for m in members),
    )


def _sample_at_once(primitive: Primitive) -> Any:
    """The primitive's ``vector_sample_runs``, if the class that gives its ``vector_sample``
    gives it too (a subclass with a sample of its own is sampled run by run), else None."""
    for klass in type(primitive).__mro__:
        if "vector_sample" in vars(klass):
            return (
                getattr(primitive, "vector_sample_runs", None)
                if "vector_sample_runs" in vars(klass)
                else None
            )
    return None


class _Batch(ArraySimulation):
    """The disjoint union of several vector simulations, run as one."""

    def __init__(self, members: Sequence[VectorSimulation]) -> None:
        first = members[0]
        self.members = list(members)
        self.graph = None
        sizes = [m.n for m in members]
        self._offsets = offsets = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
        n = int(offsets[-1])
        self._run_of = np.repeat(np.arange(len(members), dtype=np.int64), sizes)
        self._loc = np.arange(n, dtype=np.int64) - offsets[self._run_of]
        self._kt = np.repeat(np.array([m.keys.timer for m in members], dtype=np.uint64), sizes)
        self._kl = np.repeat(np.array([m.keys.loss for m in members], dtype=np.uint64), sizes)
        self._tally = [np.zeros(n, dtype=np.int64) for _ in range(4)]
        self._tp = np.repeat(np.array([m.params.tp_max for m in members], dtype=np.int64), sizes)
        self._timer_state = keyed.mix_array(self._kt, self._loc)
        super().__init__(
            _union(members, first.channel_spec, first.keys),
            first.primitive,
            params=first.params,
            keys=first.keys,
            sample_every=first.sample_every,
            trace=False,
        )
        self._loss_state = keyed.mix_array(self._kl, self._loc)
        self._slices: list[dict[str, np.ndarray]] = []
        for r, member in enumerate(self.members):
            lo, hi = int(offsets[r]), int(offsets[r + 1])
            view, taken = _sliced(member.primitive, self.primitive, n, lo, hi)
            member.use_batch_rows(
                {name: getattr(self, name)[lo:hi] for name in _AGENT_ARRAYS}, view
            )
            self._slices.append(taken)

    # -- what differs from one simulation: keys, local indices, counts per agent ---
    def uniform(self, agents: np.ndarray) -> np.ndarray:
        """One keyed uniform draw per agent, with its run's key and index in its run."""
        agents = np.asarray(agents, dtype=np.int64)
        # mix(timer key, agent) per agent, made once: uniform(key, agent, draw) goes on from it
        u = keyed.uniform_arrays(self._timer_state[agents], self.draws[agents])
        self.draws[agents] += 1
        return u

    def _loss_draws(self, t: int, recv: np.ndarray, snd: np.ndarray) -> np.ndarray:
        loc = self._loc
        return keyed.uniform_arrays(self._kl[snd], loc[snd], keyed.time_key(t), loc[recv])

    def _count_lost(self, snd: np.ndarray, lost: np.ndarray) -> None:
        super()._count_lost(snd, lost)
        np.add.at(self._tally[_LOST], snd[lost], 1)

    def _loss_args(self, t: int) -> tuple[Any, ...]:
        args = super()._loss_args(t)
        if self._ploss is None:
            return args
        state, tkey, _, edge, loss, _ = args
        return (state, tkey, self._loc, edge, loss, self._tally[_LOST])

    def _count_broadcasts(self, agents: np.ndarray) -> None:
        super()._count_broadcasts(agents)
        self._tally[_BROADCASTS][agents] += 1

    def _count_relays(self, agents: np.ndarray) -> None:
        super()._count_relays(agents)
        self._tally[_RELAYS][agents] += 1

    def _count_initiations(self, agents: np.ndarray) -> None:
        super()._count_initiations(agents)
        self._tally[_INITIATIONS][agents] += 1

    def _bind(self, proto: Primitive) -> Primitive:
        # the members' bound primitives agree on their run-level state (batch_problem)
        bound = copy.copy(proto)
        bound.opts = dict(proto.opts)
        return bound

    def _run_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self._offsets[self._run_of], self._offsets[self._run_of + 1]

    def _wave_table(self, reach: int) -> WaveTable:
        return WaveTable(self.n, reach, runs=self._run_of)

    # -- per run: samples, results -------------------------------------------------
    def random_timer(self, agents: np.ndarray) -> None:
        """A fresh timer, uniform in 1..tp_max of each agent's run (keyed draws)."""
        agents = np.asarray(agents, dtype=np.int64)
        if agents.size:
            steps = 1 + np.floor(self.uniform(agents) * self._tp[agents]).astype(np.int64)
            self._add_timers(agents, self._now + steps)

    def tp_max_of(self, agents: np.ndarray) -> np.ndarray:
        """``params.tp_max`` of each agent's run."""
        return self._tp[np.asarray(agents, dtype=np.int64)]

    def run(self, until: float | str) -> Result:
        """Not available: a batch gives one result per run (:meth:`run_all`)."""
        raise RuntimeError("a batch of runs gives one result per run: use run_all")

    def run_all(self, until: float | str | Sequence[float | str]) -> list[Result]:
        """Run the batch (each run to its horizon); each member's result, in order."""
        for m in self.members:
            m.take_for_batch()
        wall = self._run_loop(until)
        self._check_in_place()
        for result in self._results:
            result.wall_s = wall / len(self._results)
        return self._results

    def _run_loop(self, until: Any) -> float:
        """The instants of all the runs up to the last horizon; each run ends at its own.

        As the single run's loop (:meth:`ArraySimulation._run_loop`), with a sample time
        per run (a heap of them) and each run finished (:meth:`_retire`) before the
        first instant after its horizon.
        """
        self._begin()
        members = self.members
        if isinstance(until, Sequence) and not isinstance(until, str):
            ends = [parse_horizon(u, m.params.tp_max) for u, m in zip(until, members, strict=True)]
        else:
            ends = [parse_horizon(until, m.params.tp_max) for m in members]
        self.horizon = max(ends)
        self._results: list[Result] = [cast(Result, None)] * len(members)
        t0 = _time.perf_counter()
        samples: list[tuple[int | float, int]] = [(0, r) for r in range(len(members))]
        order = sorted((end, r) for r, end in enumerate(ends))
        done = 0
        while True:
            t_ev = self._next_instant()
            if samples and (t_ev is None or samples[0][0] < t_ev):
                now = samples[0][0]
                self._now = now
                due = []
                while samples and samples[0][0] == now:
                    _, r = heapq.heappop(samples)
                    due.append(r)
                    nxt = now + members[r].sample_every
                    if nxt <= ends[r]:
                        heapq.heappush(samples, (nxt, r))
                self._sample_runs(due, now)
                continue
            while done < len(order) and (t_ev is None or order[done][0] < t_ev):
                self._retire(order[done][1], order[done][0])
                done += 1
            if done == len(order):
                break
            assert t_ev is not None  # runs are left, so an event is due before their end
            self._step(t_ev)
        self._now = self.horizon
        return _time.perf_counter() - t0

    def _sample_runs(self, runs: list[int], now: int | float) -> None:
        """Sample ``runs`` at ``now``: all at once if the primitive can, else one by one."""
        at_once = _sample_at_once(self.primitive)
        rows = at_once(self, runs) if at_once is not None and len(runs) > 1 else None
        if rows is None:
            rows = [None] * len(runs)
        for r, row in zip(runs, rows, strict=True):
            member = self.members[r]
            member.add_sample(now, row)

    def mean_std_by_run(
        self, values: np.ndarray, runs: Sequence[int]
    ) -> tuple[list[float], list[float]] | None:
        """``x.mean()`` and ``x.std()`` of each run's ``x = values[alive]`` (its slice).

        The same numbers numpy gives for each slice, in one compiled pass
        (:func:`~wospp_des.engine.vector.compiled.mean_std`): a batch samples a hundred
        runs at an instant, and two reductions per run cost more than the rest of the
        instant. ``None`` without the compiled loops (the caller samples run by run).
        """
        if not compiled.ENABLED:
            return None
        idx = np.asarray(runs, dtype=np.int64)
        lo, hi = self._offsets[idx], self._offsets[idx + 1]
        means, stds = compiled.mean_std(np.asarray(values, dtype=float), self.alive, lo, hi)
        return means.tolist(), stds.tolist()

    def _retire(self, r: int, end: float) -> None:
        """Run ``r`` reached its horizon: its result, then its agents never act again."""
        m = self.members[r]
        lo, hi = int(self._offsets[r]), int(self._offsets[r + 1])
        tally = [row[lo:hi] for row in self._tally]
        outdeg = self.indptr[lo + 1 : hi + 1] - self.indptr[lo:hi]
        waves = self.kernel.waves
        counts = {
            "broadcasts": int(tally[_BROADCASTS].sum()),
            "relays": int(tally[_RELAYS].sum()),
            "initiations": int(tally[_INITIATIONS].sum()),
            "reentries": int(waves.run_reentries[r]),
            "waves_reentrant": int(waves.run_waves_reentrant[r]),
            "pings_sent": int((tally[_BROADCASTS] * outdeg).sum()),
            "pings_lost": int(tally[_LOST].sum()),
        }
        self._results[r] = m.finish_at(end, counts)
        # deaf for good, no timer, nothing to send: the run's later instants are empty
        self.busy[lo:hi] = _NEVER
        self.bpending[lo:hi] = -1
        self._tkey[lo:hi] = -1
        self.timer_at[lo:hi] = -1

    def _check_in_place(self) -> None:
        """Refuse a primitive that replaced a per-agent array (its slices went stale)."""
        for name, array in self._slices[0].items():
            if getattr(self.primitive, name) is not array:
                raise RuntimeError(
                    f"primitive {self.primitive.name!r} replaced its array {name!r} during "
                    "a batch; vector_batch primitives update their arrays in place"
                )


def _shared_params(sim: VectorSimulation, varies: bool) -> Params:
    """The params the runs of a batch must share (``tp_max`` aside when it may vary)."""
    return dataclasses.replace(sim.params, tp_max=1) if varies else sim.params


def _run_state(prim: Primitive) -> dict[str, Any]:
    """What a bound primitive holds besides per-agent arrays and its ``vector_run_state``."""
    own = getattr(type(prim), "vector_run_state", ())
    return {k: v for k, v in vars(prim).items() if not isinstance(v, np.ndarray) and k not in own}


def _sliced(own: Any, batch: Any, n: int, lo: int, hi: int) -> tuple[Any, dict[str, np.ndarray]]:
    """A run's primitive: a copy of its own bound one (``own``: its run-level state) with
    rows ``lo:hi`` of the batch primitive's per-agent arrays (first axis ``n``); and
    those arrays by name."""
    view = copy.copy(own)
    taken = {}
    for name, value in vars(batch).items():
        if isinstance(value, np.ndarray) and value.ndim and value.shape[0] == n:
            setattr(view, name, value[lo:hi])
            taken[name] = value
    return view, taken
