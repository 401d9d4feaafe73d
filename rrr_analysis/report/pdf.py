"""The PDF report: A4 portrait pages with page numbers, an outline, captioned figures and
tables that continue onto further pages.

matplotlib draws the pages (text, tables, rules) and leaves a box for each figure; pypdf
then places each figure, as vector graphics, into its box and adds the outline
(bookmarks), which matplotlib cannot write.  Text flows onto as many pages as it needs:
nothing is dropped at a page bottom.

:func:`write_pdf` renders a list of :class:`~.sections.Section` objects and knows nothing
of what they say.  The pages are figures outside pyplot, so writing a PDF neither needs
nor changes a matplotlib backend.
"""

from __future__ import annotations

import functools
import io
import textwrap

import pypdf
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.lines import Line2D
from matplotlib.textpath import TextToPath
from pypdf.generic import (
    ArrayObject,
    DecodedStreamObject,
    DictionaryObject,
    FloatObject,
    NameObject,
)

from .sections import figure_stems

__all__ = ["write_pdf", "A4", "PDFFigure", "figure_size"]

A4 = (8.27, 11.69)  # in, portrait
MARGIN = (0.5, 0.55, 0.5, 0.75)  # left, top, right, bottom, in
TEXT_W = A4[0] - MARGIN[0] - MARGIN[2]
#: the colours of the verdict and warning styles of a paragraph
TONES = {"good": "#1a7f37", "bad": "#c62828", "muted": "#777777"}
INDENT_IN = 0.25
#: a figure wider than the text by at most this fraction is shrunk to it, not laid out
#: again (the report's figures are 7.3 in wide, the text 7.27 in)
SHRINK_TOL = 0.01


def figure_size(size_in, laid_out=True) -> tuple:
    """The size (in) at which the PDF draws a figure of ``size_in``: its own, except that a
    figure with a layout engine (``laid_out``) much wider than the text is laid out again
    narrower and a little taller, so that shrinking it to the text width shrinks its fonts
    less."""
    w, h = (float(v) for v in size_in)
    if w > TEXT_W * (1 + SHRINK_TOL) and laid_out:
        narrow = max(TEXT_W, 0.8 * w)
        w, h = narrow, h * (narrow / w) ** 0.5
    return w, h


class PDFFigure:
    """A figure already drawn as a one-page PDF of ``size_in`` (:func:`figure_size`) at
    ``path``; ``ready`` (if given) is called before the file is first read, to wait for
    the process that draws it."""

    def __init__(self, path, size_in, ready=None):
        self.path, self.size_in, self.ready = path, tuple(float(v) for v in size_in), ready

    def read(self) -> bytes:
        if self.ready is not None:
            self.ready()
        with open(self.path, "rb") as f:
            return f.read()


@functools.lru_cache(maxsize=8192)
def _width_in(word, size, mono, weight):
    family = "monospace" if mono else "sans-serif"
    prop = FontProperties(family=family, size=size, weight=weight)
    w, _, _ = TextToPath().get_text_width_height_descent(word, prop, ismath=False)
    return w / 72.0


def _wrap(text, width_in, size, mono=False, weight="normal"):
    """Greedy word wrap by the fonts' real widths; a word wider than a line is split."""
    if mono:  # fixed pitch: hard-wrap at the column, keeping every character
        cols = max(int(width_in / _width_in("M", size, True, weight)), 10)
        out = []
        for line in text.split("\n"):
            indent = len(line) - len(line.lstrip(" "))
            out += textwrap.wrap(line, cols, subsequent_indent=" " * (indent + 2),
                                 break_long_words=True, break_on_hyphens=False,
                                 drop_whitespace=False) or [""]
        return [s.rstrip() for s in out]
    space = _width_in(" ", size, False, weight)
    out = []
    for para in text.split("\n"):
        line, w = "", 0.0
        for word in para.split(" "):
            ww = _width_in(word, size, False, weight)
            while ww > width_in and len(word) > 1:  # split an over-long word
                cut = len(word) * width_in // ww
                head, word = word[: max(int(cut) - 1, 1)], word[max(int(cut) - 1, 1):]
                if line:
                    out.append(line)
                out.append(head)
                line, w = "", 0.0
                ww = _width_in(word, size, False, weight)
            if line and w + space + ww > width_in:
                out.append(line)
                line, w = word, ww
            else:
                line, w = (f"{line} {word}" if line else word), (w + space + ww if line else ww)
        out.append(line)
    return out


