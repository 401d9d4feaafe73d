"""What the report says, as data: its sections (:mod:`.sections`) from the metrics.

:func:`report_sections` turns the metrics of :func:`~.build.build_report` into the list of
sections that the HTML and the PDF writer both render; nothing here knows either format.
"""

from __future__ import annotations

from ..optimal.problems import OPTIMAL
from ..scenarios import get_case
from .sections import Paragraph, Section, Table
from .tables import (
    DASH,
    SMC_ROWS,
    SMC_SKIP,
    WORKSPACE_ROWS,
    commit_text,
    json_text,
    sig,
    table_rows,
    tracking_rows,
)

__all__ = ["report_sections", "front_lines", "metric_rows", "coupling_findings",
           "METRIC_COLUMNS", "COMPARISON_COLUMNS", "COUPLING_PAIRS", "TITLE", "TITLE_ALL",
           "report_title",
           "PDF_INFO"]

#: metrics shown in the per-case tables: (key, header, format)
METRIC_COLUMNS = (
    ("rms_platform_error_mm", "RMS platform error (mm)", "{:.3g}"),
    ("max_platform_error_after_transient_mm", "max platform error after 1 s (mm)",
     "{:.3g}"),
    ("final_platform_error_mm", "final error (mm)", "{:.3g}"),
    ("rms_orientation_error_rad", "RMS orientation error (mrad)", "mrad"),
    ("rms_tracking_error_rad", "RMS tracking error 1/2/3 (mrad)", "mrad3"),
    ("max_tracking_error_rad", "max tracking error 1/2/3 (mrad)", "mrad3"),
    ("rms_sync_error_rad", "RMS sync error (mrad)", "mrad"),
    ("time_to_band_s", "in 1 mm band from (s)", "time"),
    ("rms_voltage_V", "RMS voltage (V)", "{:.3g}"),
    ("max_voltage_V", "max voltage (V)", "{:.3g}"),
    ("energy_J", "electrical energy (J)", "{:.3g}"),
    ("lyapunov_realized", "realized dV2 <= 0 (all / after 1 s)", "lyap"),
    ("rms_ratio_to_optimal", "RMS platform error / the bound's", "{:.3g}"),
)
#: the tracking bound's column heading
OPTIMAL_HEADING = "OPTIMAL (bound)"

TITLE = "rrr_analysis: NONSYNC, SYNC1 and SYNC2 on the 3-RRR"
#: the title of a report that compares other laws too
TITLE_ALL = "rrr_analysis: the paper's controllers and the optimal-feedback laws on the 3-RRR"


def report_title(metrics) -> str:
    """:data:`TITLE` for the paper's controllers, :data:`TITLE_ALL` when others ran."""
    names = {n for case in metrics["cases"].values() for n in case if n != OPTIMAL}
    return TITLE if names <= {"NONSYNC", "SYNC1", "SYNC2"} else TITLE_ALL
SUBTITLE = ("Synchronization controllers for a 3-RRR parallel manipulator: the paper's "
            "cases re-run and compared.")
PDF_INFO = {"Title": "rrr_analysis controller comparison", "Author": "rrr_analysis",
            "Subject": "NONSYNC, SYNC1 and SYNC2 on the paper's cases",
            "Keywords": "3-RRR, sliding mode control, PID neural network, synchronization"}
#: the words and paragraph styles of the claims' verdicts
VERDICTS = {True: ("HOLDS", "good"), False: ("FAILS", "bad"), None: ("not evaluated", "muted")}


#: what the OPTIMAL column is
BOUND_TEXT = ("OPTIMAL (bound): the best tracking any controller could achieve on this case "
              "(rrr_analysis.optimal.best_tracking: the open-loop optimal voltages over the "
              "whole run at the same sample time and limits, with the disturbance known and "
              "the model exact); 'RMS platform error / the bound's' is each controller's RMS "
              "error over it.")


def _fmt(value, how):
    """A metric as table text: 3 significant digits (:func:`tables.sig`), "–" if missing."""
    if how == "time":
        return "never" if value is None else sig(value)
    if value is None:
        return DASH
    if how == "mrad":
        return sig(value * 1e3)
    if how == "mrad3":
        return " / ".join(sig(v * 1e3) for v in value)
    if how == "lyap":
        return " / ".join(DASH if v is None or v != v else f"{v:.0%}" for v in value)
    if how.startswith("{"):  # a format string of the column list: keep the digits uniform
        return sig(value)
    return how.format(value)


