"""The energy section of a results report (runs with an ``[energy]`` section).

:func:`write_energy` draws the mean energy per agent (``energy_j_mean``) of every swept
point, or of the primitive when nothing is swept, with confidence intervals. Runs
without the energy columns give no section.
"""

from __future__ import annotations

from wospp_des.analysis import figures
from wospp_des.analysis.labels import axis_label
from wospp_des.analysis.markdown import sentence
from wospp_des.analysis.report_context import ReportContext, fixed_text, n_text, thin
from wospp_des.analysis.summaries import summarize

__all__ = ["ENERGY_METRIC", "write_energy"]

#: The runs column the section draws: the mean over the agents of the energy spent (J).
ENERGY_METRIC = "energy_j_mean"


def write_energy(report: ReportContext) -> None:
    """Energy per agent against the first swept key (a line per other swept key)."""
    if ENERGY_METRIC not in report.runs.columns:
        return
    runs = report.applicable(ENERGY_METRIC)
    if runs[ENERGY_METRIC].notna().sum() == 0:
        return
    varying = report.varying
    x = varying[0] if varying else "primitive"
    hue = varying[1:]
    summary = summarize(runs, ENERGY_METRIC, [*hue, x], level=report.level, interval="auto")
    shown, note = thin(summary, hue, report.max_lines)
    png = figures.plot_against(
        shown,
        report.out_dir / "energy.png",
        x=x,
        metric=ENERGY_METRIC,
        by=hue,
        title="energy per agent (J)",
    )
    report.written.append(png)
    caption = (
        f"{axis_label(ENERGY_METRIC)} per {axis_label(x)}; points: mean over runs "
        f"({n_text(summary)}), bars: {report.metric_ci_text(ENERGY_METRIC, runs[ENERGY_METRIC])}. "
        f"{note}Fixed: {fixed_text(report)}."
    )
    report.lines += [
        "## Energy",
        "",
        "Energy spent per agent over the run (transmit, listen and sleep times times the "
        "radio's currents; see docs/realism.md).",
        "",
        f"![energy per agent]({png.name})",
        "",
        f"*{sentence(caption)}*",
        "",
    ]
