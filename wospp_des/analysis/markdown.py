"""Markdown text for reports: tables from data frames, value formatting and escaping.

Every string that comes from the data (a parameter value, a name, a column, a path)
goes into a report through :func:`escape_text`, so it reads as the text it is, never
as Markdown: a ``[x](file)`` in a config stays those characters and is no link, an
``![a](file)`` no image, a ``<script>`` no tag. :func:`markdown_table` and
:func:`parameter_list` escape every cell and name they are given.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "escape_text",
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
        "| " + " | ".join(escape_text(header) for header in headers) + " |",
        "|" + "|".join(" --- " for _ in headers) + "|",
    ]
    for row in frame.itertuples(index=False, name=None):
        lines.append("| " + " | ".join(escape_text(format_value(v)) for v in row) + " |")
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
        ``name=value`` pairs joined by commas, each name and value escaped
        (:func:`escape_text`); ``"none"`` when empty.
    """
    if not parameters:
        return "none"
    return ", ".join(
        f"{escape_text(name)}={escape_text(format_value(value))}"
        for name, value in parameters.items()
    )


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


#: Characters with a meaning in (GitHub-flavoured) Markdown or HTML, escaped with a
#: backslash; ``_`` only where it could open or close emphasis (not inside a word).
_SPECIAL = re.compile(r"[\\`*\[\]<>&|~$#]|(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])")
#: Control characters, line and paragraph separators and the bidirectional controls:
#: shown by their code point, so no string can break a line or reorder the text.
_INVISIBLE = re.compile("[\x00-\x1f\x7f-\x9f\u061c\u200e\u200f\u2028-\u202e\u2066-\u2069]")


def escape_text(text: Any) -> str:
    """A string from the data as Markdown that shows exactly that string.

    Parameters
    ----------
    text
        The string (anything else is converted with ``str``).

    Returns
    -------
    str
        ``text`` with every character that Markdown or HTML would read as markup
        (``\\ ` * [ ] < > & | ~ $ #`` and a ``_`` that is not inside a word) escaped
        by a backslash, a tab or line break as a space, and every other control or
        bidirectional-override character as its code point (``\\u202e``), so the
        text stays on one line of a table cell, heading or caption and cannot link,
        embed, emphasise or reorder anything.
    """
    value = re.sub(r"[\t\n\r]", " ", str(text))
    value = _INVISIBLE.sub(lambda match: f"\\u{ord(match.group()):04x}", value)
    return _SPECIAL.sub(lambda match: "\\" + match.group(), value)
