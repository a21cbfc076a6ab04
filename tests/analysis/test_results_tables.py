"""``load_results``: the ``topology`` label, consistent dtypes and the tidy join."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import wospp_des as w
from wospp_des.analysis import load_results
from wospp_des.analysis.tables import topology_labels

CONFIG = {
    "experiment": {"name": "mixed", "seeds": 2, "horizon": 100, "sample_every": 20},
    "primitive": {"name": "leader_election"},
    "params": {"t_ref": 3, "tp_max": 30},
    "sweep": {
        "topology": [
            {"kind": "random_disc", "n": 8, "radius": 1.2},
            {"kind": "intel_lab"},
        ],
        "primitive.name": ["leader_election", "synchronization"],
    },
}


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("mixed") / "out"
    w.run_config(CONFIG, out)
    return load_results(out)


def test_topology_label_groups_generated_and_imported_runs_alike(results) -> None:
    runs = results.runs
    counts = runs.groupby("topology").size().to_dict()
    assert counts == {"intel_lab": 4, "random_disc n=8 radius=1.2": 4}
    assert runs["topology.n"].isna().sum() == 4  # why a groupby on topology.n drops runs
    assert runs.groupby("topology.n").size().sum() == 4
    assert list(runs.columns).index("topology") < list(runs.columns).index("topology.kind")


def test_no_object_columns_of_none_and_node_ids_are_nullable_integers(results) -> None:
    raw = pd.read_parquet(results.path / "runs.parquet")
    runs = results.runs
    assert runs["params.threshold"].dtype == np.float64 and runs["params.threshold"].isna().all()
    assert raw["params.threshold"].dtype == object  # as stored
    assert runs["leader"].dtype == "Int64"
    assert not [c for c in runs.columns if runs[c].dtype == object and runs[c].isna().all()]
    # values unchanged: the same cells are missing, the others are equal
    for name in raw.columns:
        a, b = raw[name], runs[name]
        assert (a.isna() == b.isna()).all(), name
        assert (a[a.notna()].astype(object) == b[b.notna()].astype(object)).all(), name


def test_tidy_joins_every_metric_row_to_its_run(results) -> None:
    tidy = results.tidy()
    assert len(tidy) == len(results.metrics)
    assert list(tidy.columns[:3]) == ["run_id", "primitive", "topology"]
    assert list(tidy.columns[-3:]) == ["time", "metric", "value"]
    by_run = results.runs.set_index("run_id")
    assert (tidy["seed"].to_numpy() == by_run.loc[tidy["run_id"], "seed"].to_numpy()).all()
    one = results.tidy("candidates", columns=["candidates_final"])
    assert set(one["metric"]) == {"candidates"}
    assert set(one["primitive"]) == {"leader_election"}
    final = one.sort_values("time").groupby("run_id")["value"].last()
    assert (final == one.groupby("run_id")["candidates_final"].first()).all()
    mean = one.groupby(["topology", "time"])["value"].mean()
    assert set(mean.index.get_level_values("topology")) == {
        "intel_lab",
        "random_disc n=8 radius=1.2",
    }


def test_labels_of_hand_built_tables() -> None:
    runs = pd.DataFrame(
        {
            "topology.kind": ["random_disc", "graphml", None],
            "topology.n": [50.0, np.nan, np.nan],
            "topology.path": [None, "lab.graphml", None],
        }
    )
    assert topology_labels(runs).tolist() == [
        "random_disc n=50",
        "graphml path=lab.graphml",
        "unknown",
    ]
    assert topology_labels(pd.DataFrame({"x": [1]})).tolist() == ["unknown"]


def test_a_hand_built_directory_loads(tmp_path: Path) -> None:
    folder = tmp_path / "r"
    folder.mkdir()
    pd.DataFrame({"run_id": ["a"], "status": ["ok"], "leader": [None]}).to_parquet(
        folder / "runs.parquet"
    )
    pd.DataFrame({"run_id": ["a"], "time": [0.0], "metric": ["m"], "value": [1.0]}).to_parquet(
        folder / "metrics.parquet"
    )
    res = load_results(folder)
    assert res.runs["topology"].tolist() == ["unknown"]
    assert res.runs["leader"].dtype == np.float64
    assert res.tidy()["value"].tolist() == [1.0]
