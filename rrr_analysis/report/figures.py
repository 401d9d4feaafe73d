"""Comparison figures of the controllers on one case (the paper's Figs. 7-9).

Every axis is labelled with its quantity and unit.  A run that diverged is drawn up to the
divergence (its result truncated there, shorter arrays) and ends in an ``x`` marker; the
legend gives the time.  A diverged run with no data is listed in the legend only.
"""

from __future__ import annotations

import numpy as np

from ._figure import new_figure

__all__ = ["COLORS", "case_figures", "fig_comparison", "fig_platform", "fig_lyapunov",
           "workspace_figures", "WIDTH_IN"]

COLORS = {"NONSYNC": "tab:blue", "SYNC1": "tab:green", "SYNC2": "tab:red",
          "OPTIMAL": "tab:purple", "NONSYNC-TUNED": "tab:cyan", "SYNC1-TUNED": "tab:olive",
          "SYNC2-TUNED": "tab:pink", "LQR": "tab:orange", "SYNC-LQR": "goldenrod",
          "MPC": "tab:gray", "SYNC-MPC": "black", "NMPC": "magenta"}

#: figure width, in: the text width of an A4 page, so the PDF shows the figures at 1:1
WIDTH_IN = 7.3


def _label(name, diverged):
    t = diverged.get(name)
    return name if t is None else f"{name} (diverged at t = {t:.3g} s)"


def _end_marker(ax, name, x, y, diverged, color, note=False):
    """The 'x' at the last sample of a diverged run; with ``note``, the time beside it."""
    if name in diverged and len(x) and len(y):
        ax.plot(x[-1], y[-1], "x", color=color, ms=9, mew=2, zorder=5)
        if note:
            ax.annotate(f"diverged at t = {diverged[name]:.3g} s", (x[-1], y[-1]),
                        xytext=(5, 4), textcoords="offset points", fontsize=7, color=color)


def _no_data(ax, results, diverged):
    """Legend entries for diverged runs that have no samples to draw."""
    for name, t in diverged.items():
        if name not in results:
            ax.plot([], [], "x", color=COLORS.get(name, "k"), ms=8, mew=2,
                    label=f"{name}: diverged at t = {t:.3g} s (no data)")


def _longest(results):
    return max(results.values(), key=lambda r: len(r.t))


def _t_end(results):
    """The time axis' right end: the longest run's last sample (at least one sample on, so
    that a run that diverged at its first sample still has an axis)."""
    t = _longest(results).t
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.01
    return max(float(t[-1]), dt)


def fig_platform(results, title, diverged=None):
    """(a) the platform path against the reference, and its error over time."""
    diverged = dict(diverged or {})
    fig = new_figure((WIDTH_IN, 3.6))
    ax, ax2 = fig.subplots(1, 2)
    ref = _longest(results).pose_ref
    ax.plot(ref[:, 0] * 1e3, ref[:, 1] * 1e3, "k--", lw=1.2, label="reference")
    for name, r in results.items():
        c = COLORS.get(name)
        x, y = r.pose[:, 0] * 1e3, r.pose[:, 1] * 1e3
        ax.plot(x, y, color=c, lw=1, label=_label(name, diverged))
        _end_marker(ax, name, x, y, diverged, c)
        err = np.maximum(r.platform_error_m * 1e3, 1e-4)
        ax2.semilogy(r.t[: len(err)], err, color=c, lw=1)
        _end_marker(ax2, name, r.t[: len(err)], err, diverged, c, note=True)
    _no_data(ax, results, diverged)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title("(a) platform path", fontsize=10)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=4,
               fontsize=7, frameon=False)
    ax2.axhline(1.0, color="0.5", ls=":", lw=1)
    ax2.set_xlim(0, _t_end(results))
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("platform position error (mm)")
    ax2.set_title("(a) platform position error", fontsize=10)
    fig.suptitle(title)
    return fig


