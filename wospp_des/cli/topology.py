"""``wospp topology info|plot|export SOURCE``: inspect or write a topology.

SOURCE is a topology file (kind guessed from the extension), a shipped dataset name
(``intel_lab``), a generator spec ``kind:key=value,...`` such as
``random_disc:n=50,radius=3.34,seed=1`` (every key a config's ``[topology]`` accepts;
``wospp topology --help`` lists them), or, for ``export``, an experiment config
(``.toml``: the topology of its first run). Handlers return an exit code and raise
:class:`~wospp_des.errors.TopologyError` on bad input. The topology package is
imported when a verb runs, so that ``wospp --help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
import textwrap
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import networkx as nx

__all__ = [
    "check_file_source",
    "cmd_export",
    "cmd_info",
    "cmd_plot",
    "kinds_help",
    "load_source",
    "register_cli",
]

_SOURCE_HELP = (
    "topology file (.graphml, .gml, .csv, .edgelist/.txt; keys after a colon: "
    "positions.csv:r=9), shipped dataset name (e.g. intel_lab), or generator spec like "
    "random_disc:n=50,radius=3.34,seed=1 (kinds and keys: wospp topology --help)"
)


def load_source(source: str, *, seed: int = 0, on_disconnected: str | None = None) -> nx.Graph:
    """Build the graph a command-line SOURCE names (see :func:`parse_source`).

    Parameters
    ----------
    source
        File, dataset name or ``kind:key=value,...`` spec.
    seed
        Seed of the generator's rng when the spec has no ``seed`` key.
    on_disconnected
        Override of the spec's ``on_disconnected`` (default ``"keep"`` for inspection).

    Returns
    -------
    networkx.Graph
    """
    import numpy as np

    from wospp_des.topology.kinds import build_topology, parse_source

    check_file_source(source)
    spec = parse_source(source)
    if on_disconnected is not None:
        spec["on_disconnected"] = on_disconnected
    return build_topology(spec, rng=np.random.default_rng(seed))


def check_file_source(source: str) -> None:
    """Say "file not found" for a SOURCE that names a file which does not exist.

    A SOURCE that is not a kind (``kind`` or ``kind:...``) and looks like a path (it has
    an extension or a folder) but names nothing is a missing file, not an unknown name;
    the generic message (with its "did you mean" hint) stays for bare names.

    Raises
    ------
    ConfigError
        SOURCE looks like a path and nothing is there.
    """
    from wospp_des.errors import ConfigError
    from wospp_des.topology.kinds import KINDS

    if source.partition(":")[0] in KINDS:
        return
    path = Path(source).expanduser()
    looks_like_path = "=" not in source and (bool(path.suffix) or len(path.parts) > 1)
    if looks_like_path and not path.exists():
        raise ConfigError(f"SOURCE: file not found: {source!r}")


def load_config_topology(path: str, *, on_disconnected: str | None = None) -> nx.Graph:
    """The topology of a config's first run (first sweep point, replicate 0).

    Built as the runner builds it: the ``[topology]`` table with the run's topology
    generator. A random topology without ``topology.seed`` is drawn anew by every run;
    this is the first run's draw.
    """
    from wospp_des.engine.rng import topology_rng
    from wospp_des.experiment.validate import load_config
    from wospp_des.topology.kinds import build_topology

    exp = load_config(path)
    run = next(iter(exp.runs()))
    spec = dict(run.config["topology"])
    if on_disconnected is not None:
        spec["on_disconnected"] = on_disconnected
    return build_topology(spec, rng=topology_rng(run.seed), base_dir=exp.base_dir)


def cmd_export(args: argparse.Namespace) -> int:
    """Write SOURCE (or a config's topology) to ``args.output`` as GraphML; return 0."""
    from wospp_des.cli.options import check_output_format
    from wospp_des.topology.export import export_graphml

    out = check_output_format(args.output, "-o/--output", ("graphml",))
    if args.source.endswith(".toml"):
        check_file_source(args.source)
        g = load_config_topology(args.source, on_disconnected=args.on_disconnected)
    else:
        g = load_source(args.source, seed=args.seed, on_disconnected=args.on_disconnected)
    written = export_graphml(g, out)
    kind = "directed " if written.is_directed() else ""
    print(
        f"wrote {out} ({written.number_of_nodes()} nodes, {written.number_of_edges()} {kind}edges)"
    )
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    """Print :func:`describe` of SOURCE (text, or JSON with ``--json``); return 0.

    With ``--t-ref``, ``--delay`` or ``--t-activate`` it adds the lossless re-entry
    bound (:func:`~wospp_des.topology.summary.reentry_bound`) and, with ``--t-ref``,
    whether that refractory length meets it.
    """
    from wospp_des.errors import ConfigError
    from wospp_des.topology.summary import (
        describe,
        format_description,
        format_reentry,
        reentry_bound,
    )

    for flag, value, strict in (
        ("--t-ref", args.t_ref, False),
        ("--delay", args.delay, False),
        ("--t-activate", args.t_activate, True),
    ):
        if value is not None and not (value > 0 if strict else value >= 0):
            raise ConfigError(f"{flag} must be a number {'>' if strict else '>='} 0, got {value}")
    g = load_source(args.source, seed=args.seed, on_disconnected=args.on_disconnected)
    info = describe(g)
    wants_bound = any(v is not None for v in (args.t_ref, args.delay, args.t_activate))
    bound = None
    if wants_bound:
        bound = reentry_bound(
            g,
            t_activate=args.t_activate if args.t_activate is not None else 1.0,
            delay=args.delay if args.delay is not None else 0.0,
        )
        info["reentry"] = bound
        if bound is not None and args.t_ref is not None:
            bound["t_ref"] = args.t_ref
            bound["holds"] = bool(args.t_ref > bound["bound"])
    if args.json:
        print(json.dumps(info, indent=2, default=str))
    else:
        print(format_description(info))
        if wants_bound:
            if bound is None:
                print("re-entry:    bound not computed (no edges, or too many nodes)")
            else:
                print(format_reentry(bound, args.t_ref))
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    """Draw SOURCE to ``args.output`` with :func:`plot_topology`; return 0.

    The output format (``.png``, ``.svg``, ``.pdf``) is checked before the topology is
    built; one-way links of a directed topology are drawn as red arrows.
    """
    from wospp_des.cli.options import IMAGE_FORMATS, check_output_format
    from wospp_des.topology.summary import plot_topology

    out = check_output_format(args.output, "-o/--output", IMAGE_FORMATS)
    g = load_source(args.source, seed=args.seed, on_disconnected=args.on_disconnected)
    plot_topology(g, out)
    one_way = sum(1 for u, v in g.edges() if not g.has_edge(v, u)) if g.is_directed() else 0
    shown = f", {one_way} one-way link(s) in red" if one_way else ""
    print(f"wrote {out} ({g.number_of_nodes()} nodes, {g.number_of_edges()} edges{shown})")
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", metavar="SOURCE", help=_SOURCE_HELP)
    p.add_argument("--seed", metavar="K", type=int, default=0, help="generator seed (default 0)")
    p.add_argument(
        "--on-disconnected",
        metavar="RULE",
        default=None,
        help="fail, largest (keep the largest component) or keep (default)",
    )


def kinds_help() -> str:
    """The kinds and their keys, as listed by ``wospp topology --help``.

    Generated from :data:`KINDS` (each builder's signature), grouped into generators,
    files (:data:`FILE_KINDS`) and shipped datasets (:data:`DATASETS`), with
    :data:`COMMON_KEYS` and :data:`LINK_KEYS`, so it cannot fall behind them. Keys
    without a default are required; ``key=value`` shows a default.
    """
    from wospp_des.topology.kinds import FILE_KINDS, GENERATOR_KINDS, KINDS, kind_parameters
    from wospp_des.topology.link_models import LOG_NORMAL_KEYS

    def show(value: object) -> str:
        return (
            "none"
            if value is None
            else str(value).lower()
            if isinstance(value, bool)
            else str(value)
        )

    width = max(map(len, KINDS))

    def rows(kinds: list[str]) -> list[str]:
        out = []
        for kind in kinds:
            optional, required = kind_parameters(kind)
            keys = [*required, *(f"{k}={show(v)}" for k, v in optional.items())]
            out += textwrap.wrap(
                ", ".join(keys) or "(no keys)",
                width=88,
                initial_indent=f"  {kind:<{width}}  ",
                subsequent_indent=" " * (width + 4),
            )
        return out

    datasets = [k for k in KINDS if k not in FILE_KINDS and k not in GENERATOR_KINDS]
    link = ", ".join(f"{k}={show(v)}" if v is not None else k for k, v in LOG_NORMAL_KEYS.items())
    return "\n".join(
        [
            "kinds and their keys (the same keys as a config's [topology] table; a SOURCE",
            "spec is kind:key=value,key=value):",
            "generators:",
            *rows(list(GENERATOR_KINDS)),
            "files (SOURCE FILE picks the kind from the extension: .graphml/.xml graphml,",
            ".gml gml, .csv/.tsv positions_csv with x, y columns, link_table with a",
            "probability column, else edgelist; give keys as FILE:key=value or kind:path=FILE,key=value):",
            *rows(list(FILE_KINDS)),
            "shipped datasets (SOURCE is the name, or name:key=value,...):",
            *rows(datasets),
            "every kind: on_disconnected=fail|largest|keep (keep for info/plot/export), seed",
            "kinds with positions: link_model=unit_disc|log_normal; log_normal takes",
            *textwrap.wrap(
                f"{link} (d50 required; r defaults to d50)",
                86,
                initial_indent="  ",
                subsequent_indent="  ",
            ),
            "a position-only input (positions_csv, graphml without edges) needs r or d50,",
            "in the file's units",
        ]
    )


def register_cli(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``topology info`` and ``topology plot`` to a ``wospp`` sub-command set.

    Parameters
    ----------
    subparsers
        The object returned by ``parser.add_subparsers()``.

    Returns
    -------
    argparse.ArgumentParser
        The ``topology`` parser. Each leaf sets ``func``: a handler taking the parsed
        namespace and returning an exit code.
    """
    top = subparsers.add_parser(
        "topology",
        help="inspect topologies",
        description="Inspect, draw or export a topology.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    plain_help = top.format_help

    def format_help() -> str:
        # The kinds' keys come from the topology package, imported only for --help.
        top.epilog = kinds_help()
        return plain_help()

    top.format_help = format_help
    verbs = top.add_subparsers(dest="topology_command", metavar="{info,plot,export}", required=True)
    info = verbs.add_parser(
        "info",
        help="print size, degrees, components, diameter, loss",
        description="Print the size, degrees, components, diameter and link loss of SOURCE "
        "(with --t-ref: whether a lossless wave can re-enter).",
    )
    _common(info)
    info.add_argument("--json", action="store_true", help="print JSON instead of text")
    info.add_argument(
        "--t-ref",
        type=float,
        default=None,
        metavar="T",
        help="refractory length: say whether no lossless wave can re-enter (docs/waves.md)",
    )
    info.add_argument(
        "--delay",
        type=float,
        default=None,
        metavar="D",
        help="link delay for edges without a 'delay' attribute (default 0), for the bound",
    )
    info.add_argument(
        "--t-activate",
        type=float,
        default=None,
        metavar="A",
        help="active phase before the broadcast (default 1), for the bound",
    )
    info.set_defaults(func=cmd_info)
    plot = verbs.add_parser(
        "plot",
        help="draw the topology to an image file",
        description="Draw SOURCE to FILE: nodes at their positions, links shaded by "
        "reception probability, one-way links of a directed topology as red arrows.",
    )
    _common(plot)
    plot.add_argument(
        "-o", "--output", required=True, metavar="FILE", help="image file (.png, .svg or .pdf)"
    )
    plot.set_defaults(func=cmd_plot)
    export = verbs.add_parser(
        "export",
        help="write the topology as GraphML (node x, y; edge prr or p_loss, delay)",
        description="Write SOURCE, or the [topology] of a config (.toml: its first run), "
        "as GraphML that `wospp topology info FILE` and configs (kind = 'graphml') read back.",
    )
    _common(export)
    export.add_argument(
        "-o", "--output", required=True, metavar="FILE", help="GraphML file to write (.graphml)"
    )
    export.set_defaults(func=cmd_export)
    return top
