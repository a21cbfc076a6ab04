"""The fidelity table: each paper figure with a number or a visible pace, against ours.

Two steps, from the repository root::

    python analysis/fidelity.py configs results     # writes the >= 20-seed configs
    # ... run the printed `wospp run` commands ...
    python analysis/fidelity.py table results -o results/report/fidelity

``configs`` copies each shipped figure config (``experiments/*.toml``) to
``results/fidelity/configs/`` with ``seeds = 20`` where it has fewer (seeds are keyed
by replicate, so the first ten runs are the shipped config's own; see the data
dictionary, *Seeds*), and figure 9 with a reduced grid (3 × 3 cells instead of
10 × 15: the full grid at 20 seeds is about 80 core-minutes). It prints one
``wospp run`` command per config. ``table`` reads the results folders and writes
``fidelity.md`` and ``fidelity.csv``: per quantity the paper's value, ours as
mean ± sd over seeds (n runs) and the folder it came from. The verdicts and causes
are in ``analysis/README.md``; they are judgements, not computed.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from wospp_des.analysis import Results, load_results
from wospp_des.analysis.markdown import markdown_table

ROOT = Path(__file__).resolve().parent.parent
SEEDS = 20

#: Config stem -> replacement of its ``[sweep]`` table (``None``: keep it).
CONFIGS: dict[str, str | None] = {
    "fig04_leader_election": None,
    "fig05_synchronization": None,
    "fig06_localize_object": None,
    "fig07_swarm_center": None,
    "fig08_size_estimation": None,
    "fig09_size_estimation": (
        '[sweep]\n"topology.n" = [10, 30, 100]\n"params.tp_max" = [100, 500, 1500]\n'
    ),
    "fig10_periphery": None,
    "fig11_aggregation": None,
    "fig12_paper_pace": None,
    "fig14_follow_leader": None,
    "fig15_gas_expansion": None,
}


def override(text: str, sweep: str | None) -> str:
    """The config text with at least :data:`SEEDS` seeds and, if given, another sweep."""

    def more(m: re.Match[str]) -> str:
        return f"seeds = {max(int(m.group(1)), SEEDS)}"

    text = re.sub(r"(?m)^seeds = (\d+)", more, text, count=1)
    if sweep is not None:
        text = re.sub(r"(?ms)^\[sweep\]\n.*?(?=^\[)", sweep + "\n", text, count=1)
    return text


def write_configs(results: Path) -> list[str]:
    """Write the configs under ``results/fidelity/configs``; return the run commands."""
    out = results / "fidelity" / "configs"
    out.mkdir(parents=True, exist_ok=True)
    commands = []
    for stem, sweep in CONFIGS.items():
        src = ROOT / "experiments" / f"{stem}.toml"
        if not src.exists():
            continue
        dst = out / f"{stem}.toml"
        dst.write_text(override(src.read_text(encoding="utf-8"), sweep), encoding="utf-8")
        commands.append(
            f"nice -n 5 wospp run {dst} --out {results / stem} --workers 1 --no-progress"
        )
    return commands


# -- reading the results -----------------------------------------------------------------
def mean_sd(values: pd.Series | np.ndarray | list[float], digits: int = 3) -> tuple[str, float]:
    """``"m ± sd (n = k)"`` over the finite values, and the mean."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return "no value", math.nan
    sd = float(v.std(ddof=1)) if v.size > 1 else math.nan
    text = f"{v.mean():.{digits}g} ± {sd:.2g} (n = {v.size})"
    return text, float(v.mean())


def runs(res: Results) -> pd.DataFrame:
    """The finished runs of a results folder."""
    r = res.runs
    return r[r["status"] == "ok"] if "status" in r.columns else r


def at_time(res: Results, metric: str, time: float) -> pd.Series:
    """Per run, the value of ``metric`` at the last sample at or before ``time``."""
    m = res.metrics
    m = m[(m["metric"] == metric) & (m["time"] <= time + 1e-9)]
    return m.sort_values("time").groupby("run_id")["value"].last()