def metric_rows(case_metrics):
    """Per controller, the cells of the metrics table (text, in the order of METRIC_COLUMNS)."""
    rows = []
    for ctrl, m in case_metrics.items():
        ctrl = OPTIMAL_HEADING if ctrl == OPTIMAL else ctrl
        if "failed" in m:  # a tracking bound whose solve failed
            rows.append({"controller": ctrl, "cells": [f"not solved ({m.get('status')})"]
                         + [DASH] * (len(METRIC_COLUMNS) - 1)})
            continue
        if "diverged" in m:
            t = m.get("time_s")
            first = "diverged" if t is None else f"diverged at t = {sig(t)} s"
            rows.append({"controller": ctrl, "cells": [first] + [DASH] *
                         (len(METRIC_COLUMNS) - 1)})
            continue
        values = []
        for key, _, how in METRIC_COLUMNS:
            if key == "lyapunov_realized":
                ly = m.get("lyapunov")
                values.append(_fmt((ly["realized_nonpositive_fraction"],
                                    ly["realized_nonpositive_fraction_after_transient"]),
                                   "lyap") if ly else DASH)
            else:
                values.append(_fmt(m.get(key), how))
        rows.append({"controller": ctrl, "cells": values})
    return rows


def _quantities(rows, caption):
    """The rows of :func:`tables.table_rows` as a quantity / value / unit table."""
    return Table(["quantity", "value", "unit"],
                 [[r["label"], r["value"], r["unit"]] for r in rows], caption,
                 group_rows={k for k, r in enumerate(rows) if r["heading"]},
                 align=("l", "r", "l"), widths=(0.62, 0.26, 0.12))


def _claims_section(claims):
    paragraphs = []
    for c in claims:
        word, style = VERDICTS[c["verdict"]]
        paragraphs += [Paragraph(f"[{word}] {c['claim']}", style),
                       Paragraph(f"Test: {c['test']}", indent=1),
                       Paragraph(f"Evidence: {c['evidence']}", indent=1)]
    return Section("claims", "The paper's claims against this run", paragraphs)


#: the metrics of the wide comparison table (controllers as rows), by key in METRIC_COLUMNS
COMPARISON_COLUMNS = ("rms_platform_error_mm", "rms_sync_error_rad", "max_voltage_V",
                      "energy_J", "rms_ratio_to_optimal", "time_to_band_s")
#: beyond this many columns (controllers and the bound) a case's table turns: one row each
WIDE = 5


def _case_section(key, case_metrics, figures):
    case = get_case(key)
    diverged = [Paragraph(f"{name}: {m['diverged']}", "bad")
                for name, m in case_metrics.items() if "diverged" in m]
    if OPTIMAL in case_metrics:
        diverged.insert(0, BOUND_TEXT if "failed" not in case_metrics[OPTIMAL] else
                        Paragraph(f"The tracking bound: {case_metrics[OPTIMAL]['failed']}",
                                  "bad"))
    rows = metric_rows(case_metrics)
    if len(rows) <= WIDE:
        share = 0.6 / max(len(rows), 1)
        table = Table(["metric"] + [r["controller"] for r in rows],
                      [[h] + [r["cells"][i] for r in rows]
                       for i, (_, h, _) in enumerate(METRIC_COLUMNS)],
                      f"Case {key}, the controllers' metrics.",
                      widths=[0.4] + [share] * len(rows))
    else:  # many controllers: one row each, the metrics that compare them
        cols = [i for i, (k, _, _) in enumerate(METRIC_COLUMNS) if k in COMPARISON_COLUMNS
                and any(i < len(r["cells"]) and r["cells"][i] != DASH for r in rows)]
        table = Table(["controller"] + [METRIC_COLUMNS[i][1] for i in cols],
                      [[r["controller"]] + [r["cells"][i] if i < len(r["cells"]) else DASH
                                            for i in cols] for r in rows],
                      f"Case {key}, the controllers' metrics (every metric of each run is in "
                      "metrics.json and metrics.csv).",
                      widths=[0.22] + [0.78 / len(cols)] * len(cols))
    return Section(f"case-{key}", f"Case {key}: {case.title}",
                   [case.description, *diverged], [table], figures)


