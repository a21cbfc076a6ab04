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

__all__ = ["ENGINES", "EngineChoice", "engine_class"]

#: Engines a simulation can run on: the SimPy reference and the array engine of
#: :mod:`wospp_des.engine.vector`.
ENGINES = ("simpy", "vector")


def engine_class(engine: str) -> type | None:
    """The class of the engine named ``engine``; ``None`` for the SimPy engine.

    The vector engine is imported only when it is asked for (it loads the compiled
    loops).

    Raises
    ------
    ConfigError
        ``engine`` is not one of :data:`ENGINES` (key ``experiment.engine``).
    """
    if engine == "simpy":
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
        other = engine_class(engine) if vars(cls).get("chooses_engine", False) else None
        if other is None:
            return super().__call__(*args, **kwargs)
        return other(*args, **kwargs)
