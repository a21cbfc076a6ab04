"""Resilience to signal loss: the loss at which each primitive first performs worse.

Reads the results of ``experiments/resilience.toml`` (size estimation, synchronisation,
leader election on the random disc and on the Intel Lab deployment) and, when present,
``experiments/resilience_dense.toml`` (the same on a denser disc) and
``experiments/resilience_locomotion.toml`` (aggregation, gradient taxis), and writes
into ``OUT``:

* ``resilience_<primitive>.png``: every performance measure of the primitive against
  ``channel.p_loss``, mean and 95 % confidence interval over seeds, one line per
  topology, the first significantly different loss marked;
* ``resilience.csv``: per primitive, topology and measure the first loss whose runs
  differ from the lossless runs (Welch t-test, two-sided, α = 0.05), without and with
  a Bonferroni correction over the loss values tested, and the first loss at which they
  differ *and are worse* (the resilience threshold);
* ``resilience.md``: the same as a Markdown table.

Convergence times of runs that never converge are missing; they are replaced by the
run's horizon (a conservative, censored value) so that failing runs count as slow
rather than vanish from the test. The effective per-link loss actually applied
(``pings_lost / pings_sent``) is reported beside the nominal ``channel.p_loss``: on a
deployment whose edges carry measured loss the nominal loss comes on top of the measured
one (``channel.edge_loss = "combine"``), so the loss applied is higher than the nominal.

Usage::

    python analysis/resilience.py results -o results/report/resilience
    python analysis/resilience.py my/sweep other/sweep -o out

The arguments are results directories (each read, whatever its experiment) or folders
holding them (in which the experiments named above are read).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from wospp_des.analysis import compare, first_significant_difference, load_results, summarize
from wospp_des.analysis.folders import results_dirs, script_arguments
from wospp_des.analysis.markdown import markdown_table

LOSS = "channel.p_loss"
#: Derived column naming a topology: its kind, and N and R_s for a random disc.
TOPOLOGY = "topology"
ALPHA = 0.05
#: Result folders read under the results root, in this order.
FOLDERS = ("resilience", "resilience_dense", "resilience_locomotion")


@dataclass(frozen=True)
class Measure:
    """One performance measure of one primitive.

    Attributes
    ----------
    primitive
        Primitive name (``runs.primitive``).
    metric
        Summary column.
    label
        Axis label with units.
    censor
        Replace missing values (never converged) with the run's horizon.
    better
        ``"lower"`` or ``"higher"``: which direction is better performance.
    target
        If set, the measure is the distance ``|metric - target|`` (lower is better),
        for instance the number of leaders, which should be exactly 1.
    """

    primitive: str
    metric: str
    label: str
    censor: bool = False
    better: str = "lower"
    target: float | None = None


MEASURES: tuple[Measure, ...] = (
    Measure("size_estimation", "n_est_mean", "mean N_est over agents (agents)", better="higher"),
    Measure("synchronization", "dphi_max_final", "Δφ_max at the horizon (rad)"),
    Measure("synchronization", "time_to_sync", "time to sync (steps; never = horizon)", True),
    Measure(
        "leader_election",
        "time_to_one_leader",
        "time to one leader (steps; never = horizon)",
        True,
    ),
    Measure(
        "leader_election",
        "candidates_final",
        "|candidates left at the horizon − 1| (leaders)",
        target=1.0,
    ),
    Measure("aggregation", "r_rms_ratio", "R_rms at the horizon / at the start"),
    Measure(
        "aggregation", "time_to_aggregate", "time to R_rms ≤ 30 % (steps; never = horizon)", True
    ),
    Measure("gradient_taxis", "dist_to_optimum_final", "mean distance to the optimum (r)"),
    Measure(
        "gradient_taxis",
        "time_to_optimum",
        "time to centroid within 1 r of the optimum (steps; never = horizon)",
        True,
    ),
)


def load_sweeps(
    root: str | Path | Sequence[str | Path], folders: Sequence[str] = FOLDERS
) -> pd.DataFrame:
    """Concatenate the ``runs`` tables of the resilience results in ``root``.

    Parameters
    ----------
    root
        Results directories (each read), or folders holding them, or one of either.
    folders
        Experiment names to read inside folders; missing ones are skipped.

    Returns
    -------
    pandas.DataFrame
        All runs, with a column ``experiment`` (the experiment name) and
        ``effective_loss`` (``pings_lost / pings_sent`` of the run).

    Raises
    ------
    FileNotFoundError
        If none of the folders exists.
    """
    roots = [root] if isinstance(root, str | Path) else list(root)
    dirs = results_dirs(roots, folders)
    order = [n for n in folders if n in dirs] + [n for n in dirs if n not in folders]
    frames = [load_results(dirs[name]).runs.assign(experiment=name) for name in order]
    if not frames:
        shown = ", ".join(str(r) for r in roots)
        raise FileNotFoundError(f"no resilience results in {shown} (looked for {folders})")
    runs = pd.concat(frames, ignore_index=True, sort=False)
    sent = runs["pings_sent"].astype(float).replace(0.0, np.nan)
    return runs.assign(
        effective_loss=runs["pings_lost"].astype(float) / sent,
        **{TOPOLOGY: [topology_label(row) for _, row in runs.iterrows()]},
    )


def topology_label(run: pd.Series) -> str:
    """A short name of a run's topology: ``"disc N=50 R_s=3.34"`` or the kind.

    Parameters
    ----------
    run
        One row of a ``runs`` table.

    Returns
    -------
    str
        The label.
    """
    kind = str(run.get("topology.kind", "?"))
    if kind == "random_disc":
        return f"disc N={run['topology.n']:g} R_s={run['topology.radius']:g}"
    return kind


def measure_values(runs: pd.DataFrame, measure: Measure) -> pd.DataFrame:
    """The runs of one measure's primitive, with the measure column ready to test.

    Parameters
    ----------
    runs
        Output of :func:`load_sweeps`.
    measure
        The measure.

    Returns
    -------
    pandas.DataFrame
        The primitive's runs; with ``censor``, missing values of the metric replaced by
        the run's ``horizon`` (steps); with ``target``, the distance to it. Empty if
        the primitive or metric is absent.
    """
    if "primitive" not in runs or measure.metric not in runs:
        return runs.iloc[0:0]
    sub = runs[runs["primitive"] == measure.primitive].copy()
    if measure.censor and "horizon" in sub:
        sub[measure.metric] = sub[measure.metric].fillna(sub["horizon"])
    if measure.target is not None:
        sub[measure.metric] = (sub[measure.metric] - measure.target).abs()
    return sub


def thresholds(
    runs: pd.DataFrame, measures: Sequence[Measure] = MEASURES, alpha: float = ALPHA
) -> pd.DataFrame:
    """First loss at which each measure differs from the lossless case, per topology.

    Parameters
    ----------
    runs
        Output of :func:`load_sweeps`.
    measures
        The measures to test.
    alpha
        Significance level of each Welch t-test.

    Returns
    -------
    pandas.DataFrame
        One row per primitive, measure and topology: ``primitive``, ``metric``,
        ``topology.kind``, ``n_baseline``, ``mean_baseline``, ``x_first`` (first loss
        with p < α, uncorrected), ``mean_at_first``, ``p_value``, ``x_first_bonferroni``
        (the same at α / number of losses tested), ``worse`` (whether the mean at
        ``x_first`` is worse than the baseline, by the measure's direction) and
        ``effective_loss_baseline`` (the loss really applied at nominal loss 0).
    """
    rows = []
    for measure in measures:
        sub = measure_values(runs, measure)
        if sub.empty or sub[measure.metric].notna().sum() == 0:
            continue
        plain = first_significant_difference(sub, measure.metric, LOSS, by=[TOPOLOGY], alpha=alpha)
        bonf = first_significant_difference(
            sub, measure.metric, LOSS, by=[TOPOLOGY], alpha=alpha, correction="bonferroni"
        )
        bonf = bonf.set_index(TOPOLOGY)["x_first"]
        worse_plain = first_worse(sub, measure, alpha)
        worse_bonf = first_worse(sub, measure, alpha, bonferroni=True)
        base_loss = sub[np.isclose(sub[LOSS].astype(float), 0.0)].groupby(TOPOLOGY)[
            "effective_loss"
        ]
        base_loss = base_loss.mean()
        for _, row in plain.iterrows():
            topo = row[TOPOLOGY]
            delta = row["mean_at_first"] - row["mean_baseline"]
            worse = (delta < 0) if measure.better == "higher" else (delta > 0)
            rows.append(
                {
                    "primitive": measure.primitive,
                    "metric": measure.metric,
                    TOPOLOGY: topo,
                    "n_baseline": int(row["n_baseline"]),
                    "mean_baseline": row["mean_baseline"],
                    "x_first": row["x_first"],
                    "mean_at_first": row["mean_at_first"],
                    "p_value": row["p_value"],
                    "x_first_bonferroni": bonf.get(topo, math.nan),
                    "worse": bool(worse) if not math.isnan(row["x_first"]) else None,
                    "x_first_worse": worse_plain.get(topo, math.nan),
                    "x_first_worse_bonferroni": worse_bonf.get(topo, math.nan),
                    "effective_loss_baseline": base_loss.get(topo, math.nan),
                }
            )
    return pd.DataFrame(rows)


def first_worse(
    sub: pd.DataFrame, measure: Measure, alpha: float, *, bonferroni: bool = False
) -> pd.Series:
    """Per topology, the first loss whose runs differ significantly and are worse.

    Parameters
    ----------
    sub
        Output of :func:`measure_values`.
    measure
        The measure (its ``better`` direction decides what is worse).
    alpha
        Significance level of each Welch t-test.
    bonferroni
        Divide ``alpha`` by the number of losses tested per topology.

    Returns
    -------
    pandas.Series
        Loss per topology label (NaN if none).
    """
    out: dict[str, float] = {}
    for topo, frame in sub.groupby(TOPOLOGY):
        ref = frame[np.isclose(frame[LOSS].astype(float), 0.0)]
        losses = sorted(v for v in frame[LOSS].unique() if not np.isclose(v, 0.0))
        level = alpha / len(losses) if bonferroni and losses else alpha
        out[topo] = math.nan
        for loss in losses:
            at = frame[np.isclose(frame[LOSS].astype(float), loss)]
            row = compare(at.assign(_k=0), ref.assign(_k=0), measure.metric, by=["_k"]).iloc[0]
            worse = row["diff"] < 0 if measure.better == "higher" else row["diff"] > 0
            if row["p_value"] < level and worse:
                out[topo] = float(loss)
                break
    return pd.Series(out, dtype=float)


def plot_primitive(
    runs: pd.DataFrame, primitive: str, table: pd.DataFrame, out: str | Path
) -> Path | None:
    """One PNG with a panel per measure of ``primitive`` against the nominal loss.

    Parameters
    ----------
    runs
        Output of :func:`load_sweeps`.
    primitive
        The primitive to draw.
    table
        Output of :func:`thresholds` (for the markers of the first significant loss).
    out
        PNG file to write.

    Returns
    -------
    pathlib.Path or None
        The file, or None if the primitive has no runs.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    measures = [m for m in MEASURES if m.primitive == primitive]
    measures = [m for m in measures if not measure_values(runs, m).empty]
    if not measures:
        return None
    figure = Figure(figsize=(5.2 * len(measures), 4.2), dpi=100, layout="constrained")
    FigureCanvasAgg(figure)
    sub_all = runs[runs["primitive"] == primitive]
    params = _parameter_text(sub_all)
    for index, measure in enumerate(measures):
        axes = figure.add_subplot(1, len(measures), index + 1)
        sub = measure_values(runs, measure)
        summary = summarize(sub, measure.metric, by=[TOPOLOGY, LOSS])
        for colour, (topo, frame) in zip(
            ("tab:blue", "tab:orange", "tab:green"), summary.groupby(TOPOLOGY), strict=False
        ):
            frame = frame.sort_values(LOSS)
            mean = frame["mean"].to_numpy(float)
            err = np.nan_to_num(
                np.vstack([mean - frame["ci_low"].to_numpy(float), frame["ci_high"] - mean])
            )
            label = str(topo)
            applied = sub.loc[sub[TOPOLOGY] == topo, "effective_loss"]
            if applied.min() > 0.05:  # measured link losses come on top of the nominal one
                label += f" (measured links; loss applied {applied.min():.2f}-{applied.max():.2f})"
            axes.errorbar(
                frame[LOSS],
                mean,
                yerr=err,
                marker="o",
                ms=4,
                capsize=3,
                color=colour,
                label=label,
            )
            hit = table[
                (table["metric"] == measure.metric)
                & (table["primitive"] == primitive)
                & (table[TOPOLOGY] == topo)
            ]
            if not hit.empty and not math.isnan(hit["x_first_worse"].iloc[0]):
                x_first = hit["x_first_worse"].iloc[0]
                axes.axvline(x_first, color=colour, linestyle=":", linewidth=1.2)
        axes.set_xlabel("nominal signal loss probability p_loss")
        axes.set_ylabel(measure.label)
        axes.grid(True, alpha=0.3)
        axes.legend(fontsize=8, title="dotted: first significantly worse", title_fontsize=7)
    figure.suptitle(
        f"{primitive} under signal loss: mean ± 95% CI over seeds\n{params}", fontsize=10
    )
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, format="png")
    return path


