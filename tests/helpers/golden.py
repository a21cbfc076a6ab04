"""The golden set: every shipped config cut small, run, and its tables written as exact text.

Imported by ``tests/golden/test_golden.py`` (which compares a fresh run with the stored
tables) and by ``tests/golden/regenerate.py`` (which writes them). The cut is code, not
a copy of the configs: :func:`cut` takes a shipped config and returns the small one, so a
change to a shipped config changes its golden run too.

Stored per config, under ``tests/golden/<config>/``:

* ``runs.csv``: the ``runs`` table without its wall-clock (``wall_s``) and ``version``
  columns, one row per run, sorted by ``run_id``;
* ``metrics.csv``: the ``metrics`` table sorted by run, time and metric;
* ``golden.json``: the cut config that was run, the engines it is checked on, and
  the Arrow type of every stored column (the dtypes of the Parquet tables).

A cell is written as text that gives back the exact value: a float as its ``repr``
(the shortest text that reads back to the same double: ``0.1``, ``nan``, ``-0.0``),
an integer in decimal, a bool as ``true``/``false``, a string as it is, a missing
value as an empty cell. Two tables are equal when their column names, types and
every cell's text are; comparing text compares the doubles bit for bit.
"""

from __future__ import annotations

import copy
import csv
import io
import json
import math
import tempfile
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS = ROOT / "experiments"
GOLDEN = ROOT / "tests" / "golden"

#: Replicates of every golden run (``experiment.seeds``).
SEEDS = 2
#: The horizon is cut to at most ``max(HORIZON_TP_MAX * tp_max, HORIZON_STEPS)`` steps.
HORIZON_TP_MAX = 2
HORIZON_STEPS = 4000
#: At most this many metric samples per run (the sampling interval is a multiple of the shipped one).
SAMPLES = 20
#: At most this many values per swept grid key (the first and the last are kept).
AXIS_VALUES = 2
#: Columns left out of the stored ``runs`` table: they differ from run to run of the same config.
VOLATILE = ("wall_s", "version")
#: Columns only a run on a chosen engine has (the engine is not part of the result).
ENGINE_COLUMNS = ("experiment.engine", "engine")
ENGINES = ("simpy", "vector", "auto")


def shipped() -> list[str]:
    """Names of the shipped configs (``experiments/*.toml`` without the suffix), sorted."""
    return sorted(p.stem for p in EXPERIMENTS.glob("*.toml"))


def load_shipped(name: str) -> dict[str, Any]:
    """The shipped config ``experiments/<name>.toml`` as a dict."""
    return tomllib.loads((EXPERIMENTS / f"{name}.toml").read_text(encoding="utf-8"))


def _steps(horizon: Any, tp_max: int) -> float:
    from wospp_des.engine.result import parse_horizon

    return float(parse_horizon(horizon, tp_max))


def _cut_time(horizon: Any, sample_every: Any, tp_max: int) -> tuple[Any, Any]:
    """The cut ``(horizon, sample_every)`` of one point whose ``tp_max`` is ``tp_max``."""
    from wospp_des.engine.result import sampling_interval

    steps = _steps(horizon, tp_max)
    cap = min(steps, max(HORIZON_TP_MAX * tp_max, HORIZON_STEPS))
    if cap == steps:
        new_horizon = horizon
    elif isinstance(horizon, str):
        new_horizon = f"{cap / tp_max:g} tp_max"
    else:
        new_horizon = int(cap)
    every = sampling_interval(sample_every, tp_max)
    factor = max(1, math.ceil(cap / every / SAMPLES))
    new_every = int(every * factor) if float(every * factor).is_integer() else every * factor
    return new_horizon, new_every


def cut(config: Mapping[str, Any]) -> dict[str, Any]:
    """The golden cut of a shipped config: few seeds, a short horizon, small sweep axes.

    Parameters
    ----------
    config
        A shipped config as read from its TOML file.

    Returns
    -------
    dict
        A copy with ``experiment.seeds = SEEDS``; each horizon (the base one and any
        set by a sweep point) cut to at most ``max(2 tp_max, 4000)`` steps, with
        the sampling interval raised by a whole factor to at most ``SAMPLES`` samples; and
        each grid key of ``[sweep]`` cut to its first and last value. Sweep ``points``
        entries are all kept (they are usually different primitives). Everything else
        is the shipped config, so a change to it changes the golden run.
    """
    out = copy.deepcopy(dict(config))
    exp = out["experiment"]
    exp["seeds"] = SEEDS
    tp_max = int(out.get("params", {}).get("tp_max", 1000))
    exp["horizon"], exp["sample_every"] = _cut_time(exp["horizon"], exp.get("sample_every"), tp_max)
    sweep = out.get("sweep", {})
    for key, values in list(sweep.items()):
        if key != "points" and isinstance(values, list) and len(values) > AXIS_VALUES:
            sweep[key] = [values[0], values[-1]]
    for entry in sweep.get("points", []):
        if "experiment.horizon" in entry:
            point_tp = int(entry.get("params.tp_max", tp_max))
            entry["experiment.horizon"], entry["experiment.sample_every"] = _cut_time(
                entry["experiment.horizon"], entry.get("experiment.sample_every"), point_tp
            )
    return out


