"""The code blocks of the documentation, and running them with their stated outputs checked.

The conventions (tests/README.md, "Docs that execute"):

- Every fenced block names its language. ```` ```python ```` blocks run; a listing of
  output or of a command's usage is fenced ```` ```text ````. An unlabelled fence, or
  a Python dialect other than ``python`` (``pycon``, ``python3``, ...), is an error.
- A ``python`` block that is not meant to run has the comment
  ``<!-- docs-test: skip REASON -->`` on the line before its fence (the reason is
  required).
- A ```` ```text ```` block right after a ``python`` block, with
  ``<!-- docs-test: output -->`` on the line before its fence, is what that block
  prints: the test compares the two (trailing spaces and blank lines aside).
- A page whose blocks take more than 10 s has ``<!-- docs-test: slow -->`` somewhere
  in it: its test is marked ``slow``.
- A page's blocks run in order, in one namespace (a later block may use the names of
  an earlier one).
- An expression statement of a block, at top level, that ends with a comment
  ``# -> VALUE`` is checked: the expression (or the one argument of ``print(...)``)
  must equal ``VALUE``, a Python literal. ``# -> VALUE ± TOL`` accepts a number within
  ``TOL`` of ``VALUE``, ``# -> VALUE ± TOL %`` within ``TOL`` per cent of it. Text after
  a ``;`` is a note for the reader. A ``# ->`` comment anywhere else is an error, and so
  is a comment that states a value with ``≈`` without being a check.
"""

from __future__ import annotations

import ast
import contextlib
import io
import math
import re
import tokenize
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]

_FENCE = re.compile(r"^(?P<indent>\s*)(?P<fence>```+|~~~+)\s*(?P<info>.*)$")
_MARKER = re.compile(r"^\s*<!--\s*docs-test:\s*(?P<what>\w+)\s*(?P<rest>.*?)\s*-->\s*$")
_CHECK = re.compile(
    r"^#\s*->\s*(?P<value>[^;±]+?)\s*(?:±\s*(?P<tol>[0-9.eE+-]+)\s*(?P<pct>%)?)?\s*(?:;.*)?$"
)
_PYTHONISH = re.compile(r"^(py|python|python3|pycon|ipython|ipython3|pytb)$")


@dataclass
class Block:
    """One fenced block of a page: its language, text, first line (1-based) and marker."""

    lang: str
    code: str
    line: int
    skip: str | None = None
    output: str | None = None  # for a python block: the output it must print


@dataclass
class Page:
    """A documentation page: its blocks, whether it is slow, and what is wrong with it."""

    path: Path
    blocks: list[Block] = field(default_factory=list)
    slow: bool = False
    errors: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        """The page's path relative to the repository."""
        path = self.path
        return path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else str(path)

    def runnable(self) -> list[Block]:
        """The ``python`` blocks that run (not marked skip)."""
        return [b for b in self.blocks if b.lang == "python" and b.skip is None]

    def skipped(self) -> list[Block]:
        """The ``python`` blocks marked ``docs-test: skip``."""
        return [b for b in self.blocks if b.lang == "python" and b.skip is not None]


def doc_pages(root: Path = ROOT) -> list[Path]:
    """Every page of the documentation: README.md, docs/**/*.md, and each folder's README.md."""
    pages = [root / "README.md", *sorted((root / "docs").rglob("*.md"))]
    # hidden folders (a tool's cache such as .pytest_cache) are not documentation
    pages += sorted(
        p
        for p in root.glob("*/README.md")
        if p.parent.name != "docs" and not p.parent.name.startswith(".")
    )
    return [p for p in pages if p.is_file()]


def parse_page(path: Path) -> Page:
    """Split a Markdown page into its fenced blocks and markers."""
    page = Page(path)
    lines = path.read_text(encoding="utf-8").splitlines()
    marker: tuple[str, str, int] | None = None
    i = 0
    while i < len(lines):
        m = _MARKER.match(lines[i])
        if m:
            what, rest = m["what"], m["rest"]
            if what == "slow":
                page.slow = True
            elif what in ("skip", "output"):
                marker = (what, rest, i + 1)
            else:
                page.errors.append(f"{page.name}:{i + 1}: unknown marker docs-test: {what}")
            i += 1
            continue
        f = _FENCE.match(lines[i])
        if not f:
            if lines[i].strip() and marker is not None:
                page.errors.append(
                    f"{page.name}:{marker[2]}: 'docs-test: {marker[0]}' is not followed by a fence"
                )
                marker = None
            i += 1
            continue
        indent, fence, info = f["indent"], f["fence"], f["info"].strip()
        start = i + 1
        body = []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence):
            text = lines[i]
            body.append(text[len(indent) :] if text.startswith(indent) else text.lstrip())
            i += 1
        i += 1  # the closing fence
        lang = info.split()[0] if info else ""
        block = Block(lang, "\n".join(body) + "\n", start + 1)
        if not lang:
            page.errors.append(
                f"{page.name}:{start}: a fence without a language; use ```text for a listing"
            )
        elif _PYTHONISH.match(lang) and lang != "python":
            page.errors.append(
                f"{page.name}:{start}: fence language {lang!r}: use ```python (it runs) or ```text"
            )
        if marker is not None and marker[0] == "output":
            before = page.blocks[-1] if page.blocks else None
            if lang != "text" or before is None or before.lang != "python" or before.skip:
                page.errors.append(
                    f"{page.name}:{marker[2]}: 'docs-test: output' must mark a text block "
                    "right after a python block that runs"
                )
            else:
                before.output = block.code
            marker = None
        if marker is not None:
            if lang != "python":
                page.errors.append(
                    f"{page.name}:{marker[2]}: 'docs-test: skip' before a {lang!r} block"
                )
            elif not marker[1]:
                page.errors.append(f"{page.name}:{marker[2]}: 'docs-test: skip' needs a reason")
            block.skip = marker[1]
            marker = None
        page.blocks.append(block)
    if marker is not None:
        page.errors.append(
            f"{page.name}:{marker[2]}: 'docs-test: {marker[0]}' is not followed by a fence"
        )
    return page


