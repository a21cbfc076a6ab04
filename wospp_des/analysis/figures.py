"""Figures drawn from summary tables (the output of :mod:`wospp_des.analysis.summaries`).

Each function takes a summary frame, draws one PNG with matplotlib's Agg canvas and
returns its path. Matplotlib is imported inside the functions, so importing this module
(or :mod:`wospp_des.analysis`) does not import it, and no global backend is switched:
every figure is a :class:`matplotlib.figure.Figure` with its own Agg canvas.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wospp_des.analysis.labels import axis_label
from wospp_des.analysis.selection import group_frames

__all__ = ["group_label", "plot_against", "plot_heatmap", "plot_series"]

_DPI = 100
_MANY_LINES = 10
_LONG_LABEL = 40  # legend labels longer than this go below the axes


def group_label(keys: Sequence[str], values: Sequence[Any]) -> str:
    """Legend text for one parameter point, for instance ``"p_loss=0.3, n=50"``.

    Parameters
    ----------
    keys
        The grouping columns (dotted paths are shortened to their last part unless two
        keys would then read the same).
    values
        The group's values, in the order of ``keys``.

    Returns
    -------
    str
        ``"key=value"`` pairs joined by commas, leaving out keys without a value at this
        point (NaN: a key of a swept table that this point's table does not set, such as
        the Gilbert-Elliott parameters of a Bernoulli channel); ``"all runs"`` when there
        are no keys.
    """
    if not keys:
        return "all runs"
    short = [key.rsplit(".", 1)[-1] for key in keys]
    names = short if len(set(short)) == len(short) else list(keys)
    pairs = [(name, value) for name, value in zip(names, values, strict=True) if not _nan(value)]
    return ", ".join(f"{name}={_format_value(value)}" for name, value in pairs) or "all runs"


def plot_series(
    summary: pd.DataFrame,
    out: str | Path,
    *,
    metric: str,
    by: Sequence[str] = (),
    title: str | None = None,
) -> Path:
    """Metric against time, one line per parameter point, with its confidence band.

    Parameters
    ----------
    summary
        Output of :func:`~wospp_des.analysis.summaries.summarize_series`: the ``by`` columns,
        ``time``, ``mean``, ``ci_low``, ``ci_high``.
    out
        PNG file to write.
    metric
        Metric name, used for the y-axis label.
    by
        Columns that identify a line.
    title
        Figure title; the metric name if None.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    figure, axes = _new_figure()
    groups = group_frames(summary, list(by))
    colours = _colours(len(groups))
    for (key, frame), colour in zip(groups, colours, strict=True):
        frame = frame.sort_values("time")
        label = group_label(list(by), key)
        axes.plot(frame["time"], frame["mean"], color=colour, label=label, linewidth=1.4)
        axes.fill_between(
            frame["time"].to_numpy(dtype=float),
            frame["ci_low"].to_numpy(dtype=float),
            frame["ci_high"].to_numpy(dtype=float),
            color=colour,
            alpha=0.2,
            linewidth=0,
        )
    axes.set_xlabel(axis_label("time"))
    axes.set_ylabel(axis_label(metric))
    axes.set_title(title or metric)
    _legend(axes, len(groups))
    return _save(figure, out)


