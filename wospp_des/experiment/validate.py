"""Experiment configs: load and validate a TOML file into an :class:`~.spec.Experiment`.

A config (documented field by field in ``experiments/README.md``) has the sections
``[experiment]``, ``[primitive]``, ``[params]``, ``[topology]``, ``[channel]``,
``[faults]``, ``[sweep]`` and ``[output]``. :func:`load_config` reads one, checks its
sections, keys and sweep, expands the sweep and checks every point
(:class:`~wospp_des.experiment.checks.PointChecker`), and returns an
:class:`~wospp_des.experiment.spec.Experiment`, whose ``runs()`` lists the runs to do.

Validation checks data and builds no simulation: the engine's value objects check a
point's values, a topology spec is checked against its kind, and topology files are
parsed (once per distinct spec). Generated topologies are drawn when a run is built
(:mod:`wospp_des.experiment.build`), so what only the drawn graph tells (whether a
connected placement exists, whether a node a primitive names is in it) is reported by
that run.

Problems raise :class:`~wospp_des.errors.ConfigError` naming the file, the line and the
key. The line is that of the error's ``key`` in the TOML text
(:mod:`wospp_des.experiment.toml_lines`), or of the sweep entry that sets it.
"""

from __future__ import annotations

import copy
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from wospp_des.engine.channel import GE_KEYS
from wospp_des.engine.params import INT64_MAX
from wospp_des.engine.primitive import did_you_mean
from wospp_des.engine.simulation import ENGINES
from wospp_des.errors import ConfigError
from wospp_des.experiment.build import check_import_path, names_code
from wospp_des.experiment.checks import CHANNEL_KEYS, PointChecker, columns
from wospp_des.experiment.spec import Experiment, Point
from wospp_des.experiment.sweep import (
    canonical_json,
    column_name,
    config_hash,
    flatten,
    sweep_values,
)
from wospp_des.experiment.toml_lines import TomlLines

__all__ = [
    "CHANNEL_KEYS",
    "EXPERIMENT_KEYS",
    "MAX_DEPTH",
    "MAX_RUNS",
    "SECTIONS",
    "load_config",
    "parse_config",
]

