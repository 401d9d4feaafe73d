"""Figures of a study: metric distributions, stability maps of grids, Sobol indices.

Each ``fig_*`` function draws from the runs table and the summary of
:func:`~rrr_analysis.study.summary.summarize` and returns a matplotlib figure outside
pyplot (the report's :func:`~rrr_analysis.report._figure.new_figure`), or None when the
study has nothing of that kind to show; :func:`write_figures` saves them all as PNG and SVG.
"""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np

from ..report._figure import new_figure
from ..report.figures import COLORS, WIDTH_IN
from .summary import STATUSES, grid_codes

__all__ = ["KEY_METRICS", "STATUS_COLORS", "fig_distributions", "fig_stability", "fig_sobol",
           "study_figures", "write_figures"]

#: the metrics whose distributions the study figure shows (those the table has)
KEY_METRICS = ("rms_platform_error_mm", "max_platform_error_after_transient_mm",
               "max_voltage_V", "energy_J")

#: colours of the run statuses (the report's green and red for good and bad), and of a grid
#: point without a run
STATUS_COLORS = {"ok": "#1a7f37", "diverged": "#c62828", "error": "#8c8c8c",
                 "no run": "#ffffff"}

_LABELS = {"rms_platform_error_mm": "RMS platform error (mm)",
           "max_platform_error_after_transient_mm": "max platform error\nafter transient (mm)",
           "max_voltage_V": "max voltage (V)", "energy_J": "energy (J)"}


def _color(law, k):
    return COLORS.get(law, f"C{k % 10}")


def _ok_values(runs, law, column):
    rows = runs[(runs["law"] == law) & (runs["status"].astype(str) == "ok")]
    v = rows[column].to_numpy(dtype=float, na_value=np.nan)
    return v[np.isfinite(v)]


def fig_distributions(study, runs, summary):
    """Box plots per law of the :data:`KEY_METRICS` over the ok runs, and the success rate
    (ok runs / runs) per law.  None when the table has neither runs nor key metrics."""
    laws = list(study.laws)
    metrics = [m for m in KEY_METRICS if m in runs.columns]
    if not laws:
        return None
    panels = len(metrics) + 1
    ncol = min(panels, 3)
    nrow = int(np.ceil(panels / ncol))
    fig = new_figure((WIDTH_IN, 2.6 * nrow + 0.4))
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    pos = np.arange(len(laws))
    for ax, m in zip(axes, metrics, strict=False):
        data = [_ok_values(runs, law, m) for law in laws]
        have = [k for k, d in enumerate(data) if d.size]
        if have:
            box = ax.boxplot([data[k] for k in have], positions=pos[have], widths=0.6,
                             patch_artist=True, showfliers=True,
                             flierprops={"markersize": 3})
            for patch, k in zip(box["boxes"], have, strict=True):
                patch.set_facecolor(_color(laws[k], k))
                patch.set_alpha(0.55)
        for k in sorted(set(range(len(laws))) - set(have)):
            none = "no value" if summary["laws"][laws[k]]["ok"] else "no ok run"
            ax.text(pos[k], 0.5, none, transform=ax.get_xaxis_transform(), ha="center",
                    fontsize=7, color="0.4")
        ax.set_xticks(pos, laws, rotation=30 if len(laws) > 3 else 0, fontsize=8)
        ax.set_xlim(-0.6, len(laws) - 0.4)
        ax.set_ylabel(_LABELS.get(m, m), fontsize=8)
        ax.tick_params(axis="y", labelsize=8)
    ax = axes[len(metrics)]
    rates = [summary["laws"][law]["success_rate"] for law in laws]
    ax.bar(pos, [np.nan if r is None else 100 * r for r in rates],
           color=[_color(law, k) for k, law in enumerate(laws)])
    for k, law in enumerate(laws):
        s = summary["laws"][law]
        ax.text(pos[k], 2, f"{s['ok']}/{s['runs']}", ha="center", fontsize=7, color="white"
                if (rates[k] or 0) > 0.15 else "black")
    ax.set_xticks(pos, laws, rotation=30 if len(laws) > 3 else 0, fontsize=8)
    ax.set_ylim(0, 105)
    ax.set_ylabel("success rate (%)", fontsize=8)
    ax.tick_params(axis="y", labelsize=8)
    for ax in axes[panels:]:
        ax.set_visible(False)
    fig.suptitle(f"{study.name or 'study'}: metrics over the ok runs", fontsize=10)
    return fig


