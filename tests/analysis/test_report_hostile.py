"""Reports of hostile results: strings from the data never include a file or add markup.

A results folder can carry any string in a parameter, a node id, a topology path, an
experiment, metric or column name, an error message. The report must show each as the
text it is in ``report.md`` and ``report.html``, and the HTML must embed only the
figures and tables the report itself wrote.
"""

from __future__ import annotations

import base64
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wospp_des.analysis import write_report
from wospp_des.analysis.markdown import escape_text, markdown_table
from wospp_des.analysis.report_html import markdown_to_html
from wospp_des.cli.main import main

pytest.importorskip("matplotlib")

SECRET = "top-secret-line: root:x:0:0 never to be shared\n"

#: Strings an attacker may put in any field, as ``str.format`` templates (``{{`` is a
#: brace): ``{secret}`` is replaced by a relative and an absolute path of the secret file.
HOSTILE = [
    "[x]({secret})",
    "![a]({secret})",
    "<script>alert(1)</script>",
    "<img src=x onerror=alert(1)>",
    "`code` and ``more``",
    "a | b || c",
    "line one\nline two\r\n| --- |",
    "*em* **bold** _u_ ~~s~~ $x^2$ #h &amp; \\[esc\\]",
    "bidi \u202eevil\u202c and \u2066isolate\u2069 \x00nul\x1b[31m",
    "[summary](summary.csv)",
    "$\\frac{{$ not math",  # matplotlib would parse it as mathtext, and fail
]

ALLOWED_TAGS = {
    "html", "head", "meta", "title", "style", "body", "main", "h1", "h2", "h3", "p",
    "figure", "img", "figcaption", "div", "table", "thead", "tbody", "tr", "th", "td",
    "code", "a", "strong", "em",
}  # fmt: skip