#: Top-level tables of a config, in the order they are documented.
SECTIONS = (
    "experiment",
    "primitive",
    "params",
    "topology",
    "channel",
    "faults",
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


def load_config(
    path: str | Path,
    *,
    engine: str | None = None,
    allow_import: bool = False,
    dry_run: bool = False,
    max_runs: int = MAX_RUNS,
) -> Experiment:
    """Read and validate an experiment config file.

    Parameters
    ----------
    path
        A TOML file (see ``experiments/README.md``).
    engine
        Overrides ``experiment.engine`` (the command line's ``--engine``).
    allow_import
        Let a ``"module:Class"`` primitive name be imported (``--allow-import``; the
        config's ``experiment.allow_import = true`` does the same). Without it such a
        config is refused: importing a module runs its code.
    dry_run
        Validate for a listing only: a ``"module:Class"`` name is checked for its
        syntax and never imported, allowed or not.
    max_runs
        Most runs (points x seeds) the config may have (``--max-runs``); checked
        before the sweep is expanded.

    Returns
    -------
    wospp_des.experiment.spec.Experiment
        With every sweep point expanded and validated.

    Raises
    ------
    ConfigError
        The file cannot be read, is not TOML, or any key, type or value is invalid; the
        message names the file, the line where it can be found, and the key.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise ConfigError(f"cannot read config: {reason}", source=repr(str(path))) from None
    except MemoryError:
        raise ConfigError("config too large to read into memory", source=str(path)) from None
    return parse_config(
        text,
        path=path,
        engine=engine,
        allow_import=allow_import,
        dry_run=dry_run,
        max_runs=max_runs,
    )


def parse_config(
    text: str,
    *,
    path: Path | None = None,
    engine: str | None = None,
    allow_import: bool = False,
    dry_run: bool = False,
    max_runs: int = MAX_RUNS,
) -> Experiment:
    """Validate a config given as TOML text (``path`` names it in messages).

    See :func:`load_config`; relative topology paths resolve against ``path``'s folder,
    or the working directory without a path.
    """
    validator = _Validator(text, path, engine)
    validator.allow_import = allow_import
    validator.dry_run = dry_run
    validator.max_runs = max_runs
    try:
        return validator.experiment()
    except RecursionError:
        raise validator.fail("nested more deeply than Python can read", None) from None
    except MemoryError:
        raise validator.fail("too large to validate in memory", None) from None


# -- validation --------------------------------------------------------------------------
def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _kind(value: Any) -> str:
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "a table",
    }.get(type(value), type(value).__name__)


class _Validator:
    """Validates one config text and builds its :class:`Experiment`."""

    def __init__(self, text: str, path: Path | None, engine: str | None = None) -> None:
        self.engine = engine
        self.text = text
        self.path = path
        self.source = str(path) if path is not None else "<config>"
        self.lines = TomlLines(text)
        self.base_dir = path.parent.resolve() if path is not None else None
        self.grid: dict[str, list[Any]] = {}
        self.entries: list[dict[str, Any]] = []
        self.checker = PointChecker(self.base_dir)
        self.allow_import = False
        self.dry_run = False
        self.max_runs = MAX_RUNS

    # errors
    def fail(self, message: str, line: int | None, key: str | None = None) -> ConfigError:
        where = f"{self.source}:{line}" if line is not None else self.source
        return ConfigError(message, source=where, key=key)

    def at(self, section: str, key: str | None, message: str) -> ConfigError:
        dotted = f"{section}.{key}" if key else section
        return self.fail(f"{dotted}: {message}", self.lines.find(section, key), dotted)

    # entry point
    def experiment(self) -> Experiment:
        try:
            raw = tomllib.loads(self.text)
        except tomllib.TOMLDecodeError as exc:
            m = re.search(r"line (\d+)", str(exc))
            raise self.fail(f"not valid TOML: {exc}", int(m.group(1)) if m else None) from None
        except RecursionError:
            raise self.fail(
                "not readable TOML: tables or lists nested too deeply "
                f"(a config needs at most a few levels; the limit is {MAX_DEPTH})",
                None,
            ) from None
        self.check_values(raw, "", 0)
        for section in raw:
            if section not in SECTIONS:
                raise self.at(
                    section,
                    None,
                    f"unknown section{did_you_mean(section, SECTIONS)}; "
                    f"sections: {', '.join(SECTIONS)}",
                )
            if not isinstance(raw[section], dict):
                raise self.at(section, None, f"must be a table, got {_kind(raw[section])}")
        base = {s: dict(raw.get(s, {})) for s in SECTIONS if s != "sweep"}
        exp = base["experiment"]
        self.check_keys("experiment", exp, EXPERIMENT_KEYS)
        self.check_keys("primitive", base["primitive"], PRIMITIVE_KEYS)
        self.check_keys("channel", base["channel"], tuple(CHANNEL_KEYS))
        self.check_keys("output", base["output"], OUTPUT_KEYS)
        if self.engine is not None:
            exp["engine"] = self.engine
        if exp.get("engine", "simpy") not in ENGINES:
            raise self.at(
                "experiment",
                "engine",
                f"must be one of {', '.join(ENGINES)}, got {exp['engine']!r}",
            )
        name = self.check_name(exp)
        allow = exp.get("allow_import", False)
        if not isinstance(allow, bool):
            raise self.at("experiment", "allow_import", f"must be true or false, got {allow!r}")
        self.allow_import = self.allow_import or allow
        replicates = self.check_seeds(exp)
        root_seed = exp.get("seed", 0)
        if not _is_int(root_seed) or root_seed < 0:
            raise self.at("experiment", "seed", f"must be an integer >= 0, got {root_seed!r}")
        self.checker.import_code = self.allow_import and not self.dry_run
        traces = base["output"].get("traces", False)
        if not isinstance(traces, bool):
            raise self.at("output", "traces", f"must be true or false, got {traces!r}")
        grid, entries = self.check_sweep(raw.get("sweep", {}))
        self.grid, self.entries = grid, entries
        self.check_size(grid, entries, len(replicates))
        points = self.expand(base, grid, entries)
        digest = config_hash(base, grid, entries)
        sweep_keys: dict[str, None] = {}
        for point in points:
            for key in flatten(point.values):
                sweep_keys.setdefault(column_name(key), None)
        return Experiment(
            name=name,
            path=self.path,
            text=self.text,
            replicates=replicates,
            root_seed=root_seed,
            config_hash=digest,
            sweep_keys=tuple(sweep_keys),
            points=tuple(points),
        )

    # bounds
    def check_values(self, value: Any, dotted: str, depth: int) -> None:
        """Every integer fits int64 and nothing nests deeper than :data:`MAX_DEPTH`."""
        if depth > MAX_DEPTH:
            section, _, key = dotted.partition(".")
            raise self.at(
                section, key or None, f"nested more than {MAX_DEPTH} levels deep (tables or lists)"
            )
        if isinstance(value, dict):
            for k, v in value.items():
                self.check_values(v, f"{dotted}.{k}" if dotted else str(k), depth + 1)
        elif isinstance(value, list):
            for v in value:
                self.check_values(v, dotted, depth + 1)
        elif _is_int(value) and not -INT64_MAX - 1 <= value <= INT64_MAX:
            section, _, key = dotted.partition(".")
            digits = len(str(abs(value)))
            raise self.at(
                section,
                key or None,
                f"must fit a 64-bit integer (at most {INT64_MAX}), got an integer of "
                f"{digits} digits",
            )

    def check_size(
        self, grid: Mapping[str, list[Any]], entries: list[dict[str, Any]], seeds: int
    ) -> None:
        """Refuse a sweep of more than ``max_runs`` runs before expanding it."""
        points = max(1, len(entries)) * math.prod(len(v) for v in grid.values())
        runs = points * seeds
        if runs > self.max_runs:
            raise self.fail(
                f"sweep: {points} point(s) x {seeds} seed(s) = {runs} runs, more than the "
                f"limit of {self.max_runs}; split the sweep, or raise the limit with "
                f"'wospp run --max-runs {runs}'",
                self.lines.find("sweep"),
                "sweep",
            )

    # sections
    def check_keys(self, section: str, table: Mapping[str, Any], allowed: Sequence[str]) -> None:
        for key in table:
            if key not in allowed:
                raise self.at(
                    section,
                    key,
                    f"unknown key{did_you_mean(key, allowed)}; "
                    f"keys of [{section}]: {', '.join(allowed)}",
                )

    def check_name(self, exp: Mapping[str, Any]) -> str:
        default = self.path.stem if self.path is not None else "experiment"
        name = exp.get("name", default)
        if not isinstance(name, str) or not name.strip():
            raise self.at("experiment", "name", f"must be a non-empty string, got {name!r}")
        if "/" in name or "\\" in name or name in (".", ".."):
            raise self.at("experiment", "name", f"must not be a path, got {name!r}")
        return name

    def check_seeds(self, exp: Mapping[str, Any]) -> tuple[int, ...]:
        seeds = exp.get("seeds", 1)
        if _is_int(seeds):
            if seeds < 1:
                raise self.at("experiment", "seeds", f"must be >= 1, got {seeds!r}")
            if seeds > self.max_runs:
                raise self.at(
                    "experiment",
                    "seeds",
                    f"{seeds} seeds are more than the limit of {self.max_runs} runs; raise "
                    f"it with 'wospp run --max-runs {seeds}'",
                )
            return tuple(range(seeds))
        if isinstance(seeds, list) and seeds:
            for s in seeds:
                if not _is_int(s) or s < 0:
                    raise self.at(
                        "experiment",
                        "seeds",
                        f"a list of seeds must hold replicate indices (integers >= 0), got {s!r}",
                    )
            if len(set(seeds)) != len(seeds):
                raise self.at("experiment", "seeds", f"lists a replicate twice: {seeds!r}")
            return tuple(seeds)
        raise self.at(
            "experiment",
            "seeds",
            f"must be a count (integer >= 1) or a non-empty list of integers, got {_kind(seeds)} "
            f"{seeds!r}",
        )

    # sweep
    def check_sweep(
        self, sweep: Mapping[str, Any]
    ) -> tuple[dict[str, list[Any]], list[dict[str, Any]]]:
        grid: dict[str, list[Any]] = {}
        entries: list[dict[str, Any]] = []
        for key, values in sweep.items():
            if key == "points":
                entries = self.check_points(values)
                continue
            self.check_sweep_key(key, self.lines.find("sweep", key))
            if not isinstance(values, list) or not values:
                raise self.at(
                    "sweep", key, f"must be a non-empty list of values, got {_kind(values)}"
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
        line = self.lines.find("sweep", "points")
        if not isinstance(values, list) or not values:
            raise self.at(
                "sweep", "points", f"must be a non-empty list of tables, got {_kind(values)}"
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

    def expand(
        self,
        base: dict[str, dict[str, Any]],
        grid: dict[str, list[Any]],
        entries: list[dict[str, Any]],
    ) -> list[Point]:
        return [self.point(base, values, index) for index, values in sweep_values(grid, entries)]

    def point(
        self, base: dict[str, dict[str, Any]], values: dict[str, Any], entry: int | None
    ) -> Point:
        config = copy.deepcopy(base)
        for key, value in values.items():
            self.apply(config, key, copy.deepcopy(value), entry)
        try:
            self.check_code(config)
            self.checker.check(config)
        except ConfigError as exc:
            raise self.point_error(exc, values, entry) from None
        cols = columns(config, import_code=self.checker.import_code)
        return Point(values=dict(values), config=config, columns=cols)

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
