"""One simulation: wires the graph, channel, kernel, agents and recorder; runs it.

A :class:`Simulation` owns all of its state (SimPy environment, keyed random streams,
recorder), so any number can run side by side in one process. A run is a pure function
of its inputs and seed.
"""

from __future__ import annotations

import gc
import time as _time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

import networkx as nx
import numpy as np
import pandas as pd
import simpy

from wospp_des.engine import rng as keyed
from wospp_des.engine.agent import Agent
from wospp_des.engine.channel import Channel, ChannelSpec
from wospp_des.engine.clock import ClockAgent, Clocks, ClockSpec
from wospp_des.engine.engines import ENGINES, EngineChoice, engine_class
from wospp_des.engine.kernel import Kernel, Phase
from wospp_des.engine.params import Params
from wospp_des.engine.primitive import Primitive
from wospp_des.engine.radio import Radio, RadioSpec, link_powers
from wospp_des.engine.result import Result, parse_horizon, sampling_interval
from wospp_des.engine.result import primitive_instance as _instance
from wospp_des.engine.trace import Recorder
from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    from wospp_des.engine.blocks import SwarmAPI
    from wospp_des.engine.vector.simulation import VectorSimulation

__all__ = [
    "ENGINES",
    "Result",
    "Simulation",
    "check_graph",
    "make_simulation",
    "parse_horizon",
    "simpy_simulation",
]


def make_simulation(
    graph: nx.Graph,
    primitive: Primitive | type[Primitive],
    *,
    engine: str = "simpy",
    **kwargs: Any,
) -> Simulation | VectorSimulation:
    """Build a simulation of ``primitive`` on ``graph`` with the engine named ``engine``.

    The same as ``Simulation(graph, primitive, engine=engine, **kwargs)``, typed as
    what it returns: a :class:`Simulation` for ``"simpy"``, else the class of
    :func:`~wospp_des.engine.engines.engine_class`.

    Parameters
    ----------
    graph, primitive
        As :class:`Simulation` takes them.
    engine
        One of :data:`~wospp_des.engine.engines.ENGINES` (``"auto"``:
        :func:`~wospp_des.engine.engines.choose_engine` picks one).
    **kwargs
        The other arguments of :class:`Simulation` (``params``, ``channel``, ``seed``,
        ``trace``, ``sample_every``, ``options``, ``env``), which every engine takes.

    Raises
    ------
    ConfigError
        An unknown engine, or an input the chosen engine does not model (named).
    """
    engine_class(engine)  # an unknown engine is refused here, by name
    built: Simulation | VectorSimulation = Simulation(graph, primitive, engine=engine, **kwargs)
    return built


def simpy_simulation(sim: SwarmAPI, what: str) -> Simulation:
    """``sim`` as the SimPy engine's simulation, for what only that engine models.

    Raises
    ------
    ConfigError
        ``sim`` runs on another engine (naming ``what``, e.g. a moving primitive).
    """
    if not isinstance(sim, Simulation):
        raise ConfigError(
            f"experiment.engine: {what} needs engine 'simpy'", key="experiment.engine"
        )
    return sim


def check_graph(graph: nx.Graph, primitive: Primitive) -> None:
    """Check that ``graph`` gives ``primitive`` what it needs to run on it.

    The graph has nodes; a primitive using direction of arrival or moving agents needs
    a position (``pos``) on every node, and moving agents a perception range
    (``graph.graph["range"]``) > 0. :class:`Simulation` checks this when it is built;
    config validation calls it on topologies read from files, which it parses anyway.

    Raises
    ------
    ConfigError
        Naming what is missing (key ``topology``).
    """
    if graph.number_of_nodes() == 0:
        raise ConfigError("topology: the graph has no nodes", key="topology")
    if not (primitive.mobile or primitive.needs_direction):
        return
    placed = all("pos" in data for _, data in graph.nodes(data=True))
    if primitive.mobile:
        if not placed:
            raise ConfigError(
                "moving agents need a position ('pos') on every node of the topology",
                key="topology",
            )
        base = graph.graph.get("range", 1.0)
        if not isinstance(base, int | float) or isinstance(base, bool) or not base > 0:
            raise ConfigError(f"topology range must be a number > 0, got {base!r}", key="topology")
    if primitive.needs_direction and not placed:
        raise ConfigError(
            f"primitive {primitive.name!r} needs direction of arrival, but the topology has "
            "no node positions ('pos')",
            key="topology",
        )


