"""Docs that execute: every Python block of the documentation runs as written.

Each page (README.md, docs/**/*.md, the README.md of each top-level folder; a new page
is picked up by itself) is one test: its ``python`` blocks run in order in one
namespace, in a temporary working directory that holds copies of ``experiments/`` and
``topologies/`` (so the paths the pages use work, and nothing is written into the
repository). Stated outputs (``# -> VALUE ± TOL``) are checked, ``test_*`` functions a
block defines are called with the pytest fixtures they name. The conventions are in
tests/README.md and ``helpers/doc_blocks.py``.
"""

from __future__ import annotations

import inspect
import shutil
from typing import Any

import pytest

from helpers.doc_blocks import ROOT, doc_pages, parse_page, run_page

PAGES = [parse_page(p) for p in doc_pages()]
#: Input folders the pages name by relative path, copied into the working directory.
INPUTS = ("experiments", "topologies")


def _param(page):
    marks = [pytest.mark.slow] if page.slow else []
    return pytest.param(page, id=page.name, marks=marks)


def test_the_documentation_pages_are_found():
    names = {p.name for p in PAGES}
    assert {"README.md", "docs/guide.md", "docs/primitives_static.md"} <= names
    assert all(p.path.is_relative_to(ROOT) for p in PAGES)


@pytest.mark.parametrize("page", [pytest.param(p, id=p.name) for p in PAGES])
def test_every_block_is_labelled_and_every_marker_is_understood(page):
    assert not page.errors, "\n".join(page.errors)


@pytest.mark.parametrize("page", [_param(p) for p in PAGES if p.runnable()])
def test_the_python_blocks_of_a_page_run_and_give_the_stated_outputs(
    page, tmp_path, monkeypatch, request
):
    for name in INPUTS:
        shutil.copytree(ROOT / name, tmp_path / name)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")

    def call_tests(namespace: dict[str, Any], names: set[str]) -> None:
        for name in sorted(names):
            fn = namespace[name]
            if not callable(fn):
                continue
            params = inspect.signature(fn).parameters
            fn(**{p: request.getfixturevalue(p) for p in params})

    run_page(page, call_tests)


@pytest.mark.parametrize(
    "where, reason",
    [(f"{p.name}:{b.line}", b.skip) for p in PAGES for b in p.skipped()] or [("none", None)],
)
def test_a_block_marked_skip_is_reported_with_its_reason(where, reason):
    if reason is None:
        return
    pytest.skip(f"{where}: not run: {reason}")