def _grid(results, title, columns, diverged=None, rows=3):
    """Quantities side by side, one row per actuator k = 1..3.

    ``columns``: ``(label, series, ref)`` each; ``label`` is a format string of ``k`` with
    the unit (``r"$\\theta_{k}$ (rad)"``), ``series(r)`` an (n, 3) array, ``ref`` the
    reference's series or None.
    """
    diverged = dict(diverged or {})
    ncol = len(columns)
    fig = new_figure((WIDTH_IN if ncol > 1 else WIDTH_IN * 0.8, 5.6 if rows == 3 else 3.0))
    axes = fig.subplots(rows, ncol, sharex=True, squeeze=False)
    r0 = _longest(results)
    for col, (label, series, ref) in enumerate(columns):
        for name, r in results.items():
            data = series(r)
            t = r.t[: len(data)]
            c = COLORS.get(name)
            for k in range(rows):
                axes[k, col].plot(t, data[:, k], color=c, lw=1,
                                  label=_label(name, diverged))
                _end_marker(axes[k, col], name, t, data[:, k], diverged, c, note=k == 0)
        if ref is not None:
            data = ref(r0)
            for k in range(rows):
                axes[k, col].plot(r0.t[: len(data)], data[:, k], "k--", lw=1,
                                  label="reference")
        for k in range(rows):
            axes[k, col].set_ylabel(label.format(k=k + 1, m=(k + 1) % 3 + 1), fontsize=9)
        axes[-1, col].set_xlabel("t (s)")
        axes[-1, col].set_xlim(0, _t_end(results))
    _no_data(axes[0, 0], results, diverged)
    if len(results) > 1 or diverged or columns[0][2] is not None:
        fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside lower center",
                   ncol=4, fontsize=7, frameon=False)
    fig.suptitle(title)
    return fig


def fig_lyapunov(result, report, title, diverged_s=None):
    """SYNC2's learning rate eta of eq. (34), and the predicted and realized dV2."""
    from ..analysis.lyapunov import aligned_dV2, sync_lyapunov

    t = result.t
    internals = result.internals
    # the realized difference that eta(k) can first affect, V2(k+2) - V2(k+1), at t_k
    realized = aligned_dV2(sync_lyapunov(result.tracking_error))
    fig = new_figure((WIDTH_IN, 6.0))
    axes = fig.subplots(3, 1, sharex=True)
    for k in range(3):
        eta, pred = internals["eta"][:, k], internals["pred_dV2"][:, k]
        real = realized[:, k]
        axes[0].plot(t[: len(eta)], eta, lw=0.8, label=f"actuator {k + 1}")
        axes[1].plot(t[: len(pred)], pred, lw=0.8)
        axes[2].plot(t[: len(real)], real, lw=0.8)
    axes[0].set_yscale("symlog", linthresh=1e-3)
    axes[0].set_ylabel(r"learning rate $\eta$ (1/rad)", fontsize=9)
    axes[1].set_ylabel(r"predicted $\Delta V_2$ (rad$^2$)", fontsize=9)
    axes[2].set_ylabel(r"realized $V_2(k{+}2) - V_2(k{+}1)$ (rad$^2$)", fontsize=9)
    axes[2].axhline(0, color="0.5", lw=0.8)
    axes[0].legend(fontsize=7, ncol=3)
    axes[0].set_title(r"SYNC2: realized $\Delta V_2 \leq 0$ at "
                      f"{report.realized_nonpositive_fraction:.0%} of steps", fontsize=10)
    if diverged_s is not None:
        axes[0].set_title(f"diverged at t = {diverged_s:.3g} s", loc="right", fontsize=9,
                          color="tab:red")
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title)
    return fig


#: with more runs than this, a case's figures start with the bar chart of the comparison
COMPARISON_MIN = 5


def fig_comparison(results, title, diverged=None):
    """Horizontal bars of each run's RMS platform error and RMS synchronization error, on a
    linear scale with the value at each bar's end, the tracking bound's (``OPTIMAL``) as a
    dashed line; diverged runs are left out and named."""
    diverged = diverged or {}
    names = [n for n in results if n != "OPTIMAL" and n not in diverged]
    m = {n: results[n].metrics() for n in names}
    fig = new_figure((WIDTH_IN, 0.6 + 0.28 * len(names)))
    axes = fig.subplots(1, 2, sharey=True)
    y = np.arange(len(names))[::-1]
    for ax, (key, scale, label) in zip(axes, (
            ("rms_platform_error_mm", 1.0, "RMS platform error (mm)"),
            ("rms_sync_error_rad", 1e3, "RMS sync error (mrad)")), strict=True):
        values = np.array([m[n][key] * scale for n in names])
        ax.barh(y, values, color=[COLORS.get(n, "0.5") for n in names], height=0.7)
        for yi, v in zip(y, values, strict=True):
            ax.text(v, yi, f" {v:.3g}", va="center", fontsize=7)
        ax.set_xlim(0, 1.25 * values.max())
        ax.set_xlabel(label)
        if "OPTIMAL" in results:
            ax.axvline(results["OPTIMAL"].metrics()[key] * scale, color=COLORS["OPTIMAL"],
                       ls="--", lw=1, label="OPTIMAL (bound)")
            ax.legend(fontsize=7, loc="lower right")
    axes[0].set_yticks(y, names, fontsize=7)
    missing = [n for n in results if n in diverged]
    fig.suptitle(f"{title}: the controllers compared"
                 + (f" (diverged: {', '.join(missing)})" if missing else ""))
    return fig


