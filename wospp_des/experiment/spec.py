"""The data of a validated experiment config: its sweep points and its runs.

:class:`Experiment` is what :func:`wospp_des.experiment.validate.load_config` returns: the
config's name, text, seeds and expanded sweep :class:`Point` objects, with
:meth:`Experiment.runs` listing one :class:`RunSpec` per point and replicate. These are
plain frozen data (picklable, no behaviour beyond listing runs); building a run's
simulation is :mod:`wospp_des.experiment.build`'s job, when the run runs.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wospp_des.experiment.sweep import run_id, run_seed

__all__ = ["Experiment", "Point", "RunSpec"]


@dataclass(frozen=True)
class Point:
    """One point of a sweep.

    Attributes
    ----------
    values
        Swept values: dotted key -> value (``{}`` without a sweep).
    config
        The resolved sections of the point (base config with the values applied).
    columns
        Every parameter leaf of the point as ``runs`` columns (``primitive``,
        ``params.t_ref``, ``topology.kind``, ``channel.p_loss``, ...), defaults included.
    """

    values: dict[str, Any]
    config: dict[str, dict[str, Any]]
    columns: dict[str, Any]


@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs to do one run (picklable; a pure function of it).

    Attributes
    ----------
    run_id, replicate, seed
        Identity of the run (see :func:`run_id`, :func:`run_seed`).
    config_hash
        Hash of the experiment's sweep-independent config.
    point
        The swept values (dotted key -> value).
    config
        The resolved sections of the point.
    columns
        The parameter columns of the run's ``runs`` row.
    base_dir
        Folder relative topology paths are resolved against.
    """

    run_id: str
    replicate: int
    seed: int
    config_hash: str
    point: dict[str, Any]
    config: dict[str, dict[str, Any]]
    columns: dict[str, Any]
    base_dir: str | None


@dataclass(frozen=True)
class Experiment:
    """A validated experiment config.

    Attributes
    ----------
    name
        ``experiment.name`` (default: the file name without ``.toml``).
    path
        The config file (or ``None`` for a config given as text).
    text
        The config's TOML text (copied to the results directory).
    replicates
        Replicate indices (``seeds = 3`` gives ``(0, 1, 2)``).
    root_seed
        ``experiment.seed``.
    config_hash
        16 hex digits identifying everything but the name, the seeds and the swept values.
    sweep_keys
        The ``runs`` columns the sweep varies (dotted paths, ``primitive``).
    points
        The expanded sweep points, in expansion order.
    """

    name: str
    path: Path | None
    text: str
    replicates: tuple[int, ...]
    root_seed: int
    config_hash: str
    sweep_keys: tuple[str, ...]
    points: tuple[Point, ...]

    @property
    def n_runs(self) -> int:
        """Number of runs: points times replicates."""
        return len(self.points) * len(self.replicates)

    @property
    def base_dir(self) -> Path | None:
        """The config's folder (relative topology paths are resolved against it)."""
        return self.path.parent.resolve() if self.path is not None else None

    def runs(self) -> Iterator[RunSpec]:
        """The runs, point by point, replicate by replicate."""
        base = str(self.base_dir) if self.base_dir is not None else None
        for point in self.points:
            for rep in self.replicates:
                yield RunSpec(
                    run_id=run_id(self.config_hash, point.values, rep),
                    replicate=rep,
                    seed=run_seed(self.root_seed, point.values, rep),
                    config_hash=self.config_hash,
                    point=point.values,
                    config=point.config,
                    columns=point.columns,
                    base_dir=base,
                )

    def manifest(self) -> dict[str, Any]:
        """The ``manifest.json`` content: name, config_hash, version, sweep_keys, n_runs."""
        from wospp_des.version import __version__

        return {
            "name": self.name,
            "config_hash": self.config_hash,
            "version": __version__,
            "sweep_keys": list(self.sweep_keys),
            "n_runs": self.n_runs,
            "n_points": len(self.points),
            "replicates": list(self.replicates),
            "root_seed": self.root_seed,
        }
