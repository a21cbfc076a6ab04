"""The reference of the primitive catalogue, made from the primitives' own declarations.

Every registered primitive declares its options (:attr:`Primitive.option_specs`, with
the defaults of :attr:`Primitive.options`) and its metrics
(:attr:`Primitive.metric_specs`). This module turns them into the text
``wospp primitives NAME`` prints and into the Markdown page
``docs/reference/primitives.md``, so the reference cannot drift from the code. The page
is regenerated with::

    python -m wospp_des.primitives.reference docs/reference/primitives.md

(or ``wospp primitives --markdown > docs/reference/primitives.md``); a test fails when
the checked-in page differs from :func:`reference_markdown`.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from wospp_des.engine.primitive import RUN_FACT_METRICS, Metric, Primitive
from wospp_des.primitives import REGISTRY, primitive_class

__all__ = [
    "REGENERATE",
    "catalogue",
    "format_default",
    "listing",
    "main",
    "reference_markdown",
    "reference_text",
]

#: The command that regenerates the checked-in page (quoted by the staleness test).
REGENERATE = "python -m wospp_des.primitives.reference docs/reference/primitives.md"


def format_default(value: Any, kind: str = "") -> str:
    """A default as a config would write it: ``absent`` for None, TOML-like otherwise.

    An option whose type says ``required`` has no default: ``required``.
    """
    if "required" in kind:
        return "required"
    if value is None:
        return "absent"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(format_default(v) for v in value) + "]"
    return repr(value)


def _about(cls: type[Primitive]) -> str:
    if cls.about:
        return cls.about
    doc = (cls.__doc__ or "").strip().splitlines()
    return doc[0] if doc else ""


def catalogue() -> dict[str, type[Primitive]]:
    """The primitives of the package's catalogue by name (not those users registered)."""
    return {n: c for n, c in REGISTRY.items() if c.__module__.startswith("wospp_des.primitives.")}


def listing() -> str:
    """Every catalogue primitive with its one-line description, one per line."""
    prims = catalogue()
    width = max(len(name) for name in prims)
    return "\n".join(f"{name:<{width}}  {_about(cls)}" for name, cls in prims.items())


def _metric_note(m: Metric) -> str:
    parts = [m.meaning]
    if m.when:
        parts.append(f"Only {m.when}.")
    if m.nan:
        parts.append(f"NaN: {m.nan}.")
    return " ".join(parts)


def _where(m: Metric) -> str:
    return {"series": "series", "summary": "summary", "both": "series + summary"}[m.kind]


def reference_text(name: str) -> str:
    """The reference of one primitive as plain text (what ``wospp primitives NAME`` prints).

    Raises
    ------
    ConfigError
        Unknown ``name`` (with a "did you mean" hint).
    """
    cls = primitive_class(name)
    wrap = textwrap.TextWrapper(width=88, initial_indent="      ", subsequent_indent="      ")
    lines = [f"{cls.name}: {_about(cls)}", ""]
    if cls.option_specs:
        lines.append("Options (keys of [params]; name, type, default, unit):")
        for opt in cls.option_specs:
            unit = f", {opt.unit}" if opt.unit else ""
            default = format_default(cls.options.get(opt.name), opt.type)
            lines.append(f"  {opt.name}: {opt.type}; default {default}{unit}")
            lines.extend(wrap.wrap(opt.meaning))
    else:
        lines.append("Options: none (only the timing parameters of [params]).")
    lines += ["", "Metrics (name, where, type, unit):"]
    for m in cls.metric_specs:
        unit = f", {m.unit}" if m.unit else ""
        lines.append(f"  {m.name}: {_where(m)}; {m.type}{unit}")
        lines.extend(wrap.wrap(_metric_note(m)))
    lines += [
        "",
        "Every run's summary also has the run facts: "
        + ", ".join(m.name for m in RUN_FACT_METRICS)
        + " (wospp primitives --markdown lists them).",
    ]
    return "\n".join(lines)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _option_table(cls: type[Primitive]) -> list[str]:
    if not cls.option_specs:
        return ["No options of its own (the timing parameters of `[params]` only).", ""]
    rows = ["| option | type | default | unit | meaning |", "|---|---|---|---|---|"]
    for opt in cls.option_specs:
        default = format_default(cls.options.get(opt.name), opt.type)
        rows.append(
            f"| `{opt.name}` | {_cell(opt.type)} | `{_cell(default)}` | {opt.unit} "
            f"| {_cell(opt.meaning)} |"
        )
    return [*rows, ""]


def _metric_table(metrics: Sequence[Metric]) -> list[str]:
    rows = ["| metric | where | type | unit | meaning |", "|---|---|---|---|---|"]
    for m in metrics:
        rows.append(
            f"| `{_cell(m.name)}` | {_where(m)} | {m.type} | {m.unit} | {_cell(_metric_note(m))} |"
        )
    return [*rows, ""]


def reference_markdown() -> str:
    """The page ``docs/reference/primitives.md``: every registered primitive's reference."""
    lines = [
        "# Primitive reference",
        "",
        "<!-- Generated from the primitives' declarations; do not edit. Regenerate with",
        f"     {REGENERATE} -->",
        "",
        "Options are keys of a config's `[params]` (beside `t_ref`, `tp_max`, `t_activate`",
        "and `expiry`) or keyword arguments of the primitive's class; every run stores each",
        "of them as a `runs` column `params.<option>`, defaults filled in. *Series* metrics",
        "are rows of the `metrics` table (`metric` = the name, sampled every",
        "`experiment.sample_every` steps, values float); *summary* metrics are columns of",
        "`runs` (one value per run). Units: `steps` of simulated time, `r` the perception",
        "range (the topology's unit of distance), `rad` and `deg` angles. NaN says when a",
        "value is missing. The same reference in a terminal: `wospp primitives NAME`.",
        "",
        "| primitive | what it does |",
        "|---|---|",
    ]
    prims = catalogue()
    lines += [f"| [`{name}`](#{name}) | {_cell(_about(cls))} |" for name, cls in prims.items()]
    lines.append("")
    for name, cls in prims.items():
        lines += [f"## {name}", "", _about(cls), "", "Options:", ""]
        lines += _option_table(cls)
        lines += ["Metrics:", ""]
        lines += _metric_table(cls.metric_specs)
    lines += [
        "## Run facts",
        "",
        "Every run's summary (every `runs` row) also has these, whatever the primitive:",
        "",
        *_metric_table(RUN_FACT_METRICS),
    ]
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Write (or, with ``--check``, compare) the Markdown reference page.

    Parameters
    ----------
    argv
        ``[PATH] [--check]`` (default path ``docs/reference/primitives.md``).

    Returns
    -------
    int
        0, or 1 with ``--check`` when the file differs from the declarations.
    """
    parser = argparse.ArgumentParser(description="Write the primitive reference page.")
    parser.add_argument("path", nargs="?", type=Path, default=Path("docs/reference/primitives.md"))
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 if stale")
    args = parser.parse_args(argv)
    text = reference_markdown()
    if args.check:
        current = args.path.read_text(encoding="utf-8") if args.path.is_file() else ""
        if current != text:
            sys.stderr.write(f"{args.path} is stale; regenerate with: {REGENERATE}\n")
            return 1
        return 0
    args.path.parent.mkdir(parents=True, exist_ok=True)
    args.path.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