def _edges(values):
    """Cell edges around sorted grid values: halfway between neighbours, half a spacing
    beyond the ends (a single value gets a cell of +-5 %, or +-0.5 at zero)."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        h = 0.05 * abs(v[0]) or 0.5
        return np.array([v[0] - h, v[0] + h])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _status_cmap():
    from matplotlib.colors import BoundaryNorm, ListedColormap

    names = [*STATUSES, "no run"]
    cmap = ListedColormap([STATUS_COLORS[n] for n in names])
    return names, cmap, BoundaryNorm(np.arange(len(names) + 1) - 0.5, len(names))


def _legend(fig, codes, extra=(), ncol=5):
    from matplotlib.patches import Patch

    names = [*STATUSES, "no run"]
    present = sorted(set(np.unique(codes).tolist()))
    handles = [Patch(facecolor=STATUS_COLORS[names[c]], edgecolor="0.5", label=names[c])
               for c in present]
    handles += list(extra)
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), ncol),
               fontsize=7, frameon=False)


def _branches(boundaries):
    """Per-value lists of boundaries to lines: the k-th boundary of every value (NaN where
    a value has fewer)."""
    k = max((len(b) for b in boundaries), default=0)
    return [np.array([b[j] if j < len(b) else np.nan for b in boundaries]) for j in range(k)]


#: most panels of a stability map of a grid of more than two axes
_MAX_PANELS = 12


def fig_stability(study, runs, summary, law):
    """The status of every grid point of ``law``, the boundary of the stable runs along the
    last axis (midpoints, the bracket as error bars) and, for NONSYNC, the analytic
    boundary of the sampled SMC loop on top.

    A 1-D grid is a strip over its axis; a 2-D grid a map, the first axis across and the
    last up; a grid of more axes one map of its last two axes per combination of the others
    (at most :data:`_MAX_PANELS`).  None for a study that is not a grid.
    """
    from matplotlib.lines import Line2D

    if study.design != "grid":
        return None
    codes = grid_codes(study, runs, law)
    names, cmap, norm = _status_cmap()
    boundary = summary.get("stability", {}).get(law, {}).get("boundary", [])
    analytic = summary.get("analytic_boundary") if law == "NONSYNC" else None
    vary = study.vary
    extra = [Line2D([], [], color="k", marker="_", ls="none", ms=10,
                    label="boundary of the runs (bracket)")] if boundary else []
    if analytic is not None:
        extra.append(Line2D([], [], color="tab:blue", lw=1.8,
                            label=f"sampled SMC loop, dt = {analytic['dt_s']:g} s"))
    last = vary[-1]
    order_last = np.argsort(np.asarray(last.grid, dtype=float))
    if len(vary) == 1:
        fig = new_figure((WIDTH_IN, 2.0))
        ax = fig.subplots()
        ax.pcolormesh(_edges(np.asarray(last.grid)[order_last]), [0, 1],
                      codes[order_last][None, :], cmap=cmap, norm=norm, edgecolors="0.85",
                      linewidth=0.3)
        for b in boundary:
            ax.axvline(b["value"], color="k", ls="--", lw=1)
            ax.errorbar(b["value"], 0.5, xerr=[[b["value"] - b["bracket"][0]],
                                               [b["bracket"][1] - b["value"]]],
                        color="k", capsize=3, lw=1)
        if analytic is not None:
            for x in analytic["at_grid"][0]["boundaries"]:
                ax.axvline(x, color="tab:blue", lw=1.8, zorder=4)
        ax.set_yticks([])
        ax.set_xlabel(last.key)
        ax.set_title(f"{law}: run status over {last.key}", fontsize=10)
        _legend(fig, codes, extra)
        return fig
    lead = vary[:-2]
    combos = list(itertools.product(*(range(len(v.grid)) for v in lead)))[:_MAX_PANELS]
    ncol = min(len(combos), 3)
    nrow = int(np.ceil(len(combos) / ncol))
    fig = new_figure((WIDTH_IN if ncol > 1 else WIDTH_IN * 0.75,
                      (3.6 if ncol > 1 else 4.4) * nrow + 0.6))
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    first = vary[-2]
    order_first = np.argsort(np.asarray(first.grid, dtype=float))
    for ax, combo in zip(axes, combos, strict=False):
        fixed = {v.key: float(v.grid[i]) for v, i in zip(lead, combo, strict=True)}
        plane = codes[combo][np.ix_(order_first, order_last)]
        ax.pcolormesh(_edges(np.asarray(first.grid)[order_first]),
                      _edges(np.asarray(last.grid)[order_last]), plane.T, cmap=cmap,
                      norm=norm, edgecolors="0.85", linewidth=0.3)
        pts = [b for b in boundary
               if all(np.isclose(b["fixed"][k], x) for k, x in fixed.items())]
        if pts:
            x = [b["fixed"][first.key] for b in pts]
            y = [b["value"] for b in pts]
            err = [[b["value"] - b["bracket"][0] for b in pts],
                   [b["bracket"][1] - b["value"] for b in pts]]
            ax.errorbar(x, y, yerr=err, fmt="_", color="k", ms=8, capsize=2, lw=1)
        if analytic is not None and not lead:
            cx = np.asarray(analytic["curve"]["x"])
            for line in _branches(analytic["curve"]["boundaries"]):
                ax.plot(cx, line, color="tab:blue", lw=1.8, zorder=4)  # over the brackets
        elif analytic is not None:
            for g in analytic["at_grid"]:
                if all(np.isclose(g["fixed"][k], x) for k, x in fixed.items()):
                    for y in g["boundaries"]:
                        ax.plot(g["fixed"][first.key], y, "o", color="tab:blue", ms=4,
                                zorder=4)
        ax.set_xlabel(first.key)
        ax.set_ylabel(last.key)
        if fixed:
            ax.set_title(", ".join(f"{k} = {x:g}" for k, x in fixed.items()), fontsize=8)
    for ax in axes[len(combos):]:
        ax.set_visible(False)
    fig.suptitle(f"{law}: run status over {first.key} and {last.key}", fontsize=10)
    _legend(fig, codes, extra, ncol=5 if ncol > 1 else 3)
    return fig


def _sobol_metrics(per_metric):
    keys = [m for m in KEY_METRICS if m in per_metric]
    return keys or list(per_metric)[:4]


def fig_sobol(study, summary, law):
    """Bar charts of the first-order (S1) and total (ST) Sobol indices of ``law`` per varied
    key, with their confidence intervals as error bars: one panel per key metric (or the
    first four metrics).  None when the study has no indices for ``law``."""
    per_metric = summary.get("sobol", {}).get(law)
    if not per_metric:
        return None
    metrics = _sobol_metrics(per_metric)
    if all("unavailable" in per_metric[m] for m in metrics):
        return None
    keys = list(study.keys)
    ncol = min(len(metrics), 2)
    nrow = int(np.ceil(len(metrics) / ncol))
    fig = new_figure((WIDTH_IN, 2.8 * nrow + 0.5))
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    pos = np.arange(len(keys))
    w = 0.38
    for ax, m in zip(axes, metrics, strict=False):
        entry = per_metric[m]
        ax.set_title(_LABELS.get(m, m).replace("\n", " "), fontsize=9)
        if "unavailable" in entry:
            ax.text(0.5, 0.5, "no indices:\n" + entry["unavailable"], ha="center",
                    va="center", fontsize=7, wrap=True, transform=ax.transAxes)
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        for j, (name, color) in enumerate((("S1", "tab:blue"), ("ST", "tab:orange"))):
            val = [entry[k][name] for k in keys]
            conf = [entry[k][f"{name}_conf"] for k in keys]
            ax.bar(pos + (j - 0.5) * w, [np.nan if v is None else v for v in val], w,
                   yerr=[np.nan if c is None else c for c in conf], capsize=3, color=color,
                   label=name, error_kw={"lw": 1})
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xticks(pos, keys, rotation=20 if len(keys) > 3 else 0, fontsize=7)
        ax.set_ylabel("Sobol index", fontsize=8)
        ax.tick_params(axis="y", labelsize=8)
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    handles, labels = next((a.get_legend_handles_labels() for a in axes
                            if a.get_legend_handles_labels()[0]), ([], []))
    fig.legend(handles, labels, loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    # the summary asks sobol_indices for its default confidence level, 95 %
    fig.suptitle(f"{law}: Sobol indices (bars: 95 % confidence interval)", fontsize=10)
    return fig


def _stem(text):
    """A file-name-safe stem (law names are, but a custom one need not be)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)


def study_figures(study, runs, summary) -> dict:
    """Every figure of the study by file stem (``distributions``, ``stability_<law>``,
    ``sobol_<law>``), those there is something to draw for."""
    figs = {"distributions": fig_distributions(study, runs, summary)}
    for law in study.laws:
        figs[f"stability_{_stem(law)}"] = fig_stability(study, runs, summary, law)
        figs[f"sobol_{_stem(law)}"] = fig_sobol(study, summary, law)
    return {stem: f for stem, f in figs.items() if f is not None}


def write_figures(study, runs, summary, folder) -> list[str]:
    """Draw :func:`study_figures` and save each as ``<stem>.png`` and ``<stem>.svg`` in
    ``folder`` (created if needed).

    Returns
    -------
    list of str
        The file names written (PNG, then SVG, per figure), relative to ``folder``.
    """
    from ..report.build import _svg  # the report's SVG: text as text, no prolog or metadata

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    names = []
    for stem, fig in study_figures(study, runs, summary).items():
        fig.savefig(folder / f"{stem}.png", dpi=90)
        (folder / f"{stem}.svg").write_text(_svg(fig), encoding="utf-8")
        names += [f"{stem}.png", f"{stem}.svg"]
    return names