class Page(HTMLParser):
    """Start tags with attributes, and all text."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.text.append(data)


def parse(page: str) -> Page:
    parser = Page()
    parser.feed(page)
    return parser


def hostile_strings(secret: Path) -> list[str]:
    """Every hostile string, once with a relative and once with an absolute secret path."""
    relative = "../" * 6 + str(secret).lstrip("/")
    return [s.format(secret=p) for s in HOSTILE for p in (relative, secret)]


def write_hostile_results(folder: Path, strings: list[str]) -> Path:
    """A results folder whose names, values, columns, metrics and errors are ``strings``."""
    rng = np.random.default_rng(3)
    key = "params.[k](../../../secret) <b>"
    metric = "met <script>x</script> [m](/etc/passwd)"
    runs, metrics = [], []
    for k, value in enumerate(strings):
        for replicate in range(3):
            run_id = f"r{k:03d}{replicate}"
            failed = replicate == 2 and k % 3 == 0
            runs.append(
                {
                    "run_id": run_id,
                    "replicate": replicate,
                    "seed": replicate,
                    "status": "failed" if failed else "ok",
                    "error": f"ValueError: {value}" if failed else None,
                    "wall_s": 0.1,
                    "version": strings[1],
                    "config_hash": strings[2],
                    "primitive": strings[3],
                    "topology.path": strings[4],
                    "params.leader": value,
                    key: float(k % 4),
                    "channel.p_loss": 0.1 * (k % 2),
                    "time_to_" + strings[5]: np.nan if failed else 10.0 + rng.normal(),
                    "found " + strings[6]: bool(replicate),
                    "score " + strings[7]: np.nan if failed else rng.normal(),
                }
            )
            if not failed:
                metrics += [(run_id, t, metric, float(t) + rng.normal()) for t in (0, 5, 10)]
    folder.mkdir(parents=True)
    pd.DataFrame(runs).to_parquet(folder / "runs.parquet")
    pd.DataFrame(metrics, columns=["run_id", "time", "metric", "value"]).to_parquet(
        folder / "metrics.parquet"
    )
    manifest = {"name": strings[0], "sweep_keys": ["params.leader", key, "channel.p_loss"]}
    (folder / "manifest.json").write_text(json.dumps(manifest), encoding="utf-8")
    return folder


def assert_safe(report: Path, strings: list[str]) -> None:
    """The checks every report of hostile results must pass (``report``: its folder)."""
    page = (report / "report.html").read_text(encoding="utf-8")
    markdown = (report / "report.md").read_text(encoding="utf-8")
    own = {path.name: path for path in report.iterdir() if path.suffix in (".png", ".csv")}
    # No byte of the secret, plain or base64, in either file.
    passwd = Path("/etc/passwd")
    for text in (page, markdown):
        assert SECRET.strip() not in text
        assert base64.b64encode(SECRET.encode()).decode() not in text
        if passwd.is_file():
            assert base64.b64encode(passwd.read_bytes()).decode()[:40] not in text
    # Only the converter's own tags; every reference is a file the report wrote.
    parsed = parse(page)
    assert {tag for tag, _ in parsed.tags} <= ALLOWED_TAGS
    images = [attrs for tag, attrs in parsed.tags if tag == "img"]
    assert images, "the report embeds its own figures"
    assert len(images) == len(re.findall(r"^!\[", markdown, flags=re.MULTILINE))
    pictures = [path.read_bytes() for path in own.values() if path.suffix == ".png"]
    for attrs in images:
        assert set(attrs) == {"src", "alt"}
        assert decoded(attrs["src"]) in pictures
    links = [attrs for tag, attrs in parsed.tags if tag == "a"]
    assert links, "the report embeds its own tables"
    for attrs in links:
        assert set(attrs) == {"href", "download"}
        assert decoded(attrs["href"]) == own[str(attrs["download"])].read_bytes()
    # Every hostile string shows as its text: on one line, controls as code points.
    shown = " ".join("".join(parsed.text).split())
    for text in strings:
        visible = re.sub(
            "[\x00-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]",
            lambda m: f"\\u{ord(m.group()):04x}",
            " ".join(text.split()),
        )
        assert visible in shown, text
    # In the Markdown: no unescaped link, image, tag, code span or control character.
    for line in markdown.splitlines():
        plain = re.sub(r"\\.", "", line)  # every backslash escape dropped
        plain = re.sub(r"`[a-z_ /]+`", "", plain)  # the report's own code spans
        assert "<" not in plain and "`" not in plain, line
        for target in re.findall(r"\]\(([^)]*)\)", plain):
            assert target in own, line
        assert not re.search("[\x00-\x08\x0b-\x1f\x7f\u202a-\u202e\u2066-\u2069]", line)
    # Every table row has as many unescaped pipes as its header.
    for block in re.findall(r"(?:^\|.*\n)+", markdown, flags=re.MULTILINE):
        rows = [re.sub(r"\\\\", "", row) for row in block.splitlines()]
        assert len({len(re.findall(r"(?<!\\)\|", row)) for row in rows}) == 1, block


def decoded(uri: str | None) -> bytes:
    assert uri is not None and uri.startswith("data:") and ";base64," in uri
    return base64.b64decode(uri.split(";base64,", 1)[1])


@pytest.fixture
def secret(tmp_path) -> Path:
    path = tmp_path / "secret.txt"
    path.write_text(SECRET, encoding="utf-8")
    return path


def test_report_of_hostile_results_embeds_nothing_else(tmp_path, secret):
    strings = hostile_strings(secret)
    folder = write_hostile_results(tmp_path / "a" / "b" / "c" / "res", strings)
    write_report(folder, folder / "report", html=True)
    assert_safe(folder / "report", strings)


def test_report_of_a_real_run_with_hostile_names(tmp_path, secret, capsys):
    """A run of a config whose name, topology file, node ids and sweep values are hostile."""
    ids = ["[x](../../../secret.txt)", "![a](/etc/passwd)", "<img|src=x|onerror=alert(1)>"]
    ids += ["`b`|c", "<script>alert(1)</script>"]
    table = tmp_path / "odd [x](secret.txt) |p| `b` <i> #h.txt"
    table.write_text("".join(f"{node} {0.5 * k} 0\n" for k, node in enumerate(ids)))
    config = tmp_path / "hostile.toml"
    name = "<img src=x onerror=alert(1)> `tick` | pipe ![a](secret.txt) [b](summary.csv)"
    config.write_text(
        "\n".join(
            [
                "[experiment]",
                f"name = {json.dumps(name)}",
                "seeds = 2",
                "horizon = 30",
                "sample_every = 10",
                "[primitive]",
                'name = "follow_leader"',
                "[topology]",
                'kind = "positions_csv"',
                "r = 0.6",
                f"path = {json.dumps(table.name)}",
                "[sweep]",
                f'"params.leader" = {json.dumps(ids[:3])}',
            ]
        ),
        encoding="utf-8",
    )
    out = tmp_path / "res"
    assert main(["run", str(config), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert main(["report", str(out), "--html"]) == 0
    capsys.readouterr()
    assert_safe(out / "report", [name, *ids[:3], table.name])


def test_markdown_table_escapes_every_cell_and_header():
    frame = pd.DataFrame({"[h](x)": ["a|b", "<i>"], "n": [1, 2]})
    table = markdown_table(frame)
    assert table.splitlines()[0] == "| \\[h\\](x) | n |"
    assert table.splitlines()[2] == "| a\\|b | 1 |"
    assert table.splitlines()[3] == "| \\<i\\> | 2 |"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[x](y)", "\\[x\\](y)"),
        ("n_est_mean", "n_est_mean"),  # inside a word, _ cannot emphasise
        ("_a_", "\\_a\\_"),
        ("a\nb\tc", "a b c"),
        ("x\u202ey", "x\\\\u202ey"),
        ("\\", "\\\\"),
        ("`", "\\`"),
    ],
)
def test_escape_text(text, expected):
    assert escape_text(text) == expected


def test_converter_honours_escapes_and_embeds_only_listed_files(tmp_path, secret):
    report = tmp_path / "report"
    report.mkdir()
    (report / "fig.png").write_bytes(b"\x89PNG own")
    (report / "stray.png").write_bytes(b"\x89PNG stray")
    (report / "link.png").symlink_to(secret)
    text = "\n".join(
        [
            "# T",
            "",
            "![own](fig.png)",
            "",
            "![stray](stray.png)",
            "",
            "![link](link.png)",
            "",
            "![up](../secret.txt)",
            "",
            f"A [plain]({secret}) and an escaped \\[x\\](fig.png) and \\<b\\>, [own](fig.png).",
        ]
    )
    files = [report / "fig.png", report / "link.png", secret]
    page = markdown_to_html(text, report, files=files)
    tags = parse(page).tags
    refs = [attrs.get("src") or attrs.get("href") for tag, attrs in tags if tag in ("img", "a")]
    own = "data:image/png;base64," + base64.b64encode(b"\x89PNG own").decode()
    assert refs == [own, own]  # the figure and the unescaped link to it, nothing else
    assert "[x](fig.png)" in page and "&lt;b&gt;" in page and "<b>" not in page
    assert base64.b64encode(SECRET.encode()).decode() not in page
    assert base64.b64encode(b"\x89PNG stray").decode() not in page
