"""Bounds on topology files, checked while they are read.

A topology file is refused before it is parsed if it is larger than
:func:`max_file_bytes`, and while it is parsed as soon as it declares more nodes than
:func:`max_file_nodes`, so a file of millions of nodes fails within seconds instead of
filling the memory with a graph no run could use. Both limits can be raised (or
lowered) with an environment variable: ``WOSPP_MAX_TOPOLOGY_BYTES`` (bytes; a suffix K,
M or G multiplies by 1024's powers) and ``WOSPP_MAX_TOPOLOGY_NODES``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from wospp_des.errors import TopologyError

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_FILE_NODES",
    "NodeCount",
    "check_file_size",
    "max_file_bytes",
    "max_file_nodes",
]

#: Default largest topology file: 100 MiB (a GraphML of 10^5 nodes with positions and a
#: million links is about 70 MB; the shipped deployments are under 1 MB).
MAX_FILE_BYTES = 100 * 1024**2
#: Default most nodes a topology file may declare (the largest shipped deployment has
#: a few hundred; generated swarms of millions are drawn, not read).
MAX_FILE_NODES = 100_000
_BYTES_ENV = "WOSPP_MAX_TOPOLOGY_BYTES"
_NODES_ENV = "WOSPP_MAX_TOPOLOGY_NODES"


def _env_size(name: str, default: int, *, suffixes: bool) -> int:
    given = os.environ.get(name, "").strip()
    if not given:
        return default
    pattern = r"(\d+)\s*([KMG]?)B?" if suffixes else r"(\d+)()"
    match = re.fullmatch(pattern, given, flags=re.IGNORECASE)
    if match is None or int(match.group(1)) < 1:
        raise TopologyError(f"{name} must be a positive whole number, got {given!r}")
    return int(match.group(1)) * 1024 ** " KMG".index(match.group(2).upper() or " ")


def max_file_bytes() -> int:
    """The largest topology file read: ``WOSPP_MAX_TOPOLOGY_BYTES`` or :data:`MAX_FILE_BYTES`."""
    return _env_size(_BYTES_ENV, MAX_FILE_BYTES, suffixes=True)


def max_file_nodes() -> int:
    """Most nodes a topology file may declare: ``WOSPP_MAX_TOPOLOGY_NODES`` or the default."""
    return _env_size(_NODES_ENV, MAX_FILE_NODES, suffixes=False)


def check_file_size(path: str | os.PathLike[str]) -> None:
    """Refuse a file larger than :func:`max_file_bytes` before reading it.

    Raises
    ------
    TopologyError
        Naming the file, its size and the limit. A file that cannot be stat'ed is left
        to the read that follows, which says why.
    """
    try:
        size = Path(path).stat().st_size
    except (OSError, ValueError):
        return
    limit = max_file_bytes()
    if size > limit:
        raise TopologyError(
            f"file of {size:,} bytes, more than the limit of {limit:,} bytes for a topology "
            f"file (set {_BYTES_ENV} to change it)",
            source=str(path),
            key="topology.path",
        )


class NodeCount:
    """Counts the nodes a file declares as it is read; refuses one too many.

    Parameters
    ----------
    source
        The file, for the message.
    """

    def __init__(self, source: str) -> None:
        self.source = source
        self.limit = max_file_nodes()
        self.count = 0

    def add(self, line: int | None, new: int = 1) -> None:
        """Count ``new`` more nodes, found at ``line``; raise past the limit."""
        self.count += new
        if self.count > self.limit:
            where = f"line {line}: " if line is not None else ""
            raise TopologyError(
                f"{where}more than {self.limit:,} nodes, the limit for a topology file "
                f"(set {_NODES_ENV} to change it; a generated topology has no such limit)",
                source=self.source,
                key="topology.path",
            )
