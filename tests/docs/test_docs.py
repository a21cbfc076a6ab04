"""The Python examples of the README and the guide run as written (docs that execute)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GUIDE = ROOT / "docs" / "guide.md"
README = ROOT / "README.md"


def _blocks(path: Path = GUIDE) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


@pytest.mark.parametrize("index", range(len(_blocks(README))))
def test_readme_example_runs(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(_blocks(README)[index], f"README.md[{index}]", "exec"), {})


@pytest.mark.parametrize("index", range(len(_blocks())))
def test_guide_example_runs(index, tmp_path, monkeypatch):
    code = _blocks()[index]
    monkeypatch.chdir(tmp_path)
    if "def test_" in code:
        namespace: dict = {}
        exec(compile(code, f"{GUIDE.name}[{index}]", "exec"), namespace)
        from wospp_des.testing import run_traced, small_graph

        for name, fn in namespace.items():
            if name.startswith("test_"):
                fn(run_traced, small_graph)
    else:
        exec(compile(code, f"{GUIDE.name}[{index}]", "exec"), {})
