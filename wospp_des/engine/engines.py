"""The engine choice: which engine's class builds a simulation (DESIGN section 8).

Two engines run one model: the SimPy engine (:class:`~wospp_des.engine.simulation.
Simulation`, the reference) and the array engine
(:class:`~wospp_des.engine.vector.VectorSimulation`). ``Simulation(..., engine=name)``
(or :func:`~wospp_des.engine.simulation.make_simulation`) builds the simulation with the
class :func:`engine_class` names: the SimPy engine's class is built by its metaclass,
:class:`EngineChoice`, only for ``"simpy"``, and each engine's class builds only itself.
"""

from __future__ import annotations

from typing import Any

from wospp_des.errors import ConfigError

__all__ = [
    "AUTO_MIN_AGENTS",
    "CONFIG_DEFAULT_ENGINE",
    "ENGINES",
    "EngineChoice",
    "choose_engine",
    "engine_class",
]

#: Engines a simulation can run on: the SimPy reference, the array engine of
#: :mod:`wospp_des.engine.vector`, and ``"auto"``, which picks one per run
#: (:func:`choose_engine`).
ENGINES = ("simpy", "vector", "auto")

#: The engine of a config that names none (``experiment.engine``; ``wospp run
#: --engine``): ``"auto"``, which never changes a result, only the time it takes.
#: ``Simulation(...)`` from Python keeps the SimPy reference as its default.
CONFIG_DEFAULT_ENGINE = "auto"

#: Under ``"auto"``, the vector engine runs swarms of at least this many agents: with
#: the primitive's vector form, and with its code blocks run agent by agent. Measured
#: (size estimation, mean degree 10, 5 tp_max of 100, set-up included): the vector
#: form 0.09 s against the SimPy engine's 0.5 s at N = 1,000 (about even at N = 30-100);
#: agent by agent 1.0 s against 0.5 s at N = 1,000 and 3.9 s against 9.1 s at N = 10,000.
AUTO_MIN_AGENTS = {"vector form": 200, "agent by agent": 3000}


def choose_engine(graph: Any, primitive: Any, params: Any, channel: Any) -> str:
    """The engine ``"auto"`` runs a simulation on: ``"vector"`` or ``"simpy"``.

    The vector engine where it models the inputs (the same checks that refuse them under
    ``"vector"``) and the swarm has at least :data:`AUTO_MIN_AGENTS` agents, else the
    SimPy engine; both give the same results, so the choice never changes one.
    """
    from wospp_des.engine.channel_spec import ChannelSpec
    from wospp_des.engine.params import Params
    from wospp_des.engine.result import primitive_instance
    from wospp_des.engine.vector.support import (
        check_graph_supported,
        check_supported,
        runs_per_agent,
    )

    proto = primitive_instance(primitive, {}) if isinstance(primitive, type) else primitive
    try:
        check_supported(
            proto,
            params if params is not None else Params(),
            channel if channel is not None else ChannelSpec(),
        )
        check_graph_supported(graph)
    except ConfigError:
        return "simpy"
    form = "agent by agent" if runs_per_agent(proto) else "vector form"
    return "vector" if graph.number_of_nodes() >= AUTO_MIN_AGENTS[form] else "simpy"


def engine_class(engine: str) -> type | None:
    """The class of the engine named ``engine``; ``None`` for the SimPy engine.

    The vector engine is imported only when it is asked for (it loads the compiled
    loops).

    Raises
    ------
    ConfigError
        ``engine`` is not one of :data:`ENGINES` (key ``experiment.engine``).
    """
    if engine in ("simpy", "auto"):  # "auto": chosen per simulation (EngineChoice)
        return None
    if engine == "vector":
        from wospp_des.engine.vector.simulation import VectorSimulation

        return VectorSimulation
    raise ConfigError(
        f"experiment.engine must be one of {', '.join(ENGINES)}, got {engine!r}",
        key="experiment.engine",
    )


class EngineChoice(type):
    """Metaclass of the SimPy engine's class: calling the class that declares
    ``chooses_engine = True`` with another ``engine`` builds that engine's class.

    A subclass (which does not declare it) builds itself whatever ``engine`` says.
    """

    def __call__(cls, *args: Any, engine: str = "simpy", **kwargs: Any) -> Any:
        """Build the simulation with the class of the engine ``engine`` names."""
        if engine == "auto" and vars(cls).get("chooses_engine", False):
            graph, primitive = args[0], args[1] if len(args) > 1 else kwargs["primitive"]
            if "options" in kwargs and isinstance(primitive, type):
                primitive = primitive(**(kwargs["options"] or {}))
                kwargs = {k: v for k, v in kwargs.items() if k != "options"}
                args = (graph, primitive, *args[2:])
            shared_clock = kwargs.get("env") is not None  # an interleaved composition's layer
            engine = (
                "simpy"
                if shared_clock
                else choose_engine(graph, primitive, kwargs.get("params"), kwargs.get("channel"))
            )
        other = engine_class(engine) if vars(cls).get("chooses_engine", False) else None
        if other is None:
            return super().__call__(*args, **kwargs)
        return other(*args, **kwargs)
