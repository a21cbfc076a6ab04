"""Smoke tests of the scripts in ``analysis/`` on small hand-built results directories.

No simulation runs: the directories are written with ``pandas.to_parquet`` in the shape
of the result contract, with the columns each script reads. The folder is not a
package: :func:`runpy.run_path` executes a script under a name of its own (not
``__main__``, so it does not run its command line) and the test calls the ``main(argv)``
that ``python analysis/<script>.py RESULTS -o OUT`` would call, in this process.
"""

from __future__ import annotations

import itertools
import runpy
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("matplotlib")

REPO_ROOT = Path(__file__).resolve().parents[2]
PNG = b"\x89PNG\r\n\x1a\n"


def script(name: str, root: Path, out: Path) -> int:
    """The exit status of ``python analysis/<name>.py ROOT -o OUT``, run in this process."""
    namespace = runpy.run_path(str(REPO_ROOT / "analysis" / f"{name}.py"), run_name=name)
    return namespace["main"]([str(root), "-o", str(out)])


def write_dir(folder: Path, runs: list[dict], metrics: list[tuple]) -> Path:
    """A results directory with the given runs and ``(run_id, time, metric, value)`` rows."""
    folder.mkdir(parents=True)
    frame = pd.DataFrame(runs)
    base = {"status": "ok", "error": None, "seed": 1, "wall_s": 0.1, "version": "0"}
    for key, value in base.items():
        frame[key] = value
    frame.to_parquet(folder / "runs.parquet")
    pd.DataFrame(metrics, columns=["run_id", "time", "metric", "value"]).to_parquet(
        folder / "metrics.parquet"
    )
    return folder


def is_png(path: Path) -> bool:
    return path.is_file() and path.stat().st_size > 1000 and path.read_bytes()[:8] == PNG