def case_figures(case, results, lyapunov=None, diverged=None):
    """All figures of one case: a list of (name, caption, figure).

    Parameters
    ----------
    case : str
        Case key, for the titles.
    results : dict of str to SimulationResult
        Runs per controller, in legend order.  A run that diverged may be included as its
        result truncated at the divergence (shorter arrays).
    lyapunov : LyapunovReport, optional
        The Lyapunov check of the SYNC2 run; adds its figure.
    diverged : dict of str to float, optional
        Controller -> time of the divergence, s, for every run that diverged, whether or
        not ``results`` holds its truncated result.  Those runs end in an ``x`` marker and
        their legend entries give the time.
    """
    diverged = {k: float(v) for k, v in (diverged or {}).items()}
    title = f"Case {case}"
    figs = [
        ("platform", "Platform path against the reference, and the position error "
                     "(Fig. 8/9 (a)).", fig_platform(results, title, diverged)),
        ("actuators", "Actuator angles against their references, and the tracking errors "
                      "(Fig. 8/9 (b), (c)).",
         _grid(results, f"{title}: (b) actuator angles and (c) tracking errors",
               [(r"$\theta_{k}$ (rad)", lambda r: r.theta, lambda r: r.theta_ref),
                (r"$e_{k}$ (mrad)", lambda r: r.tracking_error * 1e3, None)], diverged)),
        ("sync_voltage", "Synchronization errors (Fig. 8/9 (d)) and the motor voltages.",
         _grid(results, f"{title}: (d) synchronization errors and voltages",
               [(r"$e_{k} - e_{m}$ (mrad)", lambda r: r.sync_error * 1e3, None),
                (r"$V_{k}$ (V)", lambda r: r.voltage, None)], diverged)),
    ]
    if len(results) > COMPARISON_MIN:
        figs.insert(0, ("comparison", "Every controller's RMS platform and synchronization "
                        "errors (the bound's as the dashed line).",
                        fig_comparison(results, title, diverged)))
    first = _longest(results)
    if np.any(first.disturbance != 0):
        figs.insert(0, ("disturbance", "Load torques at the motor shafts (Fig. 7).",
                        _grid({"load": first}, f"{title}: disturbances (Fig. 7)",
                              [(r"$\tau_{{L,{k}}}$ ($\mu$N m)",
                                lambda r: r.disturbance * 1e6, None)])))
    if lyapunov is not None and "SYNC2" in results:
        figs.append(("lyapunov", "SYNC2: the learning rate eta of eq. (34), and the "
                     "predicted (eq. (25)) and realized changes of V2 per step.",
                     fig_lyapunov(results["SYNC2"], lyapunov, title, diverged.get("SYNC2"))))
    return figs


def workspace_figures(params, poses, resolution=200):
    """The workspace at the trajectory's orientation with the singularity loci and the
    trajectory: ``[(name, caption, figure)]`` (names start with ``workspace``)."""
    from ..workspace import fixed_orientation_map
    from .workspace_figures import plot_workspace

    phi = float(np.median(np.asarray(poses)[:, 2]))
    ws = fixed_orientation_map(params, phi, None, resolution)
    fig = new_figure((WIDTH_IN * 0.75, WIDTH_IN * 0.7))
    ax = fig.subplots()
    plot_workspace(ws, poses, params, ax=ax)
    ax.set_title(f"Workspace at phi = {np.degrees(phi):.3g} deg, working mode "
                 f"{', '.join(f'{m:+d}' for m in ws.mode)}", fontsize=10)
    caption = ("The reachable region at the trajectory's orientation (shaded), the type I "
               "(boundary) and type II singularity loci, the base joints and the paper's "
               f"circle; a {resolution} x {resolution} grid.")
    return [("workspace_map", caption, fig)]
