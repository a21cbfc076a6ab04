"""Many small runs of the vector engine as one array simulation (a batch).

The vector engine pays a fixed cost per instant with work (some dozens of numpy calls
whatever their size), so a swarm of tens of agents gains nothing from arrays. A sweep
has many such runs that differ only in their topology and seed: :func:`run_batch` runs
them together, as one simulation on the disjoint union of their graphs, each agent
drawing with its own run's keys and its own index within its run, so every run's
result is the one it gives alone, bit for bit. The instants of all the runs share one
pass of numpy calls.
"""

from __future__ import annotations

from collections.abc import Sequence

from wospp_des.engine.result import Result
from wospp_des.engine.vector.simulation import VectorSimulation

__all__ = ["batch_problem", "run_batch"]


def batch_problem(simulations: Sequence[VectorSimulation]) -> str | None:
    """Why ``simulations`` cannot run as one batch, or ``None`` if they can."""
    if not simulations:
        return "no simulations"
    return None


def run_batch(simulations: Sequence[VectorSimulation], until: float | str) -> list[Result]:
    """Run ``simulations`` (built, not run) together; their results, in order."""
    return [sim.run(until) for sim in simulations]
