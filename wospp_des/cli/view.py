"""``wospp view``: write the replay page of one run of a results directory.

The page (:mod:`wospp_des.analysis.replay`) is one self-contained HTML file that replays
the run's trace. The analysis layer is imported when the verb runs, so ``wospp --help``
loads neither pandas nor the engine.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["register_cli", "view_command"]


def register_cli(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``view`` verb to a CLI's subparsers.

    Parameters
    ----------
    subparsers
        The object returned by :meth:`argparse.ArgumentParser.add_subparsers`.

    Returns
    -------
    argparse.ArgumentParser
        The ``view`` parser; it sets ``func`` to :func:`view_command`.
    """
    p = subparsers.add_parser(
        "view",
        help="write an interactive replay page (one HTML file) of one run's trace",
        description=(
            "Write one self-contained HTML page that replays one run of results "
            "directory RESULTS from its trace: agents coloured by state, broadcasts, "
            "lost pings, links, play/pause/speed, a time slider, steps by instant and by "
            "wave, the metric series with a cursor. Open FILE.html#t=<time> to open it "
            "at a time. The run needs a trace ([output] traces = true)."
        ),
    )
    p.add_argument("results", metavar="RESULTS", type=Path, help="results directory")
    p.add_argument(
        "--run",
        metavar="RUN",
        default=None,
        help="the run (default: the first run with a trace)",
    )
    p.add_argument("-o", "--output", metavar="FILE", required=True, help="page file (.html)")
    p.add_argument(
        "--max-events",
        metavar="N",
        type=int,
        default=None,
        help="most events the page holds (default 1,000,000; over it, hear/busy events "
        "are left out first, then the end of the run)",
    )
    p.set_defaults(func=view_command)
    return p


def view_command(args: argparse.Namespace) -> int:
    """``wospp view``: write the page and say what it holds (and what it left out).

    Returns
    -------
    int
        0 once the page is written.

    Raises
    ------
    ConfigError
        Not a results directory, no such run, a run without a trace, a bad option.
    """
    from wospp_des.analysis.replay import MAX_EVENTS, write_replay
    from wospp_des.cli.options import check_output_format
    from wospp_des.errors import ConfigError

    out = check_output_format(args.output, "-o/--output", ("html",))
    limit = MAX_EVENTS if args.max_events is None else args.max_events
    if limit < 1:
        raise ConfigError(f"--max-events must be >= 1, got {limit}")
    replay = write_replay(args.results, out, args.run, max_events=limit)
    for note in replay.notes:
        print(f"wospp: warning: run {replay.run_id} not shown whole: {note}", file=sys.stderr)
    print(
        f"wrote {out} (run {replay.run_id}: {len(replay.agents):,} agents, "
        f"{replay.time.size:,} events, t = 0 to {replay.horizon:g}; open {out.name}#t=<time> "
        "to start at a time)"
    )
    return 0
