"""The ``wospp`` command line: one module per verb, wired by :mod:`wospp_des.cli.main`."""

from wospp_des.cli.main import main

__all__ = ["main"]
