"""The package reads one way: engine -> (primitives, topology) -> experiment -> analysis -> cli.

Every import in the package, at module level or inside a function, may only reach a
module of its own layer or one below. A function-level import is allowed for speed (the
command line loads a layer when a verb runs), never to reach upwards.
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

import wospp_des

ROOT = Path(wospp_des.__file__).parent
#: Layer of each top-level name of the package; the application modules are on top.
LAYERS = {
    "errors": 0,
    "metrics": 0,
    "version": 0,
    "engine": 1,
    "primitives": 2,
    "topology": 2,
    "experiment": 3,
    "analysis": 4,
    "cli": 5,
}
TOP = 6  # api, testing, __init__, __main__


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> int:
    parts = module.split(".")
    return TOP if len(parts) == 1 else LAYERS.get(parts[1], TOP)


def _imports(path: Path) -> list[tuple[str, int, bool]]:
    """(imported module, line, at run time) for every package import in a file.

    Imports under ``if TYPE_CHECKING:`` are for the type checker only, not run time.
    """
    tree = ast.parse(path.read_text())
    typing_only = {
        id(inner)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING"
        for inner in ast.walk(node)
    }
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
            if node.module == "wospp_des":
                names = [f"wospp_des.{a.name}" for a in node.names]
        else:
            continue
        run_time = id(node) not in typing_only
        found += [(n, node.lineno, run_time) for n in names if n.startswith("wospp_des")]
    return found


def test_every_import_goes_down_or_sideways():
    wrong = []
    for path in sorted(ROOT.rglob("*.py")):
        module = _module(path)
        for target, line, _ in _imports(path):
            if _layer(target) > _layer(module):
                wrong.append(f"{module}:{line} imports {target}")
    assert not wrong, "imports against the layer order:\n" + "\n".join(wrong)


def test_no_import_cycle_between_modules():
    g = nx.DiGraph()
    modules = {_module(p): p for p in ROOT.rglob("*.py")}
    for module, path in modules.items():
        for target, _, run_time in _imports(path):
            if not run_time:
                continue
            # "from pkg import name" may name a submodule or an attribute of pkg
            while target not in modules and "." in target:
                target = target.rsplit(".", 1)[0]
            if target != module and not module.startswith(target + "."):
                g.add_edge(module, target)
    cycles = [c for c in nx.simple_cycles(g) if len(c) > 1]
    assert not cycles, f"import cycles: {cycles[:5]}"


def test_the_layer_check_sees_a_wrong_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from wospp_des.cli import main\n")
    assert [(t, line) for t, line, _ in _imports(bad)] == [("wospp_des.cli", 2)]
    assert _layer("wospp_des.cli.main") > _layer("wospp_des.engine.agent")
