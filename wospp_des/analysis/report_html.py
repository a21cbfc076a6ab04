"""The report as one self-contained HTML file, made from its Markdown.

:func:`write_html_report` turns the ``report.md`` that
:func:`~wospp_des.analysis.report.write_report` wrote into ``report.html`` beside it:
the same headings, paragraphs and tables, with every figure embedded as a base64 PNG
(``data:`` URI) and every linked table of the report (the CSV files) embedded as a
download link, so the one file can be mailed or archived without its folder. It
references nothing outside itself: no external script, style sheet, image or link.

Only the files named in ``files`` -- the ones the report wrote for itself, inside its
own folder -- are ever read and embedded: an image or link naming any other file (one
of the results folder, a path outside it, a file reached by a symbolic link) is shown
as text. Strings from the data reach the Markdown escaped
(:func:`~wospp_des.analysis.markdown.escape_text`), and the converter honours those
backslash escapes, so they show as text here too, never as a link, image or tag.

The converter reads the Markdown that the report writes (headings, paragraphs, pipe
tables, images on a line of their own, captions in ``*...*``, ```code```, links,
backslash escapes), not Markdown in general; the Markdown file stays the report's
primary form.
"""

from __future__ import annotations

import base64
import html
import mimetypes
import re
from collections.abc import Iterable, Mapping
from pathlib import Path

__all__ = ["markdown_to_html", "write_html_report"]

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 72em;
       padding: 0 1em; line-height: 1.45; color: #222; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }
