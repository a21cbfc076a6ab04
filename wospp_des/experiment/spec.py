"""The data of a validated experiment config: its sweep points and its runs.

:class:`Experiment` is what :func:`wospp_des.experiment.validate.load_config` returns: the
config's name, text, seeds and sweep :class:`Points`, the sequence of its
:class:`Point` objects, with :meth:`Experiment.runs` listing one :class:`RunSpec` per
point and replicate. These are frozen data (picklable, no behaviour beyond listing
runs); building a run's simulation is :mod:`wospp_des.experiment.build`'s job, when the
run runs.

A sweep of a million points is allowed, so :class:`Points` holds the sweep rather than
its points: a point is made from its index when it is asked for (the validator has
checked every one of them, one at a time, without keeping them).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, overload

from wospp_des.experiment.checks import columns
from wospp_des.experiment.sweep import (
    point_values,
    resolve,
    run_id,
    run_seed,
    sweep_size,
    sweep_values,
)

__all__ = ["Experiment", "Point", "Points", "RunSpec"]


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


class Points(Sequence[Point]):
    """The points of a validated sweep, in expansion order, each made when asked for.

    An immutable sequence (``len``, indexing, slicing, iteration, equality) that holds
    the base config and the sweep, not the points: point ``i`` is decoded from its index
    (:func:`~wospp_des.experiment.sweep.point_values`) and resolved anew on each access,
    so the memory a sweep takes does not grow with its number of points. Two accesses
    give equal points, equal to the ones the validator checked.

    Parameters
    ----------
    base
        The config's sections without ``[sweep]`` (the validator's base config).
    grid, entries
        The checked sweep (see :func:`~wospp_des.experiment.sweep.sweep_values`).
    import_code
        Whether a ``"module:Class"`` primitive is imported for its option defaults
        (:func:`~wospp_des.experiment.checks.columns`).
    """

    __slots__ = ("_base", "_entries", "_grid", "_import_code", "_len")
    __hash__ = None  # type: ignore[assignment]  # points hold dicts, as a tuple of them would

    def __init__(
        self,
        base: dict[str, dict[str, Any]],
        grid: dict[str, list[Any]],
        entries: list[dict[str, Any]],
        *,
        import_code: bool = True,
    ) -> None:
        self._base = base
        self._grid = grid
        self._entries = entries
        self._import_code = import_code
        self._len = sweep_size(grid, entries)

    def _make(self, values: dict[str, Any]) -> Point:
        config = resolve(self._base, values)
        cols = columns(config, import_code=self._import_code)
        return Point(values=dict(values), config=config, columns=cols)

    def __len__(self) -> int:
        return self._len

    @overload
    def __getitem__(self, index: int) -> Point: ...

    @overload
    def __getitem__(self, index: slice) -> tuple[Point, ...]: ...

    def __getitem__(self, index: int | slice) -> Point | tuple[Point, ...]:
        if isinstance(index, slice):
            return tuple(self[i] for i in range(*index.indices(self._len)))
        i = index.__index__()
        if i < 0:
            i += self._len
        if not 0 <= i < self._len:
            raise IndexError(f"point index {index} out of range for {self._len} point(s)")
        return self._make(point_values(self._grid, self._entries, i)[1])

    def __iter__(self) -> Iterator[Point]:
        for _, values in sweep_values(self._grid, self._entries):
            yield self._make(values)

    def _key(self) -> tuple[Any, ...]:
        return (self._base, self._grid, self._entries, self._import_code)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Points):
            return self._key() == other._key() or (
                len(self) == len(other) and all(a == b for a, b in zip(self, other, strict=True))
            )
        if isinstance(other, tuple):
            return len(self) == len(other) and all(a == b for a, b in zip(self, other, strict=True))
        return NotImplemented

    def __repr__(self) -> str:
        return f"Points({self._len} point(s), sweep keys {list(self._grid)!r})"

    def __reduce__(self) -> tuple[Any, ...]:
        return (_points, (self._base, self._grid, self._entries, self._import_code))


def _points(
    base: dict[str, dict[str, Any]],
    grid: dict[str, list[Any]],
    entries: list[dict[str, Any]],
    import_code: bool,
) -> Points:
    """Unpickle a :class:`Points` (its keyword argument cannot be passed positionally)."""
    return Points(base, grid, entries, import_code=import_code)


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
        The sweep points, in expansion order (a :class:`Points` sequence: each point is
        made when it is asked for).
    """

    name: str
    path: Path | None
    text: str
    replicates: tuple[int, ...]
    root_seed: int
    config_hash: str
    sweep_keys: tuple[str, ...]
    points: Points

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