class _Doc:
    """Flows headings, paragraphs, tables and figure boxes onto A4 pages."""

    def __init__(self, first_page_number=1):
        self.pages = []  # matplotlib figures, one per page
        self.boxes = []  # (page index, x, y, scale, figure): figures to place with pypdf
        self.outline = []  # (level, title, page index)
        self.n_figures = self.n_tables = 0
        self.first = first_page_number
        self.y = 0.0
        self.new_page()

    # -- primitives ------------------------------------------------------------------------
    def new_page(self):
        self.pages.append(Figure(figsize=A4))  # outside pyplot: no backend involved
        self.y = A4[1] - MARGIN[1]

    @property
    def fig(self):
        return self.pages[-1]

    @property
    def room(self):
        return self.y - MARGIN[3]

    def _ensure(self, h):
        if h > self.room and not self.at_top:
            self.new_page()

    def _text(self, x, y, s, size, mono=False, **kw):
        self.fig.text(x, y, s, fontsize=size, va="top", parse_math=False,
                      family="monospace" if mono else "sans-serif",
                      transform=self.fig.dpi_scale_trans, **kw)

    def _rule(self, y, x0=MARGIN[0], x1=A4[0] - MARGIN[2], lw=0.6, color="0.3"):
        self.fig.add_artist(Line2D([x0, x1], [y, y], lw=lw, color=color,
                                   transform=self.fig.dpi_scale_trans))

    # -- blocks ----------------------------------------------------------------------------
    @property
    def at_top(self):
        return self.y >= A4[1] - MARGIN[1] - 1e-9

    def heading(self, title, level=1, new_page=None):
        """A bold heading and an outline entry; a section (level 1) starts a new page
        unless ``new_page`` says otherwise."""
        size = {1: 15, 2: 11.5, 3: 10}[level]
        lines = _wrap(title, TEXT_W, size, weight="bold")
        h = len(lines) * size * 1.3 / 72
        if new_page is None:
            new_page = level == 1
        if new_page and not self.at_top:
            self.new_page()
        elif not new_page:
            self.y -= 0.12
        self._ensure(h + 1.2)  # keep a heading with what follows
        self.outline.append((level, title, len(self.pages) - 1))
        for line in lines:
            self._text(MARGIN[0], self.y, line, size, weight="bold")
            self.y -= size * 1.3 / 72
        self.y -= 0.08

    def paragraph(self, text, size=9, mono=False, indent=0.0, color="#222222",
                  weight="normal", after=0.06, keep_together=False):
        lh = size * (1.25 if mono else 1.4) / 72
        lines = _wrap(text, TEXT_W - indent, size, mono, weight)
        if keep_together and len(lines) * lh <= A4[1] - MARGIN[1] - MARGIN[3]:
            self._ensure(len(lines) * lh)  # a block that fits on a page is not split
        for line in lines:
            self._ensure(lh)
            self._text(MARGIN[0] + indent, self.y, line, size, mono, color=color,
                       weight=weight)
            self.y -= lh
        self.y -= after

    def table(self, headers, rows, widths, align=None, caption=None, size=8,
              heading_rows=()):
        """Rows of cell text under a header row; continues, header repeated, on the next
        page.  ``widths`` are fractions of the text width; ``align`` 'l' or 'r' per column
        (headers take their column's alignment); rows whose index is in ``heading_rows``
        span the table in bold."""
        align = align or ["l"] * len(headers)
        xs, x = [], MARGIN[0]
        for w in widths:
            xs.append(x)
            x += w * TEXT_W
        pad = 0.05
        lh = size * 1.35 / 72
        self.n_tables += 1
        label = f"Table {self.n_tables}: {caption}" if caption else None

        def cells(row, weight="normal"):
            return [_wrap(str(c), widths[i] * TEXT_W - 2 * pad, size, weight=weight)
                    for i, c in enumerate(row)]

        head = cells(headers, "bold")
        head_h = max(len(c) for c in head) * lh + 0.06

        def draw_row(wrapped, weight="normal", span=False):
            if span:
                for j, line in enumerate(wrapped[0]):
                    self._text(xs[0] + pad, self.y - 0.03 - j * lh, line, size,
                               weight="bold")
            else:
                for i, lines in enumerate(wrapped):
                    for j, line in enumerate(lines):
                        if align[i] == "r":
                            self._text(xs[i] + widths[i] * TEXT_W - pad,
                                       self.y - 0.03 - j * lh, line, size, ha="right",
                                       weight=weight)
                        else:
                            self._text(xs[i] + pad, self.y - 0.03 - j * lh, line, size,
                                       weight=weight)
            self.y -= max(len(c) for c in wrapped) * lh + 0.06

        def header(cont=False):
            if label:
                self.paragraph(label + (" (continued)" if cont else ""), size=8.5,
                               weight="bold", after=0.02)
            self._rule(self.y, lw=1.0)
            draw_row(head, "bold")
            self._rule(self.y + 0.02)

        body = [(True, [_wrap(str(r[0]), TEXT_W - 2 * pad, size, weight="bold")])
                if k in heading_rows else (False, cells(r)) for k, r in enumerate(rows)]
        first_h = max(len(c) for c in body[0][1]) * lh + 0.06 if body else 0
        self._ensure((lh + 0.1 if label else 0) + head_h + first_h + 0.1)
        header()
        for k, (span, wrapped) in enumerate(body):
            h = max(len(c) for c in wrapped) * lh + 0.06
            nxt = body[k + 1][1] if span and k + 1 < len(body) else None
            need = h + (max(len(c) for c in nxt) * lh + 0.06 if nxt else 0)  # keep with next
            if need > self.room:
                self._rule(self.y + 0.02, lw=1.0)
                self.new_page()
                header(cont=True)
            draw_row(wrapped, span=span)
        self._rule(self.y + 0.02, lw=1.0)
        self.y -= 0.18

    def figure(self, fig, caption):
        """A box for ``fig`` (scaled to the text width, or to the page) and its caption."""
        self.n_figures += 1
        text = f"Figure {self.n_figures}: {caption}"
        cap = _wrap(text, TEXT_W, 8.5)
        cap_h = len(cap) * 8.5 * 1.4 / 72 + 0.1
        if isinstance(fig, PDFFigure):
            w, h = fig.size_in
        else:
            w, h = figure_size(fig.get_size_inches(), fig.get_layout_engine() is not None)
        full = A4[1] - MARGIN[1] - MARGIN[3]
        scale = min(1.0, TEXT_W / w, (full - cap_h) / h)
        self._ensure(h * scale + cap_h + 0.05)
        x = MARGIN[0] + (TEXT_W - w * scale) / 2
        self.y -= h * scale
        self.boxes.append((len(self.pages) - 1, x, self.y, scale, fig, (w, h)))
        self.y -= 0.08
        for line in cap:
            self._text(MARGIN[0], self.y, line, 8.5, color="#444444", style="italic")
            self.y -= 8.5 * 1.4 / 72
        self.y -= 0.2

    def footers(self, total, text=""):
        for i, fig in enumerate(self.pages):
            n = self.first + i
            fig.text(A4[0] / 2, 0.4, f"page {n} of {total}", ha="center", va="center",
                     fontsize=8, color="#555555", transform=fig.dpi_scale_trans)
            if text:
                fig.text(MARGIN[0], 0.4, text, va="center", fontsize=7, color="#888888",
                         transform=fig.dpi_scale_trans)

    def close(self):
        """Drop the pages (figures outside pyplot: nothing else holds them)."""
        self.pages = []