def plot_against(
    summary: pd.DataFrame,
    out: str | Path,
    *,
    x: str,
    metric: str,
    by: Sequence[str] = (),
    title: str | None = None,
    y_limits: tuple[float, float] | None = None,
    dodge: float = 0.0,
) -> Path:
    """Mean of a summary metric against a parameter, with confidence intervals.

    One line per group of ``by`` (for instance per topology); error bars show the
    interval ``[ci_low, ci_high]``. A non-numeric ``x`` is drawn as evenly spaced
    categories.

    Parameters
    ----------
    summary
        Output of :func:`~wospp_des.analysis.summaries.summarize` grouped by ``[*by, x]``.
    out
        PNG file to write.
    x
        The parameter column on the x axis, for instance ``"channel.p_loss"``.
    metric
        Metric name, used for the y-axis label.
    by
        Columns that identify a line.
    title
        Figure title; the metric name if None.
    y_limits
        Fixed y-axis range, for instance ``(0, 1)`` for a share of runs (drawn with a
        small margin so points at the ends stay visible); matplotlib's if None.
    dodge
        Shift of neighbouring lines along x, as a fraction of the x range (numeric x)
        or of one category, so that bars at the same x stay apart; 0 draws every line
        at its true x.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    figure, axes = _new_figure()
    numeric_x = pd.api.types.is_numeric_dtype(summary[x]) and not pd.api.types.is_bool_dtype(
        summary[x]
    )
    categories = [] if numeric_x else sorted(summary[x].astype(str).unique())
    groups = group_frames(summary, list(by))
    colours = _colours(len(groups))
    span = 1.0
    if numeric_x and summary[x].notna().any():
        span = float(summary[x].max() - summary[x].min()) or 1.0
    for index, ((key, frame), colour) in enumerate(zip(groups, colours, strict=True)):
        frame = frame.sort_values(x)
        if numeric_x:
            positions = frame[x].to_numpy(dtype=float)
        else:
            positions = np.array([categories.index(str(value)) for value in frame[x]], dtype=float)
        positions = positions + (index - (len(groups) - 1) / 2.0) * dodge * span
        mean = frame["mean"].to_numpy(dtype=float)
        low = mean - frame["ci_low"].to_numpy(dtype=float)
        high = frame["ci_high"].to_numpy(dtype=float) - mean
        errors = np.nan_to_num(np.vstack([low, high]), nan=0.0)
        axes.errorbar(
            positions,
            mean,
            yerr=errors,
            color=colour,
            marker="o",
            markersize=4,
            capsize=3,
            linewidth=1.4,
            label=group_label(list(by), key),
        )
    if not numeric_x:
        axes.set_xticks(range(len(categories)), categories)
    if y_limits is not None:
        margin = 0.03 * (y_limits[1] - y_limits[0])
        axes.set_ylim(y_limits[0] - margin, y_limits[1] + margin)
    axes.set_xlabel(axis_label(x))
    axes.set_ylabel(axis_label(metric))
    axes.set_title(title or metric)
    _legend(axes, len(groups))
    return _save(figure, out)


def plot_heatmap(
    table: pd.DataFrame,
    out: str | Path,
    *,
    value_label: str,
    title: str | None = None,
    limit: float | None = None,
) -> Path:
    """A heat map of a pivot table, with each cell's value written in it.

    The colour scale is diverging and centred on zero (white), so signed deviations read
    as under- (blue) or over- (red) estimates.

    Parameters
    ----------
    table
        Pivot table: the index is the y parameter, the columns the x parameter, cells the
        values (NaN cells stay blank). Index and columns must carry their names.
    out
        PNG file to write.
    value_label
        Label of the colour bar, with units.
    title
        Figure title.
    limit
        The colour scale spans ``[-limit, limit]``; the largest absolute cell value if
        None. Pass one limit to several heat maps to make their colours comparable.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    values = table.to_numpy(dtype=float)
    n_rows, n_columns = values.shape
    width = min(4.0 + 0.6 * n_columns, 16.0)
    height = min(3.0 + 0.4 * n_rows, 12.0)
    figure, axes = _new_figure(size=(width, height))
    axes.grid(False)
    if limit is None:
        limit = float(np.nanmax(np.abs(values))) if np.isfinite(values).any() else 1.0
    limit = limit if limit > 0 else 1.0
    image = axes.imshow(
        np.ma.masked_invalid(values),
        origin="lower",
        aspect="auto",
        cmap="RdBu_r",
        vmin=-limit,
        vmax=limit,
    )
    colour_bar = figure.colorbar(image, ax=axes)
    colour_bar.set_label(value_label)
    axes.set_xticks(range(n_columns), [_format_value(value) for value in table.columns])
    axes.set_yticks(range(n_rows), [_format_value(value) for value in table.index])
    axes.set_xlabel(axis_label(str(table.columns.name)))
    axes.set_ylabel(axis_label(str(table.index.name)))
    if n_rows * n_columns <= 400:
        font_size = 8 if n_rows * n_columns <= 100 else 6
        for row in range(n_rows):
            for column in range(n_columns):
                value = values[row, column]
                if np.isfinite(value):
                    axes.text(
                        column,
                        row,
                        f"{value:.3g}",
                        ha="center",
                        va="center",
                        fontsize=font_size,
                        color="white" if abs(value) > 0.6 * limit else "black",
                    )
    if title:
        axes.set_title(title)
    return _save(figure, out)


# --- helpers -------------------------------------------------------------------------


def _new_figure(size: tuple[float, float] = (6.4, 4.2)) -> tuple[Any, Any]:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ModuleNotFoundError as exc:
        raise ModuleNotFoundError(
            "figures need matplotlib; install the plot extra: pip install 'wospp-des[plot]'",
            name="matplotlib",
        ) from exc
    figure = Figure(figsize=size, dpi=_DPI, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    axes.grid(True, alpha=0.3)
    return figure, axes


def _save(figure: Any, out: str | Path) -> Path:
    """Write the figure; every text drawn as it is (a ``$`` from the data is no math)."""
    from matplotlib import rc_context
    from matplotlib.text import Text

    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    for text in figure.findobj(Text):
        text.set_parse_math(False)
    with rc_context({"text.parse_math": False}):  # tick labels are made as it draws
        figure.savefig(path, format="png")
    return path


def _colours(count: int) -> list[Any]:
    from matplotlib import colormaps

    if count <= _MANY_LINES:
        palette = colormaps["tab10"]
        return [palette(index) for index in range(count)]
    palette = colormaps["viridis"]
    return [palette(index / max(count - 1, 1)) for index in range(count)]


def _legend(axes: Any, count: int) -> None:
    if count == 0:
        return
    labels = axes.get_legend_handles_labels()[1]
    if count == 1 and labels == ["all runs"]:
        return
    if max(map(len, labels), default=0) > _LONG_LABEL:  # below the axes, one per row
        width, height = axes.figure.get_size_inches()
        axes.figure.set_size_inches(width, height + 0.25 * min(count, 12))
        axes.figure.legend(fontsize=7, loc="outside lower center")
    elif count <= 6:
        axes.legend(fontsize=8)
    else:  # outside the axes, to the right, so lines stay visible; widen to make room
        width, height = axes.figure.get_size_inches()
        axes.figure.set_size_inches(width * 1.4, height)
        axes.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)


def _nan(value: Any) -> bool:
    return isinstance(value, float | np.floating) and bool(np.isnan(value))


def _format_value(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return "nan" if np.isnan(value) else f"{float(value):g}"
    return str(value)
