"""Wave re-entry on the Intel lab deployment: how often waves come back, and what it costs.

Reads the results of ``experiments/reentry_intel_lab.toml`` (leader election, link delay
0, 1, 2 × t_ref 5, 10, 20, 40, 20 seeds each) and writes into ``OUT``:

* ``reentry.csv`` and ``reentry.md``: per delay and t_ref the share of runs in which a
  wave re-entered (``reentries > 0``), the share of runs that ended without a leader
  (``leader_found`` false), both with 95 % Wilson intervals, how many of the failures
  had a re-entry, the mean number of re-entries, and the lossless re-entry bound of the
  deployment for that delay (``docs/waves.md``);
* ``reentry_intel_lab.png``: both shares against t_ref, one line per delay, with their
  Wilson bands and the lossless bound marked.

Usage::

    python analysis/reentry.py results -o results/report/reentry
    python analysis/reentry.py my/reentry -o out

The argument is the results directory of ``reentry_intel_lab.toml`` (any name) or a
folder holding ``reentry_intel_lab``.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from wospp_des.analysis import load_results
from wospp_des.analysis.folders import pick_results, results_dirs, script_arguments
from wospp_des.analysis.markdown import markdown_table
from wospp_des.analysis.outcomes import wilson_interval
from wospp_des.topology import load_dataset
from wospp_des.topology.summary import reentry_bound

FOLDER = "reentry_intel_lab"
DELAY = "channel.delay"
T_REF = "params.t_ref"


def rates(runs: pd.DataFrame, t_activate: float = 1.0) -> pd.DataFrame:
    """One row per (delay, t_ref): re-entry and failure counts, shares and intervals.

    Parameters
    ----------
    runs
        The ``runs`` table (ok runs of leader election with ``reentries`` and
        ``leader_found``).
    t_activate
        The runs' ``t_activate`` (for the lossless bound).
    """
    runs = runs[runs["status"] == "ok"]
    graph = load_dataset("intel_lab")
    bounds = {
        d: reentry_bound(graph, t_activate=t_activate, delay=float(d)) for d in set(runs[DELAY])
    }
    rows = []
    for (delay, t_ref), df in runs.groupby([DELAY, T_REF], sort=True):
        n = len(df)
        reentered = df["reentries"] > 0
        failed = ~df["leader_found"].astype(bool)
        k_re, k_fail = int(reentered.sum()), int(failed.sum())
        lo_re, hi_re = wilson_interval(k_re, n)
        lo_f, hi_f = wilson_interval(k_fail, n)
        b = bounds[delay]
        rows.append(
            {
                "delay": delay,
                "t_ref": t_ref,
                "runs": n,
                "reentrant_runs": k_re,
                "reentrant_share": k_re / n,
                "reentrant_lo": lo_re,
                "reentrant_hi": hi_re,
                "failed_runs": k_fail,
                "failed_share": k_fail / n,
                "failed_lo": lo_f,
                "failed_hi": hi_f,
                "failed_with_reentry": int((failed & reentered).sum()),
                "reentries_mean": float(df["reentries"].mean()),
                "lossless_bound": b["bound"] if b else math.nan,
                "bound_any_loss": b["bound_any"] if b else math.nan,
            }
        )
    return pd.DataFrame(rows)


def _share(k: int, n: int, lo: float, hi: float) -> str:
    return f"{k}/{n} ({100 * k / n:.0f} %; {100 * lo:.0f}-{100 * hi:.0f})"


def write_markdown(table: pd.DataFrame, path: Path) -> None:
    """The table of :func:`rates` in Markdown."""
    shown = pd.DataFrame(
        {
            "delay": table["delay"].map(lambda v: f"{v:g}"),
            "t_ref": table["t_ref"].map(lambda v: f"{v:g}"),
            "lossless bound: t_ref >": table["lossless_bound"].map(lambda v: f"{v:g}"),
            "runs with re-entry": [
                _share(k, n, lo, hi)
                for k, n, lo, hi in table[
                    ["reentrant_runs", "runs", "reentrant_lo", "reentrant_hi"]
                ].itertuples(index=False)
            ],
            "runs without a leader": [
                _share(k, n, lo, hi)
                for k, n, lo, hi in table[
                    ["failed_runs", "runs", "failed_lo", "failed_hi"]
                ].itertuples(index=False)
            ],
            "of those, with re-entry": table["failed_with_reentry"].astype(str),
            "mean re-entries per run": table["reentries_mean"].map(lambda v: f"{v:.4g}"),
        }
    )
    text = markdown_table(shown) + "\n"
    text += "\nShares with 95 % Wilson intervals (percent) over the seeds of each point.\n"
    path.write_text(text, encoding="utf-8")


def plot(table: pd.DataFrame, path: Path) -> None:
    """Re-entry and failure shares against t_ref, one line per delay, with Wilson bands."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 3.8), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    panels = (
        ("reentrant", "runs in which a wave re-entered"),
        ("failed", "runs ending without a leader"),
    )
    for ax, (key, title) in zip(axes, panels, strict=True):
        for i, (delay, df) in enumerate(table.groupby("delay", sort=True)):
            colour = f"C{i}"
            ax.plot(df["t_ref"], df[f"{key}_share"], "o-", color=colour, label=f"delay {delay:g}")
            ax.fill_between(df["t_ref"], df[f"{key}_lo"], df[f"{key}_hi"], color=colour, alpha=0.15)
            bound = float(df["lossless_bound"].iloc[0])
            ax.axvline(bound, color=colour, linestyle=":", linewidth=1)
        ax.set_xscale("log")
        ticks = sorted(set(table["t_ref"]))
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.minorticks_off()
        ax.set_xlabel("t_ref (steps; dotted: lossless bound)")
        ax.set_title(title)
        ax.set_ylim(-0.03, 1.03)
    axes[0].set_ylabel("share of runs (95 % Wilson band)")
    axes[0].legend(loc="upper right")
    n = int(table["runs"].iloc[0]) if len(table) else 0
    fig.suptitle(f"Leader election on intel_lab, tp_max = 100, 10 tp_max, {n} seeds per point")
    fig.savefig(path, dpi=120)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``reentry.py RESULTS [RESULTS ...] -o OUT``.

    Parameters
    ----------
    argv
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status (1 if no ``reentry_intel_lab`` results are found).
    """
    roots, out = script_arguments(
        argv, __doc__, f"the {FOLDER} results directory, or a folder holding it"
    )
    folder = pick_results(results_dirs(roots, (FOLDER,)), FOLDER)
    if folder is None:
        shown = ", ".join(str(r) for r in roots)
        print(
            f"reentry.py: no {FOLDER} results in {shown}; run experiments/{FOLDER}.toml first",
            file=sys.stderr,
        )
        return 1
    res = load_results(folder)
    t_act = float(res.runs["params.t_activate"].iloc[0]) if "params.t_activate" in res.runs else 1.0
    table = rates(res.runs, t_activate=t_act)
    table.to_csv(out / "reentry.csv", index=False)
    write_markdown(table, out / "reentry.md")
    plot(table, out / "reentry_intel_lab.png")
    print((out / "reentry.md").read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
