"""Tests of ``analysis/sync_clock.py`` and ``analysis/energy_intel_lab.py`` on hand-built results.

No simulation runs: the results directories are written with ``pandas.to_parquet`` in
the shape of the result contract, with broadcast times and energies chosen so that the
expected spreads (µs) and energies per hour are worked out by hand.
"""

from __future__ import annotations

import math
import runpy
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("matplotlib")

REPO_ROOT = Path(__file__).resolve().parents[2]
PNG = b"\x89PNG\r\n\x1a\n"
BASE = {"status": "ok", "error": None, "seed": 1, "wall_s": 0.1, "version": "0"}


def load(name: str) -> dict:
    """The namespace of ``analysis/<name>.py`` (its command line not run)."""
    return runpy.run_path(str(REPO_ROOT / "analysis" / f"{name}.py"), run_name=name)


def write_dir(folder: Path, runs: list[dict], traces: list[tuple] | None = None) -> Path:
    """A results directory with these runs, no metric series and the given broadcasts."""
    folder.mkdir(parents=True)
    frame = pd.DataFrame(runs)
    for key, value in BASE.items():
        frame[key] = value
    frame.to_parquet(folder / "runs.parquet")
    pd.DataFrame({"run_id": [], "time": [], "metric": [], "value": []}, dtype=float).astype(
        {"run_id": str, "metric": str}
    ).to_parquet(folder / "metrics.parquet")
    if traces is not None:
        pd.DataFrame(traces, columns=["run_id", "time", "agent", "event"]).to_parquet(
            folder / "traces.parquet"
        )
    return folder


def test_last_wave_skips_the_wave_the_horizon_cuts() -> None:
    last_wave = load("sync_clock")["last_wave"]
    # Waves at 0, 1000 and 2000 (tp_max 1000); the one at 2000 starts 400 before the
    # horizon 2400 and is skipped; the wave at 1000 spans 1000.5 .. 1003.5.
    times = np.array([0.0, 2.0, 1003.5, 1000.5, 1001.0, 2000.0, 2001.0])
    agents = np.array([0, 1, 2, 0, 1, 0, 1])
    spread, casts, distinct = last_wave(times, agents, 1000.0, 2400.0)
    assert spread == pytest.approx(3.0)
    assert (casts, distinct) == (3, 3)
    # With a horizon of 2600 the wave at 2000 is complete and taken.
    assert last_wave(times, agents, 1000.0, 2600.0) == (pytest.approx(1.0), 2, 2)
    assert math.isnan(last_wave(np.array([]), np.array([]), 1000.0, 10.0)[0])


def test_sync_clock_reports_the_spread_in_microseconds(tmp_path: Path) -> None:
    runs, traces = [], []
    for rep, jitter in [(rep, jitter) for rep in range(3) for jitter in (0.0, 0.1)]:
        run = f"r{rep}{int(jitter * 10)}"
        # Three agents; in the last complete wave (at 1000) agent 2 fires 0.25 + 0.05 rep
        # units after agent 0: at time_unit "1 ms" that is 250 + 50 rep µs.
        gap = 0.25 + 0.05 * rep
        traces += [(run, 1.0, a, "broadcast") for a in range(3)]
        traces += [(run, 1000.0, 0, "broadcast"), (run, 1000.1, 1, "broadcast")]
        traces += [(run, 1000.0 + gap, 2 if rep < 2 else 1, "broadcast")]
        traces += [(run, 1000.0, 0, "relay"), (run, 1020.0, 1, "hear")]
        runs.append(
            {
                "run_id": run,
                "replicate": rep,
                "primitive": "synchronization",
                "topology.kind": "intel_lab",
                "clock.drift_ppm.sd": 10.0,
                "clock.jitter": jitter,
                "clock.tick": 0.0,
                "params.tp_max": 1000,
                "params.t_activate": 1.0,
                "experiment.time_unit": "1 ms",
                "horizon": 1800.0,
                "n_agents": 3,
                # 2 pi * 0.001 rad is 1 unit of tp_max = 1000: 1000 µs.
                "dphi_max_final": 2 * math.pi * 0.001,
            }
        )
    root = write_dir(tmp_path / "sync_clock", runs, traces)
    out = tmp_path / "out"
    assert load("sync_clock")["main"]([str(root), "-o", str(out)]) == 0
    table = pd.read_csv(out / "sync_clock.csv")
    assert len(table) == 2
    for row in table.itertuples(index=False):
        assert row.runs == 3
        assert row.spread_us == pytest.approx(np.mean([250.0, 300.0, 350.0]))
        assert row.spread_lo <= row.spread_us <= row.spread_hi
        assert row.spread_max_us == pytest.approx(350.0)
        # Replicate 2's last wave has agent 1 twice and agent 2 never: not whole.
        assert row.whole_waves == 2
        assert row.dphi_us == pytest.approx(1000.0)
    assert set(table["timers"]) == {"ideal", "jitter + tick"}
    assert (out / "sync_clock.png").read_bytes()[:8] == PNG
    assert "100 µs" in (out / "sync_clock.md").read_text(encoding="utf-8")


def test_sync_clock_without_traces_exits_1(tmp_path: Path) -> None:
    runs = [{"run_id": "a", "replicate": 0, "primitive": "synchronization"}]
    root = write_dir(tmp_path / "sync_clock", runs)
    assert load("sync_clock")["main"]([str(root), "-o", str(tmp_path / "out")]) == 1


def test_energy_scales_to_one_hour_and_states_the_saving(tmp_path: Path) -> None:
    runs = []
    for prim in ("synchronization", "size_estimation"):
        for sleep in (False, True):
            for rep in range(3):
                # 2,000 units of 1 ms = 2 s: J per hour = energy * 1800.
                energy = (0.1 if not sleep else 0.075) + 0.001 * rep
                runs.append(
                    {
                        "run_id": f"{prim}{sleep}{rep}",
                        "replicate": rep,
                        "primitive": prim,
                        "energy.sleep_refractory": sleep,
                        "experiment.time_unit": "1 ms",
                        "horizon": 2000.0,
                        "n_agents": 4,
                        "broadcasts": 16,
                        "energy_j_mean": energy,
                        "reentries": rep,
                    }
                )
    root = write_dir(tmp_path / "energy_intel_lab", runs)
    out = tmp_path / "out"
    assert load("energy_intel_lab")["main"]([str(root), "-o", str(out)]) == 0
    table = pd.read_csv(out / "energy_intel_lab.csv")
    assert len(table) == 4
    for row in table.itertuples(index=False):
        base = 0.075 if row.sleep_refractory else 0.1
        assert row.j_per_hour == pytest.approx((base + 0.001) * 1800)
        assert row.lo <= row.j_per_hour <= row.hi
        assert row.mw == pytest.approx(row.j_per_hour / 3.6)
        assert row.casts_per_s == pytest.approx(2.0)  # 16 / 4 agents / 2 s
        expected = 0.0 if not row.sleep_refractory else 1 - 0.076 / 0.101
        assert row.saving == pytest.approx(expected)
        assert row.reentries == pytest.approx(1.0)  # mean of 0, 1, 2
    assert (out / "energy_intel_lab.png").read_bytes()[:8] == PNG


def test_unit_seconds_reads_every_unit() -> None:
    unit_seconds = load("energy_intel_lab")["unit_seconds"]
    assert unit_seconds("1 ms") == pytest.approx(1e-3)
    assert unit_seconds("100 us") == pytest.approx(1e-4)
    assert unit_seconds("2 s") == pytest.approx(2.0)
    assert load("sync_clock")["unit_seconds"]("10 ns") == pytest.approx(1e-8)