th { background: #f3f3f3; }
td.number { text-align: right; font-variant-numeric: tabular-nums; }
figure { margin: 1em 0; }
figure img { max-width: 100%; height: auto; }
figcaption, p.caption { font-size: 0.9em; color: #444; font-style: italic; }
code { background: #f3f3f3; padding: 0 0.2em; }
.table-wrap { overflow-x: auto; }
"""

#: A backslash escape of an ASCII punctuation character, or a code span.
_LITERAL = re.compile(r"\\(?P<char>[!-/:-@\[-`{-~])|`(?P<code>[^`]*)`")
_ESCAPED = re.compile(r"\\([!-/:-@\[-`{-~])")
_IMAGE = re.compile(r"^!\[(?P<alt>(?:\\.|[^\\\]])*)\]\((?P<src>[^)\s]+)\)$")
_LINK = re.compile(r"\[(?P<text>[^\]]+)\]\((?P<href>[^)\s]+)\)")
_NUMBER = re.compile(r"^[-+–]?\d[\d.,eE+-]*( \[.*\])?( \(.*\))?$")
_HOLE = re.compile("\x00(\\d+)\x00")


def _embeddable(base_dir: Path, files: Iterable[str | Path]) -> dict[str, Path]:
    """The files a page may embed, by the name the Markdown gives them (``a.png``).

    Only regular files inside ``base_dir`` once every symbolic link is resolved count;
    a target of the Markdown is looked up here by its exact text, never opened as a
    path.
    """
    base = base_dir.resolve()
    allowed = {}
    for file in files:
        path = Path(file).resolve()
        if path.is_file() and path.is_relative_to(base):
            allowed[path.relative_to(base).as_posix()] = path
    return allowed


def _data_uri(path: Path) -> str:
    kind = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
    if path.suffix.lower() == ".csv":
        kind = "text/csv"
    return f"data:{kind};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _plain(text: str) -> str:
    """Markdown text without its backslash escapes (for a title or an attribute)."""
    return _ESCAPED.sub(r"\1", text)


def _inline(text: str, files: Mapping[str, Path]) -> str:
    """Markdown inline markup to HTML: escapes, code spans, links, bold, italics."""
    kept: list[str] = []

    def keep(fragment: str) -> str:
        kept.append(_HOLE.sub(lambda hole: kept[int(hole.group(1))], fragment))
        return f"\x00{len(kept) - 1}\x00"

    def literal(match: re.Match[str]) -> str:
        code = match.group("code")
        if code is None:
            return keep(html.escape(match.group("char")))
        return keep(f"<code>{html.escape(code)}</code>")

    def link(match: re.Match[str]) -> str:
        label = match.group("text")
        shown = _HOLE.sub(lambda hole: kept[int(hole.group(1))], match.group("href"))
        path = files.get(html.unescape(shown))
        if path is None:  # not a file of this report: the text, with where it pointed
            return keep(f"{label} (<code>{shown}</code>)")
        return keep(f'<a href="{_data_uri(path)}" download="{html.escape(path.name)}">{label}</a>')

    piece = _LITERAL.sub(literal, text.replace("\x00", ""))
    piece = _LINK.sub(link, html.escape(piece, quote=False))
    piece = re.sub(r"\*\*(\S(?:.*?\S)?)\*\*", r"<strong>\1</strong>", piece)
    piece = re.sub(r"(?<![\w*])\*(\S(?:.*?\S)?)\*(?![\w*])", r"<em>\1</em>", piece)
    return _HOLE.sub(lambda hole: kept[int(hole.group(1))], piece)


def _cells(line: str) -> list[str]:
    inner = line.strip()
    inner = inner[1:] if inner.startswith("|") else inner
    inner = inner[:-1] if inner.endswith("|") and not inner.endswith("\\|") else inner
    return [cell.strip() for cell in re.split(r"(?<!\\)\|", inner)]


def _table(lines: list[str], files: Mapping[str, Path]) -> str:
    header = _cells(lines[0])
    body = [_cells(line) for line in lines[2:]]
    rows = ["<thead><tr>" + "".join(f"<th>{_inline(c, files)}</th>" for c in header)]
    rows.append("</tr></thead><tbody>")
    for row in body:
        cells = []
        for cell in row:
            number = ' class="number"' if _NUMBER.match(_plain(cell)) else ""
            cells.append(f"<td{number}>{_inline(cell, files)}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    rows.append("</tbody>")
    return '<div class="table-wrap"><table>' + "".join(rows) + "</table></div>"


def _figure(alt: str, src: str, files: Mapping[str, Path]) -> str:
    path = files.get(src)
    if path is None:
        return f'<p class="caption">(figure not found: {html.escape(src)})</p>'
    return f'<img src="{_data_uri(path)}" alt="{html.escape(_plain(alt))}">'


def _is_caption(paragraph: list[str]) -> bool:
    text = " ".join(paragraph)
    return (
        text.startswith("*")
        and text.endswith("*")
        and not text.startswith("**")
        and not text.endswith("\\*")
    )


def markdown_to_html(
    text: str,
    base_dir: str | Path,
    *,
    files: Iterable[str | Path] = (),
    title: str | None = None,
) -> str:
    """A self-contained HTML page of a report's Markdown.

    Parameters
    ----------
    text
        The Markdown, as :func:`~wospp_des.analysis.report.write_report` writes it.
    base_dir
        The report folder: image and link targets are names of files in it.
    files
        The files the page may embed: those the report wrote for itself. A file
        outside ``base_dir`` (after resolving symbolic links) is never embedded.
    title
        Page title (default: the first heading's text, without its escapes).

    Returns
    -------
    str
        The HTML document. An image or link whose target is one of ``files`` is
        embedded as a ``data:`` URI; any other target is shown as text and not read.
    """
    base = _embeddable(Path(base_dir), files)
    blocks: list[str] = []
    paragraph: list[str] = []
    image: str | None = None  # an image waiting for its caption

    def flush_image() -> None:
        nonlocal image
        if image is not None:
            blocks.append(f"<figure>{image}</figure>")
            image = None

    def flush_paragraph() -> None:
        nonlocal image
        if not paragraph:
            return
        joined = " ".join(paragraph)
        caption = _is_caption(paragraph)
        body = _inline(joined[1:-1] if caption else joined, base)
        if caption and image is not None:
            blocks.append(f"<figure>{image}<figcaption>{body}</figcaption></figure>")
            image = None
        else:
            flush_image()
            css = ' class="caption"' if caption else ""
            blocks.append(f"<p{css}>{body}</p>")
        paragraph.clear()

    lines = text.splitlines()
    k = 0
    while k < len(lines):
        line = lines[k].rstrip()
        heading = re.match(r"^(#{1,6})\s+(.*)$", line)
        picture = _IMAGE.match(line.strip())
        if not line.strip():
            flush_paragraph()
        elif heading:
            flush_paragraph()
            flush_image()
            level = len(heading.group(1))
            title = title if title is not None else _plain(heading.group(2))
            blocks.append(f"<h{level}>{_inline(heading.group(2), base)}</h{level}>")
        elif line.lstrip().startswith("|"):
            flush_paragraph()
            flush_image()
            table = []
            while k < len(lines) and lines[k].lstrip().startswith("|"):
                table.append(lines[k])
                k += 1
            blocks.append(_table(table, base) if len(table) >= 2 else _inline(table[0], base))
            continue
        elif picture and not paragraph:
            flush_image()
            image = _figure(picture.group("alt"), picture.group("src"), base)
        else:
            paragraph.append(line.strip())
        k += 1
    flush_paragraph()
    flush_image()
    head = (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title or 'Report')}</title>\n<style>{_STYLE}</style>\n"
        "</head>\n<body>\n<main>\n"
    )
    return head + "\n".join(blocks) + "\n</main>\n</body>\n</html>\n"


def write_html_report(
    markdown: str | Path, out: str | Path | None = None, *, files: Iterable[str | Path] = ()
) -> Path:
    """Write the HTML version of a report's Markdown file.

    Parameters
    ----------
    markdown
        The ``report.md`` written by :func:`~wospp_des.analysis.report.write_report`;
        its figures and tables are read from its folder.
    out
        The HTML file (default: ``report.html`` beside ``markdown``).
    files
        The figures and tables the report wrote (the paths
        :func:`~wospp_des.analysis.report.write_report` returns): the only files the
        page embeds, see :func:`markdown_to_html`. Without them nothing is embedded.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    source = Path(markdown)
    path = Path(out) if out is not None else source.with_suffix(".html")
    page = markdown_to_html(source.read_text(encoding="utf-8"), source.parent, files=files)
    path.write_text(page, encoding="utf-8")
    return path