#: NONSYNC-TUNED within this factor of the bound in every case: "the gains, not the coupling"
TUNED_CLOSE = 1.1
#: (coupled law, its uncoupled twin): the pairs that isolate the synchronization coupling
COUPLING_PAIRS = (("SYNC-LQR", "LQR"), ("SYNC-MPC", "MPC"), ("SYNC2", "NONSYNC"))


def _case_conditions(key, settings=None) -> str:
    s = settings or get_case(key).settings
    words = [f"{s['plant']} plant",
             "disturbed" if s.get("disturbance") else "no disturbance"]
    if s.get("mismatch"):
        words.append("model mismatch")
    return ", ".join(words)


def coupling_findings(metrics) -> list:
    """Per case and coupled/uncoupled pair of :data:`COUPLING_PAIRS` present: the change of
    the RMS platform error and of the RMS synchronization error that the coupling makes,
    as dicts (case, conditions, coupled, uncoupled, platform_ratio, sync_ratio)."""
    out = []
    for key, case in metrics["cases"].items():
        for coupled, plain in COUPLING_PAIRS:
            a, b = case.get(coupled), case.get(plain)
            if not a or not b or any(k in m for m in (a, b) for k in ("diverged", "failed")):
                continue
            settings = metrics.get("meta", {}).get("settings", {}).get(key)
            out.append({"case": key, "conditions": _case_conditions(key, settings),
                        "coupled": coupled,
                        "uncoupled": plain,
                        "platform_ratio": a["rms_platform_error_mm"] / b["rms_platform_error_mm"],
                        "sync_ratio": a["rms_sync_error_rad"] / b["rms_sync_error_rad"]})
    return out


def _coupling_section(metrics):
    """Whether coupling the actuators' errors helps, read off this run's numbers."""
    found = coupling_findings(metrics)
    if not any(f["coupled"] != "SYNC2" for f in found):
        return None
    rows = [[f"{f['case']} ({f['conditions']})", f"{f['coupled']} / {f['uncoupled']}",
             f"{f['platform_ratio']:.3f}", f"{f['sync_ratio']:.3f}"] for f in found]
    table = Table(["case", "coupled / uncoupled", "RMS platform error ratio",
                   "RMS sync error ratio"], rows,
                  "The coupled law over its uncoupled twin (below 1: the coupling helps).",
                  widths=(0.36, 0.24, 0.2, 0.2))
    principled = [f for f in found if f["coupled"] != "SYNC2"]

    def span(key):
        lo, hi = (100 * g([f[key] for f in principled]) for g in (min, max))
        return f"{lo:.3g} %" if f"{lo:.3g}" == f"{hi:.3g}" else f"{lo:.3g} to {hi:.3g} %"

    def where(pred):
        hits = [f for f in principled if pred(f)]
        return ", ".join(sorted({f"case {f['case']} ({f['conditions']})" for f in hits})) \
            or "no case"

    pairs = sorted({(f["coupled"], f["uncoupled"]) for f in principled})
    named = " and ".join(a for a, _ in pairs)
    twins = " and ".join(b for _, b in pairs)
    text = [f"The optimal-feedback laws isolate the paper's question: {named} "
            f"{'is' if len(pairs) == 1 else 'are'} {twins} with a cost on the pairwise "
            "synchronization errors added, everything else equal.  With the coupling, the RMS "
            "synchronization error is "
            f"{span('sync_ratio')} of the uncoupled law's, and the RMS platform error "
            f"{span('platform_ratio')}.  The platform error falls by more than 1 % in "
            f"{where(lambda f: f['platform_ratio'] < 0.99)}; it rises by more than 1 % in "
            f"{where(lambda f: f['platform_ratio'] > 1.01)}.  SYNC2 against NONSYNC is the "
            "paper's own coupling (eq. (34) as printed), shown for comparison."]
    tuned = [(key, case["NONSYNC-TUNED"].get("rms_ratio_to_optimal"))
             for key, case in metrics["cases"].items()
             if "rms_ratio_to_optimal" in case.get("NONSYNC-TUNED", {})]
    if tuned:
        close = all(r is not None and r < TUNED_CLOSE for _, r in tuned)
        text.append("Without any coupling, the paper's own SMC with tuned gains "
                    "(NONSYNC-TUNED) has "
                    + ", ".join(f"{r:.3f}x (case {k})" for k, r in tuned)
                    + " the tracking bound's RMS platform error"
                    + (": what separates the paper's laws from the bound is their gains, not "
                       "a missing coupling." if close else "."))
    return Section("coupling", "Does synchronization coupling help?", text, [table])


