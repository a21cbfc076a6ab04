"""The golden set: every shipped config, cut small, gives exactly its stored tables.

A change that moves any value of a ``runs`` or ``metrics`` table (a model change, a
shifted seed derivation, another order of draws, a column's type) fails here, naming
the config, the engine, the table, the column and the run. A deliberate change
regenerates the set with ``python tests/golden/regenerate.py [CONFIG ...]`` and names
the configs whose tables moved in ``CHANGES.md`` (see tests/README.md).
"""

from __future__ import annotations

import pytest

from helpers import golden

REGENERATE = "python tests/golden/regenerate.py"
CASES = [
    (name, engine)
    for name in golden.shipped()
    if (golden.GOLDEN / name / "golden.json").exists()
    for engine in golden.load(name)[0]["engines"]
]


def test_every_shipped_config_has_a_golden_run():
    stored = sorted(p.parent.name for p in golden.GOLDEN.glob("*/golden.json"))
    assert stored == golden.shipped(), f"golden set out of date: run {REGENERATE}"


@pytest.mark.parametrize("name", golden.shipped())
def test_golden_cut_is_the_cut_of_the_shipped_config(name):
    meta, _ = golden.load(name)
    assert meta["cut"] == golden.cut(golden.load_shipped(name)), (
        f"experiments/{name}.toml changed since its golden run was stored: if its results "
        f"are meant to move, run {REGENERATE} {name} and say so in CHANGES.md"
    )
    engines = [e for e in golden.ENGINES if golden.supports(name, e)]
    assert meta["engines"] == engines, f"{name}: engines that run it are now {engines}"


@pytest.mark.slow
@pytest.mark.parametrize(("name", "engine"), CASES)
def test_golden_tables_are_unchanged(name, engine, tmp_path):
    _, stored = golden.load(name)
    now = golden.run_cut(name, engine, work=tmp_path)
    diff = golden.differences(stored, now)
    assert not diff, (
        f"config {name} on the {engine} engine: the golden tables changed\n  "
        + "\n  ".join(diff)
        + f"\n(a deliberate change: {REGENERATE} {name}, and name it in CHANGES.md)"
    )


def test_cut_keeps_the_shipped_config_but_seeds_horizon_and_axes():
    shipped = golden.load_shipped("resilience_locomotion")
    small = golden.cut(shipped)
    assert small["experiment"]["seeds"] == golden.SEEDS
    assert small["sweep"]["channel.p_loss"] == [0.0, 0.9]
    # points keep their primitives; their own horizons are cut too (20 tp_max -> 8)
    assert [p["primitive.name"] for p in small["sweep"]["points"]] == [
        "aggregation",
        "gradient_taxis",
    ]
    assert small["sweep"]["points"][1]["experiment.horizon"] == "8 tp_max"
    assert small["params"] == shipped["params"] and small["topology"] == shipped["topology"]
    # a short enough horizon is kept as written
    assert golden.cut(golden.load_shipped("fig05_synchronization"))["experiment"]["horizon"] == (
        "3 tp_max"
    )


def test_cells_are_exact_and_unambiguous():
    assert golden.cell(0.1 + 0.2) == "0.30000000000000004"
    assert golden.cell(-0.0) != golden.cell(0.0)
    assert golden.cell(float("nan")) == "nan" and golden.cell(None) == ""
    assert golden.cell(1) != golden.cell(1.0) and golden.cell(True) == "true"
    with pytest.raises(ValueError):
        golden.cell("")


def test_differences_name_table_column_and_run():
    stored = {
        "runs": {
            "columns": ["run_id", "replicate", "x"],
            "types": {"x": "double"},
            "rows": [["a", "0", "1.0"]],
        },
        "metrics": {"columns": ["run_id", "time", "metric", "value"], "types": {}, "rows": []},
    }
    now = {**stored, "runs": {**stored["runs"], "rows": [["a", "0", "1.0000000000000002"]]}}
    (line,) = golden.differences(stored, now)
    assert line == "runs.x, run a (replicate 0): stored '1.0', now '1.0000000000000002'"
    retyped = {**stored, "runs": {**stored["runs"], "types": {"x": "int64"}}}
    assert golden.differences(stored, retyped) == ["runs.x: type double stored, int64 now"]