def test_figures_draws_every_figure_it_has_results_for(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    common = {"topology.kind": "random_disc", "experiment.horizon": "3 tp_max"}
    sync_runs, sync_metrics = [], []
    size_runs, size_metrics = [], []
    for rep in range(3):
        run = f"s{rep}"
        sync_runs.append(
            {
                "run_id": run,
                "replicate": rep,
                "primitive": "synchronization",
                "topology.n": 15,
                "topology.radius": 1.67,
                "params.t_ref": 20,
                "params.tp_max": 100,
                "dphi_max_final": 0.25 + 0.01 * rep,
                "time_to_sync": 30.0 + rep,
                **common,
            }
        )
        sync_metrics += [(run, float(t), "dphi_max", 4.0 if t < 30 else 0.25) for t in range(60)]
        run = f"n{rep}"
        size_runs.append(
            {
                "run_id": run,
                "replicate": rep,
                "primitive": "size_estimation",
                "topology.n": 50,
                "topology.radius": 3.34,
                "params.t_ref": 5,
                "params.tp_max": 1000,
                "params.expiry": "defer",
                "n_est_mean": 31.0 + rep,
                "n_true": 50,
                **common,
            }
        )
        for t in range(0, 20_001, 100):
            size_metrics.append((run, float(t), "n_est_mean", 31 * (1 - np.exp(-t / 1000))))
            size_metrics.append((run, float(t), "n_est_std", 2.0))
    grid_runs = []
    for n, tp in itertools.product([10, 30], [100, 1500]):
        for rep in range(2):
            grid_runs.append(
                {
                    "run_id": f"g{n}-{tp}-{rep}",
                    "replicate": rep,
                    "topology.n": n,
                    "params.tp_max": tp,
                    "params.t_ref": 5,
                    "n_err_pct": 10 + rng.normal(),
                }
            )
    root = tmp_path / "results"
    write_dir(root / "fig05_synchronization", sync_runs, sync_metrics)
    write_dir(root / "fig08_size_estimation", size_runs, size_metrics)
    corrected = [{**run, "n_est_corr_mean": 49.0 + run["replicate"]} for run in size_runs]
    corr_metrics = [
        (r, t, "n_est_corr_mean", 49.0) for r, t, m, _ in size_metrics if m == "n_est_mean"
    ]
    write_dir(root / "fig08_size_correction", corrected, corr_metrics)
    grid = write_dir(root / "fig09_size_estimation", grid_runs, [])
    (grid / "manifest.json").write_text('{"sweep_keys": ["topology.n", "params.tp_max"]}')
    out = tmp_path / "out"
    assert script("paper_figures", root, out) == 0
    names = {p.name for p in out.glob("*.png")}
    assert names == {
        "fig05_synchronization.png",
        "fig08_size_estimation.png",
        "fig09_size_estimation.png",
    }
    assert all(is_png(p) for p in out.glob("*.png"))
    numbers = pd.read_csv(out / "numbers.csv")
    dphi = numbers[numbers["quantity"].str.startswith("Δφ_max")].iloc[0]
    assert dphi["mean"] == pytest.approx(0.26)
    corr = numbers[numbers["quantity"].str.startswith("corrected N_est")].iloc[0]
    assert corr["mean"] == pytest.approx(50.0)
    assert script("paper_figures", tmp_path / "empty", out) == 1


def test_resilience_finds_the_first_significantly_worse_loss(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    runs = []
    for kind, loss, rep in itertools.product(
        ["random_disc", "intel_lab"], [0.0, 0.3, 0.6], range(6)
    ):
        # the disc degrades from loss 0.6 on; the lab never does
        drop = 10.0 if (kind == "random_disc" and loss >= 0.6) else 0.0
        runs.append(
            {
                "run_id": f"{kind}-{loss}-{rep}",
                "replicate": rep,
                "primitive": "size_estimation",
                "topology.kind": kind,
                "topology.n": 50.0 if kind == "random_disc" else np.nan,
                "topology.radius": 3.34 if kind == "random_disc" else np.nan,
                "channel.p_loss": loss,
                "n_est_mean": 30.0 - drop + rng.normal(0, 0.5),
                "pings_sent": 1000,
                "pings_lost": int(1000 * loss),
                "horizon": 20_000.0,
                "n_agents": 50,
                "params.t_ref": 5,
                "params.tp_max": 1000,
            }
        )
    root = tmp_path / "results"
    write_dir(root / "resilience", runs, [])
    out = tmp_path / "out"
    assert script("resilience", root, out) == 0
    table = pd.read_csv(out / "resilience.csv").set_index("topology")
    assert table.loc["disc N=50 R_s=3.34", "x_first_worse"] == 0.6
    assert np.isnan(table.loc["intel_lab", "x_first_worse_bonferroni"])
    assert is_png(out / "resilience_size_estimation.png")
    assert "Welch" in (out / "resilience.md").read_text()


def test_size_correction_calibrates_on_half_and_reports_held_out(tmp_path: Path) -> None:
    runs = []
    for n, tp, margin, rep in itertools.product([10, 20, 30], [100, 200, 300], [2, 4], range(2)):
        bias = 0.02 if margin == 4 else 0.1
        runs.append(
            {
                "run_id": f"{n}-{tp}-{margin}-{rep}",
                "replicate": rep,
                "topology.n": n,
                "params.tp_max": tp,
                "params.quiet_margin": margin,
                "n_true": n,
                "n_est_mean": n * 0.7,
                "n_est_corr_mean": n * (1 + bias),
                "n_est_corr_valid": 1.0,
            }
        )
    root = tmp_path / "results"
    write_dir(root / "fig09_size_correction", runs, [])
    out = tmp_path / "out"
    assert script("calibrate_size_correction", root, out) == 0
    text = (out / "size_correction.md").read_text()
    assert "Quiet margin calibrated: 4 steps" in text
    assert "| quiet-gap correction | 4/4 | 2.0 % |" in text
    for name in ("size_raw", "size_corrected", "size_corrected_heldout", "size_deadtime"):
        assert is_png(out / f"{name}.png")


def test_scripts_take_any_results_folder(tmp_path: Path) -> None:
    """A results directory of any name is found by its experiment name, or read as given."""
    runs, metrics = [], []
    for rep in range(3):
        runs.append(
            {
                "run_id": f"s{rep}",
                "replicate": rep,
                "primitive": "synchronization",
                "topology.kind": "random_disc",
                "topology.n": 15,
                "topology.radius": 1.67,
                "params.t_ref": 20,
                "params.tp_max": 100,
                "dphi_max_final": 0.3,
                "time_to_sync": 20.0 + rep,
                "experiment.horizon": "3 tp_max",
            }
        )
        metrics += [(f"s{rep}", float(t), "dphi_max", 0.3) for t in range(0, 300, 10)]
    mine = write_dir(tmp_path / "somewhere" / "my_sync_run", runs, metrics)
    (mine / "manifest.json").write_text('{"name": "fig05_synchronization"}')
    out = tmp_path / "out"
    assert script("paper_figures", mine, out) == 0  # the directory itself
    assert {p.name for p in out.glob("*.png")} == {"fig05_synchronization.png"}
    out2 = tmp_path / "out2"
    assert script("paper_figures", tmp_path / "somewhere", out2) == 0  # a folder holding it
    assert (out2 / "fig05_synchronization.png").is_file()

    lossy = [
        {**run, "run_id": f"{run['run_id']}-{loss}", "channel.p_loss": loss}
        for run in runs
        for loss in (0.0, 0.5)
    ]
    for run in lossy:
        run.update(primitive="size_estimation", n_est_mean=30.0 - 10 * run["channel.p_loss"])
        run.update(pings_sent=100, pings_lost=50, horizon=300.0, n_agents=15)
    sweep = write_dir(tmp_path / "loss_sweep_2024", lossy, [])
    out3 = tmp_path / "out3"
    assert script("resilience", sweep, out3) == 0
    table = pd.read_csv(out3 / "resilience.csv")
    assert set(table["primitive"]) == {"size_estimation"}
    assert (out3 / "resilience_size_estimation.png").is_file()
