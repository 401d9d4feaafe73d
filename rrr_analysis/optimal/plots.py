"""Figures of optimal motions (matplotlib figures outside pyplot, as the report's)."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_path"]


def plot_path(result, resolution=200, margin_m=0.1, straight=True):
    """The platform's path over the workspace map with the singularity loci, start and
    goal marked; beside it, the normalized determinants along the motion against the
    margins.

    The map (:func:`~rrr_analysis.workspace.fixed_orientation_map`, drawn as the report
    draws it) is at the start's orientation: where the path turns the platform, it may
    cross that orientation's type II locus without coming near a singularity, which the
    right-hand panel shows.

    Parameters
    ----------
    result : OCPResult
        A motion (:func:`.point_to_point`): its poses and plant.
    resolution : int
        Grid points per axis of the map.
    margin_m : float
        The map's extent beyond the path's bounding box, m.
    straight : bool
        Also draw the straight line from start to goal, with its determinants.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .. import kinematics as kin
    from ..report._figure import new_figure
    from ..report.workspace_figures import plot_workspace
    from ..workspace import fixed_orientation_map
    from .point_to_point import straight_line

    plant = result.plant
    params, mode = plant.params, plant.settings["mode"]
    pose = np.asarray(result.pose)
    lo, hi = pose[:, :2].min(axis=0) - margin_m, pose[:, :2].max(axis=0) + margin_m
    ws = fixed_orientation_map(params, float(pose[0, 2]), mode, resolution,
                               bounds=(lo[0], hi[0], lo[1], hi[1]))
    fig = new_figure((12.0, 5.4))
    ax, ax2 = fig.subplots(1, 2, width_ratios=(1.1, 1.0))
    plot_workspace(ws, params=None, ax=ax)
    km = kin.model(params)
    m = np.asarray(mode, dtype=float)
    line = straight_line(pose[0], pose[-1], len(pose) - 1)
    if straight:
        ax.plot(line[:, 0] * 1e3, line[:, 1] * 1e3, color="0.4", ls=":", lw=1.2,
                label="straight line")
    ax.plot(pose[:, 0] * 1e3, pose[:, 1] * 1e3, color="k", lw=1.6, label="optimal path")
    ax.plot(*pose[0, :2] * 1e3, "o", color="tab:green", ms=8, label="start")
    ax.plot(*pose[-1, :2] * 1e3, "*", color="tab:orange", ms=12, label="goal")
    ax.legend(loc="lower right", fontsize=7)
    phi = np.round(np.degrees(pose[:, 2]), 1) + 0.0  # no "-0.0"
    ax.set_title(f"{result.name}: map at phi = {phi[0]:.1f} deg; the path turns over "
                 f"[{phi.min():.1f}, {phi.max():.1f}] deg", fontsize=9)

    s = result.t / result.t[-1]
    for poses, ls, tag in ((pose, "-", "optimal"), (line, ":", "straight")):
        if poses is line and not straight:
            continue
        out = km.evaluate(km.measures, pose=poses, mode=m)
        ax2.plot(s, out["det_A_n"][:, 0], color="tab:blue", ls=ls,
                 label=f"det A_n (type II), {tag}")
        ax2.plot(s, out["det_B_n"][:, 0], color="tab:red", ls=ls,
                 label=f"det B_n (type I), {tag}")
    for key, color in (("delta_II", "tab:blue"), ("delta_I", "tab:red")):
        d = result.limits.get(key)
        if d:
            for sign in (1, -1):
                ax2.axhline(sign * d, color=color, lw=0.6, ls="--")
    ax2.axhline(0.0, color="k", lw=0.5)
    ax2.set_xlabel("t / duration")
    ax2.set_ylabel("normalized determinant")
    ax2.set_title("singularity measures along the motion (dashed: the margins)", fontsize=9)
    ax2.legend(fontsize=7)
    return fig