def _smc_section(smc, figures):
    tables = [_quantities(table_rows(smc, SMC_ROWS, skip=SMC_SKIP),
                          "One motor's SMC loop: poles, margins, reference step, model "
                          "mismatch.")]
    headers, rows = tracking_rows(smc)
    if rows:
        tables.append(Table(headers, rows, "Tracking of the paper's circle (case 1, NONSYNC) "
                            "against the sample time.", align=["r"] * len(headers)))
    return Section("smc", "SMC loop analysis", (), tables, figures)


def _reproducibility_section(meta):
    versions = Table(["package", "version"],
                     [[k, v or "not installed"] for k, v in meta["versions"].items()],
                     "Package versions.", align=("l", "l"), widths=(0.3, 0.3))
    subsections = [Section("parameters", "Robot parameters",
                           [Paragraph(json_text(meta["parameters"]), "pre")])]
    subsections += [Section(f"settings-{key}", f"Case {key} settings",
                            [Paragraph(json_text(s), "pre")])
                    for key, s in meta["settings"].items()]
    if meta.get("tuned_laws"):
        subsections.append(Section(
            "tuned-laws", "Tuned laws",
            ["Each -TUNED law is its paper law with these settings over the case's (found by "
             "rrr.tune over the scenarios named, recorded in "
             "rrr_analysis/controllers/tuned.py by scripts/tune_laws.py):",
             Paragraph(json_text(meta["tuned_laws"]), "pre")]))
    return Section("reproducibility", "Reproducibility",
                   [Paragraph(f"Command: {meta['command']}", "code"),
                    Paragraph(f"Git commit: {commit_text(meta)}", "code"),
                    Paragraph(f"Generated: {meta['generated']}", "code")],
                   [versions], subsections=subsections)


def report_sections(metrics, figures=None) -> list:
    """The report as :class:`~.sections.Section` objects: the claims, one section per case,
    the workspace check, the SMC loop analysis and the reproducibility record.

    Parameters
    ----------
    metrics : dict
        The metrics of :func:`build_report` (``cases``, ``claims``, ``workspace_check``,
        ``smc_analysis``, ``meta``).
    figures : dict of str to list of FigureRef, optional
        The figures of each section, by section id (``case-1``, ``workspace``, ``smc``).
    """
    figures = figures or {}
    return ([_claims_section(metrics["claims"])]
            + [_case_section(key, m, figures.get(f"case-{key}", ()))
               for key, m in metrics["cases"].items()]
            + [sec for sec in [_coupling_section(metrics)] if sec is not None]
            + [Section("workspace", "Workspace and singularity check",
                       ["The paper's circle checked against the workspace and the "
                        "singularity loci of the mechanism at its working mode."],
                       [_quantities(table_rows(metrics["workspace_check"], WORKSPACE_ROWS),
                                    "The reference trajectory against the workspace.")],
                       figures.get("workspace", ())),
               _smc_section(metrics["smc_analysis"], figures.get("smc", ())),
               _reproducibility_section(metrics["meta"])])


def front_lines(metrics) -> list:
    """The lines under the report's title: what it is, its cases and claims, where from."""
    meta = metrics["meta"]
    n = {v: sum(c["verdict"] is v for c in metrics["claims"]) for v in VERDICTS}
    return [SUBTITLE, "",
            f"Cases: {', '.join(metrics['cases'])}",
            f"Claims: {n[True]} {'holds' if n[True] == 1 else 'hold'}, {n[False]} "
            f"{'fails' if n[False] == 1 else 'fail'}, {n[None]} not evaluated", "",
            f"Generated {meta['generated']}", f"Command: {meta['command']}",
            f"Git commit: {commit_text(meta)}"]