def first_time(
    res: Results, metric: str, test: Callable[[pd.Series, float], pd.Series]
) -> pd.Series:
    """Per run, the first sample time at which ``test(values, last value)`` holds."""
    m = res.metrics[res.metrics["metric"] == metric].sort_values("time")
    out = {}
    for rid, g in m.groupby("run_id"):
        ok = test(g["value"], float(g["value"].iloc[-1])).to_numpy()
        out[rid] = float(g["time"].to_numpy()[ok.argmax()]) if ok.any() else math.nan
    return pd.Series(out)


def mcc_from_summary(r: pd.DataFrame, n_col: str = "n_true") -> np.ndarray:
    """Matthews correlation per run from precision, recall, predicted share and true count.

    ``TP = recall · n_periphery_true``; predicted = ``periphery_frac · N``;
    ``FP = predicted − TP``; ``FN = n_true − TP``; ``TN = N − TP − FP − FN``. NaN when
    a margin is empty (for instance every agent called peripheral).
    """
    n = r[n_col].to_numpy(float)
    pos = r["n_periphery_true"].to_numpy(float)
    tp = r["periphery_recall"].to_numpy(float) * pos
    pred = r["periphery_frac"].to_numpy(float) * n
    fp, fn = pred - tp, pos - tp
    tn = n - tp - fp - fn
    den = np.sqrt(pred * (n - pred) * pos * (n - pos))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (tp * tn - fp * fn) / den, np.nan)


Row = tuple[str, str, str, str, str]


def _load(root: Path, stem: str) -> Results | None:
    folder = root / stem
    if not (folder / "runs.parquet").exists():
        return None
    return load_results(folder, tables=("runs", "metrics"))


def _tp(res: Results) -> float:
    return float(runs(res)["params.tp_max"].iloc[0])


def rows_fig04(res: Results) -> list[Row]:
    """Figure 4: time to one leader, runs with one candidate by the paper's last frame."""
    r = runs(res)
    t = r["time_to_one_leader"].to_numpy(float)
    by189 = int(np.sum(t <= 189))
    rng = f"; range {np.nanmin(t):.0f}-{np.nanmax(t):.0f}"
    return [
        (
            "4",
            "time to one leader (steps)",
            "one candidate in frame (f), t = 189",
            mean_sd(t)[0] + rng,
            "fig04_leader_election",
        ),
        (
            "4",
            "runs with one candidate by t = 189 / at 10 tp_max",
            "1 candidate",
            f"{by189}/{len(r)} / {int((r['candidates_final'] == 1).sum())}/{len(r)}",
            "fig04_leader_election",
        ),
    ]


def rows_fig05(res: Results) -> list[Row]:
    """Figure 5: Δφ_max after sync, its Δt, time to sync and the first expiry."""
    r = runs(res)
    tp = _tp(res)
    d = r["dphi_max_final"].to_numpy(float)
    onset = first_time(res, "dphi_max", lambda v, last: v.diff().abs() > 1e-9)
    return [
        ("5", "Δφ_max after sync (rad)", "≈ 0.25", mean_sd(d)[0], "fig05_synchronization"),
        (
            "5",
            "Δt = Δφ_max tp_max / 2π (steps)",
            "≈ 4",
            mean_sd(d * tp / (2 * math.pi))[0],
            "fig05_synchronization",
        ),
        (
            "5",
            "time to sync (steps)",
            "≈ 36",
            mean_sd(r["time_to_sync"])[0],
            "fig05_synchronization",
        ),
        (
            "5",
            "onset: first change of Δφ_max (steps)",
            "30",
            mean_sd(onset)[0],
            "fig05_synchronization",
        ),
    ]


