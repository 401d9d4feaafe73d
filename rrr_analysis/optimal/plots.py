"""Figures of point-to-point motions (matplotlib figures outside pyplot, as the report's).

- :func:`plot_path`: the platform's path over the workspace map with the singularity
  loci (:func:`.figures.path_figure`), the straight line from start to goal dashed.
- :func:`plot_margins`: the normalized determinants along the motion (and along the
  straight line) against the singularity margins.
"""

from __future__ import annotations

import numpy as np

from ..report._figure import new_figure
from ..report.figures import WIDTH_IN
from .figures import path_figure

__all__ = ["plot_path", "plot_margins"]


def plot_path(result, resolution=200, straight=True):
    """Draw a motion's platform path over the workspace map with the singularity loci.

    The path of ``result`` in the base frame (x [m], y [m]) over the fixed-orientation
    workspace map with the type I and type II loci, start (``o``) and goal (``x``) marked,
    and the straight line between them dashed (``straight``).

    The map is at the path's median orientation: where the path turns the platform, it
    may cross that orientation's type II locus without coming near a singularity
    (:func:`plot_margins` shows the determinants themselves).

    Parameters
    ----------
    result : OCPResult
        A motion, e.g. of :func:`point_to_point` (its ``pose`` (n + 1, 3) and ``plant``).
    resolution : int, optional
        Grid points per axis of the workspace map (default 200; 40 is a quick look).
    straight : bool, optional
        Whether to draw the straight line from start to goal, dashed (default True).

    Returns
    -------
    matplotlib.figure.Figure
        A figure outside pyplot (save it with ``fig.savefig``).

    Examples
    --------
    >>> from rrr_analysis.optimal import DEMO_GOAL, DEMO_START, plot_path, point_to_point
    >>> res = point_to_point(DEMO_START, DEMO_GOAL, duration_s=0.2, intervals=20)
    >>> fig = plot_path(res, resolution=40)
    >>> fig.savefig("p2p_path.png")  # doctest: +SKIP
    """
    from .point_to_point import straight_line

    pose = np.asarray(result.pose, dtype=float)
    line = straight_line(pose[0], pose[-1], 200) if straight else None
    return path_figure(result, reference=line, resolution=resolution)


def plot_margins(result, straight=True):
    """Plot the normalized singularity determinants along a motion against its margins.

    det A_n (type II, blue) and det B_n (type I, red) [-] over the normalized time
    t / duration, along the motion of ``result`` (solid) and along the straight line from
    start to goal at the same times (dotted, ``straight``), with the margins
    ``result.limits['delta_II']`` and ``['delta_I']`` dashed at +/- their value.

    Parameters
    ----------
    result : OCPResult
        A motion, e.g. of :func:`point_to_point` (its ``t``, ``pose``, ``plant`` and
        ``limits``).
    straight : bool, optional
        Whether to draw the straight line's determinants too, dotted (default True).

    Returns
    -------
    matplotlib.figure.Figure
        A figure outside pyplot, one axes with a legend.

    Examples
    --------
    >>> from rrr_analysis.optimal import DEMO_GOAL, DEMO_START, plot_margins, point_to_point
    >>> res = point_to_point(DEMO_START, DEMO_GOAL, duration_s=0.2, intervals=20)
    >>> fig = plot_margins(res)
    >>> [line.get_label() for line in fig.axes[0].get_lines()][:2]
    ['det A_n (type II), motion', 'det B_n (type I), motion']
    """
    from .. import kinematics as kin
    from .point_to_point import straight_line

    plant = result.plant
    km = kin.model(plant.params)
    mode = np.asarray(plant.settings["mode"], dtype=float)
    pose = np.asarray(result.pose, dtype=float)
    s = np.asarray(result.t) / result.t[-1]
    fig = new_figure((WIDTH_IN, 3.6))
    ax = fig.subplots()
    shown = [(s, pose, "-", "motion")]
    if straight:  # the line at the motion's times: a quintic in time, as the solver's guess
        shown.append((s, straight_line(pose[0], pose[-1], len(pose) - 1), ":",
                      "straight line"))
    for x, poses, ls, tag in shown:
        out = km.evaluate(km.measures, pose=poses, mode=mode)
        ax.plot(x, out["det_A_n"][:, 0], color="tab:blue", ls=ls,
                label=f"det A_n (type II), {tag}")
        ax.plot(x, out["det_B_n"][:, 0], color="tab:red", ls=ls,
                label=f"det B_n (type I), {tag}")
    for key, color in (("delta_II", "tab:blue"), ("delta_I", "tab:red")):
        d = result.limits.get(key)
        if d:
            for sign in (1, -1):
                ax.axhline(sign * d, color=color, lw=0.6, ls="--")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("t / duration")
    ax.set_ylabel("normalized determinant")
    ax.set_title(f"{result.name}: singularity measures along the motion (dashed: the "
                 "margins)", fontsize=9)
    ax.legend(fontsize=7)
    return fig
