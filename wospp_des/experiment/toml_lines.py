"""Where keys stand in a TOML text: a line scanner, as :mod:`tomllib` gives no positions.

:class:`TomlLines` finds the line of a table header or of a key assignment, so that
config errors can name the line they are about.
"""

from __future__ import annotations

import re

__all__ = ["TomlLines"]


class TomlLines:
    """Where keys are in a TOML text: a line scanner (tomllib gives no positions)."""

    _HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
    _KEY = re.compile(r"""^\s*(?:"((?:[^"\\]|\\.)*)"|'([^']*)'|([A-Za-z0-9_.\-]+))\s*=""")

    def __init__(self, text: str) -> None:
        self.lines = text.splitlines()
        self.headers: dict[str, int] = {}
        self.keys: dict[tuple[str, str], int] = {}
        table = ""
        for no, line in enumerate(self.lines, start=1):
            m = self._HEADER.match(line)
            if m:
                table = m.group(2).replace('"', "").replace("'", "").replace(" ", "")
                self.headers.setdefault(table, no)
                continue
            k = self._KEY.match(line)
            if k:
                key = next(g for g in k.groups() if g is not None)
                full = f"{table}.{key}" if table else key
                section, _, rest = full.partition(".")
                if table == "sweep":
                    section, rest = "sweep", key
                self.keys.setdefault((section, rest), no)

    def find(self, section: str, key: str | None = None) -> int | None:
        """Line of ``key`` in ``section`` (or of the section's header), if found."""
        if key is not None and (section, key) in self.keys:
            return self.keys[(section, key)]
        if key is not None and section != "sweep":
            parts = key.split(".")
            for n in range(len(parts) - 1, 0, -1):
                line = self.keys.get((section, ".".join(parts[:n])))
                if line is not None:
                    return line
        if key is not None and f"{section}.{key}" in self.headers:
            return self.headers[f"{section}.{key}"]
        if section in self.headers:
            return self.headers[section]
        return self.keys.get(("", section))

    def find_after(self, start: int | None, key: str, skip: int = 0) -> int | None:
        """Line of the ``skip``-th assignment of ``key`` at or after line ``start``.

        Inline tables count (``{ "params.t_ref" = 3 }``), so with one point per line
        ``skip`` = the number of earlier points setting ``key`` finds a point's line.
        """
        if start is None:
            return None
        pattern = re.compile(
            rf"""(^|[{{,\s])("{re.escape(key)}"|'{re.escape(key)}'|{re.escape(key)})\s*="""
        )
        for no in range(start, len(self.lines) + 1):
            if pattern.search(self.lines[no - 1]):
                if skip == 0:
                    return no
                skip -= 1
        return None