def rows_fig06(res: Results) -> list[Row]:
    """Figure 6: median angle error to the object at 1 tp_max and at the horizon."""
    tp = _tp(res)
    one = at_time(res, "angle_err_median_deg", tp)
    return [
        (
            "6",
            "median angle error to the object at 1 tp_max (°)",
            "converged ('accurately')",
            mean_sd(one)[0],
            "fig06_localize_object",
        ),
        (
            "6",
            "... at 4 tp_max (°)",
            "converged",
            mean_sd(runs(res)["angle_err_median_deg"])[0],
            "fig06_localize_object",
        ),
    ]


def rows_fig07(res: Results) -> list[Row]:
    """Figure 7: median error of the outer agents' centre direction at 4 tp_max."""
    return [
        (
            "7",
            "outer agents' median error towards the centre at 4 tp_max (°)",
            "'accurately point'",
            mean_sd(runs(res)["center_err_median_deg"])[0],
            "fig07_swarm_center",
        ),
    ]


def rows_fig08(res: Results) -> list[Row]:
    """Figure 8: N_est at 3 tp_max and at 20 tp_max."""
    tp = _tp(res)
    return [
        (
            "8",
            "N_est at 20 tp_max (N = 50)",
            "≈ 34",
            mean_sd(runs(res)["n_est_mean"])[0],
            "fig08_size_estimation",
        ),
        (
            "8",
            "N_est at 3 tp_max",
            "≈ 30",
            mean_sd(at_time(res, "n_est_mean", 3 * tp))[0],
            "fig08_size_estimation",
        ),
    ]


def rows_fig09(res: Results) -> list[Row]:
    """Figure 9: N_err per cell of the reduced grid."""
    r = runs(res)
    out: list[Row] = []
    paper = {(30, 1500): "≈ 10 %"}
    for (n, tp), g in r.groupby(["topology.n", "params.tp_max"]):
        value = paper.get((int(n), int(tp)), "falls with tp_max, rises with N")
        out.append(
            (
                "9",
                f"N_err (%) at N = {int(n)}, tp_max = {int(tp)}",
                value,
                mean_sd(g["n_err_pct"])[0],
                "fig09_size_estimation (3 × 3 cells)",
            )
        )
    return out


def rows_fig10(res: Results) -> list[Row]:
    """Figure 10: Algorithm 7 against the hull truth: MCC, base rate, predicted share."""
    r = runs(res)
    n = r["n_agents"].to_numpy(float)
    base = r["n_periphery_true"].to_numpy(float) / n
    return [
        (
            "10",
            "Algorithm 7: MCC against hull depth < 1 r",
            "picture only",
            mean_sd(mcc_from_summary(r, "n_agents"), 2)[0],
            "fig10_periphery",
        ),
        (
            "10",
            "... true periphery share (base rate) / share called peripheral",
            "—",
            f"{mean_sd(base, 2)[0]} / {mean_sd(r['periphery_frac'], 2)[0]}",
            "fig10_periphery",
        ),
    ]


def rows_fig12(res: Results, stem: str) -> list[Row]:
    """Figure 12: R_rms at 1 and 2 tp_max over its start, time to 30 %."""
    tp = _tp(res)
    m = res.metrics[res.metrics["metric"] == "r_rms"]
    start = m.sort_values("time").groupby("run_id")["value"].first()
    label = "as written" if stem == "fig11_aggregation" else "step_scale = 3 (reading)"
    r = runs(res)
    return [
        (
            "11/12",
            f"R_rms(1 tp_max) / R_rms(0), {label}",
            "near 0 ('almost fully aggregated')",
            mean_sd(at_time(res, "r_rms", tp) / start, 2)[0],
            stem,
        ),
        (
            "11/12",
            f"R_rms(2 tp_max) / R_rms(0), {label}",
            "near 0 (figure 11d)",
            mean_sd(at_time(res, "r_rms", 2 * tp) / start, 2)[0],
            stem,
        ),
        (
            "11/12",
            f"time to R_rms ≤ 30 % (tp_max), {label}",
            "≈ 1",
            mean_sd(r["time_to_aggregate"] / tp, 2)[0],
            stem,
        ),
    ]


