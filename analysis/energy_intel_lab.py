"""Energy per agent per hour of the static primitives on Intel Lab (CC2420 profile).

Reads the results of ``experiments/energy_intel_lab.toml`` (six static primitives,
``time_unit = "1 ms"``, ``tp_max = 1000``, ``[energy] profile = "cc2420"``, with and
without ``sleep_refractory``) and writes into ``OUT``:

* ``energy_intel_lab.csv`` and ``energy_intel_lab.md``: per primitive and radio mode
  the mean energy of one agent scaled to one hour of model time,
  ``energy_j_mean * 3600 / (horizon * time_unit)``, with a 95 % bootstrap interval
  over the seeds, the mean power (mW), the broadcasts per agent per second and the
  saving of ``sleep_refractory`` against always listening, and the mean re-entries per
  run (waves that came back after the refractory period, docs/waves.md);
* ``energy_intel_lab.png``: a bar per primitive and mode, with the intervals.

Usage::

    python analysis/energy_intel_lab.py results -o results/report/energy_intel_lab

The argument is the results directory of ``energy_intel_lab.toml`` (any name) or a
folder holding ``energy_intel_lab``.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from wospp_des.analysis import load_results
from wospp_des.analysis.folders import pick_results, results_dirs, script_arguments
from wospp_des.analysis.markdown import markdown_table
from wospp_des.analysis.outcomes import bootstrap_mean_interval

FOLDER = "energy_intel_lab"
SLEEP = "energy.sleep_refractory"
_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}


def unit_seconds(text: str) -> float:
    """Seconds of one model unit from a ``time_unit`` string such as ``"1 ms"``."""
    number, unit = str(text).split()
    return float(number) * _UNITS[unit]


def per_hour(runs: pd.DataFrame) -> pd.DataFrame:
    """The ok runs with ``j_per_hour`` (J per agent per hour) and ``casts_per_s`` added."""
    runs = runs[runs["status"] == "ok"].copy()
    seconds = runs["horizon"].astype(float) * runs["experiment.time_unit"].map(unit_seconds)
    runs["j_per_hour"] = runs["energy_j_mean"].astype(float) * 3600.0 / seconds
    runs["casts_per_s"] = runs["broadcasts"].astype(float) / runs["n_agents"] / seconds
    return runs


def summarize(runs: pd.DataFrame) -> pd.DataFrame:
    """Per primitive and radio mode: mean J per agent per hour with a 95 % interval."""
    table = per_hour(runs)
    rows = []
    for (prim, sleep), df in table.groupby(["primitive", SLEEP], sort=True):
        values = df["j_per_hour"].to_numpy(dtype=float)
        lo, hi = bootstrap_mean_interval(values)
        mean = float(values.mean())
        rows.append(
            {
                "primitive": prim,
                "sleep_refractory": bool(sleep),
                "runs": len(df),
                "j_per_hour": mean,
                "lo": lo,
                "hi": hi,
                "mw": mean / 3.6,
                "casts_per_s": float(df["casts_per_s"].mean()),
                "reentries": float(df["reentries"].mean()) if "reentries" in df else math.nan,
            }
        )
    out = pd.DataFrame(rows)
    awake = out[~out["sleep_refractory"]].set_index("primitive")["j_per_hour"]
    out["saving"] = [
        1.0 - j / awake[p] if p in awake.index else math.nan
        for p, j in zip(out["primitive"], out["j_per_hour"], strict=True)
    ]
    return out


def write_markdown(table: pd.DataFrame, path: Path) -> None:
    """The table of :func:`summarize` in Markdown."""
    shown = pd.DataFrame(
        {
            "primitive": table["primitive"],
            "sleep_refractory": table["sleep_refractory"].map(lambda v: "yes" if v else "no"),
            "J per agent per hour": [
                f"{m:.1f} ({lo:.1f}-{hi:.1f})"
                for m, lo, hi in table[["j_per_hour", "lo", "hi"]].itertuples(index=False)
            ],
            "mean power (mW)": table["mw"].map(lambda v: f"{v:.2f}"),
            "broadcasts per agent per s": table["casts_per_s"].map(lambda v: f"{v:.3g}"),
            "saving vs listening": table["saving"].map(lambda v: f"{100 * v:.1f} %"),
            "re-entries per run": table["reentries"].map(lambda v: f"{v:.4g}"),
            "runs": table["runs"].astype(str),
        }
    )
    text = markdown_table(shown) + "\n"
    text += "\nMeans over the seeds of each point with 95 % bootstrap intervals.\n"
    path.write_text(text, encoding="utf-8")


def plot(table: pd.DataFrame, path: Path) -> None:
    """A bar per primitive and radio mode with its 95 % interval."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 3.8), layout="constrained")
    ax = fig.subplots()
    prims = sorted(set(table["primitive"]))
    x = np.arange(len(prims))
    for i, sleep in enumerate((False, True)):
        df = table[table["sleep_refractory"] == sleep].set_index("primitive").reindex(prims)
        err = np.vstack([df["j_per_hour"] - df["lo"], df["hi"] - df["j_per_hour"]])
        label = "sleep while refractory" if sleep else "always listening"
        ax.bar(x + (i - 0.5) * 0.4, df["j_per_hour"], 0.4, yerr=err, capsize=3, label=label)
    ax.set_xticks(x, prims, rotation=15)
    ax.set_ylabel("J per agent per hour (95 % CI)")
    ax.set_title("Intel Lab, CC2420, time unit 1 ms, tp_max = 1000")
    ax.legend(loc="lower right", fontsize=8)
    fig.savefig(path, dpi=100)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``energy_intel_lab.py RESULTS [RESULTS ...] -o OUT``.

    Parameters
    ----------
    argv
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status (1 if no ``energy_intel_lab`` results are found).
    """
    roots, out = script_arguments(
        argv, __doc__, f"the {FOLDER} results directory, or a folder holding it"
    )
    folder = pick_results(results_dirs(roots, (FOLDER,)), FOLDER)
    if folder is None:
        shown = ", ".join(str(r) for r in roots)
        print(
            f"energy_intel_lab.py: no {FOLDER} results in {shown}; "
            f"run experiments/{FOLDER}.toml first",
            file=sys.stderr,
        )
        return 1
    table = summarize(load_results(folder, tables=("runs",)).runs)
    table.to_csv(out / "energy_intel_lab.csv", index=False)
    write_markdown(table, out / "energy_intel_lab.md")
    plot(table, out / "energy_intel_lab.png")
    print((out / "energy_intel_lab.md").read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
