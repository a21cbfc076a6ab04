"""``wospp primitives``: the primitive catalogue and each primitive's reference.

``wospp primitives`` lists the primitives (name and one line), ``wospp primitives NAME``
prints the options and metrics of one, and ``--markdown`` prints the reference page
``docs/reference/primitives.md``; all three are made from the primitives' declarations
(:mod:`wospp_des.primitives.reference`).
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["primitives_command", "register_cli"]


def register_cli(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``primitives`` verb to a CLI's subparsers.

    Parameters
    ----------
    subparsers
        The object returned by :meth:`argparse.ArgumentParser.add_subparsers`.

    Returns
    -------
    argparse.ArgumentParser
        The ``primitives`` parser; it sets ``func`` to :func:`primitives_command`.
    """
    p = subparsers.add_parser(
        "primitives",
        help="list the primitives, or print one's options and metrics",
        description=(
            "Without NAME, list the primitives a config's [primitive] name may be.\n"
            "With NAME, print that primitive's options (keys of [params], with type,\n"
            "default and unit) and metrics (series of the metrics table and summary\n"
            "columns of runs, with unit and when they are NaN).\n"
            "Exit status 0, or 2 for an unknown NAME."
        ),
        epilog=(
            "examples:\n  wospp primitives\n  wospp primitives size_estimation\n"
            "  wospp primitives --markdown > docs/reference/primitives.md"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("name", metavar="NAME", nargs="?", help="a primitive's name")
    p.add_argument(
        "--markdown",
        action="store_true",
        help="print the reference of every primitive as Markdown (docs/reference/primitives.md)",
    )
    p.set_defaults(func=primitives_command)
    return p


def primitives_command(args: argparse.Namespace) -> int:
    """``wospp primitives [NAME] [--markdown]``: print the catalogue or a reference.

    Returns
    -------
    int
        0.

    Raises
    ------
    ConfigError
        Unknown ``NAME`` (with a "did you mean" hint; exit status 2).
    """
    from wospp_des.engine.primitive import did_you_mean
    from wospp_des.errors import ConfigError
    from wospp_des.primitives import reference

    if args.markdown:
        if args.name:
            raise ConfigError("give NAME or --markdown, not both")
        sys.stdout.write(reference.reference_markdown())
        return 0
    if not args.name:
        print(reference.listing())
        print("\n`wospp primitives NAME` prints one's options and metrics.")
        return 0
    known = reference.catalogue()
    if args.name not in known:
        raise ConfigError(
            f"unknown primitive {args.name!r}"
            + did_you_mean(args.name, tuple(known))
            + "; `wospp primitives` lists them"
        )
    print(reference.reference_text(args.name))
    return 0
