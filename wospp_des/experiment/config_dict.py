"""Configs given as Python mappings, and overrides of a config's keys.

:func:`experiment_from` validates a config file, or a ``dict`` in the shape of one,
with optional dotted-key overrides, into an :class:`~wospp_des.experiment.spec.Experiment`.
A mapping is written out as TOML (:func:`toml_text`) and validated by the same code as
a file (:func:`~wospp_des.experiment.validate.parse_config`), so it is accepted or
refused exactly as the file would be; its errors name the key (``channel.p_loss: ...``)
and ``config`` (or the file, with overrides) instead of a line.
"""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from wospp_des.errors import ConfigError
from wospp_des.experiment.spec import Experiment
from wospp_des.experiment.validate import load_config, parse_config

__all__ = ["apply_overrides", "experiment_from", "toml_text"]

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(key: object) -> str:
    text = str(key)
    return text if _BARE.match(text) else json.dumps(text, ensure_ascii=False)


def _value(value: Any, where: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, Path):
        return json.dumps(str(value), ensure_ascii=False)
    if isinstance(value, Mapping):
        inner = ", ".join(f"{_key(k)} = {_value(v, f'{where}.{k}')}" for k, v in value.items())
        return "{ " + inner + " }" if inner else "{}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v, where) for v in value) + "]"
    if value is None:
        raise ConfigError(f"{where}: None has no TOML form; leave the key out", key=where)
    if hasattr(value, "item"):  # a NumPy scalar
        return _value(value.item(), where)
    raise ConfigError(f"{where}: {type(value).__name__} values are not allowed", key=where)


def toml_text(config: Mapping[str, Any]) -> str:
    """The TOML text of a config mapping: one ``[section]`` per top-level table.

    Raises
    ------
    ConfigError
        A section is not a table, or a value has no TOML form (``None``, objects).
    """
    lines: list[str] = []
    for section, table in config.items():
        if not isinstance(table, Mapping):
            raise ConfigError(
                f"{section}: a config's top level holds tables (sections), got "
                f"{type(table).__name__}",
                key=str(section),
            )
        lines.append(f"[{_key(section)}]")
        lines += [f"{_key(k)} = {_value(v, f'{section}.{k}')}" for k, v in table.items()]
        lines.append("")
    return "\n".join(lines)


def apply_overrides(config: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``config`` with dotted keys set (``None`` removes a key).

    ``"channel.p_loss"`` sets ``config["channel"]["p_loss"]``, ``"channel.delay.high"``
    a key of a nested table; in ``sweep`` the rest is one key (``"sweep.channel.p_loss"``
    sets the sweep over ``channel.p_loss``), and ``"sweep"`` alone replaces the sweep.

    Raises
    ------
    ConfigError
        A key without a section, or one that runs through a value that is not a table.
    """
    out = copy.deepcopy(dict(config))
    for dotted, value in overrides.items():
        if not isinstance(dotted, str) or not dotted:
            raise ConfigError(f"overrides: keys are dotted strings, got {dotted!r}")
        section, _, rest = dotted.partition(".")
        if not rest:
            if value is None:
                out.pop(section, None)
            else:
                out[section] = copy.deepcopy(value)
            continue
        parts = [rest] if section == "sweep" else rest.split(".")
        table = out.setdefault(section, {})
        for part in parts[:-1]:
            if not isinstance(table, dict):
                break
            table = table.setdefault(part, {})
        if not isinstance(table, dict):
            raise ConfigError(
                f"overrides: {dotted}: {section}.{'.'.join(parts[:-1])} is not a table",
                key=dotted,
            )
        if value is None:
            table.pop(parts[-1], None)
        else:
            table[parts[-1]] = copy.deepcopy(value)
    return out


def _relabel(exc: ConfigError, source: str) -> ConfigError:
    """``exc`` named after ``source`` instead of a line of generated TOML text."""
    text = str(exc)
    if exc.source and text.startswith(f"{exc.source}: "):
        text = text[len(exc.source) + 2 :]
    return ConfigError(text, source=source, key=exc.key)


def experiment_from(
    config: str | Path | Mapping[str, Any],
    overrides: Mapping[str, Any] | None = None,
    *,
    engine: str | None = None,
    allow_import: bool = False,
) -> Experiment:
    """Validate a config file or mapping, with ``overrides``, into an :class:`Experiment`.

    Parameters
    ----------
    config
        A TOML file, or a mapping shaped like one (``{"experiment": {...},
        "primitive": {...}, ...}``); a mapping's relative topology paths resolve
        against the working directory.
    overrides
        Dotted keys to set first (see :func:`apply_overrides`).
    engine, allow_import
        As for :func:`~wospp_des.experiment.validate.load_config`.

    Raises
    ------
    ConfigError
        Anything the file would be refused for, naming the key.
    """
    overrides = dict(overrides or {})
    if isinstance(config, Mapping):
        text = toml_text(apply_overrides(config, overrides))
        try:
            return parse_config(text, engine=engine, allow_import=allow_import)
        except ConfigError as exc:
            raise _relabel(exc, "config") from None
    path = Path(config)
    if not overrides:
        return load_config(path, engine=engine, allow_import=allow_import)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        load_config(path)  # raises the file's own error, with its line
        raise
    text = toml_text(apply_overrides(raw, overrides))
    try:
        return parse_config(text, path=path, engine=engine, allow_import=allow_import)
    except ConfigError as exc:
        raise _relabel(exc, f"{path} (with overrides)") from None
