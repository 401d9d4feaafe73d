"""The page of a study: one self-contained HTML file in the report's style.

:func:`write_html` lays out the declaration of the study, the run counts and metric
quantiles per law, the stability boundary of a grid against the loop analysis, the Sobol
indices, and the figures of :mod:`.figures`, embedded (SVG inline, a PNG without an SVG
as a data URI): the file needs nothing beside it, and links to nothing.
"""

from __future__ import annotations

import base64
import re
from pathlib import Path

import jinja2

from ..report.sections import Paragraph, Table
from .summary import QUANTILES

__all__ = ["write_html", "inline_svg", "report_css"]

_STAT_KEYS = ("count", "mean", "std", "min", *(name for name, _ in QUANTILES), "max")

_CAPTIONS = {
    "distributions": "Distribution of the key metrics over the ok runs of each law (box: "
                     "quartiles and median; whiskers: 1.5 interquartile ranges; dots: runs "
                     "beyond), and the share of runs that ended ok.",
    "stability": "Run status at every grid point of {law}; black bars: the boundary of the "
                 "ok runs along the last axis (midpoint and bracket){analytic}.",
    "sobol": "First-order (S1) and total (ST) Sobol indices of {law} per varied key, with "
             "their 95 % confidence intervals.",
}


def _fmt(v, digits=4):
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def _b(v):
    """A boundary value: six significant digits, enough to tell grid brackets apart."""
    return _fmt(v, 6)


def report_css() -> str:
    """The stylesheet of the report's HTML template (its ``<style>`` element), so that a
    study page looks like the report without a copy of the rules to keep in step."""
    env = jinja2.Environment(loader=jinja2.PackageLoader("rrr_analysis.report", "templates"))
    source, _, _ = env.loader.get_source(env, "report.html.j2")
    found = re.search(r"<style>(.*?)</style>", source, flags=re.S)
    return found.group(1).strip() if found else ""


def inline_svg(text: str) -> str:
    """SVG text to embed in HTML: no XML prolog or DOCTYPE, no metadata or comments, and no
    namespace declarations (HTML puts an inline ``<svg>`` in the SVG namespace itself), so
    the page holds no address of any kind."""
    text = text[text.index("<svg"):]
    text = re.sub(r"<metadata>.*?</metadata>", "", text, flags=re.S)
    text = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    return re.sub(r'\s+xmlns(:\w+)?="[^"]*"', "", text)


def _declaration(study, summary):
    rows = [("case", study.case), ("design", study.design), ("n", study.n),
            ("draws", summary["n_draws"]), ("runs", summary["n_runs"]), ("seed", study.seed),
            ("laws", ", ".join(study.laws)),
            ("metrics", ", ".join(study.metrics) if study.metrics else "all")]
    overrides = getattr(study, "overrides", None) or {}
    if overrides:
        rows.append(("overrides", ", ".join(f"{k} = {v}" for k, v in overrides.items())))
    return [(k, _fmt(v)) for k, v in rows]


def _vary_table(study):
    rows = []
    for v in study.vary:
        grid = getattr(v, "grid", None)
        if grid is not None:
            g = list(grid)
            what = "grid"
            params = (f"{len(g)} values from {_fmt(float(min(g)))} to {_fmt(float(max(g)))}"
                      if len(g) > 4 else ", ".join(_fmt(float(x)) for x in g))
        else:
            what = v.distribution
            params = ", ".join(f"{k} = {_fmt(float(x))}" for k, x in dict(v.params).items())
        rows.append([v.key, what, params])
    return Table(["key", "distribution", "parameters"], rows, caption="Varied settings",
                 align=("l", "l", "l"))


def _law_tables(study, summary):
    counts = Table(
        ["law", "runs", "ok", "diverged", "error", "success rate"],
        [[law, s["runs"], s["ok"], s["diverged"], s["error"],
          "–" if s["success_rate"] is None else f"{100 * s['success_rate']:.1f} %"]
         for law, s in summary["laws"].items()],
        caption="Runs per law")
    out = [counts]
    for law, s in summary["laws"].items():
        rows = [[c, *(_fmt(st[k]) for k in _STAT_KEYS)] for c, st in s["metrics"].items()]
        out.append(Table(["metric", *_STAT_KEYS], rows,
                         caption=f"{law}: metrics over its {s['ok']} ok runs (count: runs "
                                 "where the metric has a value)"))
    return out


