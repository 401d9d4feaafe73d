"""Figures of an optimal solution (matplotlib figures outside pyplot, as the report's).

- :func:`limits_figure`: the voltages, currents and shaft speeds of the played-back run
  against the problem's limits.
- :func:`path_figure`: the platform path over the workspace map, with the type I and
  type II singularity loci.
- :func:`error_figure`: the platform error of a solution against each controller's.
"""

from __future__ import annotations

import numpy as np

from ..report._figure import new_figure
from ..report.figures import COLORS, WIDTH_IN

__all__ = ["limits_figure", "path_figure", "error_figure"]

#: the colour of the optimal solution beside the controllers' (:data:`COLORS`)
OPTIMAL_COLOR = "k"
_MOTOR_COLORS = ("tab:blue", "tab:orange", "tab:green")


def _limit_lines(ax, value):
    for s in (1, -1):
        ax.axhline(s * value, color="0.3", lw=0.8, ls="--")


def limits_figure(result):
    """Voltages, currents and shaft speeds of ``result``'s played-back run, per motor,
    against its limits (dashed): a Figure."""
    r = result.playback()
    fig = new_figure((WIDTH_IN, 6.4))
    ax = fig.subplots(3, 1, sharex=True)
    n = len(result.voltage)
    held = np.vstack([result.voltage, result.voltage[-1:]])  # each held to the next sample
    for k, c in enumerate(_MOTOR_COLORS):
        ax[0].step(result.t[:n + 1], held[:, k], where="post", color=c, lw=1,
                   label=f"motor {k + 1}")
        ax[1].plot(r.t, r.current[:, k], color=c, lw=1)
        ax[2].plot(r.t, r.omega_m[:, k], color=c, lw=1)
    for a, key, label in ((ax[0], "v_max_V", "voltage (V)"), (ax[1], "i_max_A", "current (A)"),
                          (ax[2], "omega_max_rad_s", "shaft speed (rad/s)")):
        _limit_lines(a, result.limits[key])
        a.set_ylabel(label)
        share = result.active.get(key, 0.0)
        a.set_title(f"limit {key} = {result.limits[key]:.4g} (dashed), at its bound at "
                    f"{share:.0%} of the samples", fontsize=9)
    ax[2].set_xlabel("t (s)")
    ax[0].legend(loc="upper right", fontsize=7, ncol=3)
    fig.suptitle(f"{result.name}: {result.stats.get('solver')} {result.stats.get('status')}",
                 fontsize=10)
    return fig


def path_figure(result, params=None, reference=None, resolution=200):
    """The platform path of ``result`` over the workspace at its median orientation, with
    the type I (boundary) and type II (det A = 0) loci at that orientation and the base
    joints (left), and a close-up of the path (right); the start is an ``o``, the end an
    ``x``, and ``reference`` (poses (n, 3), m, m, rad) is dashed.

    Parameters
    ----------
    result : OCPResult
    params : RobotParams, optional
        Default: the result's plant's.
    reference : array_like, optional
    resolution : int
        Grid points per axis of the map.

    Returns
    -------
    Figure
    """
    from ..report.workspace_figures import plot_workspace
    from ..workspace import fixed_orientation_map

    params = params if params is not None else result.plant.params
    pose = np.asarray(result.pose, dtype=float)
    phi = float(np.median(pose[:, 2]))
    ws = fixed_orientation_map(params, phi, result.plant.settings.get("mode"), resolution)
    fig = new_figure((WIDTH_IN, WIDTH_IN * 0.5))
    axes = fig.subplots(1, 2)
    shown = [pose] + ([] if reference is None else
                      [np.atleast_2d(np.asarray(reference, dtype=float))])
    for ax in axes:
        plot_workspace(ws, None, params, ax=ax)
        if reference is not None:
            ax.plot(shown[1][:, 0] * 1e3, shown[1][:, 1] * 1e3, "--", color="0.4", lw=1,
                    label="reference")
        ax.plot(pose[:, 0] * 1e3, pose[:, 1] * 1e3, color=OPTIMAL_COLOR, lw=1.5,
                label=f"{result.name} path")
        ax.plot(pose[0, 0] * 1e3, pose[0, 1] * 1e3, "o", color=OPTIMAL_COLOR, ms=5,
                label="start")
        ax.plot(pose[-1, 0] * 1e3, pose[-1, 1] * 1e3, "x", color=OPTIMAL_COLOR, ms=7, mew=2,
                label="end")
        ax.get_legend().remove()
    xy = np.vstack([p[:, :2] for p in shown]) * 1e3
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) * 0.6, 5.0)  # mm
    axes[1].set_xlim(centre[0] - half, centre[0] + half)
    axes[1].set_ylim(centre[1] - half, centre[1] + half)
    axes[0].set_title("(a) workspace and singularity loci", fontsize=9)
    axes[1].set_title("(b) close-up of the path", fontsize=9)
    span = np.degrees(np.ptp(pose[:, 2]))
    fig.suptitle(f"Loci at phi = {np.degrees(phi):.3g} deg (the path's orientation spans "
                 f"{span:.3g} deg), mode {', '.join(f'{m:+d}' for m in ws.mode)}",
                 fontsize=10)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=4,
               fontsize=7, frameon=False)
    return fig


def error_figure(result, runs, diverged=None):
    """The platform position error of ``result``'s played-back run against each
    controller's run in ``runs`` (name -> SimulationResult), log scale; a controller in
    ``diverged`` (name -> time, s) is named in the legend."""
    fig = new_figure((WIDTH_IN, 3.6))
    ax = fig.subplots()
    own = result.playback()
    for name, r in runs.items():
        err = np.maximum(r.platform_error_m * 1e3, 1e-4)
        ax.semilogy(r.t[:len(err)], err, color=COLORS.get(name), lw=1, label=name)
    for name, t in (diverged or {}).items():
        ax.plot([], [], "x", color=COLORS.get(name, "k"), label=f"{name} (diverged at "
                f"t = {t:.3g} s)")
    ax.semilogy(own.t, np.maximum(own.platform_error_m * 1e3, 1e-4), color=OPTIMAL_COLOR,
                lw=1.5, label=result.name)
    ax.set_xlim(0, float(own.t[-1]))
    ax.set_xlabel("t (s)")
    ax.set_ylabel("platform position error (mm)")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title("Platform error: the tracking bound against each controller (below 1e-4 mm "
                 "drawn at 1e-4)", fontsize=10)
    return fig
