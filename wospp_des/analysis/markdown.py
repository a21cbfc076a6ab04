"""Markdown text for reports: tables from data frames and value formatting."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "estimate_text",
    "format_value",
    "markdown_table",
    "parameter_list",
    "sentence",
    "slug",
]


def format_value(value: Any, digits: int = 4) -> str:
    """Format one table cell: integers as is, floats to ``digits`` significant digits.

    Parameters
    ----------
    value
        The cell value.
    digits
        Significant digits for floats.

    Returns
    -------
    str
        The text; ``"–"`` for missing values (None, NaN, pandas NA).
    """
    if value is None or value is pd.NA or value is pd.NaT:
        return "–"
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        number = float(value)
        if math.isnan(number):
            return "–"
        if number.is_integer() and abs(number) < 10**digits:
            return str(int(number))
        return f"{number:.{digits}g}"
    return str(value)


def markdown_table(frame: pd.DataFrame, columns: Sequence[str] | None = None) -> str:
    """Render a data frame as a GitHub-flavoured Markdown table.

    Parameters
    ----------
    frame
        The rows to show (the index is not shown).
    columns
        Header texts, one per column; the column names if None.

    Returns
    -------
    str
        The table, one line per row, without a trailing newline; ``"(no rows)"`` for an
        empty frame.
    """
    headers = [str(name) for name in (columns if columns is not None else frame.columns)]
    if len(headers) != frame.shape[1]:
        raise ValueError(f"{len(headers)} headers for {frame.shape[1]} columns")
    if frame.empty:
        return "(no rows)"
    lines = [
        "| " + " | ".join(_escape(header) for header in headers) + " |",
        "|" + "|".join(" --- " for _ in headers) + "|",
    ]
    for row in frame.itertuples(index=False, name=None):
        lines.append("| " + " | ".join(_escape(format_value(value)) for value in row) + " |")
    return "\n".join(lines)


def parameter_list(parameters: Mapping[str, Any]) -> str:
    """Inline text for a set of parameters, for instance ``"params.t_ref=5, topology.n=50"``.

    Parameters
    ----------
    parameters
        Parameter name to value.

    Returns
    -------
    str
        ``name=value`` pairs joined by commas; ``"none"`` when empty.
    """
    if not parameters:
        return "none"
    return ", ".join(f"{name}={format_value(value)}" for name, value in parameters.items())


def estimate_text(mean: float, low: float, high: float) -> str:
    """``mean [low, high]`` for a table cell; ``–`` for no value, the mean without bounds."""
    if math.isnan(mean):
        return "–"
    if math.isnan(low) or math.isnan(high):
        return format_value(mean)
    return f"{format_value(mean)} [{format_value(low)}, {format_value(high)}]"


def sentence(text: str) -> str:
    """``text`` with its first letter in upper case (a caption starting with a name)."""
    return text[:1].upper() + text[1:]


def slug(text: str) -> str:
    """A file-name stem from a metric or key name: dots and odd characters as ``-``."""
    return re.sub(r"[^A-Za-z0-9_-]+", "-", text.replace(".", "-")).strip("-") or "metric"


def _escape(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")
