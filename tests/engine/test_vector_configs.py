"""The shipped configs give the same runs under both engines (reduced: shorter, fewer).

Every config of ``experiments/`` either validates with ``engine = "vector"`` or is
refused with a message naming what the vector engine does not model; the ones it
supports give equal ``runs`` rows and metric series to the SimPy engine on a few of
their sweep points over a shortened horizon. The full check (every run, full horizon)
is made by hand with ``wospp run CONFIG --engine vector`` and a table comparison.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pandas as pd
import pytest

from wospp_des.engine.simulation import parse_horizon
from wospp_des.errors import ConfigError
from wospp_des.experiment.runner import run_experiment, run_one
from wospp_des.experiment.validate import load_config, parse_config

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"
#: Configs the vector engine runs (DESIGN section 8); the others move agents.
SUPPORTED = {
    "quickstart",
    "angular_resolution",
    "fig06_localize_object",
    "fig07_swarm_center",
    "fig10_periphery",
    "fig04_leader_election",
    "fig05_synchronization",
    "fig08_size_estimation",
    "fig08_size_correction",
    "fig09_size_estimation",
    "fig09_size_correction",
    "resilience",
    "resilience_dense",
    "reentry_intel_lab",
    "resilience_bursty",
    "energy_intel_lab",
}


def _reduced(spec, steps: float):
    exp = dict(spec.config["experiment"])
    tp_max = spec.config["params"].get("tp_max", 1000)
    exp["horizon"] = min(parse_horizon(exp["horizon"], tp_max), steps)
    return dataclasses.replace(spec, config={**spec.config, "experiment": exp})


def _with_engine(spec, engine: str):
    exp = {**spec.config["experiment"], "engine": engine}
    return dataclasses.replace(spec, config={**spec.config, "experiment": exp})


def _same_row(a: dict, b: dict) -> None:
    assert a["status"] == b["status"] == "ok", (a.get("error"), b.get("error"))
    assert (a["engine"], b["engine"]) == ("simpy", "vector")  # the engines asked for
    keys = [k for k in a if k not in ("wall_s", "engine")]
    assert keys == [k for k in b if k not in ("wall_s", "engine")]
    for k in keys:
        x, y = a[k], b[k]
        assert type(x) is type(y), (k, x, y)
        assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), (k, x, y)


@pytest.mark.parametrize("path", sorted(EXPERIMENTS.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_config_runs_the_same_on_both_engines(path):
    name = path.stem
    if name not in SUPPORTED:
        with pytest.raises(ConfigError, match="vector engine does not model"):
            load_config(path, engine="vector")
        return
    vector = load_config(path, engine="vector")
    simpy = load_config(path)
    assert vector.config_hash == simpy.config_hash
    specs = list(simpy.runs())
    picks = sorted({0, len(specs) // 2, len(specs) - 1})
    for i in picks:
        spec = _reduced(specs[i], 600)
        a = run_one(_with_engine(spec, "simpy"))
        b = run_one(_with_engine(spec, "vector"))
        _same_row(a.row, b.row)
        pd.testing.assert_frame_equal(a.metrics, b.metrics)


def test_results_tables_are_the_same_and_record_the_engine_of_each_run(tmp_path):
    text = (EXPERIMENTS / "quickstart.toml").read_text()
    text = text.replace('horizon = "10 tp_max"', 'horizon = "3 tp_max"').replace(
        "seeds = 4", "seeds = 2"
    )
    tables = {}
    for engine in ("simpy", "vector"):
        exp = parse_config(text, path=EXPERIMENTS / "quickstart.toml", engine=engine)
        out = tmp_path / engine
        run_experiment(exp, out, workers=1, progress=False)
        runs = pd.read_parquet(out / "runs.parquet").sort_values("run_id", ignore_index=True)
        metrics = pd.read_parquet(out / "metrics.parquet")
        metrics = metrics.sort_values(["run_id", "time", "metric"], ignore_index=True)
        tables[engine] = (runs, metrics)
    (ra, ma), (rb, mb) = tables["simpy"], tables["vector"]
    assert "experiment.engine" not in ra.columns  # the SimPy engine asked: no column
    assert set(rb["experiment.engine"]) == {"vector"}
    assert set(ra["engine"]) == {"simpy"} and set(rb["engine"]) == {"vector"}
    pd.testing.assert_frame_equal(
        ra.drop(columns=["wall_s", "engine"]),
        rb.drop(columns=["wall_s", "experiment.engine", "engine"]),
    )
    pd.testing.assert_frame_equal(ma, mb)


def test_engine_key_is_validated(tmp_path):
    text = (EXPERIMENTS / "quickstart.toml").read_text()
    bad = text.replace('name = "quickstart"', 'name = "quickstart"\nengine = "numba"')
    with pytest.raises(ConfigError, match=r"experiment\.engine.*numba"):
        parse_config(bad)
    ok = text.replace('name = "quickstart"', 'name = "quickstart"\nengine = "vector"')
    exp = parse_config(ok, path=EXPERIMENTS / "quickstart.toml")
    assert exp.points[0].columns["experiment.engine"] == "vector"
    swept = text + '"experiment.engine" = ["simpy", "vector"]\n'
    with pytest.raises(ConfigError, match="engine"):
        parse_config(swept)


def test_command_line_engine_flag(tmp_path, capsys):
    from wospp_des.cli.main import main

    config = EXPERIMENTS / "fig06_localize_object.toml"
    assert main(["run", str(config), "--engine", "vector", "--dry-run"]) == 0
    capsys.readouterr()
    aggregation = EXPERIMENTS / "fig11_aggregation.toml"
    assert main(["run", str(aggregation), "--engine", "vector", "--dry-run"]) == 2
    assert "locomotion" in capsys.readouterr().err
