"""Helpers shared by test modules: primitives for tests, importable as ``helpers.*``.

``tests/`` is on the import path through pytest's own setting
(``pythonpath = ["tests"]`` in ``[tool.pytest.ini_options]``), so a test writes
``from helpers.primitives import OneShot``, and a config may name
``"helpers.primitives:Exploding"`` (pool workers inherit the path). Subprocesses get it
through ``PYTHONPATH``.
"""