def _after(p, nxt):
    """The space after paragraph ``p`` (in): details stay close to their verdict line."""
    if nxt is not None and nxt.indent > p.indent:
        return 0.02
    if p.indent:
        return 0.0 if nxt is not None and nxt.indent == p.indent else 0.12
    return 0.06


def _paragraphs(doc, paragraphs):
    for k, p in enumerate(paragraphs):
        nxt = paragraphs[k + 1] if k + 1 < len(paragraphs) else None
        indent = INDENT_IN * p.indent
        if p.style in TONES:
            doc.paragraph(p.text, size=9.5, color=TONES[p.style], weight="bold",
                          indent=indent, after=_after(p, nxt))
        elif p.style in ("code", "pre"):
            doc.paragraph(p.text, mono=True, size=8 if p.style == "code" else 7,
                          indent=indent, after=_after(p, nxt), keep_together=True)
        else:
            doc.paragraph(p.text, indent=indent, after=_after(p, nxt))


def _section(doc, section, figures, level=1):
    doc.heading(section.title, level=level)
    _paragraphs(doc, section.paragraphs)
    for t in section.tables:
        doc.table(t.headers, t.rows, t.widths, t.align, caption=t.caption or None,
                  heading_rows=t.group_rows)
    for f in section.figures:
        doc.figure(figures[f.stem], f.caption)
    for sub in section.subsections:
        _section(doc, sub, figures, level + 1)


