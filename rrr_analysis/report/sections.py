"""The report as data: a list of :class:`Section` objects that every writer iterates.

A section holds text, tables and figures, and may hold subsections; nothing in it is
specific to HTML or PDF.  Each writer (:mod:`.html`, :mod:`.pdf`) renders a section's
paragraphs, then its tables, then its figures, then its subsections, and takes its
table of contents (the HTML navigation, the PDF contents page and outline) from the same
list.  Figures are named by their file stem (``case1_platform``); the writers get the
figures themselves (or their SVG text) in a mapping by that stem.

Examples
--------
>>> s = Section("demo", "A demo", paragraphs=["Some text."],
...             tables=[Table(["quantity", "value"], [["x", "1.00"]])],
...             figures=[FigureRef("demo_plot", "A plot.")])
>>> [t for _, t in titles([s])]
['A demo']
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Section", "Paragraph", "Table", "FigureRef", "STYLES", "titles", "outline",
           "figure_stems"]

#: paragraph styles: running text; a bold verdict or warning line in green / red / grey;
#: a line of code (a command, a commit); a preformatted block (JSON)
STYLES = ("body", "good", "bad", "muted", "code", "pre")


@dataclass(frozen=True)
class Paragraph:
    """A paragraph of text.

    Parameters
    ----------
    text : str
        The text; a line break starts a new line only in the ``pre`` style.
    style : str
        One of :data:`STYLES`.
    indent : int
        Nesting level, 0 or more: 1 for the details under a verdict line.
    """

    text: str
    style: str = "body"
    indent: int = 0

    def __post_init__(self):
        if self.style not in STYLES:
            raise ValueError(f"paragraph style {self.style!r}: choose from {', '.join(STYLES)}")
        if self.indent < 0:
            raise ValueError(f"paragraph indent {self.indent}: must be >= 0")


@dataclass(frozen=True)
class Table:
    """A table of cell text: a header row and rows of the same length.

    Parameters
    ----------
    headers : sequence of str
    rows : sequence of sequences of str
    caption : str
        Shown above the table (the PDF numbers it "Table n: ...").
    group_rows : set of int
        Indices of rows that are group headings: their first cell spans the table.
    align : sequence of str
        ``"l"`` or ``"r"`` per column; default: the first column left, the others right.
    widths : sequence of float
        Column widths as fractions of the text width (used where the page is fixed, the
        PDF); default: equal.
    """

    headers: tuple
    rows: tuple
    caption: str = ""
    group_rows: frozenset = frozenset()
    align: tuple = ()
    widths: tuple = ()

    def __post_init__(self):
        n = len(self.headers)
        object.__setattr__(self, "headers", tuple(str(h) for h in self.headers))
        object.__setattr__(self, "rows", tuple(tuple(str(c) for c in r) for r in self.rows))
        object.__setattr__(self, "group_rows", frozenset(self.group_rows))
        align = tuple(self.align) or ("l",) + ("r",) * (n - 1)
        widths = tuple(float(w) for w in self.widths) or (1.0 / max(n, 1),) * n
        object.__setattr__(self, "align", align)
        object.__setattr__(self, "widths", widths)
        if not n:
            raise ValueError("a table needs at least one column")
        bad = [k for k, r in enumerate(self.rows) if len(r) != n]
        if bad:
            raise ValueError(f"table {self.caption!r}: rows {bad} do not have {n} cells")
        if len(align) != n or set(align) - {"l", "r"}:
            raise ValueError(f"table {self.caption!r}: align {align}: 'l' or 'r' per column")
        if len(widths) != n:
            raise ValueError(f"table {self.caption!r}: {len(widths)} widths for {n} columns")
        if any(not 0 <= k < len(self.rows) for k in self.group_rows):
            raise ValueError(f"table {self.caption!r}: group rows {sorted(self.group_rows)} "
                             f"outside its {len(self.rows)} rows")


@dataclass(frozen=True)
class FigureRef:
    """A figure of the report by file stem (``figures/<stem>.png``, ``.svg``), with its
    caption."""

    stem: str
    caption: str = ""


def _paragraph(p):
    return p if isinstance(p, Paragraph) else Paragraph(str(p))


@dataclass(frozen=True)
class Section:
    """One section of the report: an id (the HTML anchor), a title (the contents entry
    and the PDF bookmark), and its content in reading order: paragraphs, tables, figures,
    subsections.

    Plain strings given as ``paragraphs`` become body paragraphs.
    """

    id: str
    title: str
    paragraphs: tuple = ()
    tables: tuple = ()
    figures: tuple = ()
    subsections: tuple = field(default=())

    def __post_init__(self):
        object.__setattr__(self, "paragraphs", tuple(_paragraph(p) for p in self.paragraphs))
        for name, kind in (("tables", Table), ("figures", FigureRef),
                           ("subsections", Section)):
            items = tuple(getattr(self, name))
            wrong = [type(i).__name__ for i in items if not isinstance(i, kind)]
            if wrong:
                raise TypeError(f"section {self.id!r}: {name} must be {kind.__name__} "
                                f"objects, not {', '.join(wrong)}")
            object.__setattr__(self, name, items)


def titles(sections) -> list:
    """``[(id, title)]`` of the top-level sections, in order: the contents of the report."""
    return [(s.id, s.title) for s in sections]


def outline(sections, level=1) -> list:
    """``[(level, id, title)]`` of every section and subsection, depth first (level 1 for
    the top-level sections)."""
    out = []
    for s in sections:
        out.append((level, s.id, s.title))
        out += outline(s.subsections, level + 1)
    return out


def figure_stems(sections) -> list:
    """The stems of every figure the sections show, in reading order."""
    out = []
    for s in sections:
        out += [f.stem for f in s.figures]
        out += figure_stems(s.subsections)
    return out