@dataclass
class Check:
    """A stated output: ``# -> VALUE [± TOL [%]]`` at the end of a statement."""

    expected: Any
    tol: float | None
    relative: bool
    text: str

    def matches(self, actual: Any) -> bool:
        """Whether ``actual`` is the stated value (within the tolerance, if any)."""
        if self.tol is not None:
            bound = self.tol * abs(self.expected) / 100 if self.relative else self.tol
            return math.isfinite(float(actual)) and abs(float(actual) - self.expected) <= bound
        if hasattr(actual, "tolist"):  # numpy scalars and arrays, pandas Series
            actual = actual.tolist()
        return bool(actual == self.expected)


def parse_check(comment: str) -> Check | None:
    """The check a comment states, ``None`` if it states none; ``ValueError`` if malformed."""
    if not re.match(r"^#\s*->", comment):
        return None
    m = _CHECK.match(comment.strip())
    if not m:
        raise ValueError(f"cannot read the stated output {comment!r}")
    try:
        expected = ast.literal_eval(m["value"].strip())
    except (ValueError, SyntaxError) as exc:
        raise ValueError(f"the stated output {m['value']!r} is not a Python literal") from exc
    tol = float(m["tol"]) if m["tol"] else None
    if tol is not None and not isinstance(expected, int | float):
        raise ValueError(f"a tolerance needs a number, got {m['value']!r}")
    return Check(expected, tol, bool(m["pct"]), comment.strip())


def _comments(code: str) -> dict[int, str]:
    """Line (1-based, in ``code``) -> the comment on it."""
    out = {}
    for tok in tokenize.generate_tokens(io.StringIO(code).readline):
        if tok.type == tokenize.COMMENT:
            out[tok.start[0]] = tok.string
    return out


def _checked_expression(stmt: ast.stmt) -> ast.expr | None:
    """The expression a check applies to: the statement's, or the argument of ``print``."""
    if not isinstance(stmt, ast.Expr):
        return None
    value = stmt.value
    if (
        isinstance(value, ast.Call)
        and isinstance(value.func, ast.Name)
        and value.func.id == "print"
        and len(value.args) == 1
        and not value.keywords
    ):
        return value.args[0]
    return value


def run_block(
    code: str,
    namespace: dict[str, Any],
    filename: str = "<doc>",
    first_line: int = 1,
) -> int:
    """Run a block statement by statement in ``namespace``, checking its stated outputs.

    Returns the number of checks made. Raises ``AssertionError`` for a wrong output (with
    the page and line), ``ValueError`` for a misplaced or malformed ``# ->`` comment or a
    ``≈`` value that is not checked.
    """
    tree = ast.parse(code, filename)
    comments = _comments(code)
    offset = first_line - 1
    checks: dict[int, Check] = {}
    for line, text in comments.items():
        check = parse_check(text)
        if check is not None:
            checks[line] = check
        elif re.search(r"≈\s*[-+]?\d", text):
            raise ValueError(
                f"{filename}:{line + offset}: {text!r} states a value without checking it; "
                "write it as '# -> VALUE ± TOL'"
            )
    ends = {stmt.end_lineno: stmt for stmt in tree.body}
    for line in checks:
        stmt = ends.get(line)
        if stmt is None or _checked_expression(stmt) is None:
            raise ValueError(
                f"{filename}:{line + offset}: a '# ->' comment must end a top-level expression"
            )
    ast.increment_lineno(tree, offset)
    done = 0
    for stmt in tree.body:
        check = checks.get((stmt.end_lineno or 0) - offset)
        expr = _checked_expression(stmt) if check is not None else None
        if check is None or expr is None:
            exec(compile(ast.Module([stmt], []), filename, "exec"), namespace)
            continue
        actual = eval(compile(ast.Expression(expr), filename, "eval"), namespace)
        if expr is not stmt.value:  # type: ignore[attr-defined]
            print(actual)
        assert check.matches(actual), (
            f"{filename}:{stmt.lineno}: {ast.unparse(expr)} is {actual!r}, "
            f"the page states {check.text[1:].strip()}"
        )
        done += 1
    return done


def run_page(page: Page, call_tests: Callable[[dict[str, Any], set[str]], None] | None) -> int:
    """Run a page's runnable blocks in order in one namespace; returns the checks made.

    After each block, ``call_tests(namespace, names)`` gets the ``test_*`` functions
    that block defined, to run them as pytest would.
    """
    namespace: dict[str, Any] = {"__name__": "__docs__"}
    done = 0
    for block in page.runnable():
        before = set(namespace)
        if block.output is None:
            done += run_block(block.code, namespace, page.name, block.line)
        else:
            printed = io.StringIO()
            with contextlib.redirect_stdout(printed):
                done += run_block(block.code, namespace, page.name, block.line)
            got, want = _normal(printed.getvalue()), _normal(block.output)
            assert got == want, (
                f"{page.name}:{block.line}: the block printed\n{got}\nthe page states\n{want}"
            )
            done += 1
        new = {n for n in set(namespace) - before if n.startswith("test_")}
        if new and call_tests is not None:
            call_tests(namespace, new)
    return done


def _normal(text: str) -> str:
    """Text without trailing spaces on its lines, or blank lines at its ends."""
    return "\n".join(line.rstrip() for line in text.strip("\n").splitlines())
