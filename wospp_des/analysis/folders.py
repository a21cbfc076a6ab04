"""Finding results directories: named by the paths given, or found inside folders of them.

The scripts of the top-level ``analysis/`` folder read the results of particular
experiments (``fig05_synchronization``, ``resilience``, ...). They find them by the
experiment's *name* (the manifest's, which a config sets and ``wospp run`` keeps
whatever ``--out`` folder it writes to), so any folder works: a results directory given
directly, or a folder holding several (``results/``, as ``wospp run`` lays them out).
"""

from __future__ import annotations

import argparse
import json
import tomllib
from collections.abc import Iterable, Sequence
from pathlib import Path

__all__ = ["experiment_name", "is_results_dir", "pick_results", "results_dirs", "script_arguments"]


def is_results_dir(path: Path) -> bool:
    """True if ``path`` holds a ``runs`` table (file or dataset folder)."""
    return (path / "runs.parquet").exists()


def experiment_name(path: Path) -> str:
    """The experiment name of a results directory: manifest, config copy, or folder name."""
    try:
        name = json.loads((path / "manifest.json").read_text(encoding="utf-8")).get("name")
    except (OSError, ValueError, AttributeError):
        name = None
    if not isinstance(name, str) or not name:
        try:
            config = tomllib.loads((path / "experiment.toml").read_text(encoding="utf-8"))
            name = config.get("experiment", {}).get("name")
        except (OSError, ValueError, AttributeError):
            name = None
    return name if isinstance(name, str) and name else path.name


def results_dirs(paths: Iterable[str | Path], names: Sequence[str] = ()) -> dict[str, Path]:
    """Results directories by experiment name, from directories or folders of them.

    Parameters
    ----------
    paths
        Each a results directory (taken whatever its name) or a folder whose
        sub-folders are results directories (those are taken when their experiment name
        is in ``names``, or all of them without ``names``).
    names
        The experiment names looked for inside folders.

    Returns
    -------
    dict
        Experiment name -> directory. A directory given directly wins over one found in a
        folder; among those found in folders, one whose folder is named after the
        experiment wins. A path that does not exist gives nothing.
    """
    given: dict[str, Path] = {}
    found: dict[str, Path] = {}
    for raw in paths:
        path = Path(raw)
        if is_results_dir(path):
            given.setdefault(experiment_name(path), path)
            continue
        if not path.is_dir():
            continue  # nothing there: the caller says what it did not find
        for child in sorted(p for p in path.iterdir() if p.is_dir() and is_results_dir(p)):
            name = experiment_name(child)
            if names and name not in names:
                continue
            if name not in found or child.name == name:
                found[name] = child
    return {**found, **given}


def pick_results(dirs: dict[str, Path], name: str) -> Path | None:
    """The directory of experiment ``name``, or the only directory there is, or None."""
    if name in dirs:
        return dirs[name]
    if len(dirs) == 1:
        return next(iter(dirs.values()))
    return None


def script_arguments(
    argv: Sequence[str] | None, doc: str | None, results_help: str
) -> tuple[list[Path], Path]:
    """Parse ``RESULTS [RESULTS ...] -o OUT`` for an analysis script and create ``OUT``.

    Parameters
    ----------
    argv
        Arguments (default: ``sys.argv[1:]``).
    doc
        The script's module docstring; its first paragraph is the ``--help`` text.
    results_help
        What the ``RESULTS`` arguments are.

    Returns
    -------
    tuple
        ``(results, out)``: the paths given, and ``out``, created if it was missing.
    """
    parser = argparse.ArgumentParser(description=(doc or "").split("\n\n")[0])
    parser.add_argument("results", metavar="RESULTS", type=Path, nargs="+", help=results_help)
    parser.add_argument(
        "-o", "--out", metavar="OUT", type=Path, required=True, help="output folder"
    )
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    return list(args.results), args.out
