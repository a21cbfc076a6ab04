"""``experiment.time_unit`` and ``[energy]`` in configs: checks, runs, and no change without them."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pandas as pd
import pytest

from wospp_des.cli.main import main
from wospp_des.engine.time_unit import parse_time_unit
from wospp_des.errors import ConfigError
from wospp_des.experiment.batches import group_runs
from wospp_des.experiment.one_run import run_one
from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.validate import load_config, parse_config

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS = ROOT / "experiments"

BASE = """
[experiment]
horizon = 400
seeds = 2
{experiment}
[primitive]
name = "synchronization"
[params]
t_ref = 5
tp_max = 40
[topology]
kind = "random_disc"
n = 12
radius = 1.6
{sections}
"""


def config(experiment: str = "", sections: str = "", **kwargs):
    return parse_config(BASE.format(experiment=experiment, sections=sections), **kwargs)


@pytest.mark.parametrize(
    ("text", "seconds"),
    [("1 ms", 1e-3), ("100 us", 1e-4), ("100µs", 1e-4), ("1 s", 1.0), (" 2.5 ns ", 2.5e-9)],
)
def test_time_unit_lengths(text, seconds):
    assert parse_time_unit(text) == pytest.approx(seconds, rel=1e-15)


@pytest.mark.parametrize(
    "bad", ["1 ks", "ms", "1", "-1 ms", "0 ms", "1 MS", "1e999 s", 5, "1 ms x"]
)
def test_bad_time_unit_is_refused_by_name(bad):
    value = f'"{bad}"' if isinstance(bad, str) else str(bad)
    with pytest.raises(ConfigError, match=r"experiment\.time_unit") as info:
        config(experiment=f"time_unit = {value}")
    assert str(info.value).startswith("<config>:5: ")  # the line of the key


def test_energy_without_time_unit_says_to_set_it():
    with pytest.raises(ConfigError, match=r"set experiment\.time_unit"):
        config(sections='[energy]\nprofile = "cc2420"\nping_s = 0.0004')


def test_bad_energy_key_exits_2_naming_it(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    text = BASE.format(
        experiment='time_unit = "1 ms"', sections='[energy]\nprofile = "cc2420"\nping_s = -1'
    )
    path.write_text(text)
    assert main(["run", str(path), "--dry-run"]) == 2
    assert "energy.ping_s" in capsys.readouterr().err


def _energy_runs(engine: str, sleep: bool) -> pd.DataFrame:
    exp = config(
        experiment=f'time_unit = "1 ms"\nengine = "{engine}"',
        sections=f'[energy]\nprofile = "cc2420"\nping_s = 0.0004\nsleep_refractory = {str(sleep).lower()}',
    )
    return pd.DataFrame([run_one(spec).row for spec in exp.runs()])


def test_energy_columns_and_engines_agree():
    simpy = _energy_runs("simpy", True)
    vector = _energy_runs("vector", True)
    cols = ["energy_j_mean", "energy_j_max", "energy_j_total"]
    assert (simpy["status"] == "ok").all() and (vector["status"] == "ok").all()
    pd.testing.assert_frame_equal(simpy[cols], vector[cols])
    assert simpy["energy.profile"].eq("cc2420").all()
    assert simpy["experiment.time_unit"].eq("1 ms").all()
    # 12 agents alive for 0.4 s each at 3.6 V, drawing at most RX 18.8 mA
    assert (simpy["energy_j_total"] <= 12 * 0.4 * 3.6 * 18.8e-3 + 1e-12).all()
    awake = _energy_runs("simpy", False)
    # sleeping while refractory saves energy; listening throughout costs RX current
    assert (simpy["energy_j_total"] < awake["energy_j_total"]).all()
    assert awake["energy_j_mean"].to_numpy() == pytest.approx(
        (0.4 * 18.8e-3 * 3.6) - awake["broadcasts"].to_numpy() / 12 * 0.0004 * 1.4e-3 * 3.6
    )


def test_vector_energy_runs_are_not_batched():
    exp = config(
        experiment='time_unit = "1 ms"\nengine = "vector"',
        sections='[energy]\nprofile = "cc2420"\nping_s = 0.0004',
    )
    groups = group_runs(list(exp.runs()), 2)
    assert all(len(g) == 1 for g in groups)


#: (config_hash, first run_id) of shipped configs as the second edition gives them.
PINNED = {
    "quickstart.toml": ("6cb77591bc71d486", "3cc7fcdf370671e7"),
    "fig05_synchronization.toml": ("595413fa5a88167d", "7b854fb27590d5c9"),
    "resilience.toml": ("9df43c6ea52f6ecd", "479a3fa9447c6c8e"),
}


@pytest.mark.parametrize("name", sorted(PINNED))
def test_shipped_configs_keep_their_hash_and_run_ids(name):
    exp = load_config(EXPERIMENTS / name)
    assert (exp.config_hash, next(exp.runs()).run_id) == PINNED[name]


def test_no_shipped_config_without_the_sections_has_physical_columns():
    physical = ("energy", "clock")
    for path in sorted(EXPERIMENTS.glob("*.toml")):
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
        if any(k in raw for k in physical) or "time_unit" in raw["experiment"]:
            continue  # the physical-time studies use the sections on purpose
        exp = load_config(path)
        cols = exp.points[0].columns
        assert not [c for c in cols if c.startswith(("energy.", "clock.", "experiment.time_"))]


ZERO_SECTIONS = """
[energy]
profile = "cc2420"
ping_s = 0.0004
sleep_refractory = true

