"""Combining primitives (paper section 6): sequential and interleaved execution.

A composition is a primitive like any other, so a config names it and lists its parts
as an option in ``[params]`` (or ``[primitive]``)::

    [primitive]
    name = "sequential"

    [params]
    t_ref = 5
    tp_max = 50
    loop = true
    phases = [
      { primitive = "aggregation", duration = 1500, t_ref = 10, tp_max = 100 },
      { primitive = "leader_election", duration = 500, t_ref = 10, tp_max = 100 },
      { primitive = "follow_leader", duration = 1500, leader = "elect", heading = "random" },
      { primitive = "gas_expansion", duration = 300, perception_range = 0.67 },
    ]

    [primitive]
    name = "interleaved"

    [params]
    layers = [
      { primitive = "synchronization", tp_max = 100 },
      { primitive = "leader_election", t_ref = 10, label = "election" },
    ]

A *phase* (``sequential``) or *layer* (``interleaved``) is a table with

``primitive``
    the registered name of the primitive (required; compositions cannot be phases);
``duration``
    steps the phase runs (``sequential`` only; required, > 0);
``t_ref``, ``tp_max``, ``t_activate``, ``expiry``
    timing parameters of that part (default: the run's ``[params]``);
``label``
    ``interleaved`` only: prefix of that layer's metric and summary names (default: the
    primitive's name, with ``_2``, ``_3``, ... appended to repeats);
any other key
    an option of that primitive (checked by it).

**Sequential.** Phases run one after another for fixed durations -- the agents have no
way of knowing when a phase is done, so the times are hard-coded, as in the paper --
and the list starts again after the last one if ``loop`` is true (otherwise the last
phase runs until the horizon). At a phase boundary, before anything else happens at
that instant, the run switches to the phase's timing parameters
(:meth:`~wospp_des.engine.simulation.Simulation.set_params`), every agent's timer is cleared
and the new primitive's ``setup`` runs on every alive agent. Per-agent memory is left
for ``setup`` to replace, so a phase can read what the previous one left (a
``follow_leader`` phase with ``leader = "elect"`` takes the candidates of a preceding
``leader_election`` phase as its leaders). Agents that are active or refractory at the
boundary finish that activation as it was. A moving phase's perception range applies
during that phase only. Give the horizon in steps: ``"k tp_max"`` counts in the first
phase's ``tp_max``.

Metrics (sampled): ``phase`` (index of the running phase), the running phase's own
metrics, and, on topologies with positions, ``r_rms``, ``centroid_x``, ``centroid_y``,
``area`` and ``components`` (at the topology's range). Summary: ``phases_started``,
``cycles_completed``, ``phase_final`` (name of the running phase at the end),
``centroid_shift`` (distance between the first and last sampled centroid),
``r_rms_initial``, ``r_rms_final``, ``r_rms_ratio``, ``area_final``,
``components_final``, ``connected_final``.

**Interleaved.** Every layer is an independent 1-bit channel: each physical agent runs
one copy of the fixed agent loop per layer, with that layer's own state
(inactive/active/refractory), timer and memory, and a ping carries only its own layer.
Layer ``i`` is a full :class:`~wospp_des.engine.simulation.Simulation` on the run's clock, with
its own kernel, channel, trace and random streams; its seed is :func:`layer_seed`
``(seed, i)``. Consequently a static layer's trace is exactly the trace of the same
primitive run alone with seed ``layer_seed(seed, i)``. Moving layers share the agents'
positions: every layer's channel then follows positions (static primitives included),
and a move made in one layer is seen by all.

Metrics and summary: each layer's metrics and summary keys prefixed ``<label>_`` (for
example ``synchronization_dphi_max`` and ``election_candidates_final``), each layer's
``<label>_initiations``, ``<label>_relays``, ``<label>_broadcasts``,
``<label>_pings_sent`` and ``<label>_pings_lost``, plus the geometry metrics above when
agents move; the run-level counts (``relays``, ...) are the sums over the layers.
Traces: :meth:`Interleaved.layer_trace` gives one layer's trace; the run's trace holds
the rows of all layers, without a layer column.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import pandas as pd

from wospp_des.engine.kernel import Phase
from wospp_des.engine.mobility import MobileChannel, centroid, disc_components, hull_area, r_rms
from wospp_des.engine.params import Params
from wospp_des.engine.primitive import Metric, Primitive
from wospp_des.engine.simulation import Simulation, simpy_simulation

if TYPE_CHECKING:
    from wospp_des.engine.blocks import SwarmAPI
from wospp_des.errors import ConfigError
from wospp_des.primitives import registry
from wospp_des.primitives.aggregation import geometry_summary
from wospp_des.primitives.composition_specs import (
    INTERLEAVED_METRICS,
    INTERLEAVED_OPTIONS,
    SEQUENTIAL_METRICS,
    SEQUENTIAL_OPTIONS,
    interleaved_metrics,
    sequential_metrics,
)

if TYPE_CHECKING:
    from wospp_des.engine.agent import Agent
    from wospp_des.engine.channel import Ping

__all__ = ["Interleaved", "Part", "Sequential", "layer_seed", "parse_parts"]

#: Timing keys a phase or layer may override.
TIMING_KEYS = ("t_ref", "tp_max", "t_activate", "expiry")
COMPOSITIONS = ("sequential", "interleaved")


def layer_seed(seed: int | np.random.SeedSequence, layer: int) -> np.random.SeedSequence:
    """The seed of layer ``layer`` of an interleaved run with ``seed``.

    ``SeedSequence(entropy, spawn_key=(*spawn_key, layer))``: independent of the other
    layers and of the run's own streams, and the same whatever the other layers are.
    """
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, int(layer)))


@dataclasses.dataclass(frozen=True)
class Part:
    """One phase of a sequential or one layer of an interleaved composition.

    Attributes
    ----------
    proto
        The primitive (unbound, options validated).
    timing
        Timing parameters overriding the run's (keys of :data:`TIMING_KEYS`).
    duration
        Steps the phase runs (``None`` for layers).
    label
        Prefix of a layer's metric names.
    """

    proto: Primitive
    timing: dict[str, Any]
    duration: float | None
    label: str

    def params(self, base: Params) -> Params:
        """The run's parameters with this part's overrides."""
        return dataclasses.replace(base, **self.timing)


def parse_parts(option: str, value: Any, *, timed: bool) -> list[Part]:
    """Validate the ``phases`` (``timed``) or ``layers`` option into :class:`Part` objects.

    Raises
    ------
    ConfigError
        Naming ``primitive.<option>[i]`` and the offending key.
    """
    if not isinstance(value, list | tuple) or not value:
        raise ConfigError(
            f"primitive.{option} must be a non-empty list of tables, got {value!r}",
            key=f"params.{option}",
        )
    parts: list[Part] = []
    seen: dict[str, int] = {}
    for i, spec in enumerate(value):
        where = f"primitive.{option}[{i}]"
        if not isinstance(spec, Mapping):
            raise ConfigError(f"{where} must be a table, got {spec!r}", key=f"params.{option}")
        spec = dict(spec)
        name = spec.pop("primitive", None)
        if not isinstance(name, str):
            raise ConfigError(
                f"{where}.primitive must name a primitive, got {name!r}", key=f"params.{option}"
            )
        if name in COMPOSITIONS and (timed or name == "interleaved"):
            raise ConfigError(
                f"{where}.primitive: {name!r} cannot be nested here", key=f"params.{option}"
            )
        duration = spec.pop("duration", None)
        if timed:
            if (
                isinstance(duration, bool)
                or not isinstance(duration, int | float)
                or not (duration > 0 and math.isfinite(duration))
            ):
                raise ConfigError(
                    f"{where}.duration must be a number of steps > 0, got {duration!r}",
                    key=f"params.{option}",
                )
        elif duration is not None:
            raise ConfigError(
                f"{where}.duration: layers run for the whole run; remove it", key=f"params.{option}"
            )
        label = spec.pop("label", None)
        if timed and label is not None:
            raise ConfigError(f"{where}.label is for layers only", key=f"params.{option}")
        timing = {k: spec.pop(k) for k in TIMING_KEYS if k in spec}
        try:
            Params(**timing)  # checks each given value
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}", key=f"params.{option}") from None
        try:
            proto = registry.get(name, **spec)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}", key=f"params.{option}") from None
        if label is None:
            seen[name] = seen.get(name, 0) + 1
            label = name if seen[name] == 1 else f"{name}_{seen[name]}"
        elif not isinstance(label, str) or not label.isidentifier():
            raise ConfigError(
                f"{where}.label must be a snake_case name, got {label!r}", key=f"params.{option}"
            )
        parts.append(Part(proto, timing, duration, label))
    if not timed:
        labels = [p.label for p in parts]
        if len(set(labels)) != len(labels):
            raise ConfigError(
                f"primitive.{option}: layer labels must differ, got {labels}",
                key=f"params.{option}",
            )
    return parts


def _geometry(sim: SwarmAPI) -> dict[str, float]:
    ch = sim.channel
    idx = [a.index for a in sim.agents if a.alive]
    xs, ys = ch.positions()
    x = np.array([xs[i] for i in idx], dtype=float)
    y = np.array([ys[i] for i in idx], dtype=float)
    cx, cy = centroid(x, y)
    r = float(sim.graph.graph.get("range", 1.0))
    k = int(disc_components(x, y, r).max() + 1) if len(x) else 0
    return {
        "r_rms": r_rms(x, y),
        "centroid_x": cx,
        "centroid_y": cy,
        "area": hull_area(x, y),
        "components": float(k),
    }


class Sequential(Primitive):
    """Phases of primitives with fixed durations, looped (figure 16a, figure 17).

    Options
    -------
    phases
        List of phase tables (see the module docstring).
    loop
        Start again with the first phase after the last (default true).
    """

    name = "sequential"
    options: ClassVar[dict[str, Any]] = {"phases": None, "loop": True}
    about = "Paper 6: phases of primitives with fixed durations, one after another, looped."
    option_specs = SEQUENTIAL_OPTIONS
    metric_specs = SEQUENTIAL_METRICS

    def validate(self) -> None:
        """Parse the phases (each with a duration) and take direction sensing and mobility from
        them.
        """
        self.parts = parse_parts("phases", self.opts["phases"], timed=True)
        if not isinstance(self.opts["loop"], bool):
            raise ConfigError(
                f"primitive.loop must be true or false, got {self.opts['loop']!r}",
                key="params.loop",
            )
        self.needs_direction = any(p.proto.needs_direction for p in self.parts)
        self.mobile = any(p.proto.mobile for p in self.parts)

    def declared_metrics(self) -> tuple[Metric, ...]:
        """Its own metrics and the series of its phases."""
        return sequential_metrics(self.parts)

    def check_params(self, params: Params) -> None:
        """Check every phase's parameters (the run's with the phase's overrides)."""
        for part in self.parts:
            part.proto.check_params(part.params(params))

    def begin(self, sim: SwarmAPI) -> None:
        """Start the first phase."""
        self.sim = simpy_simulation(sim, "a sequential composition")
        self.base = sim.params
        self.k = -1
        self.started = 0
        self._enter(0, None)

    def _enter(self, k: int, old: Primitive | None) -> None:
        """Make phase ``k`` the running one (after ``old``) and schedule the next switch."""
        sim = self.sim
        if old is not None and hasattr(old, "end"):
            old.end(sim)
        part = self.parts[k]
        self.k = k
        self.started += 1
        sim.set_params(part.params(self.base))
        ch = sim.channel
        if isinstance(ch, MobileChannel):
            ch.set_range(ch.base_range)
        self.current: Primitive = part.proto.bind(sim)
        for agent in sim.agents:  # empty at the start: the Simulation runs setup then
            if agent.alive:
                agent.deactivate_timer()
                self.current.setup(agent)
        nxt = k + 1
        if nxt == len(self.parts):
            if not self.opts["loop"]:
                return
            nxt = 0
        if part.duration is None:  # parse_parts gives every phase one (timed=True)
            raise ConfigError("primitive.phases: a phase has no duration", key="params.phases")
        # The switch runs before everything else at its instant.
        sim.call_at(sim.now + part.duration, lambda: self._enter(nxt, self.current), Phase.BEFORE)

    # -- code blocks: the running phase's ------------------------------------------------
    def setup(self, agent: Agent) -> None:
        """The running phase's setup."""
        self.current.setup(agent)

    def initiate(self, agent: Agent) -> None:
        """The running phase's initiate."""
        self.current.initiate(agent)

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """The running phase's relay."""
        self.current.relay(agent, pings)

    def leave(self, agent: Agent) -> None:
        """``agent`` fails: the running phase adjusts its counters (if it has the hook)."""
        hook = getattr(self.current, "leave", None)
        if hook is not None:
            hook(agent)

    # -- measurement ---------------------------------------------------------------------
    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """Phase index, the swarm's geometry (on graphs with positions) and the running phase's
        sample.
        """
        out: dict[str, float] = {"phase": float(self.k)}
        if sim.channel.x is not None:
            out.update(_geometry(sim))
        out.update(self.current.sample(sim))
        return out

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """Phases started, cycles completed, the final phase and the geometry summary."""
        out: dict[str, Any] = {
            "phases_started": self.started,
            "cycles_completed": (self.started - 1) // len(self.parts),
            "phase_final": self.current.name,
        }
        out.update(geometry_summary(metrics, None, shape=True))
        return out

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """The running phase's agent table."""
        return self.current.agent_table(sim)


