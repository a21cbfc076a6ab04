"""The docs checker itself: it reads the conventions of tests/README.md and can fail."""

from __future__ import annotations

import textwrap

import pytest

from helpers.doc_blocks import parse_check, parse_page, run_block, run_page


def _page(tmp_path, text):
    path = tmp_path / "page.md"
    path.write_text(textwrap.dedent(text))
    return parse_page(path)


def test_a_stated_value_within_its_tolerance_passes_and_outside_fails():
    ns: dict = {}
    assert run_block("x = 29.43\nx  # -> 29.4 ± 0.05\n", ns) == 1
    with pytest.raises(AssertionError, match=r"x is 29.43, the page states -> 31 ± 1"):
        run_block("x = 29.43\nx  # -> 31 ± 1; waves collide\n", ns)


def test_a_relative_tolerance_is_per_cent_of_the_stated_value():
    assert run_block("y = 104\ny  # -> 100 ± 5 %\n", {}) == 1
    with pytest.raises(AssertionError):
        run_block("y = 106\ny  # -> 100 ± 5 %\n", {})


def test_without_a_tolerance_the_value_must_be_equal():
    import numpy as np

    ns = {"np": np}
    assert run_block("np.int64(3)  # -> 3\nnp.arange(3)  # -> [0, 1, 2]\n", ns) == 2
    with pytest.raises(AssertionError):
        run_block("'abc'  # -> 'abd'\n", {})
    with pytest.raises(AssertionError):
        run_block("float('nan')  # -> 1.0 ± 10\n", {})


def test_a_printed_value_is_checked_and_printed(capsys):
    assert run_block("print(6 * 7)  # -> 42\n", {}) == 1
    assert capsys.readouterr().out == "42\n"
    with pytest.raises(AssertionError):
        run_block("print(6 * 7)  # -> 41\n", {})


def test_a_multi_line_expression_is_checked_at_its_last_line():
    assert run_block("sum(\n    [1, 2],\n)  # -> 3\n", {}) == 1


def test_a_check_that_is_not_on_a_top_level_expression_is_an_error():
    with pytest.raises(ValueError, match="must end a top-level expression"):
        run_block("x = 3  # -> 3\n", {}, "page.md", 10)
    with pytest.raises(ValueError, match=r"page\.md:12"):
        run_block("if True:\n\n    1  # -> 1\n", {}, "page.md", 10)


def test_an_approximate_value_that_is_not_checked_is_an_error():
    with pytest.raises(ValueError, match="states a value without checking it"):
        run_block("x = 1  # ≈ 31\n", {})
    # in a check's note it is fine
    assert run_block("1  # -> 1; paper: ≈ 34\n", {}) == 1


@pytest.mark.parametrize("comment", ["# -> not a literal", "# -> 'a' ± 1", "# -> 3 ± x"])
def test_a_malformed_check_is_an_error(comment):
    with pytest.raises(ValueError):
        parse_check(comment)


def test_plain_comments_are_no_checks():
    assert parse_check("# the metric over time") is None
    assert parse_check("#-> 2").expected == 2


def test_a_page_runs_in_order_in_one_namespace_and_a_skipped_block_does_not_run(tmp_path):
    page = _page(
        tmp_path,
        """
        ```python
        x = 2
        ```

        <!-- docs-test: skip needs data we do not ship -->
        ```python
        raise RuntimeError("must not run")
        ```

        ```text
        output listing
        ```

        ```python
        x * 3  # -> 6
        ```
        """,
    )
    assert not page.errors
    assert [b.skip for b in page.skipped()] == ["needs data we do not ship"]
    assert run_page(page, None) == 1


def test_a_wrong_value_on_a_page_fails_with_the_page_and_line(tmp_path):
    page = _page(tmp_path, "text\n\n```python\nx = 2\nx  # -> 3\n```\n")
    with pytest.raises(AssertionError, match=r"page\.md:5: x is 2"):
        run_page(page, None)


def test_test_functions_of_a_block_are_handed_over(tmp_path):
    page = _page(tmp_path, "```python\ndef test_a(x):\n    assert x == 1\n```\n")
    seen = []
    run_page(page, lambda ns, names: seen.extend(sorted(names)))
    assert seen == ["test_a"]


@pytest.mark.parametrize(
    ("text", "error"),
    [
        ("```\nx = 1\n```\n", "a fence without a language"),
        ("```pycon\n>>> 1\n```\n", "fence language 'pycon'"),
        ("<!-- docs-test: skip -->\n```python\nx = 1\n```\n", "needs a reason"),
        ("<!-- docs-test: skip why -->\n```toml\na = 1\n```\n", "before a 'toml' block"),
        ("<!-- docs-test: skip why -->\nsome text\n```python\nx = 1\n```\n", "not followed"),
        ("<!-- docs-test: sloww -->\n", "unknown marker"),
    ],
)
def test_unlabelled_fences_and_bad_markers_are_errors(tmp_path, text, error):
    page = _page(tmp_path, text)
    assert any(error in e for e in page.errors), page.errors


def test_the_slow_marker_marks_the_page(tmp_path):
    assert _page(tmp_path, "<!-- docs-test: slow -->\n```python\nx = 1\n```\n").slow
    assert not _page(tmp_path, "```python\nx = 1\n```\n").slow


def test_an_indented_block_is_dedented(tmp_path):
    page = _page(tmp_path, "- item\n\n  ```python\n  x = 1\n  x  # -> 1\n  ```\n")
    assert page.blocks[0].code == "x = 1\nx  # -> 1\n"
    assert run_page(page, None) == 1


def test_a_marked_output_block_is_compared_with_what_the_block_prints(tmp_path):
    text = "```python\nprint('a  ')\nprint(1 + 1)\n```\n\n<!-- docs-test: output -->\n```text\n{}\n```\n"
    page = _page(tmp_path, text.format("a\n2"))
    assert not page.errors and page.blocks[0].output == "a\n2\n"
    assert run_page(page, None) == 1
    with pytest.raises(AssertionError, match="the block printed\na\n2\nthe page states\na\n3"):
        run_page(_page(tmp_path, text.format("a\n3")), None)


@pytest.mark.parametrize(
    "text",
    [
        "<!-- docs-test: output -->\n```text\n2\n```\n",  # no block before
        "```toml\na = 1\n```\n<!-- docs-test: output -->\n```text\n2\n```\n",
        "```python\nprint(2)\n```\n<!-- docs-test: output -->\n```python\nprint(2)\n```\n",
    ],
)
def test_an_output_marker_must_mark_a_text_block_after_a_python_block(tmp_path, text):
    assert any("'docs-test: output' must mark" in e for e in _page(tmp_path, text).errors)
