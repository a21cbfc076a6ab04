"""``[radio]`` in configs: checks, refusals, runs, and no change with an ideal radio."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from wospp_des.cli.main import main
from wospp_des.engine.radio import RADIO_COUNTERS
from wospp_des.experiment.one_run import run_one
from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.validate import parse_config

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS = ROOT / "experiments"

BASE = """
[experiment]
horizon = 300
seeds = 2
{experiment}
[primitive]
name = "swarm_center"
[params]
t_ref = 5
tp_max = 40
[topology]
kind = "random_disc"
n = 30
radius = 1.6
{topology}
{sections}
"""


def text(experiment: str = "", sections: str = "", topology: str = "") -> str:
    return BASE.format(experiment=experiment, sections=sections, topology=topology)


@pytest.mark.parametrize(
    ("radio", "key"),
    [
        ("airtime = -1", "radio.airtime"),
        ("airtime = nan", "radio.airtime"),
        ("capture_db = -0.5", "radio.capture_db"),
        ("capture_db = nan", "radio.capture_db"),
        ('collisions = "collide"', "radio.collisions"),
        ("airtime_s = 0.004", "radio.airtime_s"),
        ("half_duplex = 1", "radio.half_duplex"),
    ],
)
def test_bad_radio_exits_2_naming_the_key(tmp_path, capsys, radio, key):
    path = tmp_path / "radio.toml"
    path.write_text(text(sections=f"[radio]\n{radio}"))
    assert main(["run", str(path), "--dry-run"]) == 2
    assert key in capsys.readouterr().err


@pytest.mark.parametrize(
    ("radio", "key"),
    [
        ("airtime = 0.5", "radio.airtime"),
        ('collisions = "superpose"', "radio.collisions"),
        ('collisions = "destroy"', "radio.collisions"),
        ("half_duplex = true", "radio.half_duplex"),
    ],
)
def test_vector_engine_refuses_the_radio_by_name(tmp_path, capsys, radio, key):
    path = tmp_path / "radio.toml"
    path.write_text(text(experiment='engine = "vector"', sections=f"[radio]\n{radio}"))
    assert main(["run", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert key in err and "vector" in err


def test_auto_engine_runs_a_radio_on_simpy():
    exp = parse_config(
        text(experiment='engine = "auto"', sections='[radio]\ncollisions = "destroy"')
    )
    out = run_one(next(exp.runs()))
    assert out.ok and out.row["engine"] == "simpy"
    assert out.row["pings_destroyed"] > 0


IDEAL = """
[radio]
airtime = 0
collisions = "none"
capture_db = 3
half_duplex = false
"""


@pytest.mark.parametrize("name", ["quickstart.toml", "fig07_swarm_center.toml"])
def test_an_ideal_radio_changes_no_result_of_a_shipped_config(name):
    """The radio's path with every default gives the tables of no radio, bit for bit."""
    source = (EXPERIMENTS / name).read_text()
    source = source.replace('horizon = "20 tp_max"', 'horizon = "3 tp_max"')
    plain = parse_config(source, path=EXPERIMENTS / name)
    radio = parse_config(source + IDEAL, path=EXPERIMENTS / name)
    specs, seen = [], set()
    for a, b in zip(plain.runs(), radio.runs(), strict=True):  # one run per primitive
        kind = (a.columns["primitive"], a.columns["topology.kind"])
        if kind not in seen:
            seen.add(kind)
            specs.append((a, b))
    for a, b in specs[:4]:
        out_a, out_b = run_one(a), run_one(b)
        assert out_a.ok and out_b.ok
        pd.testing.assert_frame_equal(
            out_a.metrics.drop(columns="run_id"), out_b.metrics.drop(columns="run_id")
        )
        skip = {"run_id", "config_hash", "wall_s"}
        same = [k for k in out_a.row if k not in skip]
        assert {k: out_a.row[k] for k in same} == {k: out_b.row[k] for k in same}
        extra = set(out_b.row) - set(out_a.row)
        assert set(RADIO_COUNTERS) | {"radio.collisions", "radio.airtime"} <= extra
        assert out_b.row["bearings_lost"] == out_b.row["pings_destroyed"] == 0


def test_shipped_configs_have_no_radio_columns():
    for path in sorted(EXPERIMENTS.glob("*.toml")):
        cols = parse_config(path.read_text(), path=path).points[0].columns
        assert not [c for c in cols if c.startswith("radio.")]


def test_log_normal_powers_capture_some_superposed_pings():
    """Log-normal links give powers: with a small margin some groups are captured."""
    topo = 'link_model = "log_normal"\nd50 = 1.2\nsigma_db = 6'

    def lost(capture_db: float) -> int:
        sections = f'[radio]\ncollisions = "superpose"\ncapture_db = {capture_db}'
        exp = parse_config(text(sections=sections, topology=topo))
        return run_one(next(exp.runs())).row["bearings_lost"]

    # a margin of 0 dB: the strongest always captures (ties aside); a huge margin: none
    assert lost(1000) > 0
    assert lost(0) < lost(1000)


def test_radio_runs_do_not_depend_on_the_worker_count(tmp_path):
    source = text(
        sections='[radio]\nairtime = 0.5\ncollisions = "superpose"\nhalf_duplex = true\n'
        '[sweep]\n"radio.collisions" = ["superpose", "destroy"]',
    )
    tables = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        run_experiment(parse_config(source), out, workers=workers, progress=False)
        runs = pd.read_parquet(out / "runs.parquet").drop(columns="wall_s")
        tables.append(runs.sort_values("run_id").reset_index(drop=True))
    pd.testing.assert_frame_equal(tables[0], tables[1])
    assert (tables[0]["pings_concurrent"] > 0).all()
    destroyed = tables[0].loc[tables[0]["radio.collisions"] == "destroy", "pings_destroyed"]
    assert (destroyed > 0).all()
