"""What a run is asked for and what it gives back, shared by both engines.

:func:`parse_horizon` reads a horizon, :func:`primitive_instance` makes the primitive a
run uses, :class:`Result` holds a finished run. The SimPy engine
(:mod:`wospp_des.engine.simulation`) and the vector engine
(:mod:`wospp_des.engine.vector`) both build on this module, so neither imports the other
at module level and both return the same result object.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from wospp_des.engine.primitive import Primitive
from wospp_des.engine.trace import wave_table
from wospp_des.errors import ConfigError

__all__ = [
    "ReentryWarning",
    "Result",
    "parse_horizon",
    "primitive_instance",
    "sampling_interval",
]

_HORIZON = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*(?:\*\s*)?tp_max\s*$")


def parse_horizon(horizon: int | float | str, tp_max: int) -> float:
    """Horizon in steps from a number of steps or a string like ``"20 tp_max"``."""
    if isinstance(horizon, str):
        m = _HORIZON.match(horizon)
        if not m:
            raise ConfigError(
                f"experiment.horizon must be a number of steps or '<k> tp_max', got {horizon!r}",
                key="experiment.horizon",
            )
        return float(m.group(1)) * tp_max
    if isinstance(horizon, bool) or not isinstance(horizon, int | float) or not horizon >= 0:
        raise ConfigError(
            f"experiment.horizon must be a number of steps >= 0, got {horizon!r}",
            key="experiment.horizon",
        )
    if not math.isfinite(horizon):
        raise ConfigError(
            f"experiment.horizon must be finite, got {horizon!r}", key="experiment.horizon"
        )
    return horizon


def sampling_interval(sample_every: float | None, tp_max: int) -> float:
    """The metric sampling interval of a run: ``sample_every``, or ``max(1, tp_max // 10)``.

    Raises
    ------
    ConfigError
        ``sample_every`` is not a number of steps > 0.
    """
    if sample_every is None:
        return max(1, tp_max // 10)
    if isinstance(sample_every, bool) or not (
        isinstance(sample_every, int | float) and sample_every > 0
    ):
        raise ConfigError(
            f"experiment.sample_every must be > 0 steps, got {sample_every!r}",
            key="experiment.sample_every",
        )
    return sample_every


def primitive_instance(
    primitive: Primitive | type[Primitive], options: dict[str, Any]
) -> Primitive:
    """The primitive instance a simulation runs, from a class and options or an instance."""
    if isinstance(primitive, Primitive):
        if options:
            raise ConfigError("options cannot be given with a primitive instance")
        return primitive
    if isinstance(primitive, type) and issubclass(primitive, Primitive):
        return primitive(**options)
    raise TypeError(
        f"Simulation needs a Primitive class or instance, got {primitive!r}; "
        "look a name up with wospp_des.primitives.get(name, **options)"
    )


class ReentryWarning(UserWarning):
    """A wave re-entered during a run: agents became active again for a wave they had
    relayed (``docs/waves.md``), which breaks most primitives' results.

    Issued when a :class:`Result` with ``reentries > 0`` is made, so that a run from
    Python says so as ``wospp run`` does; silence it with
    ``warnings.simplefilter("ignore", ReentryWarning)``.
    """


@dataclass
class Result:
    """What a run gives back.

    Attributes
    ----------
    summary
        One-row summary: the primitive's summary metrics plus run facts (``n_agents``,
        ``n_edges``, ``horizon``, ``seed``, event counts, ``wall_s``).
    metrics
        Long table ``time, metric, value`` sampled every ``sample_every`` steps.
    trace
        The event trace (schema in :mod:`wospp_des.engine.trace`) or ``None`` if off.
    agents
        Final per-agent state: ``agent`` (node id) plus the primitive's columns.
    positions
        Agent positions ``time, agent, x, y`` at every sample time for moving
        primitives (at time 0 only for static ones); ``None`` without positions.
    n_agents
        Swarm size.
    wall_s
        Wall-clock seconds the run took (kept out of ``summary`` so that summaries are
        a pure function of the inputs).
    """

    summary: dict[str, Any]
    metrics: pd.DataFrame
    trace: pd.DataFrame | None
    agents: pd.DataFrame
    positions: pd.DataFrame | None = None
    n_agents: int = field(default=0)
    wall_s: float = field(default=0.0)

    def __post_init__(self) -> None:
        count = self.summary.get("reentries")
        if isinstance(count, int | float) and count > 0:
            warnings.warn(
                f"a wave re-entered {count:g} time(s) in this run ({self.summary.get('waves_reentrant', 0):g} "
                "wave(s)): agents became active again for a wave they had already relayed, "
                "so it may keep circulating, which breaks most primitives; see "
                "summary['reentries'], Result.waves() and docs/waves.md, section 'Re-entry'",
                ReentryWarning,
                stacklevel=5,  # __post_init__, __init__, the engine's finish, run: the caller
            )

    @property
    def series(self) -> pd.DataFrame:
        """The metrics in wide form: one column per metric, indexed by time."""
        return self.metrics.pivot(index="time", columns="metric", values="value")

    def waves(self) -> pd.DataFrame:
        """Per-wave coverage and collisions (needs the trace; see :func:`wave_table`)."""
        if self.trace is None:
            raise RuntimeError("waves() needs a trace: run with trace=True")
        return wave_table(self.trace, self.n_agents)
