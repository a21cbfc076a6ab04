"""The primitive API: two code blocks, per-agent state, and the metrics that show it.

A primitive never copies the agent loop (:mod:`wospp_des.engine.agent`); it supplies

* :meth:`Primitive.setup` -- per-agent state (``agent.mem``) and the initial timer;
* :meth:`Primitive.initiate` -- the Initiate code block (the agent's timer fired);
* :meth:`Primitive.relay` -- the Relay code block (the agent heard ``pings``);
* :meth:`Primitive.sample` -- metrics of the whole swarm at one instant;
* :meth:`Primitive.summarize` -- the run's one-row summary.

Options (primitive-specific parameters) are declared in :attr:`Primitive.options` with
their defaults; unknown options are rejected with a "did you mean" hint. The reference
of a primitive (``wospp primitives NAME``, ``docs/reference/primitives.md``) is made
from :attr:`Primitive.about`, :attr:`Primitive.option_specs` (an :class:`Option` per
key of ``options``: type, meaning, unit) and :attr:`Primitive.metric_specs` (a
:class:`Metric` per series or summary name it reports); the tests check that every
option and every metric is declared.

Example
-------
A primitive whose agents count the pings they relay::

    class CountPings(Primitive):
        name = "count_pings"

        def setup(self, agent):
            agent.mem = 0
            agent.random_timer()

        def initiate(self, agent):
            agent.random_timer()

        def relay(self, agent, pings):
            agent.mem += 1

        def sample(self, sim):
            return {"relayed": sum(a.mem for a in sim.agents)}
"""

from __future__ import annotations

import copy
import difflib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    import pandas as pd

    from wospp_des.engine.agent import Agent
    from wospp_des.engine.blocks import ChannelReadings, EventCounts, SwarmAPI
    from wospp_des.engine.channel import Ping
    from wospp_des.engine.params import Params

__all__ = ["RUN_FACT_METRICS", "Metric", "Option", "Primitive", "did_you_mean"]


