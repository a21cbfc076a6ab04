"""The primitive API: two code blocks, per-agent state, and the metrics that show it.

A primitive never copies the agent loop (:mod:`wospp_des.engine.agent`); it supplies

* :meth:`Primitive.setup` -- per-agent state (``agent.mem``) and the initial timer;
* :meth:`Primitive.initiate` -- the Initiate code block (the agent's timer fired);
* :meth:`Primitive.relay` -- the Relay code block (the agent heard ``pings``);
* :meth:`Primitive.sample` -- metrics of the whole swarm at one instant;
* :meth:`Primitive.summarize` -- the run's one-row summary.

Options (primitive-specific parameters) are declared in :attr:`Primitive.options` with
their defaults; unknown options are rejected with a "did you mean" hint.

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
from typing import TYPE_CHECKING, Any, ClassVar

from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    import pandas as pd

    from wospp_des.engine.agent import Agent
    from wospp_des.engine.channel import Ping
    from wospp_des.engine.params import Params
    from wospp_des.engine.simulation import Simulation

__all__ = ["Primitive", "did_you_mean"]


def did_you_mean(word: str, choices: Sequence[str]) -> str:
    """A " (did you mean 'x'?)" hint, or an empty string when nothing is close."""
    close = difflib.get_close_matches(str(word), list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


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
    #: Primitive-specific options and their defaults.
    options: ClassVar[Mapping[str, Any]] = {}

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

    def check_params(self, params: Params) -> None:
        """Check :attr:`opts` against a run's timing parameters (no simulation needed).

        For options whose valid values depend on ``params`` (a threshold below
        ``tp_max``, ...): raise :class:`~wospp_des.errors.ConfigError` if they clash.
        Config validation calls it for every sweep point before any run is built; a
        primitive that overrides it also calls it from :meth:`begin` with the run's
        parameters. Default: nothing to check.
        """

    def bind(self, sim: Simulation) -> Primitive:
        """A fresh copy of this primitive for one simulation (run-level state lives here)."""
        bound = copy.copy(self)
        bound.opts = dict(self.opts)
        bound.begin(sim)
        return bound

    def begin(self, sim: Simulation) -> None:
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

    def sample(self, sim: Simulation) -> dict[str, float]:
        """Metrics of the swarm now (called every ``sample_every`` steps)."""
        return {}

    def summarize(self, sim: Simulation, metrics: pd.DataFrame) -> dict[str, Any]:
        """The run's summary metrics (snake_case keys), given the sampled metrics."""
        return {}

    def agent_table(self, sim: Simulation) -> dict[str, list]:
        """Per-agent final state as columns (for ``Result.agents``)."""
        return {}

    def counters(self, sim: Simulation) -> dict[str, int]:
        """The run's event counts for the summary.

        ``initiations``, ``relays``, ``broadcasts``, ``pings_sent`` and ``pings_lost``
        of the run's kernel and channel, and the wave diagnostics ``reentries``
        (activations of an agent for a wave it had already relayed or initiated) and
        ``waves_reentrant`` (distinct waves that did; see
        :class:`~wospp_des.engine.kernel.WaveLedger`); a composition whose layers run
        their own kernels (``interleaved``) adds up its layers instead.
        """
        k, ch = sim.kernel, sim.channel
        return {
            "initiations": k.n_initiations,
            "relays": k.n_relays,
            "broadcasts": k.n_broadcasts,
            "pings_sent": ch.n_sent,
            "pings_lost": ch.n_lost,
            "reentries": k.waves.reentries,
            "waves_reentrant": k.waves.waves_reentrant,
        }
