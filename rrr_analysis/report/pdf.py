"""The PDF report: title page, table of contents, then the sections (matplotlib PdfPages)."""

from __future__ import annotations

import json
import textwrap

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.backends.backend_pdf import PdfPages  # noqa: E402

__all__ = ["write_pdf"]

A4 = (8.27, 11.69)


def _text_page(title, lines, size=9, mono=False):
    fig = plt.figure(figsize=A4)
    fig.text(0.08, 0.95, title, fontsize=15, weight="bold", va="top")
    y = 0.91
    for line in lines:
        for part in (textwrap.wrap(line, 95 if not mono else 100) or [""]):
            if y < 0.05:
                break
            fig.text(0.08, y, part, fontsize=size, va="top",
                     family="monospace" if mono else "sans-serif")
            y -= 0.018 * size / 9
    return fig


def _table_page(title, description, headers, rows):
    """A metrics table, transposed (one column per controller) to fit the page."""
    fig = plt.figure(figsize=A4)
    fig.text(0.08, 0.95, title, fontsize=15, weight="bold", va="top")
    fig.text(0.08, 0.91, "\n".join(textwrap.wrap(description, 95)), fontsize=9, va="top")
    ax = fig.add_axes([0.08, 0.35, 0.84, 0.5])
    ax.axis("off")
    cells = [[h] + [r["cells"][i] for r in rows] for i, h in enumerate(headers)]
    share = 0.62 / max(len(rows), 1)
    table = ax.table(cellText=cells, colLabels=["metric"] + [r["controller"] for r in rows],
                     colWidths=[0.38] + [share] * len(rows), loc="upper center",
                     cellLoc="left")
    table.auto_set_font_size(False)
    table.set_fontsize(8)
    table.scale(1, 1.5)
    return fig


def write_pdf(path, metrics, sections, smc_figs, columns, fmt):
    """Write the multi-page PDF; the table of contents gives each section's first page."""
    from .build import metric_rows

    meta = metrics["meta"]
    pages = []  # (section title or None, figure)
    claims = metrics["claims"]
    lines = []
    for c in claims:
        verdict = {True: "HOLDS", False: "FAILS", None: "not evaluated"}[c["verdict"]]
        lines += [f"[{verdict}] {c['claim']}", f"    test: {c['test']}",
                  f"    evidence: {c['evidence']}", ""]
    pages.append(("The paper's claims against this run",
                  _text_page("The paper's claims against this run", lines)))
    for s in sections:
        case = s["case"]
        title = f"Case {s['key']}: {case.title}"
        desc = case.description + ("  " + "  ".join(s["diverged"]) if s["diverged"] else "")
        pages.append((title, _table_page(title, desc, [h for _, h, _ in columns],
                                         metric_rows(metrics["cases"][s["key"]]))))
        pages += [(None, f) for _, _, f in s["figs"]]
    ws = metrics["workspace_check"]
    pages.append(("Workspace and singularity check",
                  _text_page("Workspace and singularity check of the trajectory",
                             [f"{k}: {v}" for k, v in ws.items()])))
    smc = metrics["smc_analysis"]
    pages.append(("SMC loop analysis", _text_page(
        "SMC loop analysis", [f"{k}: {json.dumps(v)}" for k, v in smc.items()], size=8)))
    pages += [(None, f) for _, _, f in smc_figs]
    repro = [f"command: {meta['command']}", f"git commit: {meta['git_commit'] or 'none'}",
             f"generated: {meta['generated']}", "", "package versions:"]
    repro += [f"  {k} {v}" for k, v in meta["versions"].items()]
    repro += ["", "robot parameters:", json.dumps(meta["parameters"])]
    for key, s in meta["settings"].items():
        repro += ["", f"case {key} settings:", json.dumps(s, default=str)]
    pages.append(("Reproducibility", _text_page("Reproducibility", repro, size=7, mono=True)))

    # title page and contents come first: section pages start at 3
    contents, page = [], 3
    for title, _ in pages:
        if title:
            contents.append(f"{title} {'.' * max(3, 70 - len(title))} {page}")
        page += 1
    n_claims = {v: sum(c["verdict"] is v for c in claims) for v in (True, False, None)}
    title_page = _text_page("rrr_analysis: NONSYNC, SYNC1 and SYNC2 on the 3-RRR", [
        "Synchronization controllers for a 3-RRR parallel manipulator: the paper's cases "
        "re-run and compared.", "",
        f"Cases: {', '.join(s['key'] for s in sections)}",
        f"Claims: {n_claims[True]} hold, {n_claims[False]} fail, {n_claims[None]} not "
        "evaluated", "", f"Generated {meta['generated']}", f"Command: {meta['command']}",
        f"Git commit: {meta['git_commit'] or 'none'}"], size=10)
    info = {"Title": "rrr_analysis controller comparison", "Author": "rrr_analysis",
            "Subject": "NONSYNC, SYNC1 and SYNC2 on the paper's cases",
            "Keywords": "3-RRR, sliding mode control, PID neural network, synchronization"}
    with PdfPages(path, metadata=info) as pdf:
        for fig in [title_page, _text_page("Contents", contents, size=10)] + \
                   [f for _, f in pages]:
            pdf.savefig(fig)
    for fig in (title_page,):
        plt.close(fig)
    for title, fig in pages:
        if title:
            plt.close(fig)
    return len(pages) + 2
