"""``wospp run``: validate an experiment config, run it, print what it gave.

The verb's parser (:func:`register_cli`), the dry-run listing (:func:`format_plan`), a
single run's summary (:func:`format_summary`) and the end-of-sweep overview
(:func:`format_overview`). The experiment layer is imported when the verb runs, so that
``wospp --help`` loads neither pandas nor the engine.
"""

from __future__ import annotations

import argparse
import errno
import math
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from wospp_des.cli.out_paths import check_writable_folder, out_error
from wospp_des.errors import ConfigError
from wospp_des.experiment.columns import BOOKKEEPING_COLUMNS, RUN_FACTS

__all__ = [
    "format_overview",
    "format_plan",
    "format_summary",
    "reentry_warning",
    "refractory_warning",
    "register_cli",
    "run_command",
]

#: Where the docs explain re-entry (named in the warning of :func:`reentry_warning`).
REENTRY_DOCS = "docs/waves.md, section 'Re-entry'"


def register_cli(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``run`` verb to a CLI's subparsers.

    Parameters
    ----------
    subparsers
        The object returned by :meth:`argparse.ArgumentParser.add_subparsers`.

    Returns
    -------
    argparse.ArgumentParser
        The ``run`` parser; it sets ``func`` to :func:`run_command`.
    """
    p = subparsers.add_parser(
        "run",
        help="run an experiment config (one run or a sweep) into a results directory",
        description=(
            "Validate CONFIG, then run every run of its sweep that DIR does not hold yet "
            "and write DIR/runs.parquet, DIR/metrics.parquet (and DIR/traces.parquet). "
            "Rerunning the same command resumes an interrupted sweep."
        ),
    )
    p.add_argument("config", metavar="CONFIG", type=Path, help="experiment config (TOML)")
    p.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        default=None,
        help="results directory (default: results/<experiment name>)",
    )
    p.add_argument(
        "--workers", metavar="N", type=int, default=None, help="parallel runs (default: all cores)"
    )
    p.add_argument(
        "--executor",
        choices=("local", "dask"),
        default="local",
        help="local processes (default) or a Dask distributed cluster",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="Dask scheduler address (with --executor dask; default: start a local cluster)",
    )
    p.add_argument(
        "--engine",
        choices=("simpy", "vector", "auto"),
        default=None,
        help="engine of every run (overrides experiment.engine; default: auto)",
    )
    p.add_argument(
        "--worker-timeout",
        metavar="SECONDS",
        type=float,
        default=60.0,
        help=(
            "kill and replace a pool worker silent (stopped, deadlocked) this long, and "
            "retry its runs (default: 60)"
        ),
    )
    p.add_argument("--dry-run", action="store_true", help="validate and list the runs, run nothing")
    p.add_argument(
        "--allow-import",
        action="store_true",
        help="let a 'module:Class' primitive.name be imported (it runs that module's code)",
    )
    p.add_argument(
        "--max-runs",
        metavar="N",
        type=int,
        default=None,
        help="most runs (points x seeds) a config may have (default: 1000000)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace another config's results in DIR (removes only its result files)",
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="redo runs stored with status 'failed' or 'timeout'",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--debug",
        action="store_true",
        default=argparse.SUPPRESS,
        help="show the traceback of internal errors",
    )
    p.set_defaults(func=run_command)
    return p


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def format_plan(experiment: Any) -> str:
    """The dry-run listing: one line per run and the count.

    Parameters
    ----------
    experiment
        A :class:`wospp_des.experiment.spec.Experiment`.
    """
    keys = list(experiment.sweep_keys)
    header = ["run_id", "replicate", "seed", *keys]
    rows = []
    code: set[str] = set()
    for spec in experiment.runs():  # one pass: each point is made when it is reached
        rows.append(
            [spec.run_id, str(spec.replicate), str(spec.seed)]
            + [_cell(spec.columns.get(k)) for k in keys]
        )
        if ":" in spec.config["primitive"]["name"]:
            code.add(spec.config["primitive"]["name"])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    lines = [
        f"experiment {experiment.name!r} (config_hash {experiment.config_hash}): "
        f"{len(experiment.points)} point(s) x {len(experiment.replicates)} seed(s)",
        "  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)).rstrip(),
    ]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.append(f"{experiment.n_runs} run(s)")
    for name in sorted(code):
        lines.append(
            f"primitive {name!r} names code: its module is imported when the runs run "
            "(needs --allow-import or [experiment] allow_import = true); not imported now"
        )
    return "\n".join(lines)


def format_summary(row: Mapping[str, Any]) -> str:
    """A single run's ``runs`` row as a two-column table (summary metrics first)."""
    params = [k for k in row if "." in k or k == "primitive"]
    metrics = [k for k in row if k not in params and k not in BOOKKEEPING_COLUMNS]
    keys = [*metrics, "status", "error", "seed", "wall_s"]
    keys = [k for k in keys if k in row and not (k == "error" and row[k] is None)]
    width = max(len(k) for k in keys)
    return "\n".join(f"{k.ljust(width)}  {_cell(row[k])}" for k in keys)


def format_overview(out: Path, max_metrics: int = 3, runs_table: Any = None) -> str:
    """Success rates and mean ± sd over seeds of the first summary metrics, per sweep point.

    Reads the finished ``runs`` table of ``out``; failed runs are left out. Boolean
    outcome columns (``leader_found``, ``synced``) are shown as the share of runs where
    they hold; of the numeric columns, the first ``max_metrics`` of each primitive (of
    a sweep over primitives, every one's own) that are neither node ids (``leader``) nor
    missing in every run of that primitive get mean ± sd over the runs that have a
    value (a ``time_to_*`` is missing where its condition does not hold at the
    horizon), with the count of those runs when some lack one. Runs of primitives a
    column does not apply to (:func:`wospp_des.analysis.outcomes.applicable_mask`) are
    not counted. Returns an empty string when there is nothing to show. ``runs_table``
    is the ``runs`` table when the caller has it already (it is then not read again).
    """
    import pandas as pd

    from wospp_des.analysis import load_results
    from wospp_des.analysis.labels import is_identifier_column
    from wospp_des.analysis.outcomes import applicable_mask, is_outcome_column, success_counts

    res = load_results(out, tables=("runs",), runs_table=runs_table)
    runs = res.runs[res.runs["status"] == "ok"]
    if runs.empty:
        return ""
    keys = [k for k in res.sweep_keys if k in runs.columns]
    skip = {*BOOKKEEPING_COLUMNS, *RUN_FACTS, *keys}
    candidates = [
        c
        for c in runs.columns
        if c not in skip
        and "." not in c
        and c != "primitive"
        and not is_identifier_column(c)
        and runs[c].notna().any()
    ]
    outcomes = [c for c in candidates if is_outcome_column(runs[c])]
    numeric = [
        c for c in candidates if c not in outcomes and pd.api.types.is_numeric_dtype(runs[c])
    ]
    chosen = _metrics_per_primitive(runs, numeric, max_metrics)
    if not any(chosen.values()) and not outcomes:
        return ""
    applies = {c: applicable_mask(runs, c) for c in [*outcomes, *numeric]}
    grouped = runs.groupby(keys, sort=True, dropna=False) if keys else [((), runs)]
    lines = []
    for point, df in grouped:
        point = point if isinstance(point, tuple) else (point,)
        label = (
            ", ".join(
                f"{k}={_cell(v)}"
                for k, v in zip(keys, point, strict=True)
                if not (isinstance(v, float) and math.isnan(v))  # a key this point lacks
            )
            or "all"
        )
        cells = []
        for m in outcomes:
            hits, n = success_counts(df[m])
            if n:
                cells.append(f"{m} {hits}/{n} ({100.0 * hits / n:.0f}%)")
        here = set(df["primitive"]) if "primitive" in df.columns else {None}
        shown = [m for name, ms in chosen.items() if name in here for m in ms]
        for m in dict.fromkeys(shown):
            applicable = df[applies[m].loc[df.index]]
            if applicable.empty:
                continue
            v = applicable[m].dropna()
            if v.empty:
                cells.append(f"{m} none of {len(applicable)}")
                continue
            cell = f"{m} {v.mean():.3g} ± {v.std(ddof=1) if len(v) > 1 else 0:.2g}"
            if len(v) < len(applicable):
                cell += f" ({len(v)} of {len(applicable)} runs)"
            cells.append(cell)
        lines.append(f"  {label} (n={len(df)}): " + "; ".join(cells))
    head = "success rate and mean ± sd over seeds:" if outcomes else "mean ± sd over seeds:"
    return head + "\n" + "\n".join(lines)


def _metrics_per_primitive(runs: Any, numeric: list[str], most: int) -> dict[Any, list[str]]:
    """The first ``most`` numeric columns with a value in each primitive's runs.

    Keyed by primitive name (``None`` for a table without a ``primitive`` column), so a
    sweep over primitives shows each one's own metrics, and a column missing in every run
    of a primitive is not shown for it.
    """
    if "primitive" not in runs.columns:
        return {None: [c for c in numeric if runs[c].notna().any()][:most]}
    chosen = {}
    for name, rows in runs.groupby("primitive", sort=True):
        chosen[name] = [c for c in numeric if rows[c].notna().any()][:most]
    return chosen


def reentry_warning(values: Any) -> str:
    """The warning for runs in which a wave re-entered, or ``""`` if none did.

    Parameters
    ----------
    values
        The ``reentries`` of the runs (one per run; missing values count as none).
    """
    counts = [v for v in values if v is not None and v == v]
    hit = sum(1 for v in counts if v > 0)
    if not hit:
        return ""
    return (
        f"wospp: warning: a wave re-entered in {hit} of {len(counts)} run(s) "
        "(agents became active again for a wave they had already relayed: it came back "
        "after their refractory period and may keep circulating, which breaks most "
        f"primitives); see the 'reentries' column and {REENTRY_DOCS}"
    )


def run_command(args: argparse.Namespace) -> int:
    """``wospp run``: validate, then run (or list, with ``--dry-run``) an experiment.

    Returns
    -------
    int
        0 if every run is ok; 1 if some runs failed (a message on standard error says
        how many and where to look).

    Raises
    ------
    ConfigError
        Invalid config, options or results directory.
    """
    from wospp_des.experiment.runner import run_experiment
    from wospp_des.experiment.validate import MAX_RUNS, load_config

    max_runs = getattr(args, "max_runs", None)
    if max_runs is not None and max_runs < 1:
        raise ConfigError(f"--max-runs must be >= 1, got {max_runs}")
    experiment = load_config(
        args.config,
        engine=getattr(args, "engine", None),
        allow_import=bool(getattr(args, "allow_import", False)),
        dry_run=bool(args.dry_run),
        max_runs=max_runs or MAX_RUNS,
    )
    warning = refractory_warning(experiment)
    if warning:
        print(warning, file=sys.stderr)
    if args.dry_run:
        print(format_plan(experiment))
        return 0
    out = args.out if args.out is not None else Path.cwd() / "results" / experiment.name
    check_out_path(out)
    check_writable_folder(out)
    try:
        report = run_experiment(
            experiment,
            out,
            workers=args.workers,
            executor=args.executor,
            scheduler=args.scheduler,
            force=args.force,
            retry_failed=args.retry_failed,
            progress=not args.no_progress,
            worker_timeout=getattr(args, "worker_timeout", 60.0),
        )
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            print(
                f"wospp: error: disk full writing results to {out} ({os.strerror(exc.errno)}); "
                "the runs finished so far are stored: free space and rerun the same command "
                "to resume",
                file=sys.stderr,
            )
            return 1
        refused = out_error(exc, out)
        if refused is not None:
            raise refused from None
        raise
    if report.single is not None:
        print(format_summary(report.single))
        warning = reentry_warning([report.single.get("reentries")])
    else:
        if report.total > 1:
            overview = format_overview(out, runs_table=report.runs)
            if overview:
                print(overview)
        warning = _stored_reentry_warning(out, report.runs)
    print(
        f"{out}: {report.total} run(s): {report.done} done now, "
        f"{report.skipped} already there, {report.failed} failed"
    )
    if warning:
        print(warning, file=sys.stderr)
    if report.failed:
        print(
            f"wospp: {report.failed} of {report.done} run(s) failed; see the 'status' and "
            f"'error' columns of {out / 'runs.parquet'} (rerun with --retry-failed to redo them)",
            file=sys.stderr,
        )
        return 1
    return 0


def _shown(path: Any, limit: int = 200) -> str:
    """``repr`` of a path, shortened to ``limit`` characters."""
    text = repr(str(path))
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_out_path(out: Path) -> None:
    """Refuse a results directory whose name the file system cannot hold (exit 2).

    Raises
    ------
    ConfigError
        An embedded NUL, a component longer than the file system's name limit, or a
        path longer than its path limit.
    """
    text = str(out)
    if "\0" in text:
        raise ConfigError(f"--out: the path contains a NUL character: {_shown(out)}")
    try:
        name_max = os.pathconf("/", "PC_NAME_MAX")
        path_max = os.pathconf("/", "PC_PATH_MAX")
    except (OSError, ValueError, AttributeError):
        name_max, path_max = 255, 4096
    for part in out.parts:
        if len(os.fsencode(part)) > name_max:
            raise ConfigError(
                f"--out: a name in the path is longer than {name_max} bytes: {_shown(out)}"
            )
    if len(os.fsencode(text)) >= path_max:
        raise ConfigError(f"--out: the path is longer than {path_max} bytes: {_shown(out)}")


def refractory_warning(experiment: Any) -> str:
    """The warning for points whose refractory period covers the whole timer range.

    With ``t_ref >= tp_max`` every timer expiry of an agent that relayed the last wave
    falls inside its refractory period, so it never initiates between waves: the swarm
    cannot synchronise, count itself or elect. It is a warning, not an error, because
    the model is well defined (DESIGN §2: expiries wait or are skipped by the
    ``expiry`` rule) and such points are legitimate edges of a parameter sweep.
    Returns ``""`` when no point has it.
    """
    hit = []
    for point in experiment.points:
        cols = point.columns
        t_ref, tp_max = cols.get("params.t_ref"), cols.get("params.tp_max")
        if t_ref is not None and tp_max is not None and t_ref >= tp_max:
            hit.append((t_ref, tp_max))
    if not hit:
        return ""
    t_ref, tp_max = hit[0]
    return (
        f"wospp: warning: params.t_ref >= params.tp_max in {len(hit)} of "
        f"{len(experiment.points)} point(s) (t_ref = {t_ref:g}, tp_max = {tp_max:g}): every "
        "timer expiry falls inside the refractory period, so the swarm cannot synchronise "
        "or count itself"
    )


def _stored_reentry_warning(out: Path, runs_table: Any = None) -> str:
    """:func:`reentry_warning` of the ok runs stored in ``out`` (or in ``runs_table``)."""
    from wospp_des.analysis import load_results

    runs = load_results(out, tables=("runs",), runs_table=runs_table).runs
    if "reentries" not in runs.columns:
        return ""
    return reentry_warning(runs.loc[runs["status"] == "ok", "reentries"].tolist())
