"""CLI conventions: --version, --help, metavariables, output formats, missing files."""

from __future__ import annotations

import argparse
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from wospp_des.cli.main import build_parser, main
from wospp_des.version import __version__

ROOT = Path(__file__).resolve().parents[2]

PICTURE_CONFIG = """\
[experiment]
name = "pic"
seeds = 1
horizon = 120
sample_every = 20

[primitive]
name = "synchronization"

[params]
t_ref = 3
tp_max = 60

[topology]
kind = "random_disc"
n = 12
radius = 1.5

[output]
traces = false
"""


def verb_parsers(
    parser: argparse.ArgumentParser, prefix: str = "wospp"
) -> list[tuple[str, argparse.ArgumentParser]]:
    """Every parser below ``parser`` (verbs and their sub-verbs), with its command."""
    found = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found.append((f"{prefix} {name}", sub))
                found += verb_parsers(sub, f"{prefix} {name}")
    return found


def test_version_prints_the_package_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"wospp {__version__}"


def test_version_from_the_entry_point():
    done = subprocess.run(
        [sys.executable, "-m", "wospp_des", "--version"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == f"wospp {__version__}"


def test_help_has_examples_of_real_verbs_and_the_exit_statuses(capsys):
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    assert "examples:" in text and "exit status:" in text
    examples = text.split("examples:")[1].split("exit status:")[0]
    verbs = {name.split()[1] for name, _ in verb_parsers(build_parser())}
    used = re.findall(r"^\s+wospp (\w+)", examples, flags=re.MULTILINE)
    assert len(used) >= 5 and set(used) - {"COMMAND"} <= verbs
    for line in examples.splitlines():
        if line.strip().startswith("wospp ") and "COMMAND" not in line:
            args = build_parser().parse_args(shlex.split(line)[1:])  # exits 2 if invalid
            assert callable(args.func), line
    statuses = text.split("exit status:")[1]
    for code in ("0", "1", "2", "130"):
        assert re.search(rf"^\s+{code}\s+\S", statuses, flags=re.MULTILINE), code
    assert "invalid input" in statuses and "internal error" in statuses


def test_stated_exit_statuses_are_the_real_ones(tmp_path, capsys):
    """0 for --help, 2 for a usage error, an invalid config and a missing file."""
    bad = tmp_path / "bad.toml"
    bad.write_text(PICTURE_CONFIG.replace("n = 12", "n = -1"), encoding="utf-8")
    assert main(["run", "--help"]) == 0
    assert main(["run", "--no-such-option", str(bad)]) == 2
    assert main(["run", str(bad), "--dry-run"]) == 2
    assert main(["topology", "info", str(tmp_path / "gone.graphml")]) == 2
    capsys.readouterr()


def _shown_metavar(action: argparse.Action) -> str | None:
    if action.nargs == 0 or isinstance(action, argparse._SubParsersAction):
        return None
    if action.metavar is not None:
        return str(action.metavar)
    if action.choices is not None:
        return None  # shown as {a,b}
    return action.dest if not action.option_strings else action.dest.upper()


def test_every_verb_has_a_description_and_upper_case_metavariables():
    parsers = verb_parsers(build_parser())
    assert {"wospp run", "wospp snapshot", "wospp topology plot"} <= {n for n, _ in parsers}
    for name, parser in parsers:
        assert parser.description and len(parser.description) > 20, name
        for action in parser._actions:
            metavar = _shown_metavar(action)
            if metavar is not None:
                assert metavar.isupper() and "_" not in metavar.strip("_"), (name, metavar)


def test_topology_help_lists_generators_files_and_datasets(capsys):
    from wospp_des.topology.datasets import DATASETS
    from wospp_des.topology.kinds import FILE_KINDS, GENERATOR_KINDS, kind_parameters

    assert main(["topology", "--help"]) == 0
    text = capsys.readouterr().out
    generators = text.split("generators:")[1].split("files (")[0]
    files = text.split("files (")[1].split("shipped datasets")[0]
    datasets = text.split("shipped datasets")[1].split("every kind:")[0]
    for section, kinds in (
        (generators, GENERATOR_KINDS),
        (files, FILE_KINDS),
        (datasets, DATASETS),
    ):
        listed = re.findall(r"^  (\w+)  ", section, flags=re.MULTILINE)
        assert listed == list(kinds)
    for kind in FILE_KINDS:
        optional, required = kind_parameters(kind)
        assert required == ["path"]
        row = re.search(rf"^  {kind} +(.*(?:\n {{10,}}.*)*)", files, flags=re.MULTILINE)
        assert row is not None, kind
        keys = " ".join(row.group(1).split())
        for key in optional:
            assert f"{key}=" in keys, (kind, key)
    assert ".graphml" in files and ".csv" in files and "kind:path=FILE" in files


@pytest.mark.parametrize(
    ("argv", "formats"),
    [
        (["topology", "plot", "ring:n=5"], ".png, .svg, .pdf"),
        (["topology", "export", "ring:n=5"], ".graphml"),
        (["snapshot", "CONFIG", "--times", "0"], ".png, .svg, .pdf"),
        (["animate", "CONFIG", "--frames", "2"], ".gif"),
    ],
)
def test_unsupported_output_format_is_invalid_input(tmp_path, capsys, argv, formats):
    config = tmp_path / "c.toml"
    config.write_text(PICTURE_CONFIG, encoding="utf-8")
    out = tmp_path / "x.jpgx"
    argv = [str(config) if a == "CONFIG" else a for a in argv]
    assert main([*argv, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "-o/--output" in err and "'.jpgx'" in err and f"supported formats: {formats}" in err
    assert "internal error" not in err and not out.exists()
    assert main([*argv, "-o", str(tmp_path / "noext")]) == 2
    assert "no file extension" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["topology", "info", "{dir}/gone.graphml"],
        ["topology", "plot", "{dir}/sub/gone", "-o", "{dir}/x.png"],
        ["topology", "export", "{dir}/gone.toml", "-o", "{dir}/x.graphml"],
    ],
)
def test_missing_topology_file_says_file_not_found(tmp_path, capsys, argv):
    argv = [a.format(dir=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "file not found" in err and argv[2] in err and "Traceback" not in err


def test_unknown_bare_name_keeps_its_hint(capsys):
    assert main(["topology", "info", "intel_lb"]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'intel_lab'" in err and "file not found" not in err


def test_snapshot_and_animate_say_what_they_wrote(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    config = tmp_path / "c.toml"
    config.write_text(PICTURE_CONFIG, encoding="utf-8")
    png = tmp_path / "s.svg"
    assert main(["snapshot", str(config), "-o", str(png), "--times", "0,1 tp_max"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"wrote {png} (2 panel(s) at t = 0, 60;") and "12 agents" in out
    assert png.read_text(encoding="utf-8").lstrip().startswith("<?xml")
    gif = tmp_path / "a.gif"
    assert main(["animate", str(config), "-o", str(gif), "--frames", "4", "--fps", "2"]) == 0
    out = capsys.readouterr().out
    # frames at 0, 40, 80, 120: the default trail is the 40 steps between two frames
    assert out.startswith(f"wrote {gif} (4 frame(s), t = 0 to 120, 2 fps;")
    assert "broadcast in the last 40 steps" in out
    assert gif.read_bytes()[:3] == b"GIF"


def test_topology_plot_says_how_many_one_way_links(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    import networkx as nx

    g = nx.DiGraph([(0, 1), (1, 0), (1, 2), (2, 0)])
    for v, xy in enumerate([(0, 0), (1, 0), (0, 1)]):
        g.nodes[v]["pos"] = xy
    path = tmp_path / "g.graphml"
    from wospp_des.topology.export import export_graphml

    export_graphml(g, path)
    out = tmp_path / "g.png"
    assert main(["topology", "plot", str(path), "-o", str(out)]) == 0
    assert "2 one-way link(s) in red" in capsys.readouterr().out
    assert out.read_bytes()[:4] == b"\x89PNG"