# -- tables as text ----------------------------------------------------------------------
def cell(value: Any) -> str:
    """The exact text of one table cell (see the module docstring)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        if value == "":
            raise ValueError("an empty string would read back as a missing value")
        return value
    raise TypeError(f"no exact text for a cell of type {type(value).__name__}: {value!r}")


def _arrow_type(t: Any) -> str:
    text = str(t)
    return "string" if text == "large_string" else text


def read_tables(out: Path, *, drop: tuple[str, ...] = ()) -> dict[str, dict[str, Any]]:
    """The ``runs`` and ``metrics`` tables of results folder ``out``, as text.

    Returns ``{table: {"columns": [...], "types": {column: arrow type}, "rows": [[cell,
    ...], ...]}}`` with the volatile columns and ``drop`` left out and the rows sorted
    (runs by ``run_id``; metrics by run, time and metric).
    """
    import pyarrow.parquet as pq

    tables: dict[str, dict[str, Any]] = {}
    for name in ("runs", "metrics"):
        table = pq.read_table(out / f"{name}.parquet")
        gone = [c for c in (*VOLATILE, *drop) if c in table.column_names]
        table = table.drop_columns(gone)
        keys = ["run_id"] if name == "runs" else ["run_id", "time", "metric"]
        table = table.sort_by([(k, "ascending") for k in keys])
        columns = table.column_names
        rows = [[cell(row[c]) for c in columns] for row in table.to_pylist()]
        types = {f.name: _arrow_type(f.type) for f in table.schema}
        tables[name] = {"columns": columns, "types": types, "rows": rows}
    return tables


def run_cut(name: str, engine: str, work: Path | None = None) -> dict[str, dict[str, Any]]:
    """Run the golden cut of shipped config ``name`` on ``engine``; its tables as text."""
    import wospp_des as w

    config = cut(load_shipped(name))
    with tempfile.TemporaryDirectory(prefix="wospp-golden-", dir=work) as tmp:
        out = Path(tmp) / name
        w.run_config(config, out, engine=engine)
        return read_tables(out, drop=ENGINE_COLUMNS)


def supports(name: str, engine: str) -> bool:
    """Whether ``engine`` runs the cut of config ``name`` (the vector engine refuses some)."""
    from wospp_des.errors import ConfigError
    from wospp_des.experiment.config_dict import toml_text
    from wospp_des.experiment.validate import parse_config

    try:
        parse_config(toml_text(cut(load_shipped(name))), engine=engine)
    except ConfigError:
        return False
    return True


# -- stored files ------------------------------------------------------------------------
def write_csv(path: Path, columns: list[str], rows: list[list[str]]) -> None:
    """Write a table's text as CSV (header, then one line per row)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows(rows)
    path.write_text(buf.getvalue(), encoding="utf-8")


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    """The header and rows of a CSV written by :func:`write_csv`."""
    reader = csv.reader(io.StringIO(path.read_text(encoding="utf-8")))
    header = next(reader)
    return header, list(reader)


def store(name: str, tables: dict[str, dict[str, Any]], engines: list[str]) -> Path:
    """Write the golden files of config ``name``; the folder they are in."""
    folder = GOLDEN / name
    folder.mkdir(parents=True, exist_ok=True)
    for table, t in tables.items():
        write_csv(folder / f"{table}.csv", t["columns"], t["rows"])
    meta = {
        "config": name,
        "cut": cut(load_shipped(name)),
        "engines": engines,
        "types": {table: t["types"] for table, t in tables.items()},
    }
    (folder / "golden.json").write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
    return folder


def load(name: str) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """The stored golden files of config ``name``: (``golden.json`` content, tables as text)."""
    folder = GOLDEN / name
    meta = json.loads((folder / "golden.json").read_text(encoding="utf-8"))
    tables = {}
    for table in ("runs", "metrics"):
        columns, rows = read_csv(folder / f"{table}.csv")
        tables[table] = {"columns": columns, "types": meta["types"][table], "rows": rows}
    return meta, tables


def differences(
    stored: dict[str, dict[str, Any]], now: dict[str, dict[str, Any]], limit: int = 12
) -> list[str]:
    """What differs between the stored tables and a fresh run's, one line per difference.

    Names the table, the column and the run (``run_id``, with the replicate for
    ``runs`` and the time and metric for ``metrics``); empty when they are equal.
    """
    out: list[str] = []
    for table in ("runs", "metrics"):
        a, b = stored[table], now[table]
        if a["columns"] != b["columns"]:
            gone = [c for c in a["columns"] if c not in b["columns"]]
            new = [c for c in b["columns"] if c not in a["columns"]]
            out.append(f"{table}: columns differ (missing {gone}, new {new}, or reordered)")
            continue
        for c in a["columns"]:
            if a["types"].get(c) != b["types"].get(c):
                out.append(f"{table}.{c}: type {a['types'].get(c)} stored, {b['types'].get(c)} now")
        if len(a["rows"]) != len(b["rows"]):
            out.append(f"{table}: {len(a['rows'])} rows stored, {len(b['rows'])} now")
            continue
        cols = a["columns"]
        for ra, rb in zip(a["rows"], b["rows"], strict=True):
            if ra == rb:
                continue
            where = f"run {ra[cols.index('run_id')]}"
            if table == "runs" and "replicate" in cols:
                where += f" (replicate {ra[cols.index('replicate')]})"
            if table == "metrics":
                where += f" time {ra[cols.index('time')]} metric {ra[cols.index('metric')]}"
            for c, va, vb in zip(cols, ra, rb, strict=True):
                if va != vb:
                    out.append(f"{table}.{c}, {where}: stored {va!r}, now {vb!r}")
            if len(out) >= limit:
                return [*out, "..."]
    return out