#: a number in a message (a time, an angle): messages that differ only there are one reason
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _failures(runs):
    """The failed runs grouped by their reason: the message with its numbers left out, one
    message of the group as its example."""
    bad = runs[runs["status"].astype(str) != "ok"]
    if not len(bad):
        return None
    errors = bad["error"].fillna("").astype(str)
    groups = (bad.assign(error=errors, reason=errors.map(lambda e: _NUMBER.sub("#", e)))
              .groupby(["law", "status", "reason"], sort=False)
              .agg(runs=("error", "size"), example=("error", "first")).reset_index()
              .sort_values("runs", ascending=False, kind="stable").head(20))
    return Table(["law", "status", "reason (an example)", "runs"],
                 [[r.law, r.status, r.example or "–", int(r.runs)]
                  for r in groups.itertuples()],
                 caption="Failed runs by reason: messages that differ only in their numbers "
                         "are one reason (the 20 most frequent)",
                 align=("l", "l", "l", "r"))


def _near(values, x):
    return min(values, key=lambda b: abs(b - x)) if values else None


def _analytic_at(analytic, fixed):
    for g in analytic["at_grid"]:
        if g["fixed"] == fixed:
            return g["boundaries"]
    return []


def _stability_tables(summary):
    stab = summary.get("stability")
    if not stab:
        return [], []
    analytic = summary.get("analytic_boundary")
    tables, notes = [], []
    for law, entry in stab.items():
        axes = entry["axes"]
        others, last = axes[:-1], axes[-1]
        with_analytic = analytic is not None and law == "NONSYNC"
        headers = [*others, f"{last}: boundary", "bracket", "stable side"]
        if with_analytic:
            headers += ["loop analysis", "in bracket"]
        rows = []
        for b in entry["boundary"]:
            row = [*(_b(b["fixed"][k]) for k in others), _b(b["value"]),
                   f"[{_b(b['bracket'][0])}, {_b(b['bracket'][1])}]", b["stable_side"]]
            if with_analytic:
                a = _near(_analytic_at(analytic, b["fixed"]), b["value"])
                row += [_b(a), "–" if a is None else
                        _fmt(b["bracket"][0] <= a <= b["bracket"][1])]
            rows.append(row)
        if not rows:
            notes.append(Paragraph(f"{law}: no change of status along {last} on the grid.",
                                   "muted"))
            continue
        tables.append(Table(headers, rows, caption=f"{law}: where the runs stop being ok "
                                                   f"along {last}",
                            align=("r",) * len(headers)))
    if analytic is not None:
        others = analytic["axes"][:-1]
        rows = [[*(_b(g["fixed"][k]) for k in others),
                 ", ".join(_b(x) for x in g["boundaries"]) or "none in the range",
                 _b(g["stable_limits"][0]), _b(g["stable_limits"][1])]
                for g in analytic["at_grid"]]
        base = ", ".join(f"{k} x {_fmt(v)}" for k, v in analytic["base_mismatch"].items())
        tables.append(Table(
            [*others, f"{analytic['axes'][-1]}: boundaries", "lower limit", "upper limit"],
            rows, caption=f"Sampled SMC loop (NONSYNC), dt = {_fmt(analytic['dt_s'])} s, "
                          f"{analytic['axes'][-1]} over [{_b(analytic['range'][0])}, "
                          f"{_b(analytic['range'][1])}]"
                          + (f"; other motor factors of the base scenario: {base}"
                             if base else ""),
            align=("r",) * (len(others) + 3)))
        if analytic["plant"] != "decoupled":
            notes.append(Paragraph(
                f"The base scenario's plant is {analytic['plant']}: the loop analysis models "
                "each motor alone (no reflected inertia of the mechanism), so its boundary "
                "is an approximation of that plant's.", "muted"))
    return tables, notes


