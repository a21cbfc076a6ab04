"""The README's test facts are true: the number of tests and of the quick suite.

The README states them in one sentence (``(N tests; ... `pytest -m "not slow"` ... M of
them``); this test reads the two numbers and compares them with what this pytest session
collected. It can only judge a session that collected the whole suite (``pytest`` or
``pytest -m "not slow"``, no ``-k``, no paths): in any other it skips. The CPU and wall
times next to the counts are measurements (``tests/README.md`` says how they were made)
and are not checked here.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def stated_counts(text: str) -> tuple[int, int]:
    """The total and the quick-suite test counts the README states."""
    total = re.search(r"\(([\d,]+) tests;", text)
    quick = re.search(r"`pytest -m \"not slow\"` runs ([\d,]+) of them", text)
    assert total and quick, "the README's test-facts sentence is not in the expected form"
    return int(total.group(1).replace(",", "")), int(quick.group(1).replace(",", ""))


def test_stated_counts_are_read_from_the_sentence():
    text = 'suite (1,234 tests; ...). `pytest -m "not slow"` runs 1,100 of them as a'
    assert stated_counts(text) == (1234, 1100)


def test_the_readme_states_the_numbers_of_tests_this_session_collected(request):
    config = request.config
    whole = [str(ROOT / p) for p in config.getini("testpaths")]
    args = [str(Path(a).resolve()) for a in config.args]
    markers = config.option.markexpr
    if (
        (args != whole and args != [str(ROOT)])
        or config.option.keyword
        or markers
        not in (
            "",
            "not slow",
        )
    ):
        pytest.skip("the counts can be checked only in a run of the whole suite")
    if config.getoption("deselect") or config.getoption("lf", False):
        pytest.skip("the counts can be checked only in a run of the whole suite")
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is None:
        pytest.skip("needs the terminal reporter's count of deselected tests")
    items = request.session.items
    deselected = len(reporter.stats.get("deselected", []))
    total = len(items) + deselected
    quick = sum(1 for item in items if item.get_closest_marker("slow") is None)
    stated_total, stated_quick = stated_counts((ROOT / "README.md").read_text(encoding="utf-8"))
    assert (stated_total, stated_quick) == (total, quick), (
        f"README.md states {stated_total} tests, {stated_quick} quick; this session "
        f"collected {total}, {quick} not marked slow: update the README's test-facts "
        "sentence (and re-measure its times if they moved)"
    )
