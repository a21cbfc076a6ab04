"""Statistics of the analysis layer on hand-built frames with known answers."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from wospp_des.analysis import (
    compare,
    convergence_time,
    convergence_times,
    final_values,
    first_significant_difference,
    ok_runs,
    percent_deviation,
    summarize,
    summarize_series,
)
from wospp_des.errors import ConfigError

# Hand computation for [1, 2, 3, 4]: mean 2.5, sample variance 5/3, std 1.2909944,
# sem = std / 2 = 0.6454972; t(0.975, df=3) = 3.1824463, so the 95% half-width is 2.0542603.
T_975_DF3 = 3.182446305284263
STD_1234 = math.sqrt(5.0 / 3.0)
SEM_1234 = STD_1234 / 2.0


def _runs(values, groups=None, status=None):
    frame = pd.DataFrame({"run_id": range(len(values)), "m": values})
    frame["status"] = status if status is not None else ["ok"] * len(values)
    if groups is not None:
        frame["channel.p_loss"] = groups
    return frame


def test_summarize_mean_std_ci_of_1234():
    summary = summarize(_runs([1.0, 2.0, 3.0, 4.0]), "m")
    assert len(summary) == 1
    row = summary.iloc[0]
    assert row["n"] == 4
    assert row["n_missing"] == 0
    assert row["mean"] == pytest.approx(2.5)
    assert row["std"] == pytest.approx(STD_1234)
    assert row["sem"] == pytest.approx(SEM_1234)
    assert row["ci_low"] == pytest.approx(2.5 - T_975_DF3 * SEM_1234)
    assert row["ci_high"] == pytest.approx(2.5 + T_975_DF3 * SEM_1234)
    assert row["ci_low"] == pytest.approx(0.4457397, abs=1e-6)
    assert row["ci_high"] == pytest.approx(4.5542603, abs=1e-6)


def test_summarize_level_changes_the_interval():
    summary = summarize(_runs([1.0, 2.0, 3.0, 4.0]), "m", level=0.90)
    t_95_df3 = 2.3533634348018264
    assert summary["ci_high"].iloc[0] == pytest.approx(2.5 + t_95_df3 * SEM_1234)


def test_summarize_groups_drops_failed_and_counts_missing():
    runs = _runs(
        [1.0, 2.0, 3.0, 4.0, 10.0, np.nan, 12.0, 1000.0],
        groups=[0.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.5, 0.5],
        status=["ok"] * 7 + ["failed"],
    )
    summary = summarize(runs, "m", by=["channel.p_loss"])
    assert list(summary["channel.p_loss"]) == [0.0, 0.5]
    assert list(summary["n"]) == [4, 2]
    assert list(summary["n_missing"]) == [0, 1]
    assert summary["mean"].tolist() == pytest.approx([2.5, 11.0])
    kept = summarize(runs, "m", by="channel.p_loss", include_failed=True)
    assert kept["n"].tolist() == [4, 3]
    assert kept["mean"].iloc[1] == pytest.approx((10.0 + 12.0 + 1000.0) / 3)


def test_summarize_single_value_has_no_spread():
    row = summarize(_runs([7.0]), "m").iloc[0]
    assert row["n"] == 1
    assert row["mean"] == 7.0
    assert all(math.isnan(row[name]) for name in ("std", "sem", "ci_low", "ci_high"))


def test_summarize_rejects_bad_input():
    with pytest.raises(ConfigError, match="no column"):
        summarize(_runs([1.0, 2.0]), "missing_metric")
    with pytest.raises(ConfigError, match="level"):
        summarize(_runs([1.0, 2.0]), "m", level=1.5)
    with pytest.raises(ConfigError, match="must be numeric"):
        summarize(_runs([1.0, 2.0]), "status")


def test_ok_runs_without_status_column_keeps_everything():
    frame = pd.DataFrame({"run_id": [0, 1], "m": [1.0, 2.0]})
    assert len(ok_runs(frame)) == 2


def _metrics():
    rows = []
    # Run 0 and 1 at p_loss 0, run 2 at p_loss 0.5; run 3 failed.
    series = {0: [0.0, 2.0, 4.0], 1: [2.0, 4.0, 6.0], 2: [1.0, 1.0, np.nan], 3: [9.0, 9.0, 9.0]}
    for run_id, values in series.items():
        for time, value in zip([0, 100, 200], values, strict=True):
            rows.append((run_id, time, "n_est", value))
            rows.append((run_id, time, "other", -1.0))
    return pd.DataFrame(rows, columns=["run_id", "time", "metric", "value"])


def _series_runs():
    return pd.DataFrame(
        {
            "run_id": [0, 1, 2, 3],
            "status": ["ok", "ok", "ok", "failed"],
            "channel.p_loss": [0.0, 0.0, 0.5, 0.5],
        }
    )


def test_summarize_series_per_point_and_time():
    summary = summarize_series(_metrics(), _series_runs(), "n_est", by=["channel.p_loss"])
    assert list(summary.columns[:2]) == ["channel.p_loss", "time"]
    lossless = summary[summary["channel.p_loss"] == 0.0]
    assert lossless["time"].tolist() == [0, 100, 200]
    assert lossless["mean"].tolist() == pytest.approx([1.0, 3.0, 5.0])
    assert lossless["std"].tolist() == pytest.approx([math.sqrt(2.0)] * 3)
    lossy = summary[summary["channel.p_loss"] == 0.5]
    # The failed run 3 is ignored; run 2 has one value per time and a missing last one.
    assert lossy["n"].tolist() == [1, 1, 0]
    assert lossy["n_missing"].tolist() == [0, 0, 1]
    assert lossy["mean"].iloc[0] == 1.0


def test_summarize_series_without_groups():
    summary = summarize_series(_metrics(), _series_runs(), "n_est")
    assert summary["time"].tolist() == [0, 100, 200]
    assert summary["mean"].iloc[0] == pytest.approx(1.0)


def test_final_values_takes_the_last_non_missing_value():
    shuffled = _metrics().sample(frac=1.0, random_state=3)
    final = final_values(shuffled, "n_est")
    assert final["run_id"].tolist() == [0, 1, 2, 3]
    assert final["value"].tolist() == [4.0, 6.0, 1.0, 9.0]
    assert final["time"].tolist() == [200, 200, 100, 200]
    ok_only = final_values(shuffled, "n_est", runs=_series_runs())
    assert ok_only["run_id"].tolist() == [0, 1, 2]


CRAFTED = pd.Series([10.0, 5.0, 1.0, 0.5, 2.0, 0.4, 0.3], index=[0, 10, 20, 30, 40, 50, 60])


def test_convergence_time_enters_and_stays():
    assert convergence_time(CRAFTED, band=(0.0, 1.0)) == 50.0
    assert convergence_time(CRAFTED, band=(0.0, 1.0), stay=False) == 20.0
    assert convergence_time(CRAFTED, band=(0.0, 2.0)) == 20.0


def test_convergence_time_around_the_final_value():
    # Final value 0.3: tol 0.25 gives the band [0.05, 0.55]; entered for good at t = 50.
    assert convergence_time(CRAFTED, tol=0.25) == 50.0
    # rtol 2 gives [-0.3, 0.9]; entered at t = 30, left at t = 40, back for good at t = 50.
    assert convergence_time(CRAFTED, rtol=2.0) == 50.0
    assert convergence_time(CRAFTED, rtol=2.0, stay=False) == 30.0


def test_convergence_time_never_and_edge_cases():
    assert math.isnan(convergence_time(CRAFTED, band=(20.0, 30.0)))
    assert math.isnan(convergence_time(CRAFTED, band=(20.0, 30.0), stay=False))
    ends_outside = pd.Series([0.0, 0.0, 5.0], index=[0, 1, 2])
    assert math.isnan(convergence_time(ends_outside, band=(-1.0, 1.0)))
    assert convergence_time(pd.Series([0.5, 0.5], index=[3, 4]), band=(0.0, 1.0)) == 3.0
    assert math.isnan(convergence_time(pd.Series([], dtype=float), band=(0.0, 1.0)))
    unsorted_with_gap = pd.Series([0.2, np.nan, 9.0], index=[20, 10, 0])
    assert convergence_time(unsorted_with_gap, band=(0.0, 1.0)) == 20.0


def test_convergence_time_rejects_ambiguous_bands():
    with pytest.raises(ConfigError, match="exactly one"):
        convergence_time(CRAFTED, band=(0.0, 1.0), tol=0.1)
    with pytest.raises(ConfigError, match="exactly one"):
        convergence_time(CRAFTED)
    with pytest.raises(ConfigError, match="low <= high"):
        convergence_time(CRAFTED, band=(1.0, 0.0))


def test_convergence_times_per_run():
    metrics = pd.DataFrame(
        {
            "run_id": [7] * 7 + [8] * 3 + [9] * 2,
            "time": [*CRAFTED.index, 0, 10, 20, 0, 10],
            "metric": ["dphi_max"] * 12,
            "value": [*CRAFTED.values, 5.0, 5.0, 5.0, 0.1, 0.1],
        }
    )
    times = convergence_times(metrics, "dphi_max", band=(0.0, 1.0))
    assert times["run_id"].tolist() == [7, 8, 9]
    assert times["convergence_time"].iloc[0] == 50.0
    assert math.isnan(times["convergence_time"].iloc[1])
    assert times["convergence_time"].iloc[2] == 0.0
    runs = pd.DataFrame({"run_id": [7, 8, 9], "status": ["ok", "ok", "failed"]})
    assert convergence_times(metrics, "dphi_max", (0.0, 1.0), runs=runs)["run_id"].tolist() == [
        7,
        8,
    ]


def test_compare_welch_difference_matches_hand_computation_and_scipy():
    a = _runs([1.0, 2.0, 3.0, 4.0])
    b = _runs([3.0, 4.0, 5.0, 6.0])
    row = compare(a, b, "m").iloc[0]
    # Equal sizes and variances: se = sqrt(2 * (5/3) / 4), Welch df = 2 (n - 1) = 6.
    se = math.sqrt(2.0 * (5.0 / 3.0) / 4.0)
    t_975_df6 = 2.4469118511449692
    assert row["diff"] == pytest.approx(-2.0)
    assert row["df"] == pytest.approx(6.0)
    assert row["t"] == pytest.approx(-2.0 / se)
    assert row["ci_low"] == pytest.approx(-2.0 - t_975_df6 * se)
    assert row["ci_high"] == pytest.approx(-2.0 + t_975_df6 * se)
    assert row["p_value"] == pytest.approx(2.0 * sps.t.sf(2.0 / se, 6))


def test_compare_unequal_variances_matches_welch_by_hand():
    a_values, b_values = [1.0, 2.0, 3.0, 4.0], [2.0, 4.0, 6.0, 9.0, 10.0]
    row = compare(_runs(a_values), _runs(b_values), "m", level=0.9).iloc[0]
    # By hand: means 2.5 and 6.2, sample variances 5/3 and 11.2, so the squared
    # standard errors are 5/12 and 56/25, se^2 = 797/300, and the Welch–Satterthwaite
    # df = se^4 / ((5/12)^2 / 3 + (56/25)^2 / 4) = 5.3784.
    se = math.sqrt(797.0 / 300.0)
    df = (797.0 / 300.0) ** 2 / ((5.0 / 12.0) ** 2 / 3.0 + (56.0 / 25.0) ** 2 / 4.0)
    t = -3.7 / se
    assert row["diff"] == pytest.approx(-3.7)
    assert row["df"] == pytest.approx(df) and df == pytest.approx(5.3784, abs=1e-4)
    assert row["t"] == pytest.approx(t)
    assert row["p_value"] == pytest.approx(2.0 * sps.t.sf(abs(t), df))
    half_width = sps.t.ppf(0.95, df) * se
    assert (row["ci_low"], row["ci_high"]) == pytest.approx((-3.7 - half_width, -3.7 + half_width))


def test_compare_by_group_and_degenerate_cases():
    a = _runs([1.0, 1.0, 5.0, 6.0, 9.0], groups=[0.0, 0.0, 0.5, 0.5, 0.9])
    b = _runs([2.0, 2.0, 5.0, 6.0], groups=[0.0, 0.0, 0.5, 0.5])
    table = compare(a, b, "m", by="channel.p_loss")
    assert table["channel.p_loss"].tolist() == [0.0, 0.5]  # 0.9 only in a: left out
    exact = table.iloc[0]
    assert exact["diff"] == -1.0
    assert (exact["ci_low"], exact["ci_high"]) == (-1.0, -1.0)
    assert exact["p_value"] == 0.0
    same = table.iloc[1]
    assert same["diff"] == 0.0
    assert same["p_value"] == pytest.approx(1.0)
    single = compare(_runs([1.0]), _runs([1.0, 2.0]), "m").iloc[0]
    assert math.isnan(single["p_value"])


def _resilience_runs():
    rng = np.random.default_rng(12)
    rows = []
    run_id = 0
    for kind, shift in (("disc", 5.0), ("ring", 0.0)):
        for p_loss in (0.0, 0.1, 0.3, 0.5):
            for _ in range(8):
                effect = shift if p_loss >= 0.3 else 0.0
                rows.append((run_id, "ok", kind, p_loss, 10.0 + effect + rng.normal(0.0, 0.2)))
                run_id += 1
    rows.append((run_id, "failed", "ring", 0.1, 1000.0))
    return pd.DataFrame(rows, columns=["run_id", "status", "topology.kind", "channel.p_loss", "m"])


@pytest.mark.parametrize("test", ["welch", "mannwhitney"])
def test_first_significant_difference_finds_the_obvious_threshold(test):
    table = first_significant_difference(_resilience_runs(), "m", by=["topology.kind"], test=test)
    assert table["topology.kind"].tolist() == ["disc", "ring"]
    disc, ring = table.iloc[0], table.iloc[1]
    assert disc["x_first"] == 0.3
    assert disc["n_baseline"] == 8
    assert disc["n_tested"] == 3
    assert disc["mean_at_first"] == pytest.approx(15.0, abs=0.3)
    assert disc["p_value"] < 0.05
    assert math.isnan(ring["x_first"])  # the failed outlier at 0.1 is ignored
    assert (table["test"] == test).all()


def test_first_significant_difference_failed_runs_can_be_kept():
    runs = pd.DataFrame(
        {
            "run_id": range(8),
            "status": ["ok"] * 4 + ["failed"] * 4,
            "channel.p_loss": [0.0, 0.0, 0.5, 0.5] + [0.5] * 4,
            "m": [1.0, 1.1, 1.0, 1.1, 50.0, 51.0, 52.0, 53.0],
        }
    )
    assert math.isnan(first_significant_difference(runs, "m")["x_first"].iloc[0])
    kept = first_significant_difference(runs, "m", include_failed=True)
    assert kept["x_first"].iloc[0] == 0.5


def test_first_significant_difference_bonferroni_is_stricter():
    runs = pd.DataFrame(
        {
            "run_id": range(12),
            "status": ["ok"] * 12,
            "channel.p_loss": [0.0] * 4 + [0.2] * 4 + [0.4] * 4,
            "m": [1.0, 2.0, 3.0, 4.0, 3.0, 4.0, 5.0, 6.0, 11.0, 12.0, 13.0, 14.0],
        }
    )
    p_at_02 = sps.ttest_ind([3, 4, 5, 6], [1, 2, 3, 4], equal_var=False).pvalue
    alpha = 1.5 * p_at_02  # significant at alpha, not at alpha / 2
    plain = first_significant_difference(runs, "m", alpha=alpha)
    strict = first_significant_difference(runs, "m", alpha=alpha, correction="bonferroni")
    assert plain["x_first"].iloc[0] == 0.2
    assert strict["x_first"].iloc[0] == 0.4


def test_first_significant_difference_without_baseline_runs():
    runs = _resilience_runs()
    table = first_significant_difference(runs, "m", baseline=0.05, by="topology.kind")
    assert table["n_baseline"].tolist() == [0, 0]
    assert table["x_first"].isna().all()


def test_first_significant_difference_rejects_bad_input():
    runs = _resilience_runs()
    with pytest.raises(ConfigError, match="must not be one of"):
        first_significant_difference(runs, "m", by=["channel.p_loss"])
    with pytest.raises(ConfigError, match="test"):
        first_significant_difference(runs, "m", test="anova")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="numeric"):
        first_significant_difference(runs, "m", x="topology.kind")


def test_percent_deviation():
    runs = pd.DataFrame({"n_est_mean": [45.0, 30.0, 5.0], "n_true": [50, 50, 0]})
    deviation = percent_deviation(runs)
    assert deviation.name == "n_est_deviation_pct"
    assert deviation.iloc[:2].tolist() == pytest.approx([-10.0, -40.0])
    assert math.isnan(deviation.iloc[2])
