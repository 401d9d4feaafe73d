"""The report as data: Section objects, and the HTML and PDF writers that iterate them.

Synthetic sections only (no simulation): these run in a second or two.
"""

import ast
import io
import json
import os
import re
import struct
import subprocess
import sys
import tempfile
from html import unescape
from pathlib import Path

import numpy as np
import pypdf
import pytest

from rrr_analysis.report._figure import new_figure
from rrr_analysis.report.html import write_html
from rrr_analysis.report.pdf import write_pdf
from rrr_analysis.report.sections import (
    FigureRef,
    Paragraph,
    Section,
    Table,
    figure_stems,
    outline,
    titles,
)

ROOT = Path(__file__).resolve().parents[1]
REPORT = ROOT / "rrr_analysis" / "report"


def _figure():
    fig = new_figure((5.0, 3.0))
    ax = fig.subplots()
    t = np.linspace(0.0, 1.0, 50)
    ax.plot(t, np.sin(2 * np.pi * t))
    ax.set_xlabel("t (s)")
    ax.set_ylabel("y (mm)")
    return fig


def _sections():
    table = Table(["quantity", "value", "unit"],
                  [["Group A", "", ""], ["Length", "12.5", "mm"], ["Time", "0.250", "s"]],
                  "A small table.", group_rows={0}, align=("l", "r", "l"),
                  widths=(0.6, 0.25, 0.15))
    return [
        Section("verdicts", "Verdicts",
                [Paragraph("[HOLDS] A claim that holds.", "good"),
                 Paragraph("Test: a test", indent=1),
                 Paragraph("[FAILS] A claim that fails.", "bad")]),
        Section("demo", "A section with a table & a figure",
                ["Some running text."], [table], [FigureRef("demo_sine", "A sine wave.")]),
        Section("record", "Record", [Paragraph("Command: demo --flag", "code")],
                subsections=[Section("json", "Some JSON",
                                     [Paragraph('{\n "a": 1\n}', "pre")])]),
    ]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The synthetic sections written by both writers: (sections, html text, PDF reader)."""
    folder = tmp_path_factory.mktemp("sections")
    sections = _sections()
    fig = _figure()
    buf = io.StringIO()
    fig.savefig(buf, format="svg")
    svg = buf.getvalue()
    svg = svg[svg.index("<svg"):]
    write_html(folder / "r.html", sections, {"demo_sine": svg}, title="Demo report",
               front=["First line", "", "Second paragraph"])
    pages = write_pdf(folder / "r.pdf", sections, {"demo_sine": fig}, title="Demo report",
                      front=["First line"], info={"Title": "demo"})
    reader = pypdf.PdfReader(str(folder / "r.pdf"))
    assert len(reader.pages) == pages
    return sections, (folder / "r.html").read_text(encoding="utf-8"), reader


def _nav(html):
    nav = html[html.index("<nav>"):html.index("</nav>")]
    return [(i, unescape(t)) for i, t in re.findall(r'<a href="#([^"]+)">([^<]+)</a>', nav)]


def _outline(reader, items=None, level=1):
    out = []
    for o in reader.outline if items is None else items:
        if isinstance(o, list):
            out += _outline(reader, o, level + 1)
        else:
            out.append((level, o.title, reader.get_destination_page_number(o)))
    return out


def test_html_contents_and_pdf_outline_are_the_section_titles(written):
    sections, html, reader = written
    assert _nav(html) == titles(sections)
    for level, sid, title in outline(sections):
        assert re.search(rf'<h{level + 1} id="{sid}">{re.escape(title.replace("&", "&amp;"))}'
                         rf'</h{level + 1}>', html), title
    entries = _outline(reader)
    assert entries[0][:2] == (1, "Contents")
    assert [(level, t) for level, t, _ in entries[1:]] == [(level, t) for level, _, t
                                                           in outline(sections)]
    # every bookmark opens the page its section starts on, and the contents page says so
    texts = [p.extract_text() for p in reader.pages]
    contents = texts[entries[0][2]]
    for _, title, page in entries[1:]:
        assert title in texts[page]
        assert re.search(re.escape(title) + r"\s*" + str(page + 1) + r"\b", contents), title


def test_a_section_with_a_table_and_a_figure_renders_in_both_writers(written):
    sections, html, reader = written
    part = html[html.index('id="demo"'):html.index('id="record"')]
    assert "<caption>A small table.</caption>" in part
    assert '<tr class="group"><td colspan="3">Group A</td></tr>' in part
    assert '<tr><td>Length</td><td>12.5</td><td class="l">mm</td></tr>' in part
    assert re.search(r"<figure><svg.*</svg>\s*<figcaption>A sine wave.</figcaption></figure>",
                     part, re.S)
    assert '<p class="good">[HOLDS] A claim that holds.</p>' in html
    assert '<p class="indent">Test: a test</p>' in html
    assert "<p><code>Command: demo --flag</code></p>" in html
    assert json.loads(unescape(re.search(r"<pre>(.*?)</pre>", html, re.S).group(1))) == {"a": 1}
    assert "<p>First line</p>" in html and "<p>Second paragraph</p>" in html

    texts = [p.extract_text() for p in reader.pages]
    page = next(k for k, t in enumerate(texts) if t.startswith("A section with a table"))
    text = texts[page]
    assert "Table 1: A small table." in text and "Figure 1: A sine wave." in text
    for cell in ("Group A", "Length", "12.5", "mm", "Some running text."):
        assert cell in text
    # the figure is drawn into its page as vector graphics: its axis labels are text there
    xobjects = reader.pages[page]["/Resources"]["/XObject"]
    assert "/RrrFigure0" in xobjects
    assert "t (s)" in text and "y (mm)" in text
    assert reader.metadata.title == "demo"
    assert all("demo" in t for t in texts)  # the footer on every page


def test_a_figure_missing_from_the_mapping_is_named(tmp_path):
    sections = [Section("s", "S", figures=[FigureRef("nowhere", "gone")])]
    with pytest.raises(ValueError, match="nowhere"):
        write_html(tmp_path / "r.html", sections, {}, title="t")
    with pytest.raises(ValueError, match="nowhere"):
        write_pdf(tmp_path / "r.pdf", sections, {}, title="t")
    assert figure_stems(_sections()) == ["demo_sine"]


@pytest.mark.parametrize("make, match", [
    (lambda: Table(["a", "b"], [["1"]]), "do not have 2 cells"),
    (lambda: Table(["a", "b"], [["1", "2"]], align=("l", "c")), "'l' or 'r'"),
    (lambda: Table(["a"], [["1"]], group_rows={3}), "outside"),
    (lambda: Paragraph("x", "bold"), "style 'bold'"),
    (lambda: Section("s", "S", tables=[["a"]]), "Table objects"),
])
def test_malformed_sections_fail_when_made(make, match):
    with pytest.raises((ValueError, TypeError), match=match):
        make()


def _imports(path):
    names = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            names.append("." * node.level + (node.module or ""))
        elif isinstance(node, ast.Import):
            names += [a.name for a in node.names]
    return names


@pytest.mark.parametrize("writer", ["pdf.py", "html.py"])
def test_the_writers_import_neither_the_pipeline_nor_the_content(writer):
    """No cycle: the writers know Section objects, not the report that makes them (any
    import, at the top or inside a function)."""
    names = _imports(REPORT / writer)
    assert not [n for n in names if re.search(r"(^|\.)(build|content)$", n)], names


def test_no_report_module_calls_matplotlib_use():
    for path in REPORT.glob("*.py"):
        assert not re.search(r"matplotlib\s*\.\s*use\s*\(|\.use\(\s*['\"]agg", path.read_text(),
                             re.I), path.name


def test_importing_the_report_keeps_the_users_matplotlib_backend():
    """With MPLBACKEND unset, a backend set before the import is the backend after it;
    matplotlib.use is never called, and making and writing report figures leaves pyplot
    without figures (the object API, no backend involved)."""
    code = """if True:
        import json, sys
        import matplotlib
        matplotlib.rcParams["backend"] = "pdf"
        calls = []
        real_use = matplotlib.use
        matplotlib.use = lambda *a, **k: calls.append([str(v) for v in a])
        import rrr_analysis.report.build
        import rrr_analysis.report.pdf, rrr_analysis.report.html, rrr_analysis.report.figures
        import rrr_analysis.report.analysis_figures, rrr_analysis.report.workspace_figures
        from rrr_analysis.report.analysis_figures import plot_coupling
        fig = plot_coupling({"coupling": {"freqs_hz": [0.1, 1.0, 10.0],
                                          "max_offdiagonal_ratio": [1e-3, 1e-2, 0.1],
                                          "gear_ratio": 1.0}})
        fig.savefig(sys.argv[1] + "/c.png")
        import matplotlib.pyplot as plt
        size_px = [round(v * fig.dpi) for v in fig.get_size_inches()]
        print(json.dumps({"calls": calls, "backend": matplotlib.rcParams["backend"],
                          "size_px": size_px,
                          "get_backend": matplotlib.get_backend(),
                          "pyplot_figures": plt.get_fignums(),
                          "module": rrr_analysis.report.build.__file__}))
    """
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-c", code, tmp], cwd=ROOT, env=env,
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        png = Path(tmp, "c.png").read_bytes()
    seen = json.loads(out.stdout.strip().splitlines()[-1])
    # a PNG (not the pdf backend's output under a .png name) of the figure's pixel size
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and png[12:16] == b"IHDR"
    assert list(struct.unpack(">II", png[16:24])) == seen["size_px"]
    assert Path(seen["module"]).is_relative_to(ROOT)  # this checkout's package
    assert seen["calls"] == []
    assert seen["backend"] == "pdf" and seen["get_backend"] == "pdf"
    assert seen["pyplot_figures"] == []
