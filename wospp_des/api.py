"""The shortest way in: a random-disc swarm, a primitive, a seed, a horizon -> a Result."""

from __future__ import annotations

from typing import Any

import networkx as nx

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.engine.rng import topology_rng
from wospp_des.engine.simulation import Result, Simulation
from wospp_des.primitives import Primitive, get
from wospp_des.topology.generators import random_disc

__all__ = ["simulate", "topology_rng"]


def simulate(
    primitive: str | Primitive | type[Primitive],
    *,
    graph: nx.Graph | None = None,
    n: int = 50,
    radius: float = 3.34,
    t_ref: float = 5,
    tp_max: int = 1000,
    t_activate: float = 1,
    expiry: str = "defer",
    p_loss: float = 0.0,
    delay: Any = 0,
    seed: int = 0,
    horizon: float | str = "20 tp_max",
    trace: bool = False,
    sample_every: float | None = None,
    **options: Any,
) -> Result:
    """Run one primitive once and return its :class:`~wospp_des.engine.simulation.Result`.

    Without ``graph``, the swarm is the paper's: ``n`` agents uniform in a disc of
    radius ``radius`` (perception range 1), resampled until connected, placed with a
    generator derived from ``seed``. Extra keyword arguments are the primitive's
    options.

    Examples
    --------
    >>> res = simulate("leader_election", n=30, radius=2.0, t_ref=10, tp_max=100,
    ...                seed=3, horizon="10 tp_max")
    >>> res.summary["candidates_final"]
    1
    """
    if graph is None:
        graph = random_disc(n, radius, rng=topology_rng(seed))
    return Simulation(
        graph,
        get(primitive, **options),
        params=Params(t_ref=t_ref, tp_max=tp_max, t_activate=t_activate, expiry=expiry),
        channel=ChannelSpec(p_loss=p_loss, delay=delay),
        seed=seed,
        trace=trace,
        sample_every=sample_every,
    ).run(horizon)
