"""Every column the shipped configs' tables have is in the data dictionary.

The dictionary is the section *Data dictionary* of ``experiments/README.md``: tables
whose first column names a column (`run_id`) or a family (`params.<option>`). A family
covers a column only if the code declares it: ``params.<option>`` an option of the
run's primitive, ``topology.<key>`` a key of the run's topology kind, ``<summary
metric>`` a summary metric the run's primitive declares (``docs/reference/primitives.md``).
The quick test checks the parameter columns of every sweep point of every shipped
config (no run needed); the other runs one short run of each distinct point and
checks every column and metric name it writes.
"""

from __future__ import annotations

import dataclasses
import re
from functools import cache
from pathlib import Path

import pytest

from wospp_des.engine.primitive import Primitive
from wospp_des.experiment.build import split_params
from wospp_des.experiment.columns import (
    BOOKKEEPING_COLUMNS,
    METRICS_COLUMNS,
    RUN_FACTS,
    TRACES_COLUMNS,
)
from wospp_des.experiment.one_run import run_one
from wospp_des.experiment.validate import load_config
from wospp_des.primitives import primitive_class
from wospp_des.topology.kinds import COMMON_KEYS, LINK_KEYS, kind_parameters

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = sorted((ROOT / "experiments").glob("*.toml"))


@cache
def dictionary() -> tuple[frozenset[str], str]:
    """The names in the data dictionary's tables, and the section's text."""
    text = (ROOT / "experiments" / "README.md").read_text(encoding="utf-8")
    start = text.index("## Data dictionary")
    end = text.find("\n## ", start + 1)
    section = text[start : end if end > 0 else None]
    names = re.findall(r"^\| `([^`]+)` \|", section, flags=re.M)
    return frozenset(names), section


def primitive_of(config: dict) -> Primitive:
    """The point's primitive, built from its config."""
    _, options = split_params(dict(config["params"]))
    return primitive_class(config["primitive"]["name"])(**options)


def undocumented(columns, config: dict, prim: Primitive) -> list[str]:
    """The ``columns`` of a run of ``config`` that the dictionary does not cover."""
    names, _ = dictionary()
    optional, required = kind_parameters(config["topology"]["kind"])
    topology_keys = {*optional, *required, *COMMON_KEYS, *LINK_KEYS}
    summary = {m.name for m in prim.declared_metrics() if m.summary}
    missing = []
    for column in columns:
        if column in names:
            continue
        head, _, rest = column.partition(".")
        if head == "params" and "params.<option>" in names and rest in prim.options:
            continue
        if head == "topology" and "topology.<key>" in names and rest in topology_keys:
            continue
        if head in ("energy", "clock") and f"{head}.<key>" in names:
            continue
        if head == "channel" and any(
            column.startswith(f.removesuffix("<key>")) for f in names if f.endswith(".<key>")
        ):
            continue
        if "." not in column and "<summary metric>" in names and column in summary:
            continue
        missing.append(column)
    return missing


def test_fixed_columns_are_in_the_dictionary():
    names, _ = dictionary()
    for column in (*BOOKKEEPING_COLUMNS, *RUN_FACTS):
        assert column in names, f"runs column {column!r} is not in experiments/README.md"
    _, section = dictionary()
    for table, columns in (("metrics", METRICS_COLUMNS), ("traces", TRACES_COLUMNS)):
        part = section[section.index(f"### `{table}`") :]
        part = part[: part.find("\n### ", 1) if "\n### " in part[1:] else None]
        listed = re.findall(r"^\| `([^`]+)` \|", part, flags=re.M)
        assert listed == list(columns), f"{table}: dictionary lists {listed}, tables {columns}"


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_parameter_column_of_a_shipped_config_is_in_the_dictionary(path):
    experiment = load_config(path, dry_run=True)
    for point in experiment.points:
        missing = undocumented(point.columns, point.config, primitive_of(point.config))
        assert not missing, f"{path.name}: columns {missing} are not in the data dictionary"


def _distinct_runs(path: Path):
    """One short run spec per distinct (primitive, options' kinds, topology kind) point."""
    experiment = load_config(path)
    seen = set()
    for spec in experiment.runs():
        config = spec.config
        opts = tuple(
            sorted(
                (k, repr(v))
                for k, v in config["params"].items()
                if isinstance(v, bool | str | list) or v is None
            )
        )
        key = (config["primitive"]["name"], config["topology"]["kind"], opts)
        if key in seen:
            continue
        seen.add(key)
        short = {**config, "experiment": {**config["experiment"], "horizon": 120}}
        short["experiment"]["sample_every"] = 20
        yield dataclasses.replace(spec, config=short)


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_column_a_shipped_config_writes_is_in_the_dictionary(path):
    for spec in _distinct_runs(path):
        out = run_one(spec)
        assert out.ok, out.row["error"]
        prim = primitive_of(spec.config)
        missing = undocumented(out.row, spec.config, prim)
        assert not missing, f"{path.name}: runs columns {missing} are not in the dictionary"
        assert list(out.metrics.columns) == list(METRICS_COLUMNS)
        series = {m.name for m in prim.declared_metrics() if m.series}
        names = set(out.metrics["metric"])
        assert names <= series, f"{path.name}: undeclared series {sorted(names - series)}"