def _sobol_tables(study, summary):
    sob = summary.get("sobol")
    if not sob:
        return [], []
    tables, notes = [], []
    for law, per in sob.items():
        rows, missing = [], []
        for metric, entry in per.items():
            if "unavailable" in entry:
                missing.append(f"{metric}: {entry['unavailable']}")
                continue
            for k, key in enumerate(study.keys):
                e = entry[key]
                rows.append([metric if k == 0 else "", key,
                             f"{_fmt(e['S1'], 3)} ± {_fmt(e['S1_conf'], 2)}",
                             f"{_fmt(e['ST'], 3)} ± {_fmt(e['ST_conf'], 2)}"])
        if rows:
            tables.append(Table(["metric", "key", "S1 ± 95 % CI", "ST ± 95 % CI"], rows,
                                caption=f"{law}: Sobol indices", align=("l", "l", "r", "r")))
        notes += [Paragraph(f"{law}, no indices for {m}", "muted") for m in missing]
    return tables, notes


def _figures(figures, folder, summary):
    """Figure entries for the template from the file names: an SVG per stem where there is
    one (inline), else the PNG as base64."""
    paths = [Path(f) if Path(f).is_absolute() else folder / f for f in figures]
    stems = list(dict.fromkeys(p.stem for p in paths if p.suffix in (".svg", ".png")))
    by = {(p.stem, p.suffix): p for p in paths}
    out = []
    for stem in stems:
        svg, png = by.get((stem, ".svg")), by.get((stem, ".png"))
        kind, _, law = stem.partition("_")
        analytic = (", blue: the boundary of the sampled SMC loop"
                    if kind == "stability" and law == "NONSYNC"
                    and summary.get("analytic_boundary") else "")
        caption = _CAPTIONS.get(kind, stem).format(law=law, analytic=analytic)
        out.append({"stem": stem, "caption": caption,
                    "svg": inline_svg(svg.read_text(encoding="utf-8")) if svg else None,
                    "png": None if svg else base64.b64encode(png.read_bytes()).decode()})
    return out


def write_html(study, runs, summary, figures, path):
    """Write the page of a study to ``path``: self-contained, every figure embedded.

    Parameters
    ----------
    study : Study
    runs : pandas.DataFrame
        The runs table (its failures are listed by message).
    summary : dict
        :func:`~rrr_analysis.study.summary.summarize` of the runs.
    figures : sequence of str or Path
        The figure files (:func:`~rrr_analysis.study.figures.write_figures`' names); a
        relative one is looked up beside ``path``.  Of a stem with an SVG and a PNG the SVG
        is shown.
    path : path-like
        The HTML file written (UTF-8).
    """
    path = Path(path)
    title = study.name or f"Study of case {study.case}"
    sections = [{"id": "declaration", "title": "The study",
                 "declaration": _declaration(study, summary),
                 "paragraphs": [Paragraph(study.description)] if study.description else [],
                 "tables": [_vary_table(study)], "figures": []}]
    failures = _failures(runs)
    sections.append({"id": "laws", "title": "Success and metrics per law",
                     "paragraphs": [], "tables": _law_tables(study, summary)
                     + ([failures] if failures is not None else []), "figures": []})
    tables, notes = _stability_tables(summary)
    if tables or notes:
        sections.append({"id": "stability", "title": "Stability boundary",
                         "paragraphs": [Paragraph(
                             "A run counts as stable when its status is ok; each change of "
                             "status between adjacent grid values of the last axis is a "
                             "boundary point at their midpoint."), *notes],
                         "tables": tables, "figures": []})
    tables, notes = _sobol_tables(study, summary)
    if tables or notes:
        sections.append({"id": "sobol", "title": "Sobol indices", "paragraphs": notes,
                         "tables": tables, "figures": []})
    figs = _figures(figures, path.parent, summary)
    if figs:
        sections.append({"id": "figures", "title": "Figures", "paragraphs": [],
                         "tables": [], "figures": figs})
    env = jinja2.Environment(loader=jinja2.PackageLoader("rrr_analysis.study", "templates"),
                             autoescape=True, trim_blocks=True, lstrip_blocks=True)
    html = env.get_template("study.html.j2").render(
        title=title, front=[], sections=sections, css=report_css())
    path.write_text(html, encoding="utf-8")
