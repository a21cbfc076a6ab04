"""Experiment configs: load and validate a TOML file into an :class:`~.spec.Experiment`.

A config (documented field by field in ``experiments/README.md``) has the sections
``[experiment]``, ``[primitive]``, ``[params]``, ``[topology]``, ``[channel]``,
``[faults]``, ``[energy]``, ``[clock]``, ``[sweep]`` and ``[output]``. :func:`load_config` reads one, checks its
sections, keys and sweep, checks every point of the sweep one at a time, keeping none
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

import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from wospp_des.engine.engines import ENGINES
from wospp_des.engine.params import INT64_MAX
from wospp_des.engine.primitive import did_you_mean
from wospp_des.errors import ConfigError
from wospp_des.experiment.checks import CHANNEL_KEYS, PointChecker
from wospp_des.experiment.limits import check_text
from wospp_des.experiment.spec import Experiment, Points
from wospp_des.experiment.sweep import (
    column_name,
    config_hash,
    flatten,
)
from wospp_des.experiment.sweep_checks import (
    EXPERIMENT_KEYS,
    MAX_DEPTH,
    MAX_RUNS,
    OUTPUT_KEYS,
    PRIMITIVE_KEYS,
    SECTIONS,
    SweepChecks,
    is_int,
    kind_name,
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
        With every sweep point validated (one at a time; the experiment's
        :class:`~wospp_des.experiment.spec.Points` make each one again when asked).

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
class _Validator(SweepChecks):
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
                raise self.at(section, None, f"must be a table, got {kind_name(raw[section])}")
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
        limit = exp.get("run_timeout")
        if limit is not None and not (
            isinstance(limit, int | float)
            and not isinstance(limit, bool)
            and math.isfinite(limit)
            and limit > 0
        ):
            raise self.at(
                "experiment", "run_timeout", f"must be a number of seconds > 0, got {limit!r}"
            )
        replicates = self.check_seeds(exp)
        root_seed = exp.get("seed", 0)
        if not is_int(root_seed) or root_seed < 0:
            raise self.at("experiment", "seed", f"must be an integer >= 0, got {root_seed!r}")
        self.checker.import_code = self.allow_import and not self.dry_run
        traces = base["output"].get("traces", False)
        if not isinstance(traces, bool):
            raise self.at("output", "traces", f"must be true or false, got {traces!r}")
        grid, entries = self.check_sweep(raw.get("sweep", {}))
        self.grid, self.entries = grid, entries
        self.check_size(grid, entries, len(replicates))
        sweep_keys: dict[str, None] = {}
        for values in self.check_points_of(base, grid, entries):
            for key in flatten(values):
                sweep_keys.setdefault(column_name(key), None)
        digest = config_hash(base, grid, entries)
        return Experiment(
            name=name,
            path=self.path,
            text=self.text,
            replicates=replicates,
            root_seed=root_seed,
            config_hash=digest,
            sweep_keys=tuple(sweep_keys),
            points=Points(base, grid, entries, import_code=self.checker.import_code),
        )

    # bounds
    def check_values(self, value: Any, dotted: str, depth: int) -> None:
        """Every integer fits int64, no key or string holds a control or bidirectional
        character, and nothing nests deeper than :data:`MAX_DEPTH`."""
        if depth > MAX_DEPTH:
            section, _, key = dotted.partition(".")
            raise self.at(
                section, key or None, f"nested more than {MAX_DEPTH} levels deep (tables or lists)"
            )
        if isinstance(value, dict):
            for k, v in value.items():
                inner = f"{dotted}.{k}" if dotted else str(k)
                self.check_text(str(k), inner)
                self.check_values(v, inner, depth + 1)
        elif isinstance(value, str):
            self.check_text(value, dotted)
        elif isinstance(value, list):
            for v in value:
                self.check_values(v, dotted, depth + 1)
        elif is_int(value) and not -INT64_MAX - 1 <= value <= INT64_MAX:
            section, _, key = dotted.partition(".")
            digits = len(str(abs(value)))
            raise self.at(
                section,
                key or None,
                f"must fit a 64-bit integer (at most {INT64_MAX}), got an integer of "
                f"{digits} digits",
            )

    def check_text(self, text: str, dotted: str) -> None:
        """A key or string without control or bidirectional characters (``limits``)."""
        try:
            check_text(text, dotted)
        except ConfigError as exc:
            section, _, key = dotted.partition(".")
            raise self.fail(str(exc), self.lines.find(section, key or None), dotted) from None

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
        if is_int(seeds):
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
                if not is_int(s) or s < 0:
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
            f"must be a count (integer >= 1) or a non-empty list of integers, got {kind_name(seeds)} "
            f"{seeds!r}",
        )

    # sweep
