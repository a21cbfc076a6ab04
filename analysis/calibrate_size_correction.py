"""The size-estimation bias before and after correction, on the figure-9 grid.

Reads the results of ``experiments/fig09_size_correction.toml`` (the figure-9 grid,
N = 10..100 x tp_max = 100..1500, R_s = 1 r, t_ref = 5, 25 tp_max, with the
``correct`` option of ``size_estimation`` and three quiet margins) and

1. splits the grid like a chessboard: cells whose row index (N) plus column index
   (tp_max) is even are the *calibration* cells, the others are *held out*;
2. calibrates on the calibration cells only: the quiet margin of the quiet-gap
   estimator (``n_est_corr_mean``) and, for comparison, the dead time τ of the
   textbook dead-time inversion applied to the raw estimate
   (:func:`wospp_des.primitives.size_correction.dead_time_size`, with the model's mean cycle
   ``(tp_max + 1) / 2``);
3. evaluates both on the held-out cells and writes heat maps of the signed deviation
   ``100 (N̂ - N) / N`` before (Algorithm 6) and after correction, ``size_correction.md``
   with the largest remaining deviations and ``size_correction.csv`` (one row per cell).

The two halves are interleaved on one grid (same R_s, t_ref and no loss), so the
held-out check is an interpolation between calibration cells, not a test on new
conditions; ``tests/primitives/test_correction_heldout.py`` tests other t_ref, radii
and losses, and names where the correction fails.

A cell counts as *estimated* when at least half of its agents have a corrected
estimate in every run (the estimator abstains when the swarm saturates: waves come
faster than the busy period ``t_activate + t_ref``). Usage::

    python analysis/calibrate_size_correction.py results -o results/report/size_correction
    python analysis/calibrate_size_correction.py my/grid -o out

The argument is the results directory (any name) or a folder holding
``fig09_size_correction``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np
import pandas as pd

from wospp_des.analysis import load_results
from wospp_des.analysis.figures import plot_heatmap
from wospp_des.analysis.folders import pick_results, results_dirs, script_arguments
from wospp_des.analysis.markdown import markdown_table
from wospp_des.primitives.size_correction import dead_time_size

#: The experiment this script reads.
FOLDER = "fig09_size_correction"

N, TP, MARGIN = "topology.n", "params.tp_max", "params.quiet_margin"
#: Dead times tried when calibrating the dead-time baseline (steps).
TAUS = np.round(np.arange(0.0, 30.01, 0.25), 2)
#: Share of agents with a corrected estimate needed in every run of a cell.
MIN_VALID = 0.5


def cell_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per grid cell and quiet margin: raw and corrected deviation, split membership.

    Parameters
    ----------
    runs
        The ``runs`` table of the corrected figure-9 grid.

    Returns
    -------
    pandas.DataFrame
        Columns ``topology.n``, ``params.tp_max``, ``params.quiet_margin``, ``runs``,
        ``raw_dev`` and ``corr_dev`` (mean signed deviation in percent), ``corr_dev_max``
        (largest per-run |deviation|), ``valid`` (smallest share of agents with an
        estimate over the cell's runs), ``estimated`` and ``held_out``.
    """
    ok = runs[runs["status"] == "ok"].copy()
    ok["raw_dev"] = 100 * (ok["n_est_mean"] - ok["n_true"]) / ok["n_true"]
    ok["corr_dev"] = 100 * (ok["n_est_corr_mean"] - ok["n_true"]) / ok["n_true"]
    grouped = ok.groupby([N, TP, MARGIN])
    cells = grouped.agg(
        runs=("raw_dev", "size"),
        raw_dev=("raw_dev", "mean"),
        corr_dev=("corr_dev", "mean"),
        corr_dev_max=("corr_dev", lambda v: float(np.abs(v).max())),
        valid=("n_est_corr_valid", "min"),
        n_est_mean=("n_est_mean", "mean"),
    ).reset_index()
    cells["estimated"] = (cells["valid"] >= MIN_VALID) & cells["corr_dev"].notna()
    rows = {v: i for i, v in enumerate(sorted(cells[N].unique()))}
    cols = {v: i for i, v in enumerate(sorted(cells[TP].unique()))}
    cells["held_out"] = [
        (rows[n] + cols[t]) % 2 == 1 for n, t in zip(cells[N], cells[TP], strict=True)
    ]
    return cells


def calibrate_margin(cells: pd.DataFrame) -> float:
    """The quiet margin with the smallest mean |deviation| on estimated calibration cells.

    Parameters
    ----------
    cells
        Output of :func:`cell_table`.

    Returns
    -------
    float
        The margin (steps). Margins are compared on the calibration cells that every
        margin estimates, so abstaining cannot make a margin look better.
    """
    train = cells[~cells["held_out"]]
    common = train.groupby([N, TP])["estimated"].transform("all")
    train = train[common]
    score = train.groupby(MARGIN)["corr_dev"].apply(lambda v: float(np.abs(v).mean()))
    return float(score.idxmin())


def dead_time_dev(cells: pd.DataFrame, tau: float) -> pd.Series:
    """Signed deviation (%) of the dead-time corrected estimate per cell.

    Parameters
    ----------
    cells
        Output of :func:`cell_table` (one margin's rows).
    tau
        Dead time (steps).

    Returns
    -------
    pandas.Series
        ``100 (N̂ - N) / N``, NaN where the inversion saturates.
    """
    mean_cycle = (cells[TP].to_numpy(float) + 1) / 2
    est = dead_time_size(cells["n_est_mean"].to_numpy(float), mean_cycle, tau)
    n = cells[N].to_numpy(float)
    return pd.Series(100 * (est - n) / n, index=cells.index)


