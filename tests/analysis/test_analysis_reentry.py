"""Smoke test of ``analysis/reentry.py`` on a hand-built results directory (no simulation)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pandas as pd
import pytest

pytest.importorskip("matplotlib")

REPO_ROOT = Path(__file__).resolve().parents[2]


def load_script():
    path = REPO_ROOT / "analysis" / "reentry.py"
    spec = importlib.util.spec_from_file_location("analysis_reentry", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_reentry_script_writes_table_and_figure(tmp_path):
    script = load_script()
    folder = tmp_path / "results" / "reentry_intel_lab"
    folder.mkdir(parents=True)
    rows = []
    for delay in (0, 1):
        for t_ref in (5, 20):
            for seed in range(4):
                bad = t_ref == 5 and seed < 2 + delay  # 2 or 3 of 4 runs re-enter and fail
                rows.append(
                    {
                        "run_id": f"{delay}-{t_ref}-{seed}",
                        "replicate": seed,
                        "seed": seed,
                        "status": "ok",
                        "error": None,
                        "wall_s": 0.1,
                        "version": "0",
                        "config_hash": "x",
                        "primitive": "leader_election",
                        "channel.delay": delay,
                        "params.t_ref": t_ref,
                        "params.t_activate": 1,
                        "reentries": 50 if bad else 0,
                        "leader_found": not bad,
                    }
                )
    pd.DataFrame(rows).to_parquet(folder / "runs.parquet")
    pd.DataFrame({"run_id": [], "time": [], "metric": [], "value": []}).to_parquet(
        folder / "metrics.parquet"
    )
    out = tmp_path / "out"
    assert script.main([str(tmp_path / "results"), "-o", str(out)]) == 0
    table = pd.read_csv(out / "reentry.csv")
    row = table[(table["delay"] == 1) & (table["t_ref"] == 5)].iloc[0]
    assert (row["reentrant_runs"], row["failed_runs"], row["failed_with_reentry"]) == (3, 3, 3)
    assert row["lossless_bound"] == 7.0  # intel_lab, delay 1 (docs/waves.md)
    assert "3/4 (75 %" in (out / "reentry.md").read_text()
    assert (out / "reentry_intel_lab.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
