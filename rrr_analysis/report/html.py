"""The HTML report: one self-contained file, its figures inline as SVG.

:func:`write_html` renders a list of :class:`~.sections.Section` objects with the
``report.html.j2`` template; the navigation lists the same sections.
"""

from __future__ import annotations

import jinja2

from .sections import figure_stems

__all__ = ["write_html"]


def _groups(lines):
    """Lines to paragraphs: a blank line separates them."""
    out, cur = [], []
    for line in lines:
        if line.strip():
            cur.append(line)
        elif cur:
            out.append(cur)
            cur = []
    return out + ([cur] if cur else [])


def write_html(path, sections, svgs, *, title, front=()):
    """Write ``sections`` as an HTML page to ``path``.

    Parameters
    ----------
    path : path-like
    sections : list of Section
    svgs : mapping of str to str
        The SVG text of every figure the sections show, by file stem.
    title : str
        The page's title and top heading.
    front : sequence of str
        Lines under the title; a blank line separates paragraphs.

    Raises
    ------
    ValueError
        When a section shows a figure that ``svgs`` does not hold.
    """
    missing = [s for s in figure_stems(sections) if s not in svgs]
    if missing:
        raise ValueError(f"no SVG for the figures {missing}")
    env = jinja2.Environment(loader=jinja2.PackageLoader("rrr_analysis.report", "templates"),
                             autoescape=True, trim_blocks=True, lstrip_blocks=True)
    html = env.get_template("report.html.j2").render(
        title=title, front=_groups(front), sections=sections, svgs=svgs)
    with open(path, "w", encoding="utf-8") as f:
        f.write(html)