def calibrate_tau(cells: pd.DataFrame, taus: Sequence[float] = TAUS) -> float:
    """The dead time minimising mean |deviation| on the calibration cells it estimates.

    Cells where some τ saturates count with a deviation of 100 % (so τ cannot win by
    abstaining).

    Parameters
    ----------
    cells
        Output of :func:`cell_table` (one margin's rows).
    taus
        Candidate dead times.

    Returns
    -------
    float
        The best τ (steps).
    """
    train = cells[~cells["held_out"]]
    scores = [float(dead_time_dev(train, tau).abs().fillna(100.0).mean()) for tau in taus]
    return float(taus[int(np.argmin(scores))])


def _pivot(cells: pd.DataFrame, column: str, held_out_only: bool = False) -> pd.DataFrame:
    frame = cells[cells["held_out"]] if held_out_only else cells
    table = frame.pivot_table(index=N, columns=TP, values=column, aggfunc="mean", dropna=False)
    full = cells.pivot_table(index=N, columns=TP, values="raw_dev", aggfunc="mean")
    return table.reindex(index=full.index, columns=full.columns)


def summary_rows(cells: pd.DataFrame, tau: float) -> list[list[str]]:
    """The held-out comparison table: max and mean |deviation| of each estimator.

    Parameters
    ----------
    cells
        Output of :func:`cell_table`, one margin, with column ``dead_dev``.
    tau
        The calibrated dead time (for the label).

    Returns
    -------
    list of list of str
        Rows ``[estimator, cells estimated, max |dev| of cell means, mean |dev|, worst
        cell]``.
    """
    held = cells[cells["held_out"]]
    rows = []
    for label, column, mask in (
        ("Algorithm 6 (raw), all held-out cells", "raw_dev", np.ones(len(held), bool)),
        ("Algorithm 6 (raw), cells the correction estimates", "raw_dev", held["estimated"]),
        ("quiet-gap correction", "corr_dev", held["estimated"]),
        (f"dead-time inversion, τ = {tau:g}", "dead_dev", held["dead_dev"].notna()),
    ):
        values = held.loc[np.asarray(mask, bool), [N, TP, column]].dropna()
        if values.empty:
            continue
        worst = values.loc[values[column].abs().idxmax()]
        rows.append(
            [
                label,
                f"{len(values)}/{len(held)}",
                f"{values[column].abs().max():.1f} %",
                f"{values[column].abs().mean():.1f} %",
                f"N = {worst[N]:g}, tp_max = {worst[TP]:g} ({worst[column]:+.1f} %)",
            ]
        )
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``calibrate_size_correction.py RESULTS [RESULTS ...] -o OUT``.

    Parameters
    ----------
    argv
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    roots, out = script_arguments(
        argv, __doc__, "the fig09_size_correction results directory, or a folder holding it"
    )
    folder = pick_results(results_dirs(roots, (FOLDER,)), FOLDER)
    if folder is None:
        shown = ", ".join(str(r) for r in roots)
        print(f"calibrate_size_correction.py: no {FOLDER} results in {shown}", file=sys.stderr)
        return 1
    results = load_results(folder)
    all_cells = cell_table(results.runs)
    margin = calibrate_margin(all_cells)
    cells = all_cells[all_cells[MARGIN] == margin].copy()
    tau = calibrate_tau(cells)
    cells["dead_dev"] = dead_time_dev(cells, tau)
    cells.loc[~cells["estimated"], "corr_dev"] = np.nan
    all_cells.to_csv(out / "size_correction.csv", index=False)
    seeds = int(cells["runs"].min())
    caption = f"R_s = 1 r, t_ref = 5, 25 tp_max, {seeds} runs per cell"
    label = "deviation 100 (N̂ − N) / N (%)"
    plot_heatmap(
        _pivot(cells, "raw_dev"),
        out / "size_raw.png",
        value_label=label,
        title=f"Algorithm 6 estimate N_est: deviation from N\n{caption}",
        limit=100.0,
    )
    plot_heatmap(
        _pivot(cells, "corr_dev"),
        out / "size_corrected.png",
        value_label=label,
        title=(
            f"Quiet-gap corrected estimate (margin {margin:g}): deviation from N\n{caption}; "
            "blank: abstains (saturated)"
        ),
        limit=20.0,
    )
    plot_heatmap(
        _pivot(cells, "corr_dev", held_out_only=True),
        out / "size_corrected_heldout.png",
        value_label=label,
        title=f"Quiet-gap corrected estimate, held-out cells only\n{caption}",
        limit=20.0,
    )
    plot_heatmap(
        _pivot(cells, "dead_dev"),
        out / "size_deadtime.png",
        value_label=label,
        title=f"Dead-time inversion (τ = {tau:g}, calibrated): deviation from N\n{caption}",
        limit=100.0,
    )
    header = ["estimator", "held-out cells", "max |deviation|", "mean |deviation|", "worst"]
    held = cells[cells["held_out"] & cells["estimated"]]
    text = (
        "# Size estimation: bias before and after correction\n\n"
        f"Grid N = 10..100 x tp_max = 100..1500, {caption}. Calibration on the cells with "
        "an even row + column index, evaluation on the others (held out). Quiet margin "
        f"calibrated: {margin:g} steps (of "
        f"{', '.join(f'{m:g}' for m in sorted(all_cells[MARGIN].unique()))}); dead time "
        f"calibrated: τ = {tau:g} steps. Deviations of cell means (mean over the cell's "
        "runs).\n\n"
        + markdown_table(pd.DataFrame(summary_rows(cells, tau)), header)
        + "\n\nLargest per-run |deviation| of the corrected estimate on estimated held-out "
        f"cells: {held['corr_dev_max'].max():.1f} %.\n"
    )
    (out / "size_correction.md").write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