def write_markdown(table: pd.DataFrame, runs: pd.DataFrame, out: str | Path) -> Path:
    """Write the thresholds table as Markdown.

    Parameters
    ----------
    table
        Output of :func:`thresholds`.
    runs
        Output of :func:`load_sweeps` (for seed counts).
    out
        Markdown file to write.

    Returns
    -------
    pathlib.Path
        The file.
    """

    def fmt(value: float, digits: int = 3) -> str:
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return "none ≤ 0.9"
        return f"{value:.{digits}g}"

    rows = []
    for _, row in table.iterrows():
        found = not math.isnan(row["x_first"])
        rows.append(
            [
                row["primitive"],
                row["metric"],
                row[TOPOLOGY],
                f"{row['effective_loss_baseline']:.2f}",
                f"{row['mean_baseline']:.3g}",
                fmt(row["x_first"])
                + (f" ({row['mean_at_first']:.3g}, p = {row['p_value']:.2g})" if found else ""),
                fmt(row["x_first_bonferroni"]),
                fmt(row["x_first_worse"]),
                fmt(row["x_first_worse_bonferroni"]),
            ]
        )
    header = [
        "primitive",
        "measure",
        "topology",
        "loss applied at p_loss = 0",
        "mean at p_loss = 0",
        "first p_loss with p < 0.05 (mean there, p)",
        "same, Bonferroni",
        "first p_loss significantly worse",
        "same, Bonferroni",
    ]
    seeds = int(runs.groupby(["primitive", TOPOLOGY, LOSS]).size().min())
    text = (
        "# Resilience to signal loss\n\n"
        "Welch t-test (two-sided, `first_significant_difference`) of the runs at each "
        f"nominal loss against the runs at loss 0, α = {ALPHA}, {seeds} or more seeds per "
        "point. Bonferroni columns divide α by the number of losses tested (9). "
        "'Significantly worse' also asks the mean to move in the bad direction. "
        "Convergence times of runs that never converge count as the horizon.\n\n"
        + markdown_table(pd.DataFrame(rows), header)
        + "\n"
    )
    path = Path(out)
    path.write_text(text, encoding="utf-8")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``resilience.py RESULTS [RESULTS ...] -o OUT``.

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
        argv, __doc__, "resilience results directories, or folders holding them (e.g. results)"
    )
    runs = load_sweeps(roots)
    table = thresholds(runs)
    table.to_csv(out / "resilience.csv", index=False)
    write_markdown(table, runs, out / "resilience.md")
    for primitive in dict.fromkeys(m.primitive for m in MEASURES):
        plot_primitive(runs, primitive, table, out / f"resilience_{primitive}.png")
    print((out / "resilience.md").read_text(encoding="utf-8"))
    return 0


def _parameter_text(runs: pd.DataFrame) -> str:
    parts = []
    for key, name in (("params.t_ref", "t_ref"), ("params.tp_max", "tp_max")):
        if key in runs and runs[key].nunique() == 1:
            parts.append(f"{name} = {runs[key].iloc[0]:g}")
    if "experiment.horizon" in runs and runs["experiment.horizon"].nunique() == 1:
        parts.append(f"horizon {runs['experiment.horizon'].iloc[0]}")
    seeds = runs.groupby([TOPOLOGY, LOSS]).size().min()
    parts.append(f"{seeds} seeds per point")
    return ", ".join(parts)


if __name__ == "__main__":
    sys.exit(main())