def write_pdf(path, sections, figures, *, title, front=(), info=None):
    """Write ``sections`` as an A4 PDF to ``path``; returns its number of pages.

    The PDF opens with a title page (``title`` and the ``front`` lines) and a contents
    page; every section starts a page, and its outline entry (bookmark) and contents line
    come from its title, subsections one level down.

    Parameters
    ----------
    path : path-like
    sections : list of Section
    figures : mapping of str to matplotlib.figure.Figure or PDFFigure
        Every figure the sections show, by file stem; drawn as vector graphics at the
        text width (a :class:`PDFFigure` is placed as it was drawn).
    title : str
        The title page's heading.
    front : sequence of str
        Lines of the title page under the heading (a blank line is a gap).
    info : dict, optional
        Document metadata (``Title``, ``Author``, ``Subject``, ``Keywords``); ``Title`` is
        also every page's footer.

    Raises
    ------
    ValueError
        When a section shows a figure that ``figures`` does not hold.
    """
    missing = [s for s in figure_stems(sections) if s not in figures]
    if missing:
        raise ValueError(f"no figure for the stems {missing}")
    info = dict(info or {"Title": title})
    doc = _Doc()
    for s in sections:
        _section(doc, s, figures)

    # the front matter: title page and contents, then the numbers of the body's pages
    front_doc = _Doc()
    front_doc.y -= 1.5
    front_doc.paragraph(title, size=20, weight="bold", after=0.3)
    for line in front:
        front_doc.paragraph(line, size=11)
    front_doc.heading("Contents", new_page=True)
    contents_at = len(front_doc.pages) - 1
    entries = [(level, t, p) for level, t, p in doc.outline if level <= 2]
    n_front = len(front_doc.pages) + _contents_pages(len(entries)) - 1
    for level, t, p in entries:
        _contents_line(front_doc, level, t, n_front + p + 1)
    n_front = len(front_doc.pages)
    total = n_front + len(doc.pages)
    footer = info.get("Title", "")
    front_doc.footers(total, footer)
    doc.first = n_front + 1
    doc.footers(total, footer)

    buf = io.BytesIO()
    with PdfPages(buf, metadata=info) as pdf:
        for fig in front_doc.pages + doc.pages:
            pdf.savefig(fig)
    front_doc.close()
    doc.close()
    writer = pypdf.PdfWriter(clone_from=pypdf.PdfReader(buf))
    for k, (page, x, y, scale, fig, size) in enumerate(doc.boxes):
        if isinstance(fig, PDFFigure):
            fbuf = io.BytesIO(fig.read())
        else:
            fbuf = io.BytesIO()
            own = tuple(fig.get_size_inches())
            fig.set_size_inches(size)
            try:
                fig.savefig(fbuf, format="pdf")
            finally:  # the PNG and SVG files keep the figure's own size
                fig.set_size_inches(own)
        _place(writer, writer.pages[n_front + page], pypdf.PdfReader(fbuf).pages[0],
               f"/RrrFigure{k}", scale, x * 72, y * 72)
    writer.add_outline_item(title="Contents", page_number=contents_at)
    parents = {}
    for level, t, p in doc.outline:
        parent = parents.get(level - 1) if level > 1 else None
        parents[level] = writer.add_outline_item(title=t, page_number=n_front + p,
                                                 parent=parent)
    writer.page_mode = "/UseOutlines"
    writer.add_metadata({f"/{k}": v for k, v in info.items()})
    with open(path, "wb") as f:
        writer.write(f)
    return total


def _place(writer, page, src, name, scale, x_pt, y_pt):
    """Draw page ``src`` of another PDF onto ``page``, scaled, lower left at (x, y) pt.

    The figure becomes a form XObject drawn by one ``Do``: unlike pypdf's
    ``merge_transformed_page`` this never parses the figure's content stream, which for
    the time series is most of the work.
    """
    form = DecodedStreamObject()
    form.set_data(src.get_contents().get_data())
    form.update({NameObject("/Type"): NameObject("/XObject"),
                 NameObject("/Subtype"): NameObject("/Form"),
                 NameObject("/BBox"): ArrayObject([FloatObject(float(v))
                                                   for v in src.mediabox]),
                 NameObject("/Resources"): src["/Resources"]})
    ref = writer._add_object(form.flate_encode().clone(writer))
    resources = page["/Resources"].get_object()
    if "/XObject" not in resources:
        resources[NameObject("/XObject")] = DictionaryObject()
    resources["/XObject"].get_object()[NameObject(name)] = ref
    draw = DecodedStreamObject()
    draw.set_data(f"q {scale:.6f} 0 0 {scale:.6f} {x_pt:.3f} {y_pt:.3f} cm {name} Do Q\n"
                  .encode("ascii"))
    contents = page.raw_get("/Contents")
    parts = list(contents.get_object()) if isinstance(contents.get_object(), ArrayObject) \
        else [contents]
    page[NameObject("/Contents")] = ArrayObject(parts + [writer._add_object(draw)])


def _contents_pages(n_entries):
    """Pages the contents list needs after its heading (the heading's page included)."""
    per_page = int((A4[1] - MARGIN[1] - MARGIN[3] - 0.5) / (10 * 1.6 / 72))
    return max(1, -(-n_entries // per_page))


def _contents_line(doc, level, title, page):
    size, indent = (10, 0.0) if level == 1 else (9, 0.3)
    lh = size * 1.6 / 72
    doc._ensure(lh)
    doc._text(MARGIN[0] + indent, doc.y, title, size, weight="bold" if level == 1 else "normal")
    doc._text(A4[0] - MARGIN[2], doc.y, str(page), size, ha="right")
    doc.y -= lh