class Interleaved(Primitive):
    """Independent 1-bit layers, one per primitive, running at once (figure 16b).

    Options
    -------
    layers
        List of layer tables (see the module docstring).
    """

    name = "interleaved"
    options: ClassVar[dict[str, Any]] = {"layers": None}
    about = "Paper 6: primitives at once, each on its own independent 1-bit layer."
    option_specs = INTERLEAVED_OPTIONS
    metric_specs = INTERLEAVED_METRICS

    def validate(self) -> None:
        """Parse the layers and take direction sensing and mobility from them."""
        self.parts = parse_parts("layers", self.opts["layers"], timed=False)
        self.needs_direction = any(p.proto.needs_direction for p in self.parts)
        self.mobile = any(p.proto.mobile for p in self.parts)

    def declared_metrics(self) -> tuple[Metric, ...]:
        """Its own metrics and its layers', prefixed with their labels."""
        return interleaved_metrics(self.parts)

    def check_params(self, params: Params) -> None:
        """Check every layer's parameters (the run's with the layer's overrides)."""
        for part in self.parts:
            part.proto.check_params(part.params(params))

    def begin(self, sim: SwarmAPI) -> None:
        """Build one simulation per layer on the shared SimPy environment (and shared positions when
        mobile).
        """
        sim = simpy_simulation(sim, "an interleaved composition")
        self.sim = sim
        self.layers: list[Simulation] = []
        for i, part in enumerate(self.parts):
            proto = copy.copy(part.proto)
            if self.mobile:
                proto.mobile = True  # every layer follows the moving positions
            layer = Simulation(
                sim.graph,
                proto,
                params=part.params(sim.params),
                channel=sim.channel_spec,
                seed=layer_seed(sim.seed, i),
                trace=sim.recorder is not None,
                sample_every=sim.sample_every,
                env=sim.env,
            )
            lch, ch = layer.channel, sim.channel
            if self.mobile and isinstance(lch, MobileChannel) and isinstance(ch, MobileChannel):
                lch.share_space(ch)
            if sim.recorder is not None and layer.recorder is not None:
                sim.recorder.adopt(layer.recorder)  # the run's trace holds the layers' rows
            self.layers.append(layer)
        self._keys: list[set[str]] = [set() for _ in self.parts]

    def setup(self, agent: Agent) -> None:
        """The run's own agents stay silent: only the layers signal."""
        # The run's own agents stand for the physical agents; only the layers signal.
        agent.deactivate_timer()

    def layer_trace(self, i: int) -> pd.DataFrame:
        """The trace of layer ``i`` (needs the run's trace on)."""
        rec = self.layers[i].recorder
        if rec is None:
            raise RuntimeError("layer_trace() needs a trace: run with trace=True")
        return rec.to_frame(getattr(self.sim, "horizon", math.inf))

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """The layers' samples under their labels, plus the geometry when agents move."""
        out: dict[str, float] = {}
        if self.mobile:
            out.update(_geometry(sim))
        for part, layer, keys in zip(self.parts, self.layers, self._keys, strict=True):
            for key, value in layer.primitive.sample(layer).items():
                keys.add(key)
                out[f"{part.label}_{key}"] = value
        return out

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """The layers' summaries under their labels, plus the geometry summary when agents move."""
        out: dict[str, Any] = {}
        if self.mobile:
            out.update(geometry_summary(metrics, None, shape=True))
        for part, layer, keys in zip(self.parts, self.layers, self._keys, strict=True):
            pre = f"{part.label}_"
            names = {pre + key: key for key in keys}
            own = metrics[metrics["metric"].isin(names)].copy()
            own["metric"] = own["metric"].map(names)
            for key, value in layer.primitive.summarize(layer, own).items():
                out[pre + key] = value
            for key, value in layer.primitive.counters(layer).items():
                out[pre + key] = value
        return out

    def counters(self, sim) -> dict[str, int]:
        """The layers' event counts added up (the run's own agents never signal)."""
        total: dict[str, int] = {}
        for layer in self.layers:
            for key, value in layer.primitive.counters(layer).items():
                total[key] = total.get(key, 0) + value
        return total

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """The layers' agent tables, columns prefixed with the layer labels."""
        out: dict[str, list] = {}
        for part, layer in zip(self.parts, self.layers, strict=True):
            for key, col in layer.primitive.agent_table(layer).items():
                out[f"{part.label}_{key}"] = col
        return out
