"""The HTML report: one self-contained file with the Markdown report's figures and tables."""

from __future__ import annotations

import base64
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from wospp_des.analysis import write_report
from wospp_des.analysis.report_html import markdown_to_html, write_html_report
from wospp_des.cli.main import main
from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.validate import load_config

from helpers.results import write_small

pytest.importorskip("matplotlib")


class Elements(HTMLParser):
    """Every start tag with its attributes, and the text of table cells."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.cells: list[str] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.cells.append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def parse(page: str) -> Elements:
    parser = Elements()
    parser.feed(page)
    return parser


def decoded(uri: str) -> bytes:
    assert uri.startswith("data:") and ";base64," in uri
    return base64.b64decode(uri.split(";base64,", 1)[1])


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> list[Path]:
    """A real two-point sweep's report, with its HTML version."""
    folder = tmp_path_factory.mktemp("html")
    exp = load_config(write_small(folder))
    run_experiment(exp, folder / "res", workers=1, progress=False)
    return write_report(folder / "res", folder / "res" / "report", html=True)


def test_html_is_self_contained(report):
    page = report[-1].read_text(encoding="utf-8")
    assert report[-1].name == "report.html" and report[-2].name == "report.md"
    tags = parse(page).tags
    refs = [v for _, attrs in tags for k, v in attrs.items() if k in ("src", "href") and v]
    assert refs and all(ref.startswith("data:") for ref in refs)
    assert not [t for t, a in tags if t in ("link", "script", "iframe", "object")]
    assert "url(" not in page and "@import" not in page


def test_html_embeds_every_figure_of_the_report(report):
    markdown = report[-2].read_text(encoding="utf-8")
    figures = re.findall(r"^!\[[^\]]*\]\(([^)]+)\)$", markdown, flags=re.MULTILINE)
    assert len(figures) >= 2
    images = [a for t, a in parse(report[-1].read_text(encoding="utf-8")).tags if t == "img"]
    assert len(images) == len(figures)
    folder = report[-2].parent
    for name, attrs in zip(figures, images, strict=True):
        assert str(attrs["src"]).startswith("data:image/png;base64,")
        assert decoded(str(attrs["src"])) == (folder / name).read_bytes()


def test_html_has_every_table_with_its_cells(report):
    markdown = report[-2].read_text(encoding="utf-8")
    page = parse(report[-1].read_text(encoding="utf-8"))
    separators = re.findall(r"^\|( --- \|)+$", markdown, flags=re.MULTILINE)
    assert len(separators) >= 3
    assert sum(1 for t, _ in page.tags if t == "table") == len(separators)
    cells = [
        re.sub(r"\\([!-/:-@\[-`{-~])", r"\1", cell.strip())  # the Markdown escapes
        for line in markdown.splitlines()
        if line.startswith("|") and not line.startswith("| ---")
        for cell in re.split(r"(?<!\\)\|", line.strip()[1:-1])
    ]
    assert page.cells == cells


def test_html_embeds_the_linked_csv_tables(report):
    page = parse(report[-1].read_text(encoding="utf-8"))
    links = {a["download"]: a["href"] for t, a in page.tags if t == "a" and "download" in a}
    assert "summary.csv" in links
    folder = report[-2].parent
    for name, href in links.items():
        assert decoded(str(href)) == (folder / str(name)).read_bytes()


def test_markdown_to_html_escapes_and_never_points_outside(tmp_path):
    (tmp_path / "fig.png").write_bytes(b"\x89PNG fake")
    text = "\n".join(
        [
            "# A <b> title",
            "",
            "Text with `a<b>` code, a [missing](gone.csv) file and [a site](https://example.org).",
            "",
            "![a figure](fig.png)",
            "",
            "*The caption, with **bold**.*",
            "",
            "![lost](nowhere.png)",
            "",
            "| key | value |",
            "| --- | --- |",
            "| a \\| b | 1.5 [1, 2] |",
        ]
    )
    page = markdown_to_html(text, tmp_path, files=[tmp_path / "fig.png"])
    elements = parse(page)
    assert "<title>A &lt;b&gt; title</title>" in page and "<b>" not in page
    assert "<code>a&lt;b&gt;</code>" in page
    refs = [v for _, a in elements.tags for k, v in a.items() if k in ("src", "href")]
    assert refs == ["data:image/png;base64," + base64.b64encode(b"\x89PNG fake").decode()]
    assert "missing (<code>gone.csv</code>)" in page and "https://example.org" in page
    assert "<figcaption>The caption, with <strong>bold</strong>.</figcaption>" in page
    assert "figure not found: nowhere.png" in page
    assert elements.cells == ["key", "value", "a | b", "1.5 [1, 2]"]


def test_report_verb_writes_html_only_when_asked(report, tmp_path, capsys, monkeypatch):
    import wospp_des.analysis.report as module

    asked = []

    def fake(results_dir, out, *, level, include_failed, html):
        asked.append(html)
        return [out / "summary.csv", out / "report.md", *([out / "report.html"] if html else [])]

    monkeypatch.setattr(module, "write_report", fake)
    results = report[-2].parent.parent
    assert main(["report", str(results), "-o", str(tmp_path)]) == 0
    assert capsys.readouterr().out.split() == [str(tmp_path / "report.md")]
    assert main(["report", str(results), "-o", str(tmp_path), "--html"]) == 0
    out = capsys.readouterr().out.split()
    assert out == [str(tmp_path / "report.md"), str(tmp_path / "report.html")]
    assert asked == [False, True]


def test_write_html_report_is_the_html_beside_the_markdown(report, tmp_path):
    again = write_html_report(report[-2], tmp_path / "again.html", files=report[:-2])
    assert again.read_text(encoding="utf-8") == report[-1].read_text(encoding="utf-8")
    assert write_html_report(report[-2], files=report[:-2]) == report[-1]