@contextmanager
def _quiet_gc() -> Iterator[None]:
    """Make Python's cyclic garbage collector rare while a run is in progress.

    A run allocates millions of short-lived objects (events, ping tuples) that
    reference counting frees, and creates no cycles of its own; but every allocation
    burst triggers a collection that traverses all live agents. Freezing the objects
    that exist at the start and raising the generation-0 threshold doubled throughput
    at N = 100,000 (35k -> 71k relays per CPU second) and gained a third at N = 10,000.
    Collection is never switched off, so cycles a user's code block creates are still
    collected.

    ``gc.freeze`` and the thresholds are process-wide, so the run leaves them as it
    found them: the thresholds are restored, and the objects are frozen only if none
    were frozen before (``gc.get_freeze_count() == 0``) and unfrozen again at the end.
    A caller that froze objects of its own (or a run nested in another run) keeps them
    frozen; the run then relies on the raised threshold alone.
    """
    old = gc.get_threshold()
    freeze = gc.get_freeze_count() == 0
    if freeze:
        gc.freeze()
    gc.set_threshold(100_000, 50, 100)
    try:
        yield
    finally:
        gc.set_threshold(*old)
        if freeze:
            gc.unfreeze()


class Simulation(metaclass=EngineChoice):
    """A WOSPP swarm on a graph, ready to run.

    Parameters
    ----------
    graph
        :class:`networkx.Graph` or :class:`networkx.DiGraph`. Node attribute ``pos``
        gives positions (needed for direction of arrival); edge attributes ``p_loss``
        and ``delay`` override the channel per link.
    primitive
        A :class:`Primitive` subclass (built with ``options``) or an instance. The
        engine resolves no names: ``wospp_des.Simulation`` (:func:`wospp_des.api.Simulation`)
        takes a name as well and looks it up.
    params
        Timing parameters (default :class:`Params()`).
    channel
        Loss, delay and direction sensing (default lossless, delay 0).
    seed
        Seed of every random draw of the run (int or ``numpy.random.SeedSequence``).
    trace
        Record the event trace (off by default: no memory grows with the horizon).
    sample_every
        Metric sampling interval in steps (default ``max(1, tp_max // 10)``).
    options
        Options of the primitive when it is given as a class.
    env
        A SimPy environment to share with other simulations (the layers of an
        interleaved composition share one clock); default: a new one. Whoever owns a
        shared environment runs it; a simulation built on one is not run by itself.
    engine
        ``"simpy"`` (default, the reference) or ``"vector"``: the array engine of
        :mod:`wospp_des.engine.vector`, which gives the same result bit for bit for the
        inputs it supports and refuses the others with a
        :class:`~wospp_des.errors.ConfigError`. Another engine than ``"simpy"`` is built
        by its own class (:func:`~wospp_des.engine.engines.engine_class`; here a
        :class:`~wospp_des.engine.vector.VectorSimulation`): this class builds only the
        SimPy engine.
    clock
        Local clocks of the agents (:class:`~wospp_des.engine.clock.ClockSpec`); default
        none: every agent on the model's ideal clock.
    radio
        Airtime, collisions and half duplex (:class:`~wospp_des.engine.radio.RadioSpec`);
        default none: the ideal radio, and no radio counters in the summary.
    """

    #: Calling this class (not a subclass) with another ``engine`` builds that engine's
    #: class (:class:`~wospp_des.engine.engines.EngineChoice`).
    chooses_engine = True
    #: The engine a simulation of this class runs on (the runs table records it under
    #: ``engine = "auto"``).
    engine = "simpy"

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
        env: simpy.Environment | None = None,
        engine: str = "simpy",
        clock: ClockSpec | None = None,
        radio: RadioSpec | None = None,
    ) -> None:
        if graph.number_of_nodes() == 0:
            raise ConfigError("topology: the graph has no nodes", key="topology")
        self.graph = graph
        self.params = params if params is not None else Params()
        self.channel_spec = channel if channel is not None else ChannelSpec()
        self.seed = seed
        self.keys = keyed.Keys(seed)
        self.sample_every = sampling_interval(sample_every, self.params.tp_max)
        proto = _instance(primitive, options or {})
        check_graph(graph, proto)
        self.env = env if env is not None else simpy.Environment()
        self.kernel = Kernel(self.env)
        labels = list(graph.nodes)
        self.recorder = Recorder(labels) if trace else None
        self.busy_until: list[float] = [0.0] * len(labels)
        self.channel = self._make_channel(proto)
        self.agents: list[Agent] = []
        self.primitive = proto.bind(self)
        # local clocks (wospp_des.engine.clock): the agents keep their timers on them
        self.clocks = Clocks(clock, self.keys.clock, len(labels)) if clock is not None else None
        agent_class = Agent if self.clocks is None else ClockAgent
        self.agents = [agent_class(self, i, v) for i, v in enumerate(labels)]
        self.kernel.agents = self.agents
        self.radio: Radio | None = None
        if radio is not None:  # the radio (wospp_des.engine.radio) decides what is heard
            powers = link_powers(graph, labels) if radio.collisions != "none" else {}
            self.radio = Radio(radio, self.kernel, self.agents, powers, self.recorder)
            self.kernel.radio = self.channel.radio = self.radio
        for agent in self.agents:
            self.primitive.setup(agent)
        self._rows: list[tuple[float, str, float]] = []
        self._pos_rows: list[tuple] = []
        self._ran = False
        self._stop: simpy.Event | None = None

    def _make_channel(self, proto: Primitive) -> Channel:
        args = (
            self.graph,
            self.channel_spec,
            self.keys,
            self.kernel,
            self.busy_until,
            self.recorder,
        )
        if proto.mobile:
            from wospp_des.engine.mobility import MobileChannel

            return MobileChannel(*args)
        return Channel(*args)

    @property
    def now(self) -> float:
        """Current simulation time (steps)."""
        return self.env.now

    def set_params(self, params: Params) -> None:
        """Switch the timing parameters from now on (phases of a sequential composition).

        Later activations use the new ``t_activate`` and ``t_ref``, later timers the new
        ``tp_max`` and expiry rule. An agent already active or refractory keeps the
        broadcast time and refractory end it has.
        """
        self.params = params
        for agent in self.agents:
            agent.set_timing(params.t_activate, params.t_ref)

    def call_at(self, time: float, fn: Callable[[], Any], phase: Phase) -> None:
        """Call ``fn()`` at simulation time ``time`` (now or later), in ``phase``.

        The way primitives and faults schedule work of their own: a
        :class:`~wospp_des.engine.kernel.Phase` says where at that instant ``fn`` runs
        (``BEFORE`` everything else, with the ``DELIVER`` phase, after the
        broadcasts with the ``TIMER`` phase, or with the metric ``SAMPLE``); calls
        for one time and phase run in the order they were scheduled.

        Raises
        ------
        ValueError
            If ``time`` is in the past, or ``phase`` is not a ``Phase`` other than
            ``STOP`` (the horizon's own).
        """
        self.kernel.call_at(time, fn, phase)

    def _sample(self, now: float) -> None:
        for name, value in self.primitive.sample(self).items():
            self._rows.append((now, name, float(value)))
        x, y = self.channel.x, self.channel.y
        if x is not None and y is not None and (now == 0 or self.primitive.mobile):
            self._pos_rows.extend((now, a.label, x[a.index], y[a.index]) for a in self.agents)

    def _positions(self) -> pd.DataFrame | None:
        if self.channel.x is None:
            return None
        return pd.DataFrame(self._pos_rows, columns=["time", "agent", "x", "y"])

    def run(self, until: float | str) -> Result:
        """Simulate up to and including time ``until`` (steps, or e.g. ``"20 tp_max"``).

        A simulation runs once; build a new one to run again.

        Raises
        ------
        RuntimeError
            If the simulation was started before.
        """
        self.start(until)
        with _quiet_gc():
            self.env.run(until=self._stop)
        return self.finish()

    @property
    def started(self) -> bool:
        """``True`` once :meth:`run` or :meth:`start` was called (a run cannot be redone)."""
        return self._ran

    def stream_trace(
        self, sink: Callable[[pd.DataFrame], None], *, chunk_rows: int | None = None
    ) -> None:
        """Hand the trace to ``sink`` in chunks while the run goes, instead of keeping it.

        ``sink`` is called with consecutive frames of the trace schema
        (:mod:`wospp_des.engine.trace`), each sorted by time, which laid end to end are
        the trace :meth:`run` would return; memory stays bounded by ``chunk_rows`` rows
        (:data:`~wospp_des.engine.trace.CHUNK_ROWS` by default). The
        :class:`Result`'s ``trace`` is then ``None``.

        Raises
        ------
        RuntimeError
            If the simulation was built without ``trace=True`` or has started.
        """
        if self.recorder is None:
            raise RuntimeError("stream_trace() needs a trace: build with trace=True")
        if self._ran:
            raise RuntimeError("stream_trace() must come before the run starts")
        env = self.env
        self.recorder.stream(sink, lambda: float(env.now), chunk_rows=chunk_rows)

    def start(self, until: float | str) -> None:
        """Prepare a run to ``until`` without running it (for driving with :meth:`step`).

        Raises
        ------
        RuntimeError
            If the simulation was started before.
        """
        if self._ran:
            raise RuntimeError("this Simulation has already run; build a new one")
        self._ran = True
        self.horizon = parse_horizon(until, self.params.tp_max)
        self._t0 = _time.perf_counter()
        self.kernel.every(self.sample_every, self.horizon, self._sample)
        self._stop = self.kernel.stop_at(self.horizon)

    def step(self) -> bool:
        """Process one SimPy event; ``False`` once the horizon is reached.

        Lets a caller advance several simulations in lockstep (they share no state).

        Raises
        ------
        RuntimeError
            If the run was not prepared with :meth:`start`.
        """
        stop = self._stop
        if stop is None:
            raise RuntimeError("step() needs a started run: call start(until) first")
        if stop.processed:
            return False
        self.env.step()
        return True

    def finish(self) -> Result:
        """Collect the :class:`Result` of a run driven to its horizon.

        Raises
        ------
        RuntimeError
            If the run was not started (:meth:`run` or :meth:`start`).
        """
        if self._stop is None:
            raise RuntimeError("finish() needs a started run: call start(until) first")
        wall = _time.perf_counter() - self._t0
        metrics = pd.DataFrame(self._rows, columns=["time", "metric", "value"])
        summary: dict[str, Any] = dict(self.primitive.summarize(self, metrics))
        summary.update(
            n_agents=len(self.agents),
            n_edges=self.graph.number_of_edges(),
            horizon=float(self.horizon),  # one type whatever the horizon was given as
            **self.primitive.counters(self),
        )
        if self.radio is not None:
            summary.update(self.radio.counters())
        agents = pd.DataFrame(
            {"agent": [a.label for a in self.agents], **self.primitive.agent_table(self)}
        )
        if self.clocks is not None:  # each agent's drift at the start
            agents["drift_ppm"] = self.clocks.start_ppm
        trace = None
        if self.recorder is not None and self.recorder.streaming:
            self.recorder.close(self.horizon)
        elif self.recorder is not None:
            trace = self.recorder.to_frame(self.horizon)
        return Result(
            summary=summary,
            metrics=metrics,
            trace=trace,
            agents=agents,
            positions=self._positions(),
            n_agents=len(self.agents),
            wall_s=wall,
        )
