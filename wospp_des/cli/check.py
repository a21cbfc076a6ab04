"""``wospp check``: verify a results directory, and repair it with ``--repair``.

A results directory survives a killed sweep by construction, but not a full disk, a
bad copy or a careless hand: this verb reads every part of every table and says what
is wrong (:func:`wospp_des.experiment.store.check_results`); ``--repair`` moves bad
parts to ``DIR/corrupt/`` (never deleting them) and rebuilds the manifest and schema
parts, so that rerunning the sweep redoes exactly the runs that were lost.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["check_command", "register_cli"]


def register_cli(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``check`` verb to a CLI's subparsers.

    Parameters
    ----------
    subparsers
        The object returned by :meth:`argparse.ArgumentParser.add_subparsers`.

    Returns
    -------
    argparse.ArgumentParser
        The ``check`` parser; it sets ``func`` to :func:`check_command`.
    """
    p = subparsers.add_parser(
        "check",
        help="verify a results directory (every part readable, runs and metrics paired)",
        description=(
            "Verify results directory DIR: manifest, schema parts, every part readable "
            "and holding only its run, runs and metrics parts paired. Exit status 0 if "
            "clean, 1 if problems were found, 2 if DIR is not a results directory."
        ),
    )
    p.add_argument("dir", metavar="DIR", type=Path, help="results directory")
    p.add_argument(
        "--repair",
        action="store_true",
        help=(
            "move bad parts to DIR/corrupt/ and rebuild the manifest and schema parts; "
            "rerun the sweep afterwards to redo the runs moved aside"
        ),
    )
    p.set_defaults(func=check_command)
    return p


def check_command(args: argparse.Namespace) -> int:
    """``wospp check``: print the problems of a results directory.

    Returns
    -------
    int
        0 if the directory is clean (after repairing, with ``--repair``), else 1.

    Raises
    ------
    ConfigError
        DIR is not a results directory, or (``--repair``) another process writes to it.
    """
    from wospp_des.experiment.store import check_results, repair_results

    root = Path(args.dir)
    if args.repair:
        problems = repair_results(root, warn=lambda message: print(f"repaired: {message}"))
    else:
        problems = check_results(root)
    for problem in problems:
        hint = "" if problem.fix is None or args.repair else " (--repair fixes it)"
        print(f"{problem.path}: {problem.message}{hint}")
    if problems:
        print(f"{root}: {len(problems)} problem(s)")
        return 1
    print(f"{root}: clean")
    return 0
