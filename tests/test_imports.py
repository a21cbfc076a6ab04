"""What importing a part of the package loads: light entry points stay light.

Each check runs in a fresh interpreter, since this test session has loaded everything.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def _loaded_after(code: str, modules: list[str]) -> list[str]:
    """The ``modules`` present in ``sys.modules`` after running ``code`` in a new process."""
    probe = textwrap.dedent(
        f"""
        import sys
        {code}
        print(",".join(m for m in {modules!r} if m in sys.modules))
        """
    )
    path = os.pathsep.join(filter(None, [str(REPO_ROOT), os.environ.get("PYTHONPATH")]))
    done = subprocess.run(
        [sys.executable, "-c", probe],
        cwd=REPO_ROOT,
        env={**os.environ, "PYTHONPATH": path},
        capture_output=True,
        text=True,
        check=True,
    )
    return [m for m in done.stdout.strip().split(",") if m]


@pytest.mark.parametrize(
    "code",
    [
        "import wospp_des",
        "import wospp_des.engine.faults",
        "import wospp_des.topology",
        "import wospp_des.analysis",
    ],
)
def test_import_does_not_load_matplotlib(code):
    assert _loaded_after(code, ["matplotlib"]) == []


def test_the_pytest_plugin_loads_neither_the_engine_nor_pandas_nor_networkx():
    # pytest imports wospp_des.testing in every session of every project that has
    # wospp-des installed (entry point pytest11); hypothesis is an optional extra.
    modules = ["pandas", "networkx", "wospp_des.engine", "hypothesis"]
    loaded = _loaded_after("import wospp_des.testing", modules)
    assert loaded == []


def test_building_the_command_line_parser_loads_neither_pandas_nor_the_engine():
    code = "from wospp_des.cli.main import build_parser; build_parser()"
    assert _loaded_after(code, ["pandas", "wospp_des.engine"]) == []


def test_import_wospp_des_loads_neither_pandas_nor_the_engine():
    assert _loaded_after("import wospp_des", ["pandas", "numpy", "wospp_des.engine"]) == []


@pytest.mark.parametrize("engine", ["simpy", "vector", "auto"])
def test_validating_a_config_loads_neither_numba_nor_the_vector_kernels(engine):
    # The sweep driver validates every config (including the vector engine's support
    # checks) but runs no simulation itself: numba, about 100 MiB, belongs to workers.
    code = (
        "from wospp_des.experiment.runner import run_experiment; "
        "from wospp_des.experiment.validate import load_config; "
        f"load_config('experiments/fig05_synchronization.toml', engine={engine!r})"
    )
    modules = ["numba", "wospp_des.engine.vector.compiled", "wospp_des.engine.vector.simulation"]
    assert _loaded_after(code, modules) == []


def test_the_vector_package_still_exports_its_engine_on_first_use():
    code = "import wospp_des.engine.vector as v; v.VectorSimulation; v.check_supported"
    assert _loaded_after(code, ["numba", "wospp_des.engine.vector.simulation"]) == [
        "numba",
        "wospp_des.engine.vector.simulation",
    ]
