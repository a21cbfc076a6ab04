"""The ``wospp`` command line.

Each verb lives in a module of this package (:data:`VERBS`) whose
``register_cli(subparsers)`` adds it; its parser sets ``func``
(``parser.set_defaults(func=...)``), a function of the parsed arguments returning the
exit status. Verb modules import the layers they drive only when the verb runs, so
``wospp --help`` answers without loading pandas or the engine.

Exit status: 0 success; 1 internal error, or some runs of a sweep failed (they are
recorded with status ``failed``); 2 invalid input (config, topology, options, an output
folder that cannot be written), with a message naming the file, line and key, never a
traceback; 130 interrupted; 141 standard output closed early (``wospp ... | head``),
quietly.

Also runnable as ``python -m wospp_des``.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import re
import select
import sys
import traceback
import warnings
from collections.abc import Sequence

from wospp_des.cli.out_paths import OUT_ERRNOS
from wospp_des.errors import ConfigError
from wospp_des.version import __version__

__all__ = ["EPILOG", "LINE_LIMIT", "STDOUT_CLOSED", "VERBS", "build_parser", "main", "shorten"]

#: Longest word of an error message printed (a value or a line echoed from an input
#: file is cut there, with an ellipsis).
LINE_LIMIT = 200

#: Exit status when standard output is a pipe closed early (``wospp ... | head``):
#: 128 + SIGPIPE, what a program the signal ends reports, so ``set -o pipefail`` sees
#: the same as for ``yes | head``; nothing is printed.
STDOUT_CLOSED = 141

#: Modules whose ``register_cli(subparsers)`` adds the verbs, in the order of ``--help``.
VERBS = (
    "wospp_des.cli.run",
    "wospp_des.cli.topology",
    "wospp_des.cli.report",
    "wospp_des.cli.pictures",
    "wospp_des.cli.view",
    "wospp_des.cli.check",
    "wospp_des.cli.primitives",
)


#: Examples and exit statuses, shown by ``wospp --help`` (the statuses of :func:`main`).
EPILOG = """\
examples:
  wospp run experiments/quickstart.toml --out results/quickstart
  wospp run experiments/quickstart.toml --dry-run
  wospp report results/quickstart --html
  wospp topology info intel_lab
  wospp topology plot random_disc:n=50,radius=3.34,seed=1 -o swarm.png
  wospp snapshot experiments/fig05_synchronization.toml -o sync.png --times 0,"1 tp_max"
  wospp animate experiments/fig05_synchronization.toml -o sync.gif --frames 40
  wospp view results/traced -o replay.html
  wospp primitives size_estimation
  wospp COMMAND --help      the options of one command

exit status:
  0    success
  1    internal error (rerun with --debug for the traceback); some runs of a sweep
       failed (stored with status 'failed'); 'wospp check' found problems
  2    invalid input: config, topology, option, output format or an output folder
       that cannot be written (the message names the file, line, key or option);
       usage error
  130  interrupted (rerun the same command to resume a sweep)
  141  standard output closed early (a pipe into head): the rest is not printed
"""


def build_parser() -> argparse.ArgumentParser:
    """The ``wospp`` parser with every verb of :data:`VERBS`."""
    parser = argparse.ArgumentParser(
        prog="wospp",
        description="WOSPP discrete-event simulation: experiments and tools.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"wospp {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of internal errors"
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in VERBS:
        importlib.import_module(name).register_cli(subparsers)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Print a warning as ``wospp: warning: ...`` (no source line)."""
    print(f"wospp: warning: {message}", file=sys.stderr)


def shorten(message: str, limit: int = LINE_LIMIT) -> str:
    """``message`` with every word longer than ``limit`` characters cut, with ``...``.

    A value or line echoed from an input (a 1 MB string, a 1 MB TOML line) is one long
    run without spaces: it is cut, the sentence around it is kept.
    """
    return re.sub(rf"\S{{{limit + 1},}}", lambda m: m.group(0)[: limit - 3] + "...", message)


def _stdout_closed() -> bool:
    """Whether standard output is a pipe whose reader left; if so, silence it.

    Asks the system (``poll``: an error on the write end of a pipe without a reader);
    a broken pipe elsewhere, standard output still open, returns False. The rest of
    the output then goes to the null device, so the flush at exit raises no second
    ``BrokenPipeError``.
    """
    try:
        fd = sys.stdout.fileno()
    except (OSError, ValueError):  # no file descriptor (a captured stream)
        return False
    poll = getattr(select, "poll", None)
    if poll is not None:
        poller = poll()
        poller.register(fd, select.POLLOUT)
        if not any(events & select.POLLERR for _, events in poller.poll(0)):
            return False
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)
    return True


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``wospp``.

    Parameters
    ----------
    argv
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status (see the module docstring).
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help or a usage error (argparse prints it)
        return int(exc.code or 0)
    handler = getattr(args, "func", None) or getattr(args, "handler", None)
    if handler is None:
        parser.print_help(sys.stderr)
        return 2
    debug = bool(getattr(args, "debug", False))
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            status = int(handler(args))
            sys.stdout.flush()  # a reader that closed early shows here, not at exit
            return status
    except BrokenPipeError:
        if not _stdout_closed():
            raise
        return STDOUT_CLOSED
    except ConfigError as exc:
        print(shorten(f"wospp: error: {exc}"), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("wospp: interrupted; rerun the same command to resume", file=sys.stderr)
        return 130
    except RecursionError:
        print("wospp: error: input nested too deeply to read", file=sys.stderr)
        return 2
    except MemoryError:
        print("wospp: error: out of memory (input too large?)", file=sys.stderr)
        return 1
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, errno.EDQUOT) and not debug:
            where = f" writing {exc.filename}" if exc.filename else ""
            print(f"wospp: error: disk full{where} ({os.strerror(exc.errno)})", file=sys.stderr)
            return 1
        if exc.errno in OUT_ERRNOS and exc.filename and not debug:  # a path we cannot use
            reason = os.strerror(exc.errno) if exc.errno is not None else str(exc)
            if exc.errno == errno.ENOTDIR:
                reason += " (a folder on the path is a file)"
            print(shorten(f"wospp: error: cannot use {exc.filename!r}: {reason}"), file=sys.stderr)
            return 2
        if debug:
            traceback.print_exc()
        else:
            print(
                shorten(
                    f"wospp: internal error: {type(exc).__name__}: {exc} "
                    "(rerun with --debug for the traceback)"
                ),
                file=sys.stderr,
            )
        return 1
    except Exception as exc:
        if debug:
            traceback.print_exc()
        else:
            print(
                f"wospp: internal error: {type(exc).__name__}: {exc} "
                "(rerun with --debug for the traceback)",
                file=sys.stderr,
            )
        return 1


if __name__ == "__main__":
    sys.exit(main())
