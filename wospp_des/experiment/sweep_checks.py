"""The sweep half of config validation: sweep keys, points, their lines in the file.

:class:`SweepChecks` is the base of the validator in :mod:`wospp_des.experiment.validate`:
it checks the ``[sweep]`` table (grid keys and explicit points), checks its points one
at a time (applying a point's values to the config), and turns a point's error into a
:class:`~wospp_des.errors.ConfigError` with the file and the line of its key (the
sweep entry that sets it, or the key itself). The config's sections and keys are the
constants below.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator, Mapping
from typing import Any

from wospp_des.engine.channel import GE_KEYS
from wospp_des.engine.primitive import did_you_mean
from wospp_des.errors import ConfigError
from wospp_des.experiment.build import check_import_path, names_code
from wospp_des.experiment.checks import CHANNEL_KEYS, PointChecker, columns
from wospp_des.experiment.limits import check_limits
from wospp_des.experiment.spec import Point
from wospp_des.experiment.sweep import (
    canonical_json,
    sweep_values,
)
from wospp_des.experiment.toml_lines import TomlLines

__all__ = [
    "DELAY_KEYS",
    "EXPERIMENT_KEYS",
    "MAX_DEPTH",
    "MAX_RUNS",
    "OUTPUT_KEYS",
    "PRIMITIVE_KEYS",
    "SECTIONS",
    "SWEEPABLE_EXPERIMENT_KEYS",
    "SweepChecks",
    "is_int",
    "kind_name",
]

#: Top-level tables of a config, in the order they are documented.
SECTIONS = (
    "experiment",
    "primitive",
    "params",
    "topology",
    "channel",
    "faults",
    "energy",
    "clock",
    "radio",
    "sweep",
    "output",
)
#: Keys of ``[experiment]``.
EXPERIMENT_KEYS = (
    "name",
    "seeds",
    "seed",
    "horizon",
    "sample_every",
    "engine",
    "allow_import",
    "time_unit",
    "run_timeout",
)
#: Keys of ``[experiment]`` a sweep may vary.
SWEEPABLE_EXPERIMENT_KEYS = ("horizon", "sample_every")
#: Keys of ``[primitive]``.
PRIMITIVE_KEYS = ("name",)
#: Keys of ``[output]``.
OUTPUT_KEYS = ("traces",)
#: Default cap on the runs of a config (points x seeds), checked before expanding.
MAX_RUNS = 1_000_000
#: Deepest nesting of tables and lists a config may have (no key needs more than 4).
MAX_DEPTH = 32
#: Keys of a ``channel.delay`` table.
DELAY_KEYS = ("dist", "low", "high", "mean")


def is_int(value: Any) -> bool:
    """Whether ``value`` is an integer (not a boolean)."""
    return isinstance(value, int) and not isinstance(value, bool)


def kind_name(value: Any) -> str:
    """The type of a TOML value in words (``"a table"``), for messages."""
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "a table",
    }.get(type(value), type(value).__name__)


class SweepChecks:
    """Checks and expands a config's sweep; errors carry the file and line of their key.

    The validator sets the attributes below before it calls these methods.
    """

    lines: TomlLines
    source: str
    grid: dict[str, list[Any]]
    entries: list[dict[str, Any]]
    checker: PointChecker
    allow_import: bool
    dry_run: bool

    def fail(self, message: str, line: int | None, key: str | None = None) -> ConfigError:
        """The error ``message`` at ``line`` of the config file, carrying ``key``."""
        where = f"{self.source}:{line}" if line is not None else self.source
        return ConfigError(message, source=where, key=key)

    def at(self, section: str, key: str | None, message: str) -> ConfigError:
        """The error ``message`` about ``section.key``, at that key's line."""
        dotted = f"{section}.{key}" if key else section
        return self.fail(f"{dotted}: {message}", self.lines.find(section, key), dotted)

    def check_sweep(
        self, sweep: Mapping[str, Any]
    ) -> tuple[dict[str, list[Any]], list[dict[str, Any]]]:
        """Check the ``[sweep]`` table: its grid keys and explicit points."""
        grid: dict[str, list[Any]] = {}
        entries: list[dict[str, Any]] = []
        for key, values in sweep.items():
            if key == "points":
                entries = self.check_points(values)
                continue
            self.check_sweep_key(key, self.lines.find("sweep", key))
            if not isinstance(values, list) or not values:
                raise self.at(
                    "sweep", key, f"must be a non-empty list of values, got {kind_name(values)}"
                )
            seen: set[str] = set()
            for v in values:
                text = canonical_json(v)
                if text in seen:
                    raise self.at("sweep", key, f"lists the value {v!r} twice")
                seen.add(text)
            grid[key] = values
        for entry in entries:
            for key in entry:
                if key in grid:
                    raise self.at(
                        "sweep", "points", f"{key!r} is both a grid key and set by a point"
                    )
        keys = list(grid) + [k for e in entries for k in e]
        for a in keys:
            for b in keys:
                if b.startswith(a + "."):
                    raise self.at(
                        "sweep", b, f"overlaps the swept key {a!r} (one is inside the other)"
                    )
        return grid, entries

    def check_points(self, values: Any) -> list[dict[str, Any]]:
        """Check the ``points`` list of explicit sweep points; return them."""
        line = self.lines.find("sweep", "points")
        if not isinstance(values, list) or not values:
            raise self.at(
                "sweep", "points", f"must be a non-empty list of tables, got {kind_name(values)}"
            )
        entries = []
        seen: set[str] = set()
        for i, entry in enumerate(values):
            if not isinstance(entry, dict) or not entry:
                raise self.fail(
                    f"sweep.points[{i}]: must be a non-empty table of dotted keys, got {entry!r}",
                    line,
                )
            for key in entry:
                skip = sum(1 for e in values[:i] if isinstance(e, dict) and key in e)
                self.check_sweep_key(
                    key, self.lines.find_after(line, key, skip) or line, f"sweep.points[{i}]"
                )
            text = canonical_json(entry)
            if text in seen:
                raise self.fail(f"sweep.points[{i}]: repeats an earlier point {entry!r}", line)
            seen.add(text)
            entries.append(dict(entry))
        return entries

    def check_sweep_key(self, key: str, line: int | None, where: str = "sweep") -> None:
        """A swept key must name something a config can set."""
        parts = key.split(".")
        section = parts[0]
        prefix = f"{where}: {key!r}"
        if section not in SECTIONS or section == "sweep" or any(not p for p in parts):
            choices = [s for s in SECTIONS if s != "sweep"]
            raise self.fail(
                f"{prefix} names nothing: a swept key is a dotted path into "
                f"{', '.join(choices)}{did_you_mean(section, choices)}",
                line,
            )
        rest = parts[1:]
        if section == "experiment":
            if len(rest) != 1 or rest[0] not in SWEEPABLE_EXPERIMENT_KEYS:
                raise self.fail(
                    f"{prefix} names nothing a sweep can vary"
                    f"{did_you_mean('.'.join(rest), SWEEPABLE_EXPERIMENT_KEYS)}; experiment keys "
                    f"that can be swept: {', '.join(SWEEPABLE_EXPERIMENT_KEYS)}",
                    line,
                )
        elif section == "primitive":
            if rest != ["name"]:
                raise self.fail(f"{prefix} names nothing (did you mean 'primitive.name'?)", line)
        elif section == "output":
            raise self.fail(f"{prefix}: [output] cannot be swept", line)
        elif section == "channel" and rest:
            tables = {"delay": DELAY_KEYS, "gilbert_elliott": GE_KEYS}
            ok = rest[0] in CHANNEL_KEYS and (
                len(rest) == 1 or (len(rest) == 2 and rest[1] in tables.get(rest[0], ()))
            )
            if not ok:
                choices = [f"channel.{k}" for k in CHANNEL_KEYS] + [
                    f"channel.{t}.{k}" for t, keys in tables.items() for k in keys
                ]
                raise self.fail(
                    f"{prefix} names nothing{did_you_mean(key, choices)}; channel keys: "
                    f"{', '.join(CHANNEL_KEYS)}",
                    line,
                )
        elif section == "params" and len(rest) != 1:
            raise self.fail(f"{prefix} names nothing: params keys are not tables", line)
        # Option names depend on the point's primitive, and topology parameters on the
        # point's kind: both are checked per point (PointChecker.check).

    def check_points_of(
        self,
        base: dict[str, dict[str, Any]],
        grid: dict[str, list[Any]],
        entries: list[dict[str, Any]],
    ) -> Iterator[dict[str, Any]]:
        """Check every point of the sweep, one at a time; yield each one's swept values.

        Nothing of a point is kept once it is checked (the sweep may have a million), so
        the :class:`~wospp_des.experiment.spec.Points` of the experiment remake them.
        """
        for index, values in sweep_values(grid, entries):
            self.check_point(base, values, index)
            yield values

    def point(
        self, base: dict[str, dict[str, Any]], values: dict[str, Any], entry: int | None
    ) -> Point:
        """One point: the base config with the point's values applied, checked."""
        config, cols = self.check_point(base, values, entry)
        return Point(values=dict(values), config=config, columns=cols)

    def check_point(
        self, base: dict[str, dict[str, Any]], values: dict[str, Any], entry: int | None
    ) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
        """Check one point; its resolved sections and its ``runs`` columns."""
        config = copy.deepcopy(base)
        for key, value in values.items():
            self.apply(config, key, copy.deepcopy(value), entry)
        try:
            self.check_code(config)
            self.checker.check(config)
            check_limits(config)
        except ConfigError as exc:
            raise self.point_error(exc, values, entry) from None
        return config, columns(config, import_code=self.checker.import_code)

    def check_code(self, config: Mapping[str, Any]) -> None:
        """A ``"module:Class"`` primitive is imported only if the config's user allows it."""
        name = config["primitive"].get("name")
        if names_code(name):
            check_import_path(name)
        if names_code(name) and not (self.allow_import or self.dry_run):
            raise ConfigError(
                f"primitive.name: {name[:80]!r} names code (a module to import, which runs "
                "it); run with 'wospp run --allow-import' or set "
                "[experiment] allow_import = true if you trust it",
                key="primitive.name",
            )

    def apply(self, config: dict[str, Any], key: str, value: Any, entry: int | None) -> None:
        """Set the dotted ``key`` of ``config`` to ``value`` (from sweep entry ``entry``)."""
        parts = key.split(".")
        node = config
        for i, part in enumerate(parts[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                inside = ".".join(parts[: i + 1])
                raise self.sweep_error(key, f"{inside} is not a table", entry)
            node = child
        if len(parts) == 1 and not isinstance(value, dict):
            raise self.sweep_error(
                key,
                f"replaces the whole [{key}] table, so its values must be tables, got {value!r}",
                entry,
            )
        node[parts[-1]] = value

    def sweep_line(self, key: str, entry: int | None) -> int | None:
        """Line where ``key`` is swept: its grid line, or the line of points[entry]."""
        if entry is None or key in self.grid:
            return self.lines.find("sweep", key)
        start = self.lines.find("sweep", "points")
        skip = sum(1 for e in self.entries[:entry] if key in e)
        return self.lines.find_after(start, key, skip) or start

    def sweep_error(self, key: str, message: str, entry: int | None) -> ConfigError:
        """The error ``message`` about sweep key ``key``, at its sweep entry's line."""
        return self.fail(f"sweep: {key!r} {message}", self.sweep_line(key, entry))

    def key_line(self, key: str, values: dict[str, Any], entry: int | None) -> int | None:
        """Line of a dotted config key: where the sweep sets it, else where the file does."""
        swept = [k for k in values if key == k or key.startswith(k + ".")]
        if swept:
            return self.sweep_line(swept[0], entry)
        section, _, rest = key.partition(".")
        return self.lines.find(section, rest or None)

    def point_error(
        self, exc: ConfigError, values: dict[str, Any], entry: int | None
    ) -> ConfigError:
        """Re-raise a point's error with the file, the line of its key and the point."""
        message = str(exc)
        line = self.key_line(exc.key, values, entry) if exc.key else None
        if not values:
            return self.fail(message, line, exc.key)
        shown = ", ".join(f"{k} = {canonical_json(v)}" for k, v in values.items())
        return self.fail(f"{message} (in sweep point {shown})", line, exc.key)
