"""Shared parsing of topology files: text lines, fields, numbers, ids, edge attributes.

The readers of :mod:`wospp_des.topology.graph_files` and
:mod:`wospp_des.topology.tables` split lines into fields with :func:`read_rows`, read
numbers with :func:`parse_float`, turn integer-looking ids into ints with
:func:`int_ids` and normalise edge attributes (reception probability -> ``p_loss``)
with :func:`edge_attrs`. Problems raise :class:`~wospp_des.errors.TopologyError`.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Hashable, Iterable, Iterator, Mapping, Sequence

import numpy as np

from wospp_des.errors import TopologyError
from wospp_des.topology.file_limits import check_file_size

__all__ = [
    "PRR_NAMES",
    "RECEIVER_NAMES",
    "SENDER_NAMES",
    "PathLike",
    "as_number",
    "edge_attrs",
    "int_ids",
    "open_lines",
    "parse_float",
    "pick_column",
    "read_rows",
    "split_fields",
]

PathLike = str | os.PathLike[str]

#: Attribute / column names read as a reception probability (``p_loss = 1 - value``).
PRR_NAMES = ("prr", "pdr", "pdr_mean", "probability", "prob", "reception")

SENDER_NAMES = ("sender", "src", "source", "from", "tx", "u", "src_eui64", "node1")
RECEIVER_NAMES = ("receiver", "dst", "target", "to", "rx", "v", "dst_eui64", "node2")
_INT_RE = re.compile(r"-?(0|[1-9][0-9]*)")
_INT64 = 2**63 - 1


def open_lines(path: PathLike) -> list[str]:
    """Read a text file, raising TopologyError if it is missing, unreadable or too large.

    A file larger than :func:`~wospp_des.topology.file_limits.max_file_bytes` is refused
    before it is opened.
    """
    if "\0" in str(path):
        shown = repr(str(path))
        shown = shown if len(shown) <= 200 else shown[:197] + "..."
        raise TopologyError(f"the path contains a NUL character: {shown}", key="topology.path")
    check_file_size(path)
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read().splitlines()
    except MemoryError:
        raise TopologyError("file too large to read into memory", source=str(path)) from None
    except FileNotFoundError:
        raise TopologyError("file not found", source=str(path)) from None
    except UnicodeDecodeError as exc:
        raise TopologyError(f"not a UTF-8 text file ({exc.reason})", source=str(path)) from None
    except OSError as exc:
        raise TopologyError(f"cannot read file: {exc.strerror}", source=str(path)) from None


def split_fields(text: str, delimiter: str | None) -> list[str]:
    """Split one line into fields: ``delimiter``, else comma, semicolon or whitespace."""
    if not text:
        return []
    if delimiter is None:
        delimiter = "," if "," in text else ";" if ";" in text else None
    if delimiter is None:
        return text.split()
    return [f.strip() for f in text.split(delimiter)]


def read_rows(
    path: PathLike, delimiter: str | None, *, dict_tail: bool = False
) -> Iterator[tuple[int, list[str]]]:
    """Yield ``(line number, fields)`` for non-blank, non-comment lines.

    With ``dict_tail``, a ``{...}`` at the end of a line stays one field.
    """
    if delimiter == "":
        raise TopologyError(
            "topology.delimiter must be a non-empty string, got ''", key="topology.delimiter"
        )
    for lineno, raw in enumerate(open_lines(path), start=1):
        text = raw.strip()
        if not text or text.startswith("#"):
            continue
        if dict_tail and "{" in text:
            head, _, tail = text.partition("{")
            yield lineno, [*split_fields(head.strip().rstrip(",;"), delimiter), "{" + tail]
        else:
            yield lineno, split_fields(text, delimiter)


def parse_float(text: str) -> float | None:
    """``text`` as a finite float, or ``None`` if it is not a number (or is infinite or NaN)."""
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def int_ids(ids: Sequence[Hashable], source: str | None = None) -> dict[Hashable, Hashable]:
    """Map string ids to ints when *all* of them are canonical integers.

    Raises
    ------
    TopologyError
        An integer id (given or mapped) does not fit int64 (results store node ids so).
    """
    if ids and all(isinstance(i, str) and _INT_RE.fullmatch(i) for i in ids):
        mapping: dict[Hashable, Hashable] = {i: int(str(i)) for i in ids}
    else:
        mapping = {i: i for i in ids}
    check_int_ids(mapping.values(), source)
    return mapping


def check_int_ids(ids: Iterable[Hashable], source: str | None) -> None:
    """Raise TopologyError if an integer node id does not fit int64."""
    for node in ids:
        if (
            isinstance(node, int)
            and not isinstance(node, bool)
            and not _INT64 >= node >= -_INT64 - 1
        ):
            shown = str(node) if len(str(node)) <= 40 else str(node)[:37] + "..."
            raise TopologyError(
                f"node id {shown} does not fit a 64-bit integer (at most {_INT64})",
                source=source,
            )


def pick_column(header: Sequence[str], names: Sequence[str]) -> int | None:
    """Index of the first of ``names`` among the ``header`` fields (case- and space-insensitive), or
    ``None``.
    """
    lowered = [h.strip().lower() for h in header]
    for name in names:
        if name in lowered:
            return lowered.index(name)
    return None


def edge_attrs(attrs: Mapping[str, object], where: str, source: str) -> dict[str, object]:
    """Normalise edge attributes: reception probability -> p_loss (and ``prr``), numeric delay.

    An edge with both ``p_loss`` and a reception probability (as written by ``wospp
    topology export``) keeps both when they agree (``prr = 1 - p_loss``).
    """
    out = dict(attrs)
    prr_keys = [k for k in out if k.lower() in PRR_NAMES]
    if len(prr_keys) == 1 and "p_loss" in out:
        key = prr_keys[0]
        prr, p_loss = as_number(out[key]), as_number(out["p_loss"])
        if prr is None or p_loss is None or abs(1.0 - prr - p_loss) > 1e-9:
            raise TopologyError(
                f"{where}: {key} and p_loss disagree ({attrs[key]!r} and {attrs['p_loss']!r}); "
                "give one of them, or prr = 1 - p_loss",
                source=source,
            )
        out[key] = prr
        prr_keys = []
    if prr_keys and "p_loss" in out:
        raise TopologyError(
            f"{where}: give either p_loss or {prr_keys[0]}, not both", source=source
        )
    if len(prr_keys) > 1:
        raise TopologyError(
            f"{where}: several reception probabilities ({', '.join(prr_keys)})", source=source
        )
    for key in prr_keys:
        value = as_number(out.pop(key))
        if value is None or not 0.0 <= value <= 1.0:
            raise TopologyError(
                f"{where}: {key} must be a probability in [0, 1], got {attrs[key]!r}",
                source=source,
            )
        out["p_loss"] = 1.0 - value
        out["prr"] = value  # as read, so an export writes it without rounding noise
    if "p_loss" in out:
        value = as_number(out["p_loss"])
        if value is None or not 0.0 <= value <= 1.0:
            raise TopologyError(
                f"{where}: p_loss must be a number in [0, 1], got {attrs['p_loss']!r}",
                source=source,
            )
        out["p_loss"] = value
    if "delay" in out:
        value = as_number(out["delay"])
        if value is None or value < 0:
            raise TopologyError(
                f"{where}: delay must be a finite number >= 0, got {attrs['delay']!r}",
                source=source,
            )
        out["delay"] = value
    return out


def as_number(value: object) -> float | None:
    """``value`` as a finite float if it is a number or numeric text, else ``None`` (booleans are
    not numbers).
    """
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float | np.integer | np.floating):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, str):
        return parse_float(value.strip())
    return None
