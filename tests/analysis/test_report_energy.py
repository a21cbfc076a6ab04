"""The report's energy section: drawn for runs with energy columns, absent otherwise."""

from __future__ import annotations

import pytest

from wospp_des.analysis import write_report
from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.validate import parse_config

CONFIG = """
[experiment]
name = "energy"
seeds = 2
horizon = 200
{time_unit}
[primitive]
name = "synchronization"
[params]
t_ref = 4
tp_max = 20
[topology]
kind = "random_disc"
n = 8
radius = 1.6
[sweep]
"params.t_ref" = [2, 8]
{energy}
"""

ENERGY = '[energy]\nprofile = "cc2420"\nping_s = 0.0004\nsleep_refractory = true'


@pytest.mark.parametrize("with_energy", [True, False])
def test_energy_figure_only_with_energy_columns(tmp_path, with_energy):
    text = CONFIG.format(
        time_unit='time_unit = "1 ms"' if with_energy else "",
        energy=ENERGY if with_energy else "",
    )
    results = tmp_path / "results"
    run_experiment(parse_config(text), results, workers=1, progress=False)
    written = write_report(results, tmp_path / "report")
    names = {p.name for p in written}
    report = (tmp_path / "report" / "report.md").read_text()
    assert ("energy.png" in names) is with_energy
    assert ("## Energy" in report) is with_energy
