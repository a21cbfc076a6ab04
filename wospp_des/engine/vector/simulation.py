"""The vector engine's simulation of one run: built from a graph, run, its result.

:class:`VectorSimulation` is the :class:`~wospp_des.engine.vector.core.ArraySimulation`
of one graph (read by :func:`~wospp_des.engine.vector.inputs.read_graph`): ``run``
returns the same :class:`~wospp_des.engine.result.Result` as the SimPy engine. A batch
of runs (:mod:`.batch`) drives several through the public methods below.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import networkx as nx
import numpy as np
import pandas as pd

from wospp_des.engine import rng as keyed
from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.engine.primitive import Primitive
from wospp_des.engine.result import Result, primitive_instance, sampling_interval
from wospp_des.engine.vector.core import ArraySimulation
from wospp_des.engine.vector.inputs import read_graph
from wospp_des.engine.vector.support import check_supported
from wospp_des.errors import ConfigError

__all__ = ["VectorSimulation"]


class VectorSimulation(ArraySimulation):
    """A WOSPP swarm on a static graph, run with array operations per instant.

    Built by ``Simulation(..., engine="vector")`` with the same arguments; ``run``
    returns the same :class:`~wospp_des.engine.result.Result` as the SimPy engine.
    Primitives' vector forms use the array state and the timer methods of
    :class:`~wospp_des.engine.vector.core.ArraySimulation`.
    """

    graph: nx.Graph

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
        params = params if params is not None else Params()
        spec = channel if channel is not None else ChannelSpec()
        proto = primitive_instance(primitive, options or {})
        check_supported(proto, params, spec)
        self.graph = graph
        self.channel_spec = spec
        self.seed = seed
        keys = keyed.Keys(seed)
        super().__init__(
            read_graph(graph, spec, keys),
            proto,
            params=params,
            keys=keys,
            sample_every=sampling_interval(sample_every, params.tp_max),
            trace=trace,
        )

    # -- what a batch of runs reads and drives (:mod:`.batch`) ---------------------------
    @property
    def has_run(self) -> bool:
        """Whether this simulation has run (or been taken by a batch)."""
        return self._ran

    @property
    def keeps_trace(self) -> bool:
        """Whether this simulation records the event trace."""
        return self._trace

    @property
    def link_arrays(self) -> tuple[float | np.ndarray | None, np.ndarray | None, int]:
        """The links as the engine runs them: the loss (``None``: lossless, a float:
        every link, or one per link in CSR order), the per-link delays (``None``: all
        the constant delay) and the constant delay."""
        return self._ploss, self._delay, self._d0

    def take_for_batch(self) -> None:
        """Mark this simulation as run by a batch, which gives its result."""
        if self._ran:
            raise RuntimeError("this Simulation has already run; build a new one")
        self._ran = True
        self._metric_rows = []

    def use_batch_rows(self, rows: Mapping[str, np.ndarray], primitive: Primitive) -> None:
        """Measure this run on a batch's state: ``rows`` (this run's slices of the
        batch's agent arrays, by name) replace its own, and ``primitive`` (its bound
        primitive's copy holding slices of the batch primitive's arrays) its own."""
        for name, rows_of_run in rows.items():
            if getattr(self, name).shape != rows_of_run.shape:
                raise ValueError(f"rows {name!r} of another shape than this run's")
            setattr(self, name, rows_of_run)
        self.primitive = primitive

    def add_sample(self, now: int | float, row: Mapping[str, float] | None) -> None:
        """Record the metrics ``row`` sampled at ``now`` (a batch samples its runs);
        ``None``: sample this run now with its primitive's ``vector_sample``."""
        self._now = now
        if row is None:
            row = self.primitive.vector_sample(self)
        for name, value in row.items():
            self._metric_rows.append((now, name, float(value)))

    def finish_at(self, end: float, counts: Mapping[str, int]) -> Result:
        """The result of a run a batch ran to its horizon ``end``, with its ``counts``
        (``broadcasts``, ``relays``, ``initiations``, ``reentries``,
        ``waves_reentrant``, ``pings_sent``, ``pings_lost``)."""
        self._now = end
        self.horizon = end
        k = self.kernel
        k.n_broadcasts = counts["broadcasts"]
        k.n_relays = counts["relays"]
        k.n_initiations = counts["initiations"]
        k.n_instants = 0  # not kept per run
        k.waves.reentries = counts["reentries"]
        k.waves.waves_reentrant = counts["waves_reentrant"]
        self.channel.n_sent = counts["pings_sent"]
        self.channel.n_lost = counts["pings_lost"]
        return self._finish(0.0)

    # -- running -------------------------------------------------------------------
    def run(self, until: float | str) -> Result:
        """Simulate up to and including time ``until`` (steps, or e.g. ``"20 tp_max"``)."""
        return self._finish(self._run_loop(until))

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
            n_edges=self.n_edges,
            horizon=float(self.horizon),  # one type whatever the horizon was given as
            **self.primitive.counters(self),
        )
        agents = pd.DataFrame({"agent": self.labels, **table})
        trace = self._trace_frame() if self._trace else None
        positions = None
        xs, ys = self.channel.x, self.channel.y
        if xs is not None and ys is not None:
            rows = [(0, v, x, y) for v, x, y in zip(self.labels, xs, ys, strict=True)]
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
