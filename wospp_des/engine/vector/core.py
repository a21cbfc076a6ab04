"""The array simulation both a single vector run and a batch of runs are built as.

:class:`ArraySimulation` holds the agent state in arrays and the graph as a CSR
adjacency (a :class:`~wospp_des.engine.vector.inputs.LinkArrays`, its one input),
offers the array API the primitives' vector forms call (timers, draws), and runs
instants in the kernel's phase order (:mod:`.phases`). A single run
(:class:`~wospp_des.engine.vector.simulation.VectorSimulation`) builds one from its
graph; a batch (:mod:`.batch`) from the union of its runs' graphs.
"""

from __future__ import annotations

import heapq
import time as _time
from typing import Any

import networkx as nx
import numpy as np

from wospp_des.engine import rng as keyed
from wospp_des.engine.channel import BLANK_PING, Ping
from wospp_des.engine.params import Params
from wospp_des.engine.primitive import Primitive
from wospp_des.engine.result import parse_horizon
from wospp_des.engine.vector import compiled
from wospp_des.engine.vector.inputs import LinkArrays
from wospp_des.engine.vector.phases import LIST_EDGES, Phases
from wospp_des.engine.vector.support import runs_per_agent
from wospp_des.engine.vector.timers import make_timers
from wospp_des.engine.vector.tracing import TraceRows
from wospp_des.engine.vector.views import AgentView, PingBatch, RunCounts
from wospp_des.engine.vector.waves import WaveTable
from wospp_des.errors import ConfigError

__all__ = ["ArraySimulation"]

_NO_I64 = np.zeros(0, dtype=np.int64)
_NO_U64 = np.zeros(0, dtype=np.uint64)
_NO_F64 = np.zeros(0, dtype=np.float64)

#: Up to this many keyed draws at once are made one by one (:meth:`ArraySimulation.uniform`).
_FEW_DRAWS = 4
#: The refractory end of a failed agent: no instant reaches it (it hears nothing).
_DEAF = np.iinfo(np.int64).max // 4