[clock]
drift_ppm = 0
walk_ppm = 0
jitter = 0
tick = 0
"""


@pytest.mark.parametrize("name", ["quickstart.toml", "resilience.toml"])
def test_zero_sections_change_no_result_of_a_shipped_config(name):
    """Energy accounting and an ideal clock leave a shipped config's results as they are."""
    text = (EXPERIMENTS / name).read_text()
    text = text.replace('horizon = "20 tp_max"', 'horizon = "3 tp_max"')  # short runs
    plain = parse_config(text, path=EXPERIMENTS / name)
    text = text.replace("[experiment]\n", '[experiment]\ntime_unit = "1 ms"\n', 1)
    physical = parse_config(text + ZERO_SECTIONS, path=EXPERIMENTS / name)
    specs, seen = [], set()
    for a, b in zip(plain.runs(), physical.runs(), strict=True):  # one run per primitive
        kind = (a.columns["primitive"], a.columns["topology.kind"])
        if kind not in seen:
            seen.add(kind)
            specs.append((a, b))
    for a, b in specs:
        assert a.seed == b.seed and a.point == b.point
        out_a, out_b = run_one(a), run_one(b)
        assert out_a.ok and out_b.ok
        pd.testing.assert_frame_equal(
            out_a.metrics.drop(columns="run_id"), out_b.metrics.drop(columns="run_id")
        )
        skip = {"run_id", "config_hash", "wall_s"}
        same = [k for k in out_a.row if k not in skip]
        assert {k: out_a.row[k] for k in same} == {k: out_b.row[k] for k in same}
        extra = set(out_b.row) - set(out_a.row)
        assert {"energy_j_mean", "energy_j_total", "energy.profile", "clock.drift_ppm"} <= extra


def test_vector_engine_refuses_clock_by_name(tmp_path, capsys):
    path = tmp_path / "clock.toml"
    path.write_text(BASE.format(experiment='engine = "vector"', sections="[clock]\ndrift_ppm = 10"))
    assert main(["run", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "clock" in err and "vector" in err


@pytest.mark.parametrize(
    ("clock", "key"),
    [
        ("drift_ppm = 1e6", "clock.drift_ppm"),
        ("drift_ppm = nan", "clock.drift_ppm"),
        ("jitter = -1", "clock.jitter"),
        ("tick = inf", "clock.tick"),
        ('drift_ppm = {dist = "gauss", sd = 2}', "clock.drift_ppm.dist"),
        ("drift = 3", "clock.drift"),
    ],
)
def test_bad_clock_exits_2_naming_the_key(tmp_path, capsys, clock, key):
    path = tmp_path / "clock.toml"
    path.write_text(BASE.format(experiment="", sections=f"[clock]\n{clock}"))
    assert main(["run", str(path), "--dry-run"]) == 2
    assert key in capsys.readouterr().err


def test_clock_runs_do_not_depend_on_the_worker_count(tmp_path):
    text = BASE.format(
        experiment="",
        sections='[clock]\ndrift_ppm = {dist = "normal", sd = 20000}\njitter = 0.5\ntick = 0.25\n'
        '[sweep]\n"clock.jitter" = [0, 0.5]',
    )
    tables = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        run_experiment(parse_config(text), out, workers=workers, progress=False)
        runs = pd.read_parquet(out / "runs.parquet").drop(columns="wall_s")
        tables.append(runs.sort_values("run_id").reset_index(drop=True))
    pd.testing.assert_frame_equal(tables[0], tables[1])
    assert tables[0]["dphi_max_final"].nunique() > 1


@pytest.mark.parametrize(
    ("section", "extra"),
    [
        ("clock", "[clock]\ndrift_ppm = 10"),
        ("energy", '[energy]\nprofile = "cc2420"\nping_s = 1e-4'),
    ],
)
def test_physical_sections_are_refused_for_interleaved_layers(section, extra):
    text = """
[experiment]
horizon = 100
time_unit = "1 ms"
[primitive]
name = "interleaved"
[params]
layers = [{primitive = "synchronization"}, {primitive = "size_estimation"}]
[topology]
kind = "random_disc"
n = 6
radius = 1.6
"""
    with pytest.raises(ConfigError, match="interleaved") as info:
        parse_config(text + extra)
    assert info.value.key == section
