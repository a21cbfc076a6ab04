"""The ``wospp report`` command: a Markdown report with figures for a results directory.

The main CLI adds it with :func:`register_cli`; the parsed arguments carry the handler
as ``func``::

    subparsers = parser.add_subparsers(dest="command")
    register_cli(subparsers)
    args = parser.parse_args(argv)
    return args.func(args)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from wospp_des.cli.out_paths import check_writable_folder, out_error
from wospp_des.errors import ConfigError

__all__ = ["register_cli", "report_command"]


def register_cli(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``report`` command to a CLI's subparsers.

    Parameters
    ----------
    subparsers
        The object returned by :meth:`argparse.ArgumentParser.add_subparsers`.

    Returns
    -------
    argparse.ArgumentParser
        The ``report`` parser; it sets ``func`` to :func:`report_command`, a handler
        taking the parsed arguments and returning the exit status.
    """
    parser = subparsers.add_parser(
        "report",
        help="write report.md with figures and tables for a results directory",
        description=(
            "Read DIR (written by 'wospp run CONFIG --out DIR') and write report.md, PNG "
            "figures and CSV tables into OUT; with --html also report.html, the same "
            "report as one self-contained file (figures and tables embedded). Failed runs "
            "are left out unless --include-failed is given."
        ),
    )
    parser.add_argument("results_dir", metavar="DIR", type=Path, help="results directory")
    parser.add_argument(
        "-o",
        "--out",
        metavar="OUT",
        type=Path,
        default=None,
        help="output folder (default: DIR/report)",
    )
    parser.add_argument(
        "--level",
        type=float,
        default=0.95,
        help="confidence level of intervals and bands (default: 0.95)",
    )
    parser.add_argument(
        "--include-failed", action="store_true", help="keep runs whose status is not 'ok'"
    )
    parser.add_argument(
        "--html",
        action="store_true",
        help="also write OUT/report.html: one file with the figures and tables embedded",
    )
    parser.set_defaults(func=report_command)
    return parser


def report_command(args: argparse.Namespace) -> int:
    """Run ``wospp report`` with parsed arguments.

    Parameters
    ----------
    args
        Namespace with ``results_dir``, ``out`` (None for ``DIR/report``), ``level``,
        ``include_failed`` and ``html``.

    Returns
    -------
    int
        0 on success. The path of ``report.md`` (and of ``report.html``) is written to
        standard output.

    Raises
    ------
    ConfigError
        If DIR is not a results directory, the level is invalid, matplotlib is missing,
        or OUT is a file, lies under a file or cannot be written.
    """
    from wospp_des.analysis.report import write_report

    out = args.out if args.out is not None else args.results_dir / "report"
    check_writable_folder(out)
    try:
        written = write_report(
            args.results_dir,
            out,
            level=args.level,
            include_failed=args.include_failed,
            html=bool(getattr(args, "html", False)),
        )
    except ModuleNotFoundError as exc:
        if exc.name is None or exc.name.split(".")[0] != "matplotlib":
            raise
        raise ConfigError(f"wospp report: {exc}") from exc
    except OSError as exc:
        refused = out_error(exc, out)
        if refused is None:
            raise
        raise refused from None
    for path in written:
        if path.suffix in (".md", ".html"):
            sys.stdout.write(f"{path}\n")
    return 0
