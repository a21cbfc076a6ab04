"""The paper's figures that carry numbers, regenerated from result tables.

Reads the results directories written by ``wospp run`` (or ``run_config``) for the
shipped figure configs -- given one by one, or found in folders holding them, by their
experiment name (so any ``--out`` folder works) -- and writes one PNG per figure into ``OUT``, plus ``numbers.csv`` and
``numbers.md``: each quantity the paper states in numbers, the paper's value and ours
(mean and 95 % Student-t confidence interval over seeds).

==============================  =================================================
experiment                      figure
==============================  =================================================
``fig04_leader_election``       4: candidates left over time
``fig05_synchronization``       5: order parameter Δφ_max over time
``fig08_size_estimation``       8: N_est (mean over agents) over time (with
                                ``fig08_size_correction`` also the corrected one)
``fig09_size_estimation``       9: deviation of N_est from N over (N, tp_max)
                                (``fig09_size_correction`` is used when the full
                                grid is absent)
``fig11_aggregation``           12: R_rms over time (figure 11's swarm)
==============================  =================================================

Missing experiments are skipped. Usage::

    python analysis/paper_figures.py results -o results/report/figures
    python analysis/paper_figures.py my/fig05 my/fig08 -o out   # any folders
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wospp_des.analysis import Results, load_results, summarize, summarize_series
from wospp_des.analysis.figures import plot_heatmap
from wospp_des.analysis.folders import results_dirs, script_arguments
from wospp_des.analysis.markdown import markdown_table

#: The paper's values (section 5) that the figures let us compare with.
PAPER = {
    "fig04_time": "189 steps (one run)",
    "fig04_leaders": "1",
    "fig05_dphi": "≈ 0.25 rad",
    "fig05_dt": "≈ 4 steps",
    "fig05_sync": "t ≈ 36 (onset at 30)",
    "fig08_nest": "≈ 34",
    "fig08_nest3": "≈ 30 at t = 3 tp_max",
    "fig09_30_1500": "≈ 10 %",
    "fig12_linear": "linear fall, nearly aggregated at ≈ 1 tp_max",
}


def ci_text(values: pd.Series | np.ndarray, digits: int = 3) -> tuple[str, dict[str, float]]:
    """Mean and 95 % Student-t confidence interval as text and numbers.

    Parameters
    ----------
    values
        One value per seed (missing values are dropped).
    digits
        Significant digits of the text.

    Returns
    -------
    tuple
        ``"m ± h (n = k)"`` and a dict with ``mean``, ``ci_low``, ``ci_high``, ``n``.
    """
    frame = pd.DataFrame({"v": np.asarray(values, dtype=float)})
    row = summarize(frame, "v").iloc[0]
    half = (row["ci_high"] - row["ci_low"]) / 2
    text = f"{row['mean']:.{digits}g} ± {half:.2g} (n = {int(row['n'])})"
    if math.isnan(half):
        text = f"{row['mean']:.{digits}g} (n = {int(row['n'])})"
    return text, {k: float(row[k]) for k in ("mean", "ci_low", "ci_high", "n")}


def parameter_caption(results: Results, extra: Sequence[str] = ()) -> str:
    """The figure's parameters as a caption line.

    Parameters
    ----------
    results
        A results directory.
    extra
        Further text to append.

    Returns
    -------
    str
        For instance ``"N = 15, R_s = 1.67 r, t_ref = 20, tp_max = 100, 10 seeds"``.
    """
    runs = results.runs
    ok = runs[runs["status"] == "ok"]
    parts = []
    names = (
        ("topology.n", "N = {:g}"),
        ("topology.radius", "R_s = {:g} r"),
        ("params.t_ref", "t_ref = {:g}"),
        ("params.tp_max", "tp_max = {:g}"),
    )
    for key, template in names:
        if key in ok and key not in results.sweep_keys and ok[key].nunique() == 1:
            parts.append(template.format(ok[key].iloc[0]))
    if "experiment.horizon" in ok and ok["experiment.horizon"].nunique() == 1:
        parts.append(f"horizon {ok['experiment.horizon'].iloc[0]}")
    seeds = ok.groupby(list(results.sweep_keys)).size().min() if results.sweep_keys else len(ok)
    parts.append(f"{int(seeds)} seeds")
    return ", ".join([*parts, *extra])


def _series(results: Results, metric: str) -> pd.DataFrame:
    return summarize_series(results.metrics, results.runs, metric)


def _new(size: tuple[float, float] = (7.0, 4.4)) -> tuple[Any, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=size, dpi=100, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    axes.grid(True, alpha=0.3)
    return figure, axes


def _band(axes: Any, summary: pd.DataFrame, scale: float, colour: str, label: str) -> None:
    t = summary["time"].to_numpy(float) / scale
    axes.plot(t, summary["mean"], color=colour, linewidth=1.6, label=label)
    axes.fill_between(
        t,
        summary["ci_low"].to_numpy(float),
        summary["ci_high"].to_numpy(float),
        color=colour,
        alpha=0.25,
        linewidth=0,
    )


def _first_run(results: Results, metric: str) -> pd.DataFrame:
    ok = results.runs[results.runs["status"] == "ok"].sort_values("replicate")
    run_id = ok["run_id"].iloc[0]
    m = results.metrics
    return m[(m["run_id"] == run_id) & (m["metric"] == metric)].sort_values("time")


def _save(figure: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, format="png")
    return path


def figure_04(results: Results, out: Path) -> tuple[Path, list[dict]]:
    """Figure 4: candidates left over time, leader election.

    Parameters
    ----------
    results
        The ``fig04_leader_election`` results.
    out
        Output folder.

    Returns
    -------
    tuple
        The PNG and the rows of the numbers table.
    """
    figure, axes = _new()
    runs = results.runs[results.runs["status"] == "ok"]
    time_text, time_stats = ci_text(runs["time_to_one_leader"])
    one = int((runs["candidates_final"] == 1).sum())
    _band(axes, _series(results, "candidates"), 1.0, "tab:blue", "mean over seeds, 95% CI")
    first = _first_run(results, "candidates")
    axes.plot(first["time"], first["value"], color="0.3", lw=0.8, label="replicate 0")
    axes.set_yscale("log")
    axes.set_xlim(0, 400)
    axes.set_xlabel("time t (steps)")
    axes.set_ylabel("candidates left")
    axes.legend(fontsize=8)
    axes.set_title(
        "Figure 4, leader election: candidates over time\n"
        + parameter_caption(results)
        + f"\ntime to one leader {time_text} steps; one leader at the end in {one}/{len(runs)}",
        fontsize=9,
    )
    path = _save(figure, out / "fig04_leader_election.png")
    rows = [
        _row("4", "time to one leader (steps)", PAPER["fig04_time"], time_text, time_stats),
        _row(
            "4",
            "runs ending with one leader",
            PAPER["fig04_leaders"] + " (one run)",
            f"{one}/{len(runs)}",
            {},
        ),
    ]
    return path, rows


def figure_05(results: Results, out: Path) -> tuple[Path, list[dict]]:
    """Figure 5: Δφ_max over time, synchronisation.

    Parameters
    ----------
    results
        The ``fig05_synchronization`` results.
    out
        Output folder.

    Returns
    -------
    tuple
        The PNG and the rows of the numbers table.
    """
    runs = results.runs[results.runs["status"] == "ok"]
    tp_max = float(runs["params.tp_max"].iloc[0])
    dphi_text, dphi = ci_text(runs["dphi_max_final"])
    dt_text, dt = ci_text(runs["dphi_max_final"] * tp_max / (2 * math.pi))
    sync_text, sync = ci_text(runs["time_to_sync"])
    figure, axes = _new()
    _band(axes, _series(results, "dphi_max"), 1.0, "tab:blue", "mean over seeds, 95% CI")
    first = _first_run(results, "dphi_max")
    axes.plot(first["time"], first["value"], color="0.3", lw=0.8, label="replicate 0")
    axes.axhline(0.25, color="tab:red", ls="--", lw=1, label="paper: 0.25 rad after sync")
    axes.set_xlim(0, min(150.0, float(first["time"].max())))
    axes.set_xlabel("time t (steps)")
    axes.set_ylabel("order parameter Δφ_max (rad)")
    right = axes.secondary_yaxis(
        "right",
        functions=(lambda p: p * tp_max / (2 * math.pi), lambda s: s * 2 * math.pi / tp_max),
    )
    right.set_ylabel("Δt = Δφ_max · tp_max / 2π (steps)")
    axes.legend(fontsize=8)
    axes.set_title(
        "Figure 5, synchronisation: Δφ_max over time\n"
        + parameter_caption(results)
        + f"\nfinal Δφ_max {dphi_text} rad; time to sync {sync_text} steps",
        fontsize=9,
    )
    path = _save(figure, out / "fig05_synchronization.png")
    rows = [
        _row("5", "Δφ_max after sync (rad)", PAPER["fig05_dphi"], dphi_text, dphi),
        _row("5", "Δt = Δφ_max·tp_max/2π (steps)", PAPER["fig05_dt"], dt_text, dt),
        _row("5", "time to sync (steps)", PAPER["fig05_sync"], sync_text, sync),
    ]
    return path, rows


def figure_08(
    results: Results, out: Path, corrected: Results | None = None
) -> tuple[Path, list[dict]]:
    """Figure 8: N_est (mean over agents) over time, size estimation.

    Parameters
    ----------
    results
        The ``fig08_size_estimation`` results.
    out
        Output folder.
    corrected
        The ``fig08_size_correction`` results, if any: their collision-corrected
        estimate ``n_est_corr_mean`` is drawn too.

    Returns
    -------
    tuple
        The PNG and the rows of the numbers table.
    """
    runs = results.runs[results.runs["status"] == "ok"]
    tp_max = float(runs["params.tp_max"].iloc[0])
    n_true = float(runs["n_true"].iloc[0])
    nest_text, nest = ci_text(runs["n_est_mean"])
    series = _series(results, "n_est_mean")
    at3 = results.metrics[
        (results.metrics["metric"] == "n_est_mean")
        & np.isclose(results.metrics["time"], 3 * tp_max)
        & results.metrics["run_id"].isin(runs["run_id"])
    ]
    at3_text, at3_stats = ci_text(at3["value"])
    figure, axes = _new()
    _band(axes, series, tp_max, "tab:blue", "mean over seeds, 95% CI")
    first = _first_run(results, "n_est_mean")
    spread = _first_run(results, "n_est_std")
    axes.errorbar(
        first["time"].to_numpy(float)[::10] / tp_max,
        first["value"].to_numpy(float)[::10],
        yerr=spread["value"].to_numpy(float)[::10],
        fmt="o",
        ms=3,
        color="0.3",
        capsize=2,
        lw=0.8,
        label="replicate 0, ± std over agents",
    )
    rows_corr = []
    if corrected is not None and "n_est_corr_mean" in corrected.runs:
        ok = corrected.runs[corrected.runs["status"] == "ok"]
        corr_series = _series(corrected, "n_est_corr_mean").dropna(subset=["mean"])
        _band(axes, corr_series, tp_max, "tab:green", "corrected estimate (option correct)")
        corr_text, corr_stats = ci_text(ok["n_est_corr_mean"])
        rows_corr.append(
            _row("8", "corrected N_est at 20 tp_max, N = 50", "(none)", corr_text, corr_stats)
        )
    axes.axhline(n_true, color="k", ls=":", lw=1, label=f"true N = {n_true:g}")
    axes.axhline(34, color="tab:red", ls="--", lw=1, label="paper: ≈ 34")
    axes.set_xlabel("time t (tp_max)")
    axes.set_ylabel("N_est, mean over agents (agents)")
    axes.legend(fontsize=8, loc="lower right")
    axes.set_title(
        "Figure 8, size estimation: N_est over time\n"
        + parameter_caption(results, ["expiry rule " + str(runs["params.expiry"].iloc[0])])
        + f"\nN_est at the horizon {nest_text}"
        + (f"; corrected {rows_corr[0]['ours']}" if rows_corr else ""),
        fontsize=9,
    )
    path = _save(figure, out / "fig08_size_estimation.png")
    rows = [
        _row("8", "N_est at 20 tp_max, N = 50", PAPER["fig08_nest"], nest_text, nest),
        _row("8", "N_est at 3 tp_max", PAPER["fig08_nest3"], at3_text, at3_stats),
        *rows_corr,
    ]
    return path, rows


def figure_09(results: Results, out: Path) -> tuple[Path, list[dict]]:
    """Figure 9: percentage deviation of N_est from N over N and tp_max.

    Parameters
    ----------
    results
        ``fig09_size_estimation`` (or ``fig09_size_correction``) results.
    out
        Output folder.

    Returns
    -------
    tuple
        The PNG and the rows of the numbers table.
    """
    runs = results.runs[results.runs["status"] == "ok"]
    table = runs.pivot_table(
        index="topology.n", columns="params.tp_max", values="n_err_pct", aggfunc="mean"
    )
    seeds = int(runs.groupby(["topology.n", "params.tp_max"]).size().min())
    caption = parameter_caption(results).rsplit(",", 1)[0] + f", {seeds} runs per cell"
    path = plot_heatmap(
        table,
        out / "fig09_size_estimation.png",
        value_label="N_err = 100 (N − N_est) / N (%)",
        title="Figure 9, size estimation: percentage deviation N_err\n" + caption,
        limit=100.0,
    )
    cell = runs[(runs["topology.n"] == 30) & (runs["params.tp_max"] == 1500)]["n_err_pct"]
    text, stats = ci_text(cell)
    rows = [_row("9", "N_err at N = 30, tp_max = 1500 (%)", PAPER["fig09_30_1500"], text, stats)]
    for n, tp in ((100, 100), (10, 1500), (100, 1500)):
        cell = runs[(runs["topology.n"] == n) & (runs["params.tp_max"] == tp)]["n_err_pct"]
        if len(cell):
            text, stats = ci_text(cell)
            rows.append(
                _row("9", f"N_err at N = {n}, tp_max = {tp} (%)", "(colour only)", text, stats)
            )
    return path, rows


def figure_12(results: Results, out: Path) -> tuple[Path, list[dict]]:
    """Figure 12: R_rms over time, aggregation on figure 11's swarm.

    Parameters
    ----------
    results
        The ``fig11_aggregation`` results.
    out
        Output folder.

    Returns
    -------
    tuple
        The PNG and the rows of the numbers table.
    """
    runs = results.runs[results.runs["status"] == "ok"]
    tp_max = float(runs["params.tp_max"].iloc[0])
    m = results.metrics
    at1 = m[
        (m["metric"] == "r_rms") & np.isclose(m["time"], tp_max) & m["run_id"].isin(runs["run_id"])
    ].set_index("run_id")["value"]
    ratio1 = at1 / runs.set_index("run_id")["r_rms_initial"].reindex(at1.index)
    r1_text, r1 = ci_text(ratio1)
    agg_text, agg = ci_text(runs["time_to_aggregate"] / tp_max)
    figure, axes = _new()
    first = _first_run(results, "r_rms")
    axes.plot(first["time"] / tp_max, first["value"], color="tab:blue", lw=1, label="replicate 0")
    series = _series(results, "r_rms")
    _band(axes, series, tp_max, "tab:red", f"mean over {len(runs)} seeds, 95% CI")
    axes.set_xlabel("time t (tp_max)")
    axes.set_ylabel("R_rms, RMS distance to the centroid (r)")
    axes.legend(fontsize=8)
    axes.set_title(
        "Figure 12, aggregation: R_rms over time\n"
        + parameter_caption(results)
        + f"\nR_rms(1 tp_max)/R_rms(0) {r1_text}; R_rms ≤ 30 % from {agg_text} tp_max",
        fontsize=9,
    )
    path = _save(figure, out / "fig12_aggregation.png")
    rows = [
        _row("12", "R_rms(1 tp_max) / R_rms(0)", PAPER["fig12_linear"], r1_text, r1),
        _row("12", "time to R_rms ≤ 30 % of start (tp_max)", "≈ 1", agg_text, agg),
    ]
    return path, rows


def _row(figure: str, quantity: str, paper: str, ours: str, stats: dict) -> dict:
    return {"figure": figure, "quantity": quantity, "paper": paper, "ours": ours, **stats}


#: Results directory names (the first present is used), the function that draws from
#: it, and an optional companion directory passed as its third argument when present.
FIGURES: tuple[tuple[tuple[str, ...], Callable[..., tuple[Path, list[dict]]], str | None], ...] = (
    (("fig04_leader_election",), figure_04, None),
    (("fig05_synchronization",), figure_05, None),
    (("fig08_size_estimation",), figure_08, "fig08_size_correction"),
    (("fig09_size_estimation", "fig09_size_correction"), figure_09, None),
    (("fig11_aggregation",), figure_12, None),
)


def make_figures(
    root: str | Path | Sequence[str | Path], out: str | Path
) -> tuple[list[Path], pd.DataFrame]:
    """Draw every figure whose results are under ``root``.

    Parameters
    ----------
    root
        Folder with one results directory per experiment.
    out
        Output folder.

    Returns
    -------
    tuple
        The PNGs written and the numbers table (one row per quantity).
    """
    out_dir = Path(out)
    roots = [root] if isinstance(root, str | Path) else list(root)
    known = [n for names, _, companion in FIGURES for n in (*names, companion) if n]
    dirs = results_dirs(roots, known)
    written, rows = [], []
    for names, draw, companion in FIGURES:
        for name in names:
            folder = dirs.get(name)
            if folder is not None:
                extra = []
                if companion and companion in dirs:
                    extra.append(load_results(dirs[companion]))
                path, new_rows = draw(load_results(folder), out_dir, *extra)
                written.append(path)
                rows.extend({**row, "results": name} for row in new_rows)
                break
    numbers = pd.DataFrame(rows)
    if not numbers.empty:
        numbers.to_csv(out_dir / "numbers.csv", index=False)
        text = markdown_table(numbers[["figure", "quantity", "paper", "ours", "results"]])
        (out_dir / "numbers.md").write_text(text + "\n", encoding="utf-8")
    return written, numbers


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``paper_figures.py RESULTS [RESULTS ...] -o OUT``.

    Parameters
    ----------
    argv
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0, or 1 if no figure could be drawn.
    """
    roots, out = script_arguments(
        argv, __doc__, "results directories, or folders holding them (e.g. results)"
    )
    written, numbers = make_figures(roots, out)
    for path in written:
        print(path)
    if not numbers.empty:
        print(markdown_table(numbers[["figure", "quantity", "paper", "ours"]]))
    return 0 if written else 1


if __name__ == "__main__":
    sys.exit(main())
