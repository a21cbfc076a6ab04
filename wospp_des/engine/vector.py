"""The vector engine: the agent loop of Algorithm 1 as array operations per instant.

``Simulation(..., engine="vector")`` (or ``experiment.engine = "vector"``) runs the same
model as the SimPy engine (:mod:`wospp_des.engine.agent`, :mod:`wospp_des.engine.kernel`)
on numpy arrays: agent state (active, refractory end, pending broadcast, timer, wave
tag) lives in arrays, the graph in a CSR adjacency, and only instants with work are
visited. At one instant, in the kernel's phase order:

1. the broadcasts due now go out (in agent-index order): each sender's out-neighbours
   are one CSR slice; loss is the keyed draw ``uniform(keys.loss, sender, time_key(now),
   receiver)`` over all of them at once; pings that reach a busy receiver are dropped,
   the others are filed under their arrival time;
2. the pings arriving now are heard by the receivers that are inactive and not
   refractory; a receiver adopts the wave of its lowest-index sender; the primitive's
   vector Relay block runs on all of them at once;
3. the timers expiring now fire, with the expiry rules ``defer``, ``literal`` and
   ``skip``; the primitive's vector Initiate block runs;
4. metrics are sampled.

The draws are the SimPy engine's keyed draws (:mod:`wospp_des.engine.rng`), and the
order in which the SimPy engine records trace rows and registers timers is reproduced
(each ping and each timer carries the sequence number of the moment it was created),
so traces, metric series and summaries are identical bit for bit. Tests compare the
two engines on generated graphs and on the shipped configs.

A primitive runs here only if it declares its vector form next to its code blocks
(in its own module): ``vector_setup(vs)``, ``vector_initiate(vs, agents)``,
``vector_relay(vs, agents, pings)``, ``vector_sample(vs)``,
``vector_summarize(vs, metrics)`` and ``vector_agent_table(vs)``, where ``vs`` is the
:class:`VectorSimulation` and ``agents`` an integer array of agent indices in the order
the SimPy engine runs their code blocks. A subclass that overrides a code block without
overriding its vector form is refused (:func:`vector_form_problem`), so the two forms
cannot drift apart silently. A class that sets ``vector_agents = True`` instead (the
directional primitives, whose blocks sum per-ping floats) has its own code blocks run
agent by agent, in the SimPy engine's order, on :class:`AgentView` objects, with the
SimPy engine's bearing code (:meth:`Channel.bearing`). Whatever else the engine does not model (locomotion,
faults, random or non-integer delays, shared clocks of compositions, any other channel
option) is refused with a :class:`~wospp_des.errors.ConfigError` that names it.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import math
import time as _time
from typing import Any

import networkx as nx
import numpy as np
import pandas as pd

from wospp_des.engine import rng as keyed
from wospp_des.engine.channel import BLANK_PING, Channel, ChannelSpec, DelayDistribution, Ping
from wospp_des.engine.params import Params
from wospp_des.engine.primitive import Primitive
from wospp_des.engine.result import Result, parse_horizon, primitive_instance
from wospp_des.engine.trace import EVENT_KINDS, TRACE_COLUMNS, Recorder, _label_dtype
from wospp_des.errors import ConfigError

__all__ = [
    "VECTOR_METHODS",
    "PingBatch",
    "VectorSimulation",
    "check_supported",
    "vector_form_problem",
]

#: Code block or measurement -> its vector form, as a primitive declares them.
VECTOR_METHODS = {
    "setup": "vector_setup",
    "initiate": "vector_initiate",
    "relay": "vector_relay",
    "sample": "vector_sample",
    "summarize": "vector_summarize",
    "agent_table": "vector_agent_table",
}
_KIND = {k: i for i, k in enumerate(EVENT_KINDS)}
_CHANNEL_MODELLED = ("p_loss", "delay", "noise", "sectors", "edge_loss")


def _owner(cls: type, name: str) -> type | None:
    for klass in cls.__mro__:
        if name in vars(klass):
            return klass
    return None


def vector_form_problem(primitive: Primitive) -> str | None:
    """Why ``primitive`` cannot run on the vector engine, or ``None`` if it can.

    Every code block and measurement needs a vector form defined in the same class as
    the block or in a subclass of it, unless the class itself declares
    ``vector_agents = True`` (its own blocks then run agent by agent on
    :class:`AgentView` objects); a run-level ``counters`` hook of its own (the layers of
    a composition) is not modelled.
    """
    cls = type(primitive)
    name = primitive.name or cls.__name__
    if primitive.mobile:
        return f"primitive {name!r} moves its agents (locomotion)"
    if _owner(cls, "counters") is not Primitive:
        return f"primitive {name!r} reports its own counters (a composition)"
    if vars(cls).get("vector_agents", False):
        return None  # its own code blocks run on agent views: nothing can drift
    for block, vec in VECTOR_METHODS.items():
        v_owner = _owner(cls, vec)
        if v_owner is None:
            return f"primitive {name!r} declares no vector form ({vec})"
        b_owner = _owner(cls, block)
        if b_owner is not None and not issubclass(v_owner, b_owner):
            return (
                f"primitive {name!r}: {b_owner.__name__}.{block} overrides the code "
                f"block but its vector form {vec} is {v_owner.__name__}'s"
            )
    return None


def _refuse(key: str, why: str) -> ConfigError:
    return ConfigError(
        f"{key}: {why}; the vector engine does not model it (use engine 'simpy')", key=key
    )


def check_supported(primitive: Primitive, params: Params, channel: ChannelSpec) -> None:
    """Refuse, naming the feature, what the vector engine does not model.

    Checks the primitive's vector form (:func:`vector_form_problem`), integer timing and
    a constant integer delay, and that every other channel field is at its default. Per-edge
    delays are checked when the graph is read. Config validation calls this for runs on the
    vector engine, so an unsupported config is refused before anything runs.

    Raises
    ------
    ConfigError
        Naming the unsupported key.
    """
    problem = vector_form_problem(primitive)
    if problem is not None:
        raise _refuse("primitive.name", problem)
    for name in ("t_ref", "t_activate"):
        v = getattr(params, name)
        if not _is_int(v):
            raise _refuse(f"params.{name}", f"a non-integer value ({v!r})")
    model = channel.delay_model
    if isinstance(model, DelayDistribution):
        raise _refuse("channel.delay", f"a random delay distribution ({model.dist})")
    if not _is_int(model):
        raise _refuse("channel.delay", f"a non-integer delay ({model!r})")
    if channel.loss_model != "bernoulli":
        raise _refuse(
            "channel.loss_model",
            f"{channel.loss_model!r} loss (a link state per directed link over time)",
        )
    for f in dataclasses.fields(ChannelSpec):
        if f.init and f.name not in _CHANNEL_MODELLED and getattr(channel, f.name) != f.default:
            raise _refuse(f"channel.{f.name}", f"{getattr(channel, f.name)!r}")


def _stable_order(r: np.ndarray) -> np.ndarray:
    """``np.argsort(r, kind="stable")`` of non-negative integers below 2**32, in linear time.

    numpy sorts 16-bit integers stably with a radix sort; two passes (low, then high
    16 bits) give the stable order of 32-bit ones.
    """
    lo = np.argsort(r.astype(np.uint16), kind="stable")
    if r.size == 0 or int(r.max()) < 1 << 16:
        return lo
    hi = (r[lo] >> 16).astype(np.uint16)
    return lo[np.argsort(hi, kind="stable")]


def _is_int(v: Any) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool)


class PingBatch:
    """The pings the agents of one vector Relay call heard, grouped by agent.

    Attributes
    ----------
    count
        Pings heard per agent (same order as the call's ``agents``).
    """

    __slots__ = ("_order", "_snd", "_starts", "count")

    def __init__(
        self, count: np.ndarray, starts: np.ndarray, order: np.ndarray, snd: np.ndarray
    ) -> None:
        self.count = count
        self._starts = starts
        self._order = order
        self._snd = snd

    @property
    def offsets(self) -> np.ndarray:
        """Start of each agent's pings in :attr:`senders` (length ``len(agents) + 1``)."""
        return np.concatenate(([0], np.cumsum(self.count)))

    @property
    def senders(self) -> np.ndarray:
        """Sender of each ping, agent by agent, in sender order (the order the SimPy
        engine hands pings to the Relay block)."""
        cnt = self.count
        off = self.offsets
        idx = np.repeat(self._starts, cnt) + (np.arange(off[-1]) - np.repeat(off[:-1], cnt))
        return self._snd[self._order[idx]]


class _WaveMembers:
    """Re-entry bookkeeping of :class:`~wospp_des.engine.kernel.WaveLedger` on arrays.

    A wave is its initiator and start time; its members are the agents that became
    active for it. Each membership is one integer key ``(start * n + initiator) * n +
    agent`` in a set, so a batch of relays is tested and recorded with one set
    operation each. A relay whose key is already there is a re-entry; the wave keys
    that re-entered are kept to count distinct waves. Memory grows with the run's
    activations (the SimPy engine frees a wave's set when the wave dies out).
    """

    __slots__ = ("_members", "_n", "_reentered", "_small", "reentries", "waves_reentrant")

    def __init__(self, n: int, horizon_bound: int) -> None:
        self.reentries = 0
        self.waves_reentrant = 0
        self._n = n
        self._members: set[int] = set()
        self._reentered: set[int] = set()
        # int64 keys when they cannot overflow, Python integers otherwise
        self._small = (horizon_bound + 1) * n * n < 2**62

    def _keys(self, agents: np.ndarray, w0: np.ndarray, w1: np.ndarray) -> list[int]:
        n = self._n
        if self._small:
            return ((w1 * n + w0) * n + agents).tolist()
        return [
            (t * n + i) * n + a
            for a, i, t in zip(agents.tolist(), w0.tolist(), w1.tolist(), strict=True)
        ]

    def initiate(self, agents: np.ndarray, t: int) -> None:
        """``agents`` (distinct) start waves of their own at time ``t``."""
        if agents.size:
            self._members.update(self._keys(agents, agents, np.full(agents.size, t)))

    def relay(self, agents: np.ndarray, w0: np.ndarray, w1: np.ndarray) -> None:
        """``agents`` (distinct) become active for the waves ``(w0, w1)``."""
        members = self._members
        keys = self._keys(agents, w0, w1)
        again = [j for j, k in enumerate(keys) if k in members]
        members.update(keys)
        if not again:
            return
        self.reentries += len(again)
        n = self._n
        for j in again:
            wk = keys[j] // n
            if wk not in self._reentered:
                self._reentered.add(wk)
                self.waves_reentrant += 1


class _Counters:
    """The kernel's and channel's event counts (what ``Primitive.counters`` reads)."""

    def __init__(self, n: int) -> None:
        self.n_instants = 0
        self.n_initiations = 0
        self.n_relays = 0
        self.n_broadcasts = 0
        self.waves = _WaveMembers(n, 0)


class _ChannelView:
    """What primitives read from ``sim.channel``: positions and the ping counts."""

    def __init__(
        self, x: list[float] | None, y: list[float] | None, spec: ChannelSpec, keys: Any
    ) -> None:
        self.x = x
        self.y = y
        # what Channel.bearing reads, so directions come from the SimPy engine's code
        self.spec = spec
        self.keys = keys
        self._sector = 2.0 * math.pi / spec.sectors if spec.sectors else 0.0
        self.has_positions = x is not None
        self.n_sent = 0
        self.n_lost = 0


class AgentView:
    """One agent of a :class:`VectorSimulation`, with the API of :class:`~wospp_des.engine.agent.Agent`.

    For primitives that declare ``vector_agents = True``: the engine runs their own
    code blocks agent by agent (in the SimPy engine's order) on these views of its
    arrays, so per-ping float work (directions of arrival) is the same code, bit for bit.
    """

    __slots__ = ("_vs", "index", "label", "mem")

    def __init__(self, vs: VectorSimulation, index: int, label: Any) -> None:
        self._vs = vs
        self.index = index
        self.label = label
        self.mem: Any = None

    alive = True
    payload = None

    @property
    def now(self) -> int | float:
        """Current simulation time (steps)."""
        return self._vs.now

    @property
    def params(self) -> Params:
        """The run's timing parameters."""
        return self._vs.params

    @property
    def timer_at(self) -> int | None:
        """Expiry time of the timer, ``None`` if deactivated."""
        t = int(self._vs.timer_at[self.index])
        return None if t < 0 else t

    @property
    def timer_remaining(self) -> int | float | None:
        """Steps until the timer expires, or ``None`` if it is deactivated."""
        t = self.timer_at
        return None if t is None else t - self._vs.now

    @property
    def pos(self) -> tuple[float, float] | None:
        """The agent's position, or ``None`` on graphs without positions."""
        ch = self._vs.channel
        return None if ch.x is None else (ch.x[self.index], ch.y[self.index])

    def set_timer(self, steps: int) -> None:
        """``Agent.set_timer``."""
        self._vs.set_timer(np.array([self.index]), steps)

    def random_timer(self) -> None:
        """``Agent.random_timer``."""
        self._vs.random_timer(np.array([self.index]))

    def deactivate_timer(self) -> None:
        """``Agent.deactivate_timer``."""
        self._vs.deactivate_timer(np.array([self.index]))

    def uniform(self) -> float:
        """``Agent.uniform``: a keyed draw of (seed, agent, draw counter)."""
        return float(self._vs.uniform(np.array([self.index]))[0])

    def randint(self, low: int, high: int) -> int:
        """``Agent.randint``."""
        return low + int(self.uniform() * (high - low + 1))

    def go_silent(self) -> None:
        """``Agent.go_silent``."""
        self._vs.go_silent(np.array([self.index]))


class VectorSimulation:
    """A WOSPP swarm on a static graph, run with array operations per instant.

    Built by ``Simulation(..., engine="vector")`` with the same arguments; ``run``
    returns the same :class:`~wospp_des.engine.result.Result` as the SimPy engine.
    Primitives' vector forms use the array state and the timer methods below.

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

    def __init__(
        self,
        graph: nx.Graph,
        primitive: Primitive | type[Primitive],
        *,
        params: Params | None = None,
        channel: ChannelSpec | None = None,
        seed: int | np.random.SeedSequence = 0,
        trace: bool = False,
        sample_every: float | None = None,
        options: dict[str, Any] | None = None,
        env: Any = None,
    ) -> None:
        if graph.number_of_nodes() == 0:
            raise ConfigError("topology: the graph has no nodes")
        if env is not None:
            raise ConfigError(
                "experiment.engine: the vector engine runs on its own clock; a shared "
                "SimPy environment (an interleaved composition) needs engine 'simpy'"
            )
        self.graph = graph
        self.params = params if params is not None else Params()
        self.channel_spec = channel if channel is not None else ChannelSpec()
        self.seed = seed
        self.keys = keyed.Keys(seed)
        if sample_every is None:
            sample_every = max(1, self.params.tp_max // 10)
        if isinstance(sample_every, bool) or not (
            isinstance(sample_every, int | float) and sample_every > 0
        ):
            raise ConfigError(f"experiment.sample_every must be > 0 steps, got {sample_every!r}")
        self.sample_every = sample_every
        proto = primitive_instance(primitive, options or {})
        check_supported(proto, self.params, self.channel_spec)
        labels = list(graph.nodes)
        self.labels = labels
        n = self.n = len(labels)
        self._build_graph(graph, labels)
        if proto.needs_direction and self.channel.x is None:
            raise ConfigError(
                f"primitive {proto.name!r} needs direction of arrival, but the topology has "
                "no node positions ('pos')"
            )
        self.kernel = _Counters(n)
        self.alive = np.ones(n, dtype=bool)
        self.active = np.zeros(n, dtype=bool)
        self.busy = np.zeros(n, dtype=np.int64)
        self.bpending = np.full(n, -1, dtype=np.int64)
        self.wave_i = np.full(n, -1, dtype=np.int64)
        self.wave_t = np.full(n, -1, dtype=np.int64)
        self.draws = np.zeros(n, dtype=np.int64)
        self.timer_at = np.full(n, -1, dtype=np.int64)
        self._tkey = np.full(n, -1, dtype=np.int64)
        self._tcount = 0
        self._seq = 0
        self._now: int | float = 0
        self._bc: dict[int, list[np.ndarray]] = {}
        self._dl: dict[int, list[tuple[np.ndarray, ...]]] = {}
        self._tm: dict[int, tuple[list[int], list[int]]] = {}
        self._heap: list[int] = []
        self._trace = bool(trace)
        self._rows: list[tuple[np.ndarray, ...]] = []
        self._n_rows = 0
        self._withdrawn: list[int] = []
        self._inactive_row = np.full(n, -1, dtype=np.int64)
        self._metric_rows: list[tuple[float, str, float]] = []
        self._ran = False
        self._per_agent = bool(vars(type(proto)).get("vector_agents", False))
        self.agents = (
            [AgentView(self, i, v) for i, v in enumerate(labels)] if self._per_agent else []
        )
        self.primitive = proto.bind(self)
        if self._per_agent:
            for agent in self.agents:
                self.primitive.setup(agent)
        else:
            self.primitive.vector_setup(self)

    # -- inputs --------------------------------------------------------------------
    def _build_graph(self, graph: nx.Graph, labels: list) -> None:
        # the graph's own dicts of neighbours: iterating them avoids networkx's views
        raw = graph._succ if graph.is_directed() else graph._adj
        adj = graph.succ if graph.is_directed() else graph.adj
        n = len(labels)
        lens = np.fromiter(map(len, (raw[v] for v in labels)), dtype=np.int64, count=n)
        self.indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(lens, out=self.indptr[1:])
        flat = itertools.chain.from_iterable(raw[v] for v in labels)
        if labels != list(range(n)):
            flat = map({v: i for i, v in enumerate(labels)}.__getitem__, flat)
        self.indices = np.fromiter(flat, dtype=np.int64, count=int(lens.sum()))
        attrs = set()
        for nbrs in raw.values():
            for d in nbrs.values():
                if d:
                    attrs.update(d)
        spec = self.channel_spec
        ploss = Channel._link_loss(graph, labels, adj, spec) if "p_loss" in attrs else None
        self._ploss: np.ndarray | float | None
        if ploss is not None:
            self._ploss = np.concatenate([np.asarray(r, dtype=float) for r in ploss] + [[]])
        elif spec.p_loss > 0.0:
            self._ploss = float(spec.p_loss)
        else:
            self._ploss = None
        self._d0 = int(spec.delay_model)
        delays = (
            Channel._edge_values(graph, labels, adj, "delay", None) if "delay" in attrs else None
        )
        self._delay: np.ndarray | None = None
        if delays is not None:
            flat = []
            for v, row in zip(labels, delays, strict=True):
                for u, d in zip(adj[v], row, strict=True):
                    if d is not None and not _is_int(d):
                        raise _refuse("channel.delay", f"edge {v!r}->{u!r} has delay {d!r}")
                    flat.append(self._d0 if d is None else int(d))
            self._delay = np.asarray(flat, dtype=np.int64)
        pos = nx.get_node_attributes(graph, "pos")
        if len(pos) == len(labels) and labels:
            x = [float(pos[v][0]) for v in labels]
            y = [float(pos[v][1]) for v in labels]
            self.channel = _ChannelView(x, y, spec, self.keys)
        else:
            self.channel = _ChannelView(None, None, spec, self.keys)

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
        self.set_timer(agents, self.randint(agents, 1, self.params.tp_max))

    def deactivate_timer(self, agents: np.ndarray) -> None:
        """Stop the timers of ``agents``."""
        self._tkey[agents] = -1
        self.timer_at[agents] = -1

    def uniform(self, agents: np.ndarray) -> np.ndarray:
        """One keyed uniform draw per agent: ``Agent.uniform`` of each, in turn."""
        u = keyed.uniform_arrays(self.keys.timer, agents, self.draws[agents])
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

    # -- scheduling ----------------------------------------------------------------
    def _push(self, t: int) -> None:
        heapq.heappush(self._heap, int(t))

    def _add_timers(self, agents: np.ndarray, times: np.ndarray) -> None:
        k = np.arange(self._tcount, self._tcount + agents.size, dtype=np.int64)
        self._tcount += agents.size
        self._tkey[agents] = k
        self.timer_at[agents] = times
        if agents.size < 64:
            for a, kk, t in zip(agents.tolist(), k.tolist(), times.tolist(), strict=True):
                self._file_timers(t, [a], [kk])
            return
        order = np.argsort(times, kind="stable")
        ts = times[order]
        cut = np.flatnonzero(ts[1:] != ts[:-1]) + 1
        a_s, k_s = agents[order].tolist(), k[order].tolist()
        bounds = [0, *cut.tolist(), ts.size]
        for lo, hi in itertools.pairwise(bounds):
            self._file_timers(int(ts[lo]), a_s[lo:hi], k_s[lo:hi])

    def _file_timers(self, t: int, agents: list[int], k: list[int]) -> None:
        """File timer entries (agents and their keys, in registration order) under ``t``."""
        lst = self._tm.get(t)
        if lst is None:
            self._tm[t] = (agents, k)
            self._push(t)
        else:
            lst[0].extend(agents)
            lst[1].extend(k)

    def _schedule_broadcasts(self, agents: np.ndarray) -> None:
        agents = agents[self.active[agents] & (self.bpending[agents] < 0)]
        if agents.size == 0:
            return
        t = self._now + self.params.t_activate
        self.bpending[agents] = t
        lst = self._bc.get(t)
        if lst is None:
            self._bc[t] = [agents]
            self._push(t)
        else:
            lst.append(agents)

    # -- trace -------------------------------------------------------------------
    def _emit(self, t: Any, agent: Any, kind: str, sender: Any, w0: Any, w1: Any) -> int:
        """Append trace rows (arrays broadcast); returns the index of the first one."""
        agent = np.asarray(agent, dtype=np.int64)
        m = agent.size
        cols = tuple(
            np.broadcast_to(np.asarray(c, dtype=np.int64), (m,))
            for c in (t, agent, _KIND[kind], sender, w0, w1)
        )
        return self._emit_cols(cols)

    def _emit_cols(self, cols: tuple[np.ndarray, ...]) -> int:
        start = self._n_rows
        self._rows.append(cols)
        self._n_rows += cols[0].size
        return start

    # -- the phases of one instant -----------------------------------------------
    def _deliver(self, t: int) -> None:
        p = self.params
        bl = self._bc.pop(t, None)
        if bl is not None:
            # an agent has at most one broadcast pending, so the senders are distinct
            b = np.sort(np.concatenate(bl)) if len(bl) > 1 else np.sort(bl[0])
            b = b[self.bpending[b] == t]
            self._send(t, b)
        chunks = self._dl.pop(t, None)
        if chunks is None:
            return
        if len(chunks) == 1:
            # pings of one send phase are in (sender, adjacency) order: sorting them
            # stably by receiver leaves each receiver's pings in sender order
            recv, snd, w0, w1, seq = chunks[0]
            order = _stable_order(recv)
        else:
            recv, snd, w0, w1, seq = (np.concatenate(c) for c in zip(*chunks, strict=True))
            order = np.lexsort((snd, recv))
        r_sorted = recv[order]
        m = r_sorted.size
        brk = np.flatnonzero(r_sorted[1:] != r_sorted[:-1]) + 1
        starts = np.concatenate(([0], brk))
        counts = np.diff(np.concatenate((starts, [m])))
        uniq = r_sorted[starts]
        # receivers are heard in the order of their first ping (the SimPy engine's dict)
        if len(chunks) == 1:
            first_seq = seq[order[starts]]
        else:
            first_seq = np.minimum.reduceat(seq[order], starts)
        wake = np.argsort(first_seq)
        deaf_u = self.active[uniq] | (self.busy[uniq] > t)
        if self._trace:
            self._trace_hear(t, recv, snd, w0, w1, seq, uniq, starts, wake, deaf_u)
        g = wake[~deaf_u[wake]]  # groups of the hearers, in wake order
        if g.size == 0:
            return
        hearers = uniq[g]
        fpos = order[starts[g]]
        self.active[hearers] = True
        self.busy[hearers] = t + p.t_activate + p.t_ref
        self.kernel.n_relays += hearers.size
        self.wave_i[hearers] = hw0 = w0[fpos]
        self.wave_t[hearers] = hw1 = w1[fpos]
        self.kernel.waves.relay(hearers, hw0, hw1)
        pings = PingBatch(counts[g], starts[g], order, snd)
        if self._per_agent:
            self._relay_agents(hearers, pings)
        else:
            self.primitive.vector_relay(self, hearers, pings)
        self._schedule_broadcasts(hearers)

    def _send(self, t: int, b: np.ndarray) -> None:
        if b.size == 0:
            return
        p = self.params
        ch = self.channel
        self.active[b] = False
        self.bpending[b] = -1
        self.busy[b] = t + p.t_ref
        self.kernel.n_broadcasts += b.size
        bw0 = self.wave_i[b]
        bw1 = self.wave_t[b]
        starts = self.indptr[b]
        lens = self.indptr[b + 1] - starts
        total = int(lens.sum())
        ch.n_sent += total
        rep = np.repeat(np.arange(b.size), lens)
        offs = np.cumsum(lens) - lens
        eidx = np.repeat(starts - offs, lens)
        eidx += np.arange(total)
        recv = self.indices[eidx]
        snd = b[rep]
        lost = None
        if self._ploss is not None:
            u = keyed.uniform_arrays(self.keys.loss, snd, keyed.time_key(t), recv)
            pl = self._ploss[eidx] if isinstance(self._ploss, np.ndarray) else self._ploss
            lost = u < pl
            ch.n_lost += int(lost.sum())
        arrival = (t + self._delay[eidx]) if self._delay is not None else t + self._d0
        deaf = self.busy[recv] > arrival
        if lost is not None:
            deaf &= ~lost
            ok = ~(lost | deaf)
        else:
            ok = ~deaf
        if self._trace:
            pos = eidx - starts[rep]
            self._trace_send(t, b, bw0, bw1, rep, pos, recv, snd, arrival, lost, deaf)
        if not ok.any():
            return
        if lost is not None or deaf.any():
            recv, rep, snd = recv[ok], rep[ok], snd[ok]
        m = recv.size
        seq = np.arange(self._seq, self._seq + m, dtype=np.int64)
        self._seq += m
        item = (recv, snd, bw0[rep], bw1[rep], seq)
        if self._delay is None:
            self._file_pings(t + self._d0, item)
            return
        arr = arrival[ok]
        for a in np.unique(arr).tolist():
            sel = arr == a
            self._file_pings(a, tuple(c[sel] for c in item))

    def _file_pings(self, t: int, item: tuple[np.ndarray, ...]) -> None:
        lst = self._dl.get(t)
        if lst is None:
            self._dl[t] = [item]
            if t != self._now:
                self._push(t)
        else:
            lst.append(item)

    def _trace_send(self, t, b, bw0, bw1, rep, pos, recv, snd, arrival, lost, deaf) -> None:
        k = b.size
        rows_t = [np.full(k, t), np.full(k, t + self.params.t_ref)]
        rows_a = [b, b]
        rows_e = [np.full(k, _KIND["broadcast"]), np.full(k, _KIND["inactive"])]
        rows_s = [np.full(k, -1), np.full(k, -1)]
        rows_w0 = [bw0, bw0]
        rows_w1 = [bw1, bw1]
        key1 = [np.arange(k), np.arange(k)]
        key2 = [np.zeros(k, dtype=np.int64), np.ones(k, dtype=np.int64)]
        arrival = np.broadcast_to(arrival, recv.shape)
        for mask, kind, when in (
            (lost, "lost", np.full(recv.size, t)),
            (deaf, "busy", arrival),
        ):
            if mask is None or not mask.any():
                continue
            rows_t.append(when[mask])
            rows_a.append(recv[mask])
            rows_e.append(np.full(int(mask.sum()), _KIND[kind]))
            rows_s.append(snd[mask])
            rows_w0.append(bw0[rep[mask]])
            rows_w1.append(bw1[rep[mask]])
            key1.append(rep[mask])
            key2.append(pos[mask] + 2)
        k1 = np.concatenate(key1)
        k2 = np.concatenate(key2)
        order = np.lexsort((k2, k1))
        cols = tuple(
            np.concatenate(c).astype(np.int64)[order]
            for c in (rows_t, rows_a, rows_e, rows_s, rows_w0, rows_w1)
        )
        start = self._emit_cols(cols)
        # row index of each broadcaster's "inactive" row, for a later withdrawal
        is_inactive = cols[2] == _KIND["inactive"]
        where = np.flatnonzero(is_inactive)
        self._inactive_row[cols[1][where]] = start + where

    def _trace_hear(self, t, recv, snd, w0, w1, seq, uniq, starts, wake, deaf_u) -> None:
        # group of each ping (groups: receivers sorted by index, as ``uniq``)
        by_seq = np.argsort(recv, kind="stable")  # each receiver's pings in seq order
        sizes = np.diff(np.concatenate((starts, [recv.size])))
        grp = np.empty(recv.size, dtype=np.int64)
        grp[by_seq] = np.repeat(np.arange(uniq.size), sizes)
        rank_of_group = np.empty(uniq.size, dtype=np.int64)
        rank_of_group[wake] = np.arange(uniq.size)
        rr = rank_of_group[grp]
        deaf = deaf_u[grp]
        # deaf receivers record "busy" rows in arrival order, hearers "hear" rows by sender
        sub = np.where(deaf, seq, snd)
        kind = np.where(deaf, _KIND["busy"], _KIND["hear"])
        cols = [np.full(recv.size, t), recv, kind, snd, w0, w1]
        key_r, key_s = rr, sub
        hear_g = np.flatnonzero(~deaf_u)
        if hear_g.size:
            # the relay row of each hearer: its first (lowest) sender's wave
            ping_of = np.full(uniq.size, -1, dtype=np.int64)
            cand = np.flatnonzero(~deaf)
            o = cand[np.lexsort((snd[cand], grp[cand]))]
            g_o = grp[o]
            head = np.concatenate(([True], g_o[1:] != g_o[:-1]))
            ping_of[g_o[head]] = o[head]
            f = ping_of[hear_g]
            big = np.iinfo(np.int64).max
            relay = [
                np.full(hear_g.size, t),
                uniq[hear_g],
                np.full(hear_g.size, _KIND["relay"]),
                snd[f],
                w0[f],
                w1[f],
            ]
            cols = [np.concatenate((c, r)) for c, r in zip(cols, relay, strict=True)]
            key_r = np.concatenate((key_r, rank_of_group[hear_g]))
            key_s = np.concatenate((key_s, np.full(hear_g.size, big)))
        order = np.lexsort((key_s, key_r))
        self._emit_cols(tuple(np.asarray(c, dtype=np.int64)[order] for c in cols))

    def _expire(self, t: int) -> None:
        entries = self._tm.pop(t, None)
        if entries is None:
            return
        a = np.asarray(entries[0], dtype=np.int64)
        due = a[self._tkey[a] == np.asarray(entries[1], dtype=np.int64)]
        if due.size == 0:
            return
        p = self.params
        free = ~self.active[due] & (self.busy[due] <= t)
        rule = p.expiry
        busy_agents = due[~free]
        kinds = np.full(due.size, _KIND["initiate"])
        if self._trace:
            w0 = self.wave_i[due].copy()
            w1 = self.wave_t[due].copy()
        fa = due[free]
        self._tkey[fa] = -1
        self.timer_at[fa] = -1
        self.active[fa] = True
        self.busy[fa] = t + p.t_activate + p.t_ref
        self.kernel.n_initiations += fa.size
        self.wave_i[fa] = fa
        self.wave_t[fa] = t
        self.kernel.waves.initiate(fa, t)
        if rule == "defer":
            if busy_agents.size:
                self._add_timers(busy_agents, self.busy[busy_agents].copy())
            kinds[~free] = _KIND["deferred"]
            woken = fa
        elif rule == "skip":
            self._tkey[busy_agents] = -1
            self.timer_at[busy_agents] = -1
            kinds[~free] = _KIND["skipped"]
            woken = due
        else:  # literal
            self._tkey[busy_agents] = -1
            self.timer_at[busy_agents] = -1
            self.kernel.n_initiations += busy_agents.size
            ref = busy_agents[~self.active[busy_agents]]
            if self._trace and ref.size:
                rows = self._inactive_row[ref]
                self._withdrawn.extend(rows[rows >= 0].tolist())
            self.active[ref] = True
            self.busy[ref] = t + p.t_activate + p.t_ref
            self.wave_i[ref] = ref
            self.wave_t[ref] = t
            self.kernel.waves.initiate(ref, t)
            woken = due
        if self._trace:
            own = free | (rule == "literal")
            w0 = np.where(own, due, w0)
            w1 = np.where(own, t, w1)
            cols = (np.full(due.size, t), due, kinds, np.full(due.size, -1), w0, w1)
            self._emit_cols(tuple(np.asarray(c, dtype=np.int64) for c in cols))
        if woken.size:
            if self._per_agent:
                for i in woken.tolist():
                    self.primitive.initiate(self.agents[i])
            else:
                self.primitive.vector_initiate(self, woken)
            self._schedule_broadcasts(woken)

    # -- running -------------------------------------------------------------------
    def run(self, until: float | str) -> Result:
        """Simulate up to and including time ``until`` (steps, or e.g. ``"20 tp_max"``)."""
        if self._ran:
            raise RuntimeError("this Simulation has already run; build a new one")
        self._ran = True
        self.horizon = horizon = parse_horizon(until, self.params.tp_max)
        bound = math.ceil(horizon) if math.isfinite(horizon) else 2**63
        self.kernel.waves = _WaveMembers(self.n, bound)
        t0 = _time.perf_counter()
        interval = self.sample_every
        next_sample: int | float | None = 0
        heap = self._heap
        while True:
            t_ev = None
            while heap:
                t = heap[0]
                if t in self._bc or t in self._dl or t in self._tm:
                    t_ev = t
                    break
                heapq.heappop(heap)
            if next_sample is not None and (t_ev is None or next_sample < t_ev):
                self._now = next_sample
                self._sample(next_sample)
                nxt = next_sample + interval
                next_sample = nxt if nxt <= horizon else None
                continue
            if t_ev is None or t_ev > horizon:
                break
            heapq.heappop(heap)
            self._now = t_ev
            if t_ev in self._bc or t_ev in self._dl:
                self.kernel.n_instants += 1
            self._deliver(t_ev)
            self._expire(t_ev)
        self._now = horizon
        return self._finish(_time.perf_counter() - t0)

    def _relay_agents(self, hearers: np.ndarray, pings: PingBatch) -> None:
        """Run the primitive's own Relay block agent by agent, as the SimPy engine does."""
        prim = self.primitive
        counts = pings.count.tolist()
        if not prim.needs_direction:
            for i, c in zip(hearers.tolist(), counts, strict=True):
                prim.relay(self.agents[i], [BLANK_PING] * c)
            return
        ch = self.channel
        now = self._now
        senders = pings.senders.tolist()
        bearing = Channel.bearing
        k = 0
        for i, c in zip(hearers.tolist(), counts, strict=True):
            heard = [
                Ping(bearing(ch, i, (s, None, ch.x[s], ch.y[s], None), now), None)
                for s in senders[k : k + c]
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

    def _finish(self, wall: float) -> Result:
        metrics = pd.DataFrame(self._metric_rows, columns=["time", "metric", "value"])
        prim = self.primitive
        if self._per_agent:
            summary: dict[str, Any] = dict(prim.summarize(self, metrics))
            table = prim.agent_table(self)
        else:
            summary = dict(prim.vector_summarize(self, metrics))
            table = prim.vector_agent_table(self)
        summary.update(
            n_agents=self.n,
            n_edges=self.graph.number_of_edges(),
            horizon=self.horizon,
            **self.primitive.counters(self),
        )
        agents = pd.DataFrame({"agent": self.labels, **table})
        trace = self._trace_frame() if self._trace else None
        positions = None
        if self.channel.x is not None:
            ch = self.channel
            rows = [(0, v, x, y) for v, x, y in zip(self.labels, ch.x, ch.y, strict=True)]
            positions = pd.DataFrame(rows, columns=["time", "agent", "x", "y"])
        return Result(
            summary=summary,
            metrics=metrics,
            trace=trace,
            agents=agents,
            positions=positions,
            n_agents=self.n,
            wall_s=wall,
        )

    def _trace_frame(self) -> pd.DataFrame:
        """The trace as :meth:`Recorder.to_frame` builds it from the same rows."""
        if not self._rows:
            return Recorder(self.labels).to_frame(self.horizon)
        t, a, e, s, wi, ws = (np.concatenate(c) for c in zip(*self._rows, strict=True))
        keep = np.ones(t.size, dtype=bool)
        if self._withdrawn:
            keep[np.asarray(self._withdrawn, dtype=np.int64)] = False
        keep &= t <= self.horizon
        if not keep.any():
            return Recorder(self.labels).to_frame(self.horizon)
        t, a, e, s, wi, ws = (c[keep] for c in (t, a, e, s, wi, ws))
        labels = np.asarray(self.labels, dtype=object)
        dtype = _label_dtype(self.labels)

        def lab(idx: np.ndarray) -> pd.Series:
            out = pd.Series(labels[np.where(idx >= 0, idx, 0)], dtype=dtype)
            return out.where(idx >= 0)

        ws_f = np.where(wi >= 0, ws.astype(float), np.nan)
        df = pd.DataFrame(
            {
                "time": t.astype(float),
                "agent": pd.Series(labels[a], dtype=dtype),
                "event": pd.Categorical.from_codes(e, categories=list(EVENT_KINDS)),
                "sender": lab(s),
                "wave_initiator": lab(wi),
                "wave_start": ws_f,
            }
        )
        assert tuple(df.columns) == TRACE_COLUMNS
        return df.sort_values("time", kind="stable", ignore_index=True)
