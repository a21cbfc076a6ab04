"""Synchronisation on drifting clocks: the spread of firing times in microseconds.

Reads the results of ``experiments/sync_clock.toml`` (synchronization at
``time_unit = "1 ms"``, ``tp_max = 1000``, on the figure-5 swarm and on Intel Lab, drift
sd 0 to 10,000 ppm, ``t_activate`` 1 and 0.1, with and without jitter and a 32 kHz
tick; traces on) and writes
into ``OUT``:

* ``sync_clock.csv`` and ``sync_clock.md``: per topology, ``t_activate``, timer model
  and drift the
  spread of the firing times of the last complete wave (the last group of broadcasts,
  split at gaps over ``tp_max / 2``, that starts at least ``tp_max / 2`` before the
  horizon), in microseconds, mean over the seeds with a 95 % bootstrap interval; the
  share of runs whose last wave has every agent fire exactly once (Wilson interval);
  and the primitive's own ``dphi_max_final`` (the spread of the agents' timers at the
  last sample) converted to microseconds, ``dphi / (2 pi) * tp_max * time_unit``;
* ``sync_clock.png``: the firing spread against the drift, one panel per
  ``t_activate``, one line per topology and timer model, with the 100 µs of the Reachback Firefly Algorithm marked.

Usage::

    python analysis/sync_clock.py results -o results/report/sync_clock

The argument is the results directory of ``sync_clock.toml`` (any name) or a folder
holding ``sync_clock``.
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
from wospp_des.analysis.outcomes import bootstrap_mean_interval, wilson_interval

FOLDER = "sync_clock"
DRIFT = "clock.drift_ppm.sd"
JITTER = "clock.jitter"
#: The synchronisation the Reachback Firefly Algorithm kept on MicaZ motes (SenSys 2005).
RFA_US = 100.0
_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}


def unit_seconds(text: str) -> float:
    """Seconds of one model unit from a ``time_unit`` string such as ``"1 ms"``."""
    number, unit = str(text).split()
    return float(number) * _UNITS[unit]


def last_wave(
    times: np.ndarray, agents: np.ndarray, tp_max: float, horizon: float
) -> tuple[float, int, int]:
    """Spread, broadcasts and distinct agents of the last complete wave of broadcasts.

    Parameters
    ----------
    times, agents
        Broadcast times (model units) and the agent of each.
    tp_max
        The period: groups of broadcasts are split at gaps over ``tp_max / 2``.
    horizon
        End of the run: the last group starting less than ``tp_max / 2`` before it may
        be cut, so the one before it is taken.

    Returns
    -------
    tuple
        ``(spread, broadcasts, agents)`` of that group (spread in model units); NaN and
        zeros when there is none.
    """
    order = np.argsort(times, kind="stable")
    t, a = np.asarray(times, dtype=float)[order], np.asarray(agents)[order]
    if t.size == 0:
        return math.nan, 0, 0
    starts = np.concatenate(([0], np.flatnonzero(np.diff(t) > tp_max / 2.0) + 1))
    ends = np.concatenate((starts[1:], [t.size]))
    complete = [i for i, s in enumerate(starts) if t[s] <= horizon - tp_max / 2.0]
    if not complete:
        return math.nan, 0, 0
    s, e = starts[complete[-1]], ends[complete[-1]]
    return float(t[e - 1] - t[s]), int(e - s), int(np.unique(a[s:e]).size)


def per_run(runs: pd.DataFrame, traces: pd.DataFrame) -> pd.DataFrame:
    """One row per ok run: its last wave's firing spread (µs) and whether it is whole."""
    runs = runs[runs["status"] == "ok"]
    casts = traces[traces["event"] == "broadcast"]
    groups = dict(tuple(casts.groupby("run_id", sort=False)))
    rows = []
    for r in runs.to_dict("records"):
        unit = unit_seconds(r["experiment.time_unit"])
        tp_max, horizon = float(r["params.tp_max"]), float(r["horizon"])
        df = groups.get(r["run_id"])
        if df is None:
            spread, n_casts, n_agents = math.nan, 0, 0
        else:
            spread, n_casts, n_agents = last_wave(
                df["time"].to_numpy(), df["agent"].to_numpy(), tp_max, horizon
            )
        n = int(r["n_agents"])
        rows.append(
            {
                "topology": r["topology.kind"],
                "t_activate": float(r["params.t_activate"]),
                "timers": "jitter + tick" if float(r[JITTER]) > 0 else "ideal",
                "drift_ppm_sd": float(r[DRIFT]),
                "spread_us": spread * unit * 1e6,
                "whole_wave": n_casts == n and n_agents == n,
                "dphi_us": float(r["dphi_max_final"]) / (2 * math.pi) * tp_max * unit * 1e6,
            }
        )
    return pd.DataFrame(rows)


