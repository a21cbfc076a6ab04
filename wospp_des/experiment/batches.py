"""Which runs of a sweep go together: groups of vector-engine runs done as one task.

The vector engine can run many small runs as one array simulation
(:func:`wospp_des.engine.vector.batch.run_batch`) when they differ only in their
topology and seed. :func:`group_runs` decides which runs of a sweep are handed to it
together; an executor then does each group as one task
(:func:`wospp_des.experiment.one_run.run_group`), whose outputs are, run for run, those
of the runs done alone. Grouping is a matter of speed only: whether the engine accepts
a group is its own decision (``batch_problem``), and a group it refuses is done one run
at a time.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from typing import Any

from wospp_des.engine.engines import CONFIG_DEFAULT_ENGINE
from wospp_des.engine.result import parse_horizon
from wospp_des.errors import ConfigError
from wospp_des.experiment.build import primitive_class
from wospp_des.experiment.spec import RunSpec
from wospp_des.experiment.sweep import PHYSICAL_SECTIONS

__all__ = ["MAX_AGENTS", "MAX_RUNS", "MIN_SPLIT", "group_runs", "runs_alone"]

#: Most runs in one group.
MAX_RUNS = 400
#: Most agents in one group (a run whose topology does not say its size counts as this many).
MAX_AGENTS = 25_000
#: Smallest group a split for idle workers makes (a group is split only into halves of
#: at least this many runs).
MIN_SPLIT = 10


def runs_alone(specs: Sequence[RunSpec]) -> list[tuple[RunSpec, ...]]:
    """Every run a group of one (batching off)."""
    return [(spec,) for spec in specs]


def _frozen(value: Any) -> Hashable:
    """A hashable, type-exact image of a config value (``1``, ``1.0`` and ``True`` differ)."""
    if isinstance(value, dict):
        return ("dict", tuple(sorted((str(k), _frozen(v)) for k, v in value.items())))
    if isinstance(value, (list, tuple)):
        return (type(value).__name__, tuple(_frozen(v) for v in value))
    return (type(value).__name__, repr(value))


def _batch_key(spec: RunSpec) -> Hashable | None:
    """What runs that may go together share, or ``None`` for a run that goes alone.

    A vector-engine run (or an ``"auto"`` one: a group of them is batched on the vector
    engine) without a trace and without faults; the key is its resolved
    config without the ``topology`` section, and its ``base_dir``.
    """
    config = spec.config
    if config.get("experiment", {}).get("engine", CONFIG_DEFAULT_ENGINE) not in ("vector", "auto"):
        return None
    if config.get("output", {}).get("traces", False) or config.get("faults"):
        return None
    if any(config.get(s) for s in PHYSICAL_SECTIONS):  # counted per run
        return None
    cls = _primitive(config.get("primitive", {}).get("name"))
    if cls is None or not vars(cls).get("vector_batch", False):
        return None  # the engine would refuse the group: not worth building it
    rest = {k: v for k, v in config.items() if k != "topology"}
    # every run of a batch ends at its own horizon; tp_max may vary where the primitive says
    rest["experiment"] = {k: v for k, v in rest.get("experiment", {}).items() if k != "horizon"}
    if vars(cls).get("vector_batch_tp_max", False):
        rest["params"] = {k: v for k, v in rest.get("params", {}).items() if k != "tp_max"}
    return (spec.base_dir, _frozen(rest))


def _primitive(name: Any) -> type | None:
    """The primitive class ``name`` resolves to, or None (its runs fail when built)."""
    try:
        return primitive_class(name)
    except Exception:
        return None


def _steps(spec: RunSpec) -> float:
    """The run's horizon in steps (1 if its config does not say it validly)."""
    config = spec.config
    try:
        return float(parse_horizon(config["experiment"]["horizon"], config["params"]["tp_max"]))
    except (KeyError, TypeError, ValueError, ConfigError):
        return 1.0