class ArraySimulation(Phases, TraceRows):
    """Agents in arrays on a static graph, run with array operations per instant.

    Parameters
    ----------
    links
        The agents and links (:func:`~wospp_des.engine.vector.inputs.read_graph`).
    proto
        The primitive, unbound: it is bound to this simulation and set up.
    params
        Protocol parameters.
    keys
        The keyed draws' keys (of the run's seed).
    sample_every
        Sampling interval, in steps.
    trace
        Whether to record the event trace.

    Attributes
    ----------
    n
        Number of agents.
    labels
        Node ids, in agent-index order.
    timer_at
        Expiry time of each agent's timer (-1: no timer).
    """

    engine = "vector"
    #: The graph read (``None`` for a batch, whose graph is its runs' union).
    graph: nx.Graph | None

    def __init__(
        self,
        links: LinkArrays,
        proto: Primitive,
        *,
        params: Params,
        keys: keyed.Keys,
        sample_every: int | float,
        trace: bool,
    ) -> None:
        self.params = params
        self.keys = keys
        self.sample_every = sample_every
        self.n = links.n
        self.labels = links.labels
        self.indptr = links.indptr
        self.indices = links.indices
        self.n_edges = links.n_edges
        self._ploss = links.ploss
        self._d0 = links.d0
        self._delay = links.delay
        self._dist = links.dist
        self._edge_delay = links.edge_delay
        self._bursts = links.bursts
        self.channel = links.channel
        self._start(proto, trace)

    def _start(self, proto: Primitive, trace: bool, per_agent: bool = False) -> None:
        """Agent state, scheduling and the bound primitive, on the graph read already
        (the primitive's code blocks agent by agent if ``per_agent`` or it needs them)."""
        n = self.n
        self._proto = proto
        self._membership: Any = None
        if proto.needs_direction and self.channel.x is None:
            raise ConfigError(
                f"primitive {proto.name!r} needs direction of arrival, but the topology has "
                "no node positions ('pos')"
            )
        self.kernel = RunCounts(n)
        self.alive = np.ones(n, dtype=bool)
        self.active = np.zeros(n, dtype=bool)
        self.busy = np.zeros(n, dtype=np.int64)
        self.bpending = np.full(n, -1, dtype=np.int64)
        self.wave_i = np.full(n, -1, dtype=np.int64)
        self.wave_t = np.full(n, -1, dtype=np.int64)
        self.wave_id = np.zeros(n, dtype=np.int64)
        self._first = np.full(n, np.iinfo(np.int64).max, dtype=np.int64)
        self._first_sender: np.ndarray | None = None
        self._bits: tuple[np.ndarray, ...] | None = None
        self._loss_state: np.ndarray | None = None
        self.draws = np.zeros(n, dtype=np.int64)
        self.timer_at = np.full(n, -1, dtype=np.int64)
        self._tkey = np.full(n, -1, dtype=np.int64)
        self._timers = make_timers(self._tkey, self.timer_at)
        self._seq = 0
        self._now: int | float = 0
        self._bc: dict[int, list[np.ndarray]] = {}
        self._dl: dict[int, list[tuple[np.ndarray, ...]]] = {}
        self._heap: list[int] = []
        self._trace = bool(trace)
        # pings heard the instant they are sent, without filing them (see _hear_direct)
        self._direct = (
            not self._trace
            and self._delay is None
            and self._d0 == 0
            and self._dist is None
            and self._bursts is None
        )
        # adjacency lists for instants with few broadcasts (see Phases._hear_few)
        self._nbrs: list[list[int]] | None = None
        if self._direct and self._ploss is None and self.indices.size <= LIST_EDGES:
            ip, flat = self.indptr.tolist(), self.indices.tolist()
            self._nbrs = [flat[ip[i] : ip[i + 1]] for i in range(n)]
        self._rows: list[tuple[np.ndarray, ...]] = []
        self._n_rows = 0
        self._withdrawn: list[int] = []
        self._inactive_row = np.full(n, -1, dtype=np.int64)
        self._metric_rows: list[tuple[float, str, float]] = []
        self._ran = False
        self._per_agent = per_agent or runs_per_agent(proto)
        self.agents = (
            [AgentView(self, i, v) for i, v in enumerate(self.labels)] if self._per_agent else []
        )
        prim: Any = self._bind(proto)  # vector forms are found by name
        self.primitive = prim
        if self._per_agent:
            for agent in self.agents:
                prim.setup(agent)
        else:
            prim.vector_setup(self)

    def _bind(self, proto: Primitive) -> Primitive:
        return proto.bind(self)

    # -- what code blocks use ------------------------------------------------------
    @property
    def now(self) -> int | float:
        """Current simulation time (steps)."""
        return self._now

    def set_timer(self, agents: np.ndarray, steps: int | np.ndarray) -> None:
        """Set the timers of ``agents`` (in call order) to expire ``steps`` from now."""
        agents = np.asarray(agents, dtype=np.int64)
        if agents.size == 0:
            return
        steps = np.asarray(steps)
        if not np.issubdtype(steps.dtype, np.integer):
            raise ConfigError("the vector engine sets timers to whole numbers of steps")
        if (steps <= 0).any():
            bad = steps[steps <= 0].flat[0]
            raise ConfigError(f"timer must be set to a positive number of steps, got {bad!r}")
        times = np.broadcast_to(self._now + steps.astype(np.int64), agents.shape).copy()
        self._add_timers(agents, times)

    def random_timer(self, agents: np.ndarray) -> None:
        """A fresh timer, uniform in 1..tp_max, for each of ``agents`` (keyed draws)."""
        agents = np.asarray(agents, dtype=np.int64)
        if agents.size:
            # whole numbers in 1..tp_max: set_timer's checks cannot fail
            self._add_timers(agents, self._now + self.randint(agents, 1, self.params.tp_max))

    def tp_max_of(self, agents: np.ndarray) -> int | np.ndarray:
        """``params.tp_max`` for ``agents`` (in a batch, of each one's run; :mod:`.batch`)."""
        return self.params.tp_max

    def deactivate_timer(self, agents: np.ndarray) -> None:
        """Stop the timers of ``agents``."""
        self._tkey[agents] = -1
        self.timer_at[agents] = -1

    def uniform(self, agents: np.ndarray) -> np.ndarray:
        """One keyed uniform draw per agent: ``Agent.uniform`` of each, in turn."""
        draws = self.draws[agents]
        if draws.size <= _FEW_DRAWS:
            # a handful: the scalar draws (the same numbers) beat a dozen array calls
            key = self.keys.timer
            pairs = zip(np.asarray(agents).tolist(), draws.tolist(), strict=True)
            u = np.array([keyed.uniform(key, a, d) for a, d in pairs], dtype=np.float64)
        else:
            u = keyed.uniform_arrays(self.keys.timer, agents, draws)
        self.draws[agents] += 1
        return u

    def randint(self, agents: np.ndarray, low: int, high: int) -> np.ndarray:
        """A keyed uniform integer in ``low..high`` per agent (``Agent.randint``)."""
        return low + np.floor(self.uniform(agents) * (high - low + 1)).astype(np.int64)

    def go_silent(self, agents: np.ndarray) -> None:
        """``Agent.go_silent`` for each of ``agents`` (inside a code block)."""
        agents = np.asarray(agents, dtype=np.int64)
        agents = agents[self.active[agents] & (self.bpending[agents] < 0)]
        if agents.size == 0:
            return
        self.active[agents] = False
        self.busy[agents] = self._now
        if self._trace:
            self._emit(self._now, agents, "silent", -1, self.wave_i[agents], self.wave_t[agents])

    # -- membership (:mod:`.membership`) ------------------------------------------------
    def run_agent_by_agent(self) -> None:
        """Set the simulation up afresh running the primitive's code blocks agent by
        agent (a no-op if it does already); before ``run`` only."""
        if self._ran:
            raise RuntimeError("this Simulation has already run; build a new one")
        if not self._per_agent:
            self._start(self._proto, self._trace, per_agent=True)

    def use_membership(self, schedule: Any) -> None:
        """Apply ``schedule``'s membership changes first at their instants: it gives
        ``next_time()`` (the next instant with one, or ``None``) and ``apply(t)``."""
        self._membership = schedule

    def fail_agent(self, i: int) -> None:
        """Agent ``i`` stops taking part: no sending, no hearing, no timer."""
        self.alive[i] = False
        self.bpending[i] = -1
        self.active[i] = False
        self.deactivate_timer(np.array([i], dtype=np.int64))
        self.busy[i] = _DEAF
        self.primitive.leave(self.agents[i])

    def join_agent(self, i: int) -> None:
        """Agent ``i`` starts (or resumes) taking part; the primitive's ``setup`` runs."""
        self.alive[i] = True
        self.busy[i] = self._now
        self.primitive.setup(self.agents[i])

    # -- running -------------------------------------------------------------------
    def _run_loop(self, until: float | str) -> float:
        """Visit every instant with work up to the horizon; returns the wall time."""
        self._begin()
        self.horizon = horizon = parse_horizon(until, self.params.tp_max)
        t0 = _time.perf_counter()
        interval = self.sample_every
        next_sample: int | float | None = 0
        while True:
            t_ev = self._next_instant()
            if next_sample is not None and (t_ev is None or next_sample < t_ev):
                self._now = next_sample
                self._sample(next_sample)
                nxt = next_sample + interval
                next_sample = nxt if nxt <= horizon else None
                continue
            if t_ev is None or t_ev > horizon:
                break
            self._step(t_ev)
        self._now = horizon
        return _time.perf_counter() - t0

    def _begin(self) -> None:
        """Once per simulation: mark it run and number its waves from here on."""
        if self._ran:
            raise RuntimeError("this Simulation has already run; build a new one")
        self._ran = True
        delay = int(self._delay.max()) if self._delay is not None and self._delay.size else 0
        if self._dist is not None:
            delay = max(delay, int(self._dist.high))
        self.kernel.waves = self._wave_table(int(self.params.t_activate) + max(self._d0, delay))

    def _next_instant(self) -> int | None:
        """The earliest instant with work (broadcasts, pings or timers due), or None."""
        heap = self._heap
        while heap and not (heap[0] in self._bc or heap[0] in self._dl):
            heapq.heappop(heap)
        t = self._timers.next_time()
        if heap and (t is None or heap[0] < t):
            t = heap[0]
        if self._membership is not None:
            tm = self._membership.next_time()
            if tm is not None and (t is None or tm < t):
                t = tm
        return t

    def _step(self, t: int) -> None:
        """The instant ``t`` (the first with work): deliveries, then timers."""
        if self._heap and self._heap[0] == t:
            heapq.heappop(self._heap)
        self._now = t
        if self._membership is not None:
            self._membership.apply(t)  # membership changes come first at an instant
        if t in self._bc or t in self._dl:
            self.kernel.n_instants += 1
        self._deliver(t)
        self._expire(t)

    def _scratch(self) -> np.ndarray:
        """-1 per agent: the compiled fan-out's record of first senders (left so)."""
        if self._first_sender is None:
            self._first_sender = np.full(self.n, -1, dtype=np.int64)
        return self._first_sender

    def _run_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """First agent of each agent's run and the one after its last (one run: all)."""
        return np.zeros(self.n, dtype=np.int64), np.full(self.n, self.n, dtype=np.int64)

    def _bit_args(self) -> tuple[Any, ...]:
        """The bit-row inputs of :func:`~wospp_des.engine.vector.compiled.hear_direct`."""
        if self._bits is None:
            lo, hi = self._run_bounds()
            limit = compiled.BIT_ROWS_MAX_AGENTS
            bits, row_at = compiled.bit_rows(self.indptr, self.indices, lo, hi, limit)
            free = np.zeros(int((hi - lo).max(initial=0) + 63) // 64, dtype=np.uint64)
            self._bits = (bits, row_at, lo, hi, free)
        return (*self._bits, compiled.BIT_ROWS)

    def _loss_args(self, t: int) -> tuple[Any, ...]:
        """The loss inputs of :func:`~wospp_des.engine.vector.compiled.hear_direct` at ``t``."""
        if self._ploss is None:
            return (_NO_U64, np.uint64(0), _NO_I64, _NO_F64, 0.0, _NO_I64)
        if self._loss_state is None:
            # mix(loss key, sender) per agent: the draw of a ping goes on from there
            self._loss_state = keyed.mix_array(self.keys.loss, np.arange(self.n))
        edge = self._ploss if isinstance(self._ploss, np.ndarray) else _NO_F64
        loss = 0.0 if isinstance(self._ploss, np.ndarray) else float(self._ploss)
        tkey = np.uint64(keyed.time_key(t))
        return (self._loss_state, tkey, _NO_I64, edge, loss, _NO_I64)

    def _wave_table(self, reach: int) -> WaveTable:
        return WaveTable(self.n, reach)

    def _relay_agents(self, hearers: np.ndarray, pings: PingBatch) -> None:
        """Run the primitive's own Relay block agent by agent, as the SimPy engine does."""
        prim = self.primitive
        counts = pings.count.tolist()
        if not prim.needs_direction:
            for i, c in zip(hearers.tolist(), counts, strict=True):
                prim.relay(self.agents[i], [BLANK_PING] * c)
            return
        ch = self.channel
        x, y = ch.x, ch.y
        assert x is not None and y is not None  # needs_direction: checked when built
        now = self._now
        senders = pings.senders.tolist()
        perceived = ch.bearings.perceived
        k = 0
        for i, c in zip(hearers.tolist(), counts, strict=True):
            xi, yi = x[i], y[i]
            heard = [
                Ping(perceived(i, xi, yi, s, x[s], y[s], now), None) for s in senders[k : k + c]
            ]
            k += c
            prim.relay(self.agents[i], heard)

    def start(self, *args: Any, **kwargs: Any) -> None:
        """Not available: the vector engine runs a simulation in one go (:meth:`run`)."""
        raise ConfigError(
            "experiment.engine: the vector engine runs a simulation in one go (run); "
            "driving it step by step needs engine 'simpy'"
        )

    step = start
    finish = start

    def _sample(self, now: int | float) -> None:
        if self._per_agent:
            rows = self.primitive.sample(self)
            for name, value in rows.items():
                self._metric_rows.append((now, name, float(value)))
            return
        for name, value in self.primitive.vector_sample(self).items():
            self._metric_rows.append((now, name, float(value)))
