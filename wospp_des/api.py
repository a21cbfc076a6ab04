"""The shortest ways in.

:func:`simulate`: a random-disc swarm (or any graph), a primitive, a seed, a horizon ->
a :class:`~wospp_des.engine.simulation.Result`. :func:`run_config`: an experiment
config (a TOML file or a dict shaped like one) -> its results directory, loaded as
:class:`~wospp_des.analysis.load.Results`, as ``wospp run`` would make it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import networkx as nx

from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.engine.rng import topology_rng
from wospp_des.engine.simulation import Result, Simulation
from wospp_des.primitives import Primitive, get
from wospp_des.topology.generators import random_disc

if TYPE_CHECKING:
    from wospp_des.analysis.load import Results

__all__ = ["run_config", "simulate", "topology_rng"]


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
    return load_results(folder)