def did_you_mean(word: str, choices: Sequence[str]) -> str:
    """A " (did you mean 'x'?)" hint, or an empty string when nothing is close."""
    close = difflib.get_close_matches(str(word), list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


#: Where a metric appears: the ``metrics`` time series, the ``runs`` summary, or both.
METRIC_KINDS = ("series", "summary", "both")


@dataclass(frozen=True)
class Option:
    """The reference of one option of a primitive (its default is in ``options``).

    Attributes
    ----------
    name
        The key (in ``[params]`` of a config, a keyword of the primitive's class).
    type
        The values it takes, in words (``"integer >= 1 or absent"``).
    meaning
        What it does, one or two sentences; say what ``None`` (absent) means.
    unit
        Unit of a number (``steps``, ``r`` for the perception range, ``rad``), or empty.
    """

    name: str
    type: str
    meaning: str
    unit: str = ""


@dataclass(frozen=True)
class Metric:
    """The reference of one metric a primitive reports.

    Attributes
    ----------
    name
        The metric's name: a ``metric`` value of the ``metrics`` table, a summary key
        (a column of ``runs``), or both.
    kind
        ``"series"`` (sampled every ``sample_every``), ``"summary"`` (once per run) or
        ``"both"`` (the same quantity as a series and its final value in the summary).
    meaning
        What it measures.
    unit
        Unit (``steps``, ``rad``, ``deg``, ``r``, ``agents``, ...) or empty (a fraction
        or a flag says so in ``type`` or ``meaning``).
    type
        Type of the summary value: ``"float"``, ``"int"``, ``"bool"``, ``"str"`` or
        ``"node id"`` (series values are always floats).
    nan
        When the value is NaN (missing, for a summary of another type); empty: never.
    when
        The options or conditions under which it is reported; empty: always.
    """

    name: str
    kind: str
    meaning: str
    unit: str = ""
    type: str = "float"
    nan: str = ""
    when: str = ""

    def __post_init__(self) -> None:
        if self.kind not in METRIC_KINDS:
            raise ValueError(f"Metric {self.name!r}: kind must be one of {METRIC_KINDS}")

    @property
    def series(self) -> bool:
        """True if the metric is a time series of the ``metrics`` table."""
        return self.kind in ("series", "both")

    @property
    def summary(self) -> bool:
        """True if the metric is a summary key (a ``runs`` column)."""
        return self.kind in ("summary", "both")


#: The run facts every primitive's summary carries (added by the simulation and by
#: :meth:`Primitive.counters`); the column names of
#: :data:`wospp_des.experiment.columns.RUN_FACTS`.
RUN_FACT_METRICS: tuple[Metric, ...] = (
    Metric("n_agents", "summary", "Agents of the run (nodes of the topology).", "agents", "int"),
    Metric("n_edges", "summary", "Edges (links) of the topology at the start.", "links", "int"),
    Metric("horizon", "summary", "Simulated time the run ended at.", "steps"),
    Metric("initiations", "summary", "Timer expiries that started a wave.", "events", "int"),
    Metric("relays", "summary", "Activations by a heard ping (Relay code block).", "events", "int"),
    Metric("broadcasts", "summary", "Pings broadcast (one per activation).", "events", "int"),
    Metric(
        "pings_sent",
        "summary",
        "Pings put on links (one per out-link per broadcast).",
        "pings",
        "int",
    ),
    Metric("pings_lost", "summary", "Pings lost on their link.", "pings", "int"),
    Metric(
        "reentries",
        "summary",
        "Activations of an agent for a wave it had already relayed or initiated (docs/waves.md).",
        "events",
        "int",
    ),
    Metric("waves_reentrant", "summary", "Distinct waves that re-entered.", "waves", "int"),
)


class Primitive:
    """Base class of all primitives. Subclasses override the code blocks they need.

    Parameters
    ----------
    **options
        Values for the keys of :attr:`options`; others keep their defaults.
    """

    #: Name used in configs (``[primitive] name = ...``).
    name: ClassVar[str] = ""
    #: True if the code blocks use ``ping.bearing`` (needs positions).
    needs_direction: bool = False  # (composites set it per instance, from their parts)
    #: True if agents move (needs a mobile channel).
    mobile: bool = False
    #: True if the code blocks give broadcasts a payload (``agent.payload``); the vector
    #: engine does not model payloads and refuses such a primitive by name.
    carries_payloads: ClassVar[bool] = False
    #: Primitive-specific options and their defaults.
    options: ClassVar[Mapping[str, Any]] = {}
    #: One line saying what the primitive does (``wospp primitives`` lists it).
    about: ClassVar[str] = ""
    #: The reference of every key of :attr:`options` (type, meaning, unit).
    option_specs: ClassVar[tuple[Option, ...]] = ()
    #: The reference of every metric the primitive reports (series and summary keys;
    #: the run facts, :data:`RUN_FACT_METRICS`, come on top).
    metric_specs: ClassVar[tuple[Metric, ...]] = ()

    def __init__(self, **options: Any) -> None:
        for key in options:
            if key not in self.options:
                raise ConfigError(
                    f"primitive {self.name!r} has no option {key!r}"
                    + did_you_mean(key, tuple(self.options))
                    + (f"; its options are {', '.join(self.options)}" if self.options else ""),
                    key=f"params.{key}",
                )
        self.opts: dict[str, Any] = {**self.options, **options}
        self.validate()

    def validate(self) -> None:
        """Check :attr:`opts`; raise :class:`~wospp_des.errors.ConfigError` if invalid."""

    def declared_metrics(self) -> tuple[Metric, ...]:
        """The metrics this instance reports: :attr:`metric_specs`.

        Compositions add the metrics of their parts (which only an instance knows).
        """
        return self.metric_specs

    def check_params(self, params: Params) -> None:
        """Check :attr:`opts` against a run's timing parameters (no simulation needed).

        For options whose valid values depend on ``params`` (a threshold below
        ``tp_max``, ...): raise :class:`~wospp_des.errors.ConfigError` if they clash.
        Config validation calls it for every sweep point before any run is built; a
        primitive that overrides it also calls it from :meth:`begin` with the run's
        parameters. Default: nothing to check.
        """

    def bind(self, sim: SwarmAPI) -> Primitive:
        """A fresh copy of this primitive for one simulation (run-level state lives here)."""
        bound = copy.copy(self)
        bound.opts = dict(self.opts)
        bound.begin(sim)
        return bound

    def begin(self, sim: SwarmAPI) -> None:
        """Initialise run-level state before any agent is set up."""

    # -- code blocks ----------------------------------------------------------------
    def setup(self, agent: Agent) -> None:
        """Per-agent state and initial timer; default: no state, a fresh random timer."""
        agent.random_timer()

    def initiate(self, agent: Agent) -> None:
        """The Initiate code block: the agent's timer fired."""

    def relay(self, agent: Agent, pings: list[Ping]) -> None:
        """The Relay code block: the agent heard ``pings`` (all arriving at this instant)."""

    def leave(self, agent: Agent) -> None:
        """Called when ``agent`` fails (stops taking part); run-level counters adjust here."""

    # -- measurement ------------------------------------------------------------------

    def sample(self, sim: SwarmAPI) -> dict[str, float]:
        """Metrics of the swarm now (called every ``sample_every`` steps)."""
        return {}

    def summarize(self, sim: SwarmAPI, metrics: pd.DataFrame) -> dict[str, Any]:
        """The run's summary metrics (snake_case keys), given the sampled metrics."""
        return {}

    def agent_table(self, sim: SwarmAPI) -> dict[str, list]:
        """Per-agent final state as columns (for ``Result.agents``)."""
        return {}

    def counters(self, sim: SwarmAPI) -> dict[str, int]:
        """The run's event counts for the summary.

        ``initiations``, ``relays``, ``broadcasts``, ``pings_sent`` and ``pings_lost``
        of the run's kernel and channel, and the wave diagnostics ``reentries``
        (activations of an agent for a wave it had already relayed or initiated) and
        ``waves_reentrant`` (distinct waves that did; see
        :class:`~wospp_des.engine.kernel.WaveLedger`); a composition whose layers run
        their own kernels (``interleaved``) adds up its layers instead.
        """
        k: EventCounts = sim.kernel
        ch: ChannelReadings = sim.channel
        return {
            "initiations": k.n_initiations,
            "relays": k.n_relays,
            "broadcasts": k.n_broadcasts,
            "pings_sent": ch.n_sent,
            "pings_lost": ch.n_lost,
            "reentries": k.waves.reentries,
            "waves_reentrant": k.waves.waves_reentrant,
        }