def _agents(spec: RunSpec) -> int:
    """The run's swarm size from its topology section (``n``, ``rows * cols``,
    ``n1 + n2``), or :data:`MAX_AGENTS` if the section does not say it (a file, a
    dataset): such a run fills a group by itself rather than risk an unbounded one."""
    topo = spec.config.get("topology") or {}

    def count(key: str) -> int | None:
        v = topo.get(key)
        return v if isinstance(v, int) and not isinstance(v, bool) else None

    n, rows, cols, n1, n2 = (count(k) for k in ("n", "rows", "cols", "n1", "n2"))
    if n is not None:
        return n
    if rows is not None and cols is not None:
        return rows * cols
    if n1 is not None and n2 is not None:
        return n1 + n2
    return MAX_AGENTS


def group_runs(specs: Sequence[RunSpec], workers: int) -> list[tuple[RunSpec, ...]]:
    """The runs of ``specs`` in groups, each to be done as one task.

    Runs go in one group when their engine is ``"vector"`` (or ``"auto"``), their primitive declares
    ``vector_batch``, their trace is off, they
    have no ``faults`` and their resolved configs are identical but for the
    ``topology`` section, the seed, ``experiment.horizon`` (each run of a batch ends at
    its own) and, if the primitive declares ``vector_batch_tp_max``, ``params.tp_max``,
    with the same ``base_dir``. Every other run is a group of one. The runs that may go
    together are taken longest horizon first (a batch lasts as long as its longest run,
    so runs of one horizon belong together) and cut into groups of at most
    :data:`MAX_RUNS` runs and :data:`MAX_AGENTS` agents (as the topology section says
    them: ``n``, ``rows * cols``, ``n1 + n2``; a run of a file or dataset goes alone). Groups come in the order of their kinds' first runs.

    With several workers and fewer than ``2 * workers`` groups, some workers would idle
    while others do long groups. The largest group (by runs; the first of equals) is
    then cut in two halves by run order, in its place, and so on until there are
    ``2 * workers`` groups or no group has ``2 * MIN_SPLIT`` runs: a split never makes a
    group of fewer than :data:`MIN_SPLIT` runs, below which a group no longer amortises
    the engine's fixed cost per instant and idle workers are the cheaper loss. With
    several workers the groups are then ordered longest first (horizon times agents),
    so that the last group to finish is a short one. One worker is never idle, so with
    one worker nothing is split or reordered. The order of the groups changes nothing
    in the stored tables (one part per run, read in run id order).

    Parameters
    ----------
    specs
        The runs to do, in sweep order.
    workers
        The workers that will do the groups (at least 1).

    Returns
    -------
    list of tuple of RunSpec
        The groups; every run of ``specs`` is in exactly one.
    """
    kinds: dict[Hashable, list[RunSpec]] = {}
    for spec in specs:
        key = _batch_key(spec)
        kinds.setdefault(object() if key is None else key, []).append(spec)
    groups: list[list[RunSpec]] = []
    for runs in kinds.values():
        # runs of one horizon together: a batch lasts as long as its longest run
        runs = sorted(runs, key=_steps, reverse=True)
        agents = 0
        for j, spec in enumerate(runs):
            n = _agents(spec)
            if j and len(groups[-1]) < MAX_RUNS and agents + n <= MAX_AGENTS:
                groups[-1].append(spec)
                agents += n
            else:
                groups.append([spec])
                agents = n
    while workers > 1 and len(groups) < 2 * workers:
        largest = max(range(len(groups)), key=lambda i: len(groups[i]), default=None)
        if largest is None or len(groups[largest]) < 2 * MIN_SPLIT:
            break
        group = groups[largest]
        half = len(group) // 2
        groups[largest : largest + 1] = [group[:half], group[half:]]
    if workers > 1:
        # longest first, so that no worker is left with a long group at the end
        groups.sort(key=_work, reverse=True)
    return [tuple(g) for g in groups]


def _work(group: Sequence[RunSpec]) -> float:
    """A rough measure of a group's work: its horizon in steps times (1 + its agents)."""
    return max(_steps(spec) for spec in group) * (1 + sum(_agents(spec) for spec in group))