def rows_fig14(res: Results) -> list[Row]:
    """Figure 14: followers with the leader, distance to it, at 4, 12, 40 tp_max."""
    tp = _tp(res)
    r = runs(res)
    out: list[Row] = [
        (
            "14",
            "followers connected to the leader at 40 tp_max",
            "all follow, in a line",
            mean_sd(r["follow_fraction"], 2)[0],
            "fig14_follow_leader",
        ),
        (
            "14",
            "... lowest over the run",
            "—",
            mean_sd(r["follow_fraction_min"], 2)[0],
            "fig14_follow_leader",
        ),
    ]
    for k in (4, 12, 40):
        out.append(
            (
                "14",
                f"mean follower distance to the leader at {k} tp_max (r)",
                "aggregates (b, c), then a line (d)",
                mean_sd(at_time(res, "leader_dist", k * tp), 2)[0],
                "fig14_follow_leader",
            )
        )
    return out


def rows_fig15(res: Results) -> list[Row]:
    """Figure 15: hull area at 280 steps against the final area, time to 90 % of it."""
    a280 = at_time(res, "area", 280)
    final = runs(res).set_index("run_id")["area_final"]
    t90 = first_time(res, "area", lambda v, last: v >= 0.9 * last)
    return [
        (
            "15",
            "hull area at 280 steps / at 1000 steps",
            "fully expanded at 280 steps",
            mean_sd((a280 / final.reindex(a280.index)).to_numpy(), 2)[0],
            "fig15_gas_expansion",
        ),
        (
            "15",
            "time to 90 % of the area at 1000 steps (steps)",
            "≤ 280",
            mean_sd(t90)[0],
            "fig15_gas_expansion",
        ),
        (
            "15",
            "connected at range r at the end",
            "connected",
            f"{int(runs(res)['connected_final'].sum())}/{len(runs(res))}",
            "fig15_gas_expansion",
        ),
    ]


READERS: dict[str, Callable[[Results], list[Row]]] = {
    "fig04_leader_election": rows_fig04,
    "fig05_synchronization": rows_fig05,
    "fig06_localize_object": rows_fig06,
    "fig07_swarm_center": rows_fig07,
    "fig08_size_estimation": rows_fig08,
    "fig09_size_estimation": rows_fig09,
    "fig10_periphery": rows_fig10,
    "fig11_aggregation": lambda res: rows_fig12(res, "fig11_aggregation"),
    "fig12_paper_pace": lambda res: rows_fig12(res, "fig12_paper_pace"),
    "fig14_follow_leader": rows_fig14,
    "fig15_gas_expansion": rows_fig15,
}


def table(root: Path) -> pd.DataFrame:
    """One row per quantity: figure, quantity, paper, ours (mean ± sd, n), results folder."""
    rows: list[Row] = []
    for stem, read in READERS.items():
        res = _load(root, stem)
        if res is not None:
            rows.extend(read(res))
    return pd.DataFrame(rows, columns=["fig.", "quantity", "paper", "ours", "results"])


def main(argv: list[str]) -> int:
    """``configs RESULTS`` or ``table RESULTS [-o OUT]``."""
    if len(argv) >= 2 and argv[0] == "configs":
        print("\n".join(write_configs(Path(argv[1]))))
        return 0
    if len(argv) >= 2 and argv[0] == "table":
        out = Path(argv[3]) if len(argv) >= 4 and argv[2] == "-o" else Path(argv[1]) / "fidelity"
        out.mkdir(parents=True, exist_ok=True)
        frame = table(Path(argv[1]))
        frame.to_csv(out / "fidelity.csv", index=False)
        text = markdown_table(frame)
        (out / "fidelity.md").write_text(text + "\n", encoding="utf-8")
        print(text)
        return 0
    print(__doc__)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