def summarize(table: pd.DataFrame) -> pd.DataFrame:
    """Per topology, t_activate, timer model and drift: means and 95 % intervals."""
    rows = []
    keys = ["topology", "t_activate", "timers", "drift_ppm_sd"]
    for (topo, t_act, timers, drift), df in table.groupby(keys, sort=True):
        spread = df["spread_us"].dropna().to_numpy()
        dphi = df["dphi_us"].dropna().to_numpy()
        lo, hi = bootstrap_mean_interval(spread)
        dlo, dhi = bootstrap_mean_interval(dphi)
        n, k = len(df), int(df["whole_wave"].sum())
        wlo, whi = wilson_interval(k, n)
        rows.append(
            {
                "topology": topo,
                "t_activate": t_act,
                "timers": timers,
                "drift_ppm_sd": drift,
                "runs": n,
                "spread_us": float(spread.mean()) if spread.size else math.nan,
                "spread_lo": lo,
                "spread_hi": hi,
                "spread_max_us": float(spread.max()) if spread.size else math.nan,
                "whole_waves": k,
                "whole_lo": wlo,
                "whole_hi": whi,
                "dphi_us": float(dphi.mean()) if dphi.size else math.nan,
                "dphi_lo": dlo,
                "dphi_hi": dhi,
            }
        )
    return pd.DataFrame(rows)


def write_markdown(table: pd.DataFrame, path: Path) -> None:
    """The table of :func:`summarize` in Markdown."""
    shown = pd.DataFrame(
        {
            "topology": table["topology"],
            "t_activate": table["t_activate"].map(lambda v: f"{v:g}"),
            "timers": table["timers"],
            "drift sd (ppm)": table["drift_ppm_sd"].map(lambda v: f"{v:g}"),
            "firing spread, last wave (µs)": [
                f"{m:.0f} ({lo:.0f}-{hi:.0f})"
                for m, lo, hi in table[["spread_us", "spread_lo", "spread_hi"]].itertuples(
                    index=False
                )
            ],
            "largest (µs)": table["spread_max_us"].map(lambda v: f"{v:.0f}"),
            "runs with one broadcast per agent": [
                f"{k}/{n} ({100 * lo:.0f}-{100 * hi:.0f} %)"
                for k, n, lo, hi in table[
                    ["whole_waves", "runs", "whole_lo", "whole_hi"]
                ].itertuples(index=False)
            ],
            "dphi_max_final (µs)": [
                f"{m:.0f} ({lo:.0f}-{hi:.0f})"
                for m, lo, hi in table[["dphi_us", "dphi_lo", "dphi_hi"]].itertuples(index=False)
            ],
        }
    )
    text = markdown_table(shown) + "\n"
    text += (
        "\nMeans over the seeds of each point with 95 % bootstrap intervals; shares with "
        f"95 % Wilson intervals. Reachback Firefly Algorithm on MicaZ: {RFA_US:g} µs.\n"
    )
    path.write_text(text, encoding="utf-8")


def plot(table: pd.DataFrame, path: Path) -> None:
    """Firing spread against drift sd: a panel per t_activate, a line per topology and timers."""
    from matplotlib.figure import Figure

    acts = sorted(set(table["t_activate"]), reverse=True)
    fig = Figure(figsize=(4.5 * len(acts) + 1, 4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(acts), sharey=True))
    for ax, t_act in zip(axes, acts, strict=True):
        part = table[table["t_activate"] == t_act]
        for i, ((topo, timers), df) in enumerate(part.groupby(["topology", "timers"], sort=True)):
            x = df["drift_ppm_sd"].to_numpy(dtype=float)
            x = np.where(x > 0, x, 1.0)  # drift 0 drawn at 1 on the log axis
            style = "-" if timers == "ideal" else "--"
            colour = f"C{i // 2}"
            ax.plot(x, df["spread_us"], "o" + style, color=colour, label=f"{topo}, {timers}")
            ax.fill_between(x, df["spread_lo"], df["spread_hi"], color=colour, alpha=0.15)
        ax.axhline(RFA_US, color="k", linestyle=":", linewidth=1, label="RFA on MicaZ (100 µs)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("drift sd (ppm; 0 drawn at 1)")
        ax.set_title(f"t_activate = {t_act:g} (time unit 1 ms, tp_max = 1000)", fontsize=9)
    axes[0].set_ylabel("firing spread of the last wave (µs, 95 % band)")
    axes[0].legend(fontsize=7)
    fig.savefig(path, dpi=90)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``sync_clock.py RESULTS [RESULTS ...] -o OUT``.

    Parameters
    ----------
    argv
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status (1 if no ``sync_clock`` results with traces are found).
    """
    roots, out = script_arguments(
        argv, __doc__, f"the {FOLDER} results directory, or a folder holding it"
    )
    folder = pick_results(results_dirs(roots, (FOLDER,)), FOLDER)
    res = load_results(folder) if folder is not None else None
    if res is None or res.traces is None:
        shown = ", ".join(str(r) for r in roots)
        print(
            f"sync_clock.py: no {FOLDER} results with traces in {shown}; "
            f"run experiments/{FOLDER}.toml first",
            file=sys.stderr,
        )
        return 1
    table = summarize(per_run(res.runs, res.traces))
    table.to_csv(out / "sync_clock.csv", index=False)
    write_markdown(table, out / "sync_clock.md")
    plot(table, out / "sync_clock.png")
    print((out / "sync_clock.md").read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
