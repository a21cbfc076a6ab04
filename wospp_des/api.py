"""The shortest ways in.

:func:`simulate`: a random-disc swarm (or any graph or topology spec), a primitive, a
seed, a horizon -> a :class:`~wospp_des.engine.simulation.Result`. :func:`Simulation`:
the engine's simulation with the primitive given by name as well, as a config names it.
:func:`run_config`: an experiment config (a TOML file or a dict shaped like one) -> its
results directory, loaded as :class:`~wospp_des.analysis.load.Results`, as ``wospp
run`` would make it. Names are looked up by the experiment layer's resolver
(:func:`wospp_des.experiment.build.primitive_class`), the one ``wospp run`` uses.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import networkx as nx

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.engine.primitive import Primitive
from wospp_des.engine.result import ReentryWarning
from wospp_des.engine.rng import topology_rng
from wospp_des.engine.simulation import Result
from wospp_des.engine.simulation import Simulation as EngineSimulation
from wospp_des.experiment.build import primitive_class
from wospp_des.topology import build_topology
from wospp_des.topology.generators import random_disc

if TYPE_CHECKING:
    from wospp_des.analysis.load import Results

__all__ = ["Simulation", "run_config", "simulate", "topology_rng"]


def _resolved(primitive: str | Primitive | type[Primitive]) -> Primitive | type[Primitive]:
    """A primitive class for a name (registered or ``"module:Class"``), else as given."""
    return primitive_class(primitive) if isinstance(primitive, str) else primitive


def Simulation(
    graph: nx.Graph,
    primitive: str | Primitive | type[Primitive],
    **kwargs: Any,
) -> EngineSimulation:
    """The engine's :class:`~wospp_des.engine.simulation.Simulation`, the primitive by name too.

    ``wospp_des.Simulation(graph, "leader_election", params=..., options={...})`` is
    ``wospp_des.engine.simulation.Simulation(graph, LeaderElection, ...)``: a name is
    looked up as a config's ``primitive.name`` is (a registered name, or
    ``"package.module:ClassName"``, imported); a class or an instance is passed on.
    Every other argument is the engine class's (``params``, ``channel``, ``seed``,
    ``trace``, ``options``, ``engine``, ...); what comes back is its object (with
    ``engine="vector"`` a :class:`~wospp_des.engine.vector.VectorSimulation`).

    Raises
    ------
    ConfigError
        An unknown name (with a suggestion), or any invalid argument.

    Examples
    --------
    >>> from wospp_des import Params
    >>> from wospp_des.topology import ring
    >>> sim = Simulation(ring(8), "leader_election", params=Params(t_ref=8, tp_max=20))
    >>> sim.run(200).summary["leader_found"]
    True
    """
    return EngineSimulation(graph, _resolved(primitive), **kwargs)


def simulate(
    primitive: str | Primitive | type[Primitive],
    *,
    graph: nx.Graph | None = None,
    topology: Mapping[str, Any] | None = None,
    n: int = 50,
    radius: float = 3.34,
    t_ref: float = 5,
    tp_max: int = 1000,
    t_activate: float = 1,
    expiry: str = "defer",
    p_loss: float = 0.0,
    delay: Any = 0,
    loss_model: str = "bernoulli",
    gilbert_elliott: Any = None,
    seed: int = 0,
    horizon: float | str = "20 tp_max",
    trace: bool = False,
    sample_every: float | None = None,
    engine: str = "simpy",
    **options: Any,
) -> Result:
    """Run one primitive once and return its :class:`~wospp_des.engine.simulation.Result`.

    Without ``graph`` or ``topology``, the swarm is the paper's: ``n`` agents uniform in
    a disc of radius ``radius`` (perception range 1), resampled until connected, placed
    with a generator derived from ``seed``. Extra keyword arguments are the primitive's
    options. A run in which a wave re-entered warns (:class:`ReentryWarning`).

    Parameters
    ----------
    primitive
        A registered name (``"leader_election"``), ``"package.module:ClassName"``, a
        :class:`Primitive` class or an instance.
    graph
        Any networkx graph (edge ``p_loss`` and ``delay`` override the channel per link).
    topology
        Instead of ``graph``: a config's ``[topology]`` table, built with
        ``topology_rng(seed)`` as ``wospp run`` builds it, e.g. ``{"kind": "intel_lab"}``
        or ``{"kind": "positions_csv", "path": "nodes.csv", "r": 9, "link_model":
        "log_normal", "d50": 8}`` (link models: ``docs/links.md``).
    p_loss, delay, loss_model, gilbert_elliott
        The channel, as a config's ``[channel]``: independent loss, link delay (a number
        or a distribution table), and bursty loss (``loss_model = "gilbert_elliott"``
        with the chain's ``{"p_good_bad", "p_bad_good", "loss_good", "loss_bad"}``).
    engine
        ``"simpy"`` or ``"vector"`` (:class:`~wospp_des.engine.simulation.Simulation`).

    Examples
    --------
    >>> res = simulate("leader_election", n=30, radius=2.0, t_ref=10, tp_max=100,
    ...                seed=3, horizon="10 tp_max")
    >>> res.summary["candidates_final"]
    1
    """
    if graph is not None and topology is not None:
        raise TypeError("simulate() takes a graph or a topology spec, not both")
    if topology is not None:
        graph = build_topology(topology, rng=topology_rng(seed))
    elif graph is None:
        graph = random_disc(n, radius, rng=topology_rng(seed))
    channel = ChannelSpec(
        p_loss=p_loss, delay=delay, loss_model=loss_model, gilbert_elliott=gilbert_elliott
    )
    return EngineSimulation(
        graph,
        _resolved(primitive),
        params=Params(t_ref=t_ref, tp_max=tp_max, t_activate=t_activate, expiry=expiry),
        channel=channel,
        seed=seed,
        trace=trace,
        sample_every=sample_every,
        options=options,
        engine=engine,
    ).run(horizon)


def run_config(
    config: str | Path | Mapping[str, Any],
    out: str | Path | None = None,
    *,
    workers: int = 1,
    overrides: Mapping[str, Any] | None = None,
    engine: str | None = None,
    force: bool = False,
    retry_failed: bool = False,
    allow_import: bool = False,
    progress: bool = False,
) -> Results:
    """Run an experiment config into a results directory and load it, as ``wospp run`` does.

    Parameters
    ----------
    config
        A TOML file (``experiments/README.md``), or a dict in the same shape
        (``{"experiment": {...}, "primitive": {...}, "params": {...}, ...}``), which is
        validated exactly as the file would be (errors name the key).
    out
        The results directory; default ``results/<experiment name>`` under the working
        directory. Runs already there are not redone (a rerun resumes).
    workers
        Runs at a time; 1 (the default) runs them in this process, more start worker
        processes (spawned: a script calling this needs ``if __name__ == "__main__":``).
    overrides
        Dotted keys set before validation, e.g. ``{"experiment.seeds": 2,
        "channel.p_loss": 0.1, "sweep.topology.n": [10, 20]}`` (``None`` removes a key;
        see :func:`wospp_des.experiment.config_dict.apply_overrides`).
    engine, force, retry_failed, allow_import
        As ``wospp run --engine``, ``--force``, ``--retry-failed``, ``--allow-import``.
    progress
        Show a progress bar on standard error.

    Returns
    -------
    Results
        The whole directory (:func:`wospp_des.analysis.load_results`): ``runs`` (one row
        per run, failed ones included, status in ``status``), ``metrics``, ``traces``.
        When a wave re-entered in some run, a :class:`ReentryWarning` says in how many.

    Raises
    ------
    ConfigError
        An invalid config or override, or ``out`` holds another config's results.

    Examples
    --------
    >>> res = run_config(
    ...     {"experiment": {"name": "demo", "seeds": 2, "horizon": 200},
    ...      "primitive": {"name": "synchronization"},
    ...      "params": {"t_ref": 5, "tp_max": 50},
    ...      "topology": {"kind": "random_disc", "n": 10, "radius": 1.5}},
    ...     out=getfixture("tmp_path") / "demo")  # doctest: +SKIP
    >>> len(res.runs)  # doctest: +SKIP
    2
    """
    from wospp_des.analysis.load import load_results
    from wospp_des.experiment.config_dict import experiment_from
    from wospp_des.experiment.runner import run_experiment

    experiment = experiment_from(config, overrides, engine=engine, allow_import=allow_import)
    folder = Path(out) if out is not None else Path.cwd() / "results" / experiment.name
    run_experiment(
        experiment,
        folder,
        workers=workers,
        force=force,
        retry_failed=retry_failed,
        progress=progress,
    )
    results = load_results(folder)
    runs = results.runs
    if "reentries" in runs.columns:
        hit = int((runs.loc[runs["status"] == "ok", "reentries"] > 0).sum())
        if hit:
            warnings.warn(
                f"a wave re-entered in {hit} of {int((runs['status'] == 'ok').sum())} run(s) "
                "(agents became active again for a wave they had already relayed, which "
                "breaks most primitives); see the 'reentries' column and docs/waves.md",
                ReentryWarning,
                stacklevel=2,
            )
    return results
