"""Outcome rates, applicability of result columns and intervals that respect bounds.

The Wilson values are worked by hand from the closed form (z = 1.959964 at 95 %):
for ``k = 0`` the upper end is ``z² / (n + z²)``, for ``k = n`` the lower end is
``n / (n + z²)``, and for ``k = n / 2`` the interval is ``0.5 ± z·sqrt(1/(4n) +
z²/(4n²)) / (1 + z²/n)``. The report tests use hand-built results directories (no
simulation).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from wospp_des.analysis import write_report
from wospp_des.analysis.outcomes import (
    applicable_mask,
    bootstrap_mean_interval,
    interval_method,
    is_outcome_column,
    outcome_columns,
    success_counts,
    success_rates,
    wilson_interval,
)
from wospp_des.analysis.summaries import summarize

Z = 1.959963984540054


def test_wilson_interval_hand_worked_values():
    low, high = wilson_interval(0, 20)
    assert low == 0.0
    assert high == pytest.approx(Z * Z / (20 + Z * Z), abs=1e-12)  # 0.1611
    assert high == pytest.approx(0.1611, abs=1e-4)
    low, high = wilson_interval(14, 20)
    assert (low, high) == (pytest.approx(0.4810, abs=1e-4), pytest.approx(0.8545, abs=1e-4))
    low, high = wilson_interval(5, 10)
    assert (low, high) == (pytest.approx(0.2366, abs=1e-4), pytest.approx(0.7634, abs=1e-4))


def test_wilson_interval_of_every_run_succeeding_is_below_one_only_at_the_low_end():
    low, high = wilson_interval(10, 10)
    assert high == 1.0  # exactly, not 0.9999999
    assert low == pytest.approx(10 / (10 + Z * Z), abs=1e-12)  # 0.7225
    assert low < 1.0


def test_wilson_interval_narrows_at_lower_level_and_handles_no_runs():
    assert wilson_interval(3, 10, 0.9)[0] > wilson_interval(3, 10, 0.95)[0]
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(11, 10)
    with pytest.raises(ValueError, match="level"):
        wilson_interval(1, 10, 1.0)


def test_bootstrap_interval_stays_in_the_range_of_the_values_and_is_deterministic():
    values = np.array([0.0, 0.0, 0.0, 0.0, 9.0])
    t_half = sps.t.ppf(0.975, 4) * values.std(ddof=1) / math.sqrt(5)
    assert values.mean() - t_half < 0.0  # the t interval would go below 0
    low, high = bootstrap_mean_interval(values)
    assert 0.0 <= low <= values.mean() <= high <= 9.0
    assert (low, high) == bootstrap_mean_interval(values)
    assert all(math.isnan(v) for v in bootstrap_mean_interval(np.array([3.0])))


def test_interval_method_by_name_and_sign():
    assert interval_method("n_est_deviation_pct", [1.0, 2.0]) == "t"
    assert interval_method("time_to_sync", [0.0, 5.0, np.nan]) == "bootstrap"
    assert interval_method("candidates_final", [0, 1, 2]) == "bootstrap"
    assert interval_method("some_signed_metric", [-1.0, 2.0]) == "t"


def mixed_runs() -> pd.DataFrame:
    """Leader election (4 runs, 3 with one leader) next to synchronisation (2 runs)."""
    leader = {
        "primitive": "leader_election",
        "leader_found": [True, True, True, False],
        "time_to_one_leader": [10.0, 12.0, 14.0, np.nan],
        "synced": [None] * 4,
        "time_to_sync": [np.nan] * 4,
    }
    sync = {
        "primitive": "synchronization",
        "leader_found": [None] * 2,
        "time_to_one_leader": [np.nan] * 2,
        "synced": [True, False],
        "time_to_sync": [50.0, np.nan],
    }
    frames = [pd.DataFrame(leader), pd.DataFrame(sync)]
    runs = pd.concat(frames, ignore_index=True)
    runs["leader_found"] = runs["leader_found"].astype(object)
    runs["synced"] = runs["synced"].astype(object)
    runs["run_id"] = [f"r{i}" for i in range(len(runs))]
    runs["status"] = "ok"
    return runs


def test_applicability_tells_not_applicable_from_never_reached():
    runs = mixed_runs()
    leader = applicable_mask(runs, "time_to_one_leader")
    assert leader.tolist() == [True] * 4 + [False] * 2
    assert applicable_mask(runs, "time_to_sync").tolist() == [False] * 4 + [True] * 2
    assert applicable_mask(runs, "leader_found").tolist() == leader.tolist()
    # without a companion: by primitive
    runs["candidates_final"] = [1, 1, 1, 2, np.nan, np.nan]
    assert applicable_mask(runs, "candidates_final").tolist() == leader.tolist()
    assert not applicable_mask(runs, "no_such_column").any()


def test_outcome_columns_and_success_counts_skip_other_primitives():
    runs = mixed_runs()
    assert outcome_columns(runs) == ["leader_found", "synced"]
    assert is_outcome_column(runs["synced"])
    assert not is_outcome_column(runs["time_to_sync"])
    assert success_counts(runs["leader_found"]) == (3, 4)
    assert success_counts(runs["synced"]) == (1, 2)
    table = success_rates(runs, "leader_found", ["primitive"])
    row = table[table["primitive"] == "leader_election"].iloc[0]
    assert (row["successes"], row["n"], row["rate"]) == (3, 4, 0.75)
    assert (row["ci_low"], row["ci_high"]) == wilson_interval(3, 4)
    assert table.loc[table["primitive"] == "synchronization", "n"].item() == 0


def write_mixed_results(folder: Path) -> Path:
    """Two loss values; leader election (10 seeds) and synchronisation (4 seeds) per value.

    At p_loss = 0 every leader-election run finds its leader; at 0.5, 7 of 10 do, the
    times are 0 except one large one (a t interval would go below 0), and
    ``reentries`` is 0 in all but one run.
    """
    rows = []
    for p_loss in (0.0, 0.5):
        for seed in range(10):
            found = p_loss == 0.0 or seed < 7
            time = (90.0 if seed == 0 else 0.0) if found else np.nan
            rows.append(
                {
                    "primitive": "leader_election",
                    "channel.p_loss": p_loss,
                    "seed": seed,
                    "leader_found": found,
                    "synced": None,
                    "time_to_one_leader": time,
                    "time_to_sync": np.nan,
                    "reentries": 30 if seed == 0 else 0,
                    "leader": 5 + seed if found else np.nan,  # a node id
                }
            )
        for seed in range(4):
            rows.append(
                {
                    "primitive": "synchronization",
                    "channel.p_loss": p_loss,
                    "seed": seed,
                    "leader_found": None,
                    "synced": seed < 2,
                    "time_to_one_leader": np.nan,
                    "time_to_sync": 100.0 + seed if seed < 2 else np.nan,
                    "reentries": 0,
                }
            )
    runs = pd.DataFrame(rows)
    runs["leader_found"] = runs["leader_found"].astype(object)
    runs["synced"] = runs["synced"].astype(object)
    runs.insert(0, "run_id", [f"r{i:03d}" for i in range(len(runs))])
    runs["replicate"] = runs["seed"]
    runs["status"] = "ok"
    runs["error"] = None
    runs["wall_s"] = 0.1
    runs["version"] = "0.1.0"
    runs["config_hash"] = "abc"
    folder.mkdir(parents=True)
    runs.to_parquet(folder / "runs.parquet")
    pd.DataFrame(columns=["run_id", "time", "metric", "value"]).astype(
        {"run_id": str, "time": float, "metric": str, "value": float}
    ).to_parquet(folder / "metrics.parquet")
    manifest = {"name": "mixed", "sweep_keys": ["primitive", "channel.p_loss"]}
    (folder / "manifest.json").write_text(json.dumps(manifest))
    return folder


@pytest.fixture(scope="module")
def mixed_report(tmp_path_factory):
    pytest.importorskip("matplotlib")
    base = tmp_path_factory.mktemp("mixed")
    folder = write_mixed_results(base / "res")
    written = write_report(folder, base / "report")
    return base / "report", written


def test_report_rates_outcomes_with_wilson_intervals(mixed_report):
    out, written = mixed_report
    names = {path.name for path in written}
    assert "outcome_leader_found_vs_channel-p_loss.png" in names
    assert "outcome_synced_vs_channel-p_loss.png" in names
    table = pd.read_csv(out / "outcome_leader_found.csv")
    assert table["n"].tolist() == [10, 10]  # synchronisation runs do not count
    lossless = table[table["channel.p_loss"] == 0.0].iloc[0]
    assert lossless["successes"] == 10 and lossless["ci_high"] == 1.0
    assert lossless["ci_low"] == pytest.approx(10 / (10 + Z * Z), abs=1e-9)
    lossy = table[table["channel.p_loss"] == 0.5].iloc[0]
    assert lossy["rate"] == pytest.approx(0.7)
    report = (out / "report.md").read_text()
    assert "## Outcomes" in report
    assert "Wilson score interval" in report
    assert "| channel.p_loss | runs | holds in | rate | interval |" in report
    assert "| 0.5 | 10 | 7 | 0.7 |" in report


def test_report_keeps_not_applicable_apart_from_never_reached(mixed_report):
    out, _ = mixed_report
    summary = pd.read_csv(out / "summary.csv")
    times = summary[summary["metric"] == "time_to_one_leader"]
    # only leader-election points; at p_loss 0.5, 7 reached and 3 never did
    assert set(times["primitive"]) == {"leader_election"}
    lossy = times[times["channel.p_loss"] == 0.5].iloc[0]
    assert (lossy["n"], lossy["n_missing"]) == (7, 3)
    assert lossy["mean"] == pytest.approx(90.0 / 7)  # over the runs that reached it
    report = (out / "report.md").read_text()
    assert "(reached 7/10)" in report
    assert "n/a" in report  # synchronisation points have no time to one leader
    assert "leader" not in set(summary["metric"])  # node ids get no statistics
    assert "The condition was reached in 17 of 20 runs" in report
    assert "8 runs of primitives that do not report time_to_one_leader" in report


def test_report_bands_do_not_go_below_zero(mixed_report):
    out, _ = mixed_report
    summary = pd.read_csv(out / "summary.csv")
    for metric in ("time_to_one_leader", "reentries"):
        rows = summary[(summary["metric"] == metric) & summary["ci_low"].notna()]
        assert len(rows) > 0
        assert (rows["ci_low"] >= 0.0).all(), metric
    # the t interval of the same values does go below 0 (so the test can fail)
    runs = pd.read_parquet(out.parent / "res" / "runs.parquet")
    leader = runs[runs["primitive"] == "leader_election"]
    t_rows = summarize(leader, "time_to_one_leader", ["channel.p_loss"], interval="t")
    assert (t_rows["ci_low"] < 0.0).all()
    report = (out / "report.md").read_text()
    assert "percentile bootstrap" in report
