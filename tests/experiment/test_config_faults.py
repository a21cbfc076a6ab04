"""The ``[faults]`` config section: validated with the rest, applied to every run."""

from __future__ import annotations

import pytest

from wospp_des.errors import ConfigError
from wospp_des.experiment.runner import run_one
from wospp_des.experiment.validate import load_config

CONFIG = """
[experiment]
name = "faults"
seeds = 1
horizon = "6 tp_max"
sample_every = 50

[primitive]
name = "size_estimation"

[params]
t_ref = 3
tp_max = 100

[topology]
kind = "random_disc"
n = 20
radius = 1.0

[faults]
{faults}
"""


def _write(tmp_path, faults):
    path = tmp_path / "faults.toml"
    path.write_text(CONFIG.format(faults=faults))
    return path


def test_fail_at_halves_the_swarm(tmp_path):
    exp = load_config(_write(tmp_path, 'fail_at = [{time = "3 tp_max", fraction = 0.5}]'))
    (spec,) = list(exp.runs())
    out = run_one(spec)
    assert out.row["status"] == "ok", out.row.get("error")
    assert out.row["n_true"] == 10


def test_bad_faults_key_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"faults\.toml.*fail_att"):
        load_config(_write(tmp_path, "fail_att = [{time = 10, fraction = 0.5}]"))


def test_pictures_apply_the_faults_once(tmp_path):
    # Applied twice, fraction 0.5 would leave 10 of the 40 agents instead of 20.
    from wospp_des.cli.pictures import run_for_pictures

    path = _write(tmp_path, 'fail_at = {time = "2 tp_max", fraction = 0.5}')
    path.write_text(path.read_text().replace("n = 20", "n = 40"))
    sim, result = run_for_pictures(path)
    assert len(sim.agents) == 40
    assert sum(agent.alive for agent in sim.agents) == 20
    assert result.summary["n_true"] == 20


def test_swept_faults_are_parameter_columns_of_the_runs(tmp_path):
    # the data dictionary promises every leaf of a point's config as a column: two
    # fractions of failing agents must not give two runs that look alike
    path = _write(tmp_path, "fail_at = {time = 50, fraction = 0.5}")
    path.write_text(path.read_text() + '\n[sweep]\n"faults.fail_at.fraction" = [0.25, 0.75]\n')
    rows = [run_one(spec).row for spec in load_config(path).runs()]
    assert [r["faults.fail_at.fraction"] for r in rows] == [0.25, 0.75]
    assert all(r["faults.fail_at.time"] == 50 for r in rows)
    assert [r["n_true"] for r in rows] == [15, 5]
    plain = load_config(_write(tmp_path, "")).runs()
    assert not any(k.startswith("faults") for spec in plain for k in spec.columns)
