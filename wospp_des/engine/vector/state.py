"""The array state of a vector simulation, as the mix-ins that work on it see it.

:class:`~wospp_des.engine.vector.phases.Phases` and
:class:`~wospp_des.engine.vector.tracing.TraceRows` are mix-ins of
:class:`~wospp_des.engine.vector.core.ArraySimulation`; this base declares the
attributes and methods they use from it (annotations only: nothing is set here), so
each mix-in is type-checked on its own.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wospp_des.engine import rng as keyed
from wospp_des.engine.params import Params

if TYPE_CHECKING:
    from wospp_des.engine.bursts import BurstArrays
    from wospp_des.engine.channel_spec import DelayDistribution
    from wospp_des.engine.vector.timers import HeapTimers, ListTimers
    from wospp_des.engine.vector.views import AgentView, ChannelReadout, PingBatch, RunCounts

__all__: list[str] = []


class ArrayState:
    """Attributes of :class:`ArraySimulation` that its mix-ins read and write."""

    n: int
    labels: list[Any]
    params: Params
    keys: keyed.Keys
    horizon: float
    primitive: Any  # a Primitive with vector forms (found by name)
    agents: list[AgentView]
    kernel: RunCounts
    channel: ChannelReadout
    # graph
    indptr: np.ndarray
    indices: np.ndarray
    _ploss: np.ndarray | float | None
    _d0: int
    _delay: np.ndarray | None
    _dist: DelayDistribution | None  # random integer delays (uniform_int), or None
    _edge_delay: np.ndarray | None  # with _dist: which edges have a delay of their own
    _bursts: BurstArrays | None  # Gilbert-Elliott chains per edge, or None
    # agent state
    active: np.ndarray
    busy: np.ndarray
    bpending: np.ndarray
    # initiator and start of each agent's wave: up to date only with a trace (the trace
    # rows are their only readers; the hot relay path leaves them otherwise)
    wave_i: np.ndarray
    wave_t: np.ndarray
    wave_id: np.ndarray
    timer_at: np.ndarray
    _tkey: np.ndarray
    _first: np.ndarray
    # scheduling
    _now: int | float
    _seq: int
    _heap: list[int]
    _bc: dict[int, list[np.ndarray]]
    _dl: dict[int, list[tuple[np.ndarray, ...]]]
    _timers: ListTimers | HeapTimers
    _per_agent: bool
    _direct: bool
    _nbrs: list[list[int]] | None
    # trace
    _trace: bool
    _rows: list[tuple[np.ndarray, ...]]
    _n_rows: int
    _withdrawn: list[int]
    _inactive_row: np.ndarray

    if TYPE_CHECKING:

        def _relay_agents(self, hearers: np.ndarray, pings: PingBatch) -> None: ...

        def _scratch(self) -> np.ndarray: ...

        def _loss_args(self, t: int) -> tuple[Any, ...]: ...

        def _bit_args(self) -> tuple[Any, ...]: ...

        def _emit_cols(self, cols: tuple[np.ndarray, ...]) -> int: ...

        def _trace_send(
            self,
            t: int,
            b: np.ndarray,
            bw0: np.ndarray,
            bw1: np.ndarray,
            rep: np.ndarray,
            pos: np.ndarray,
            recv: np.ndarray,
            snd: np.ndarray,
            arrival: np.ndarray | int,
            lost: np.ndarray | None,
            deaf: np.ndarray,
        ) -> None: ...

        def _trace_hear(
            self,
            t: int,
            recv: np.ndarray,
            snd: np.ndarray,
            w0: np.ndarray,
            w1: np.ndarray,
            seq: np.ndarray,
            uniq: np.ndarray,
            starts: np.ndarray,
            wake: np.ndarray,
            deaf_u: np.ndarray,
        ) -> None: ...
