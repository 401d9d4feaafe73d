"""Figures of the workspace maps (matplotlib figures outside pyplot, unless ``ax`` is given)."""

from __future__ import annotations

import numpy as np

from ._figure import new_figure

__all__ = ["plot_workspace", "plot_dexterity", "plot_orientation_workspace", "save_figure"]


def _extent(x_m, y_m):
    """imshow extent (mm) with pixels centred on the grid points."""
    dx, dy = (x_m[1] - x_m[0]) / 2, (y_m[1] - y_m[0]) / 2
    return [(x_m[0] - dx) * 1e3, (x_m[-1] + dx) * 1e3, (y_m[0] - dy) * 1e3, (y_m[-1] + dy) * 1e3]


def _loci(ax, ws, legend=True):
    """Type I locus (the reachable boundary) and type II locus (det A = 0) of a map."""
    x_mm, y_mm = ws.x_m * 1e3, ws.y_m * 1e3
    ax.contour(x_mm, y_mm, ws.reach_margin_m, levels=[0.0], colors="tab:red", linewidths=1.2)
    detA = np.ma.masked_invalid(ws.det_A_normalized)
    if np.nanmin(ws.det_A_normalized) < 0 < np.nanmax(ws.det_A_normalized):
        ax.contour(x_mm, y_mm, detA, levels=[0.0], colors="tab:blue", linewidths=1.2,
                   linestyles="--")
    if legend:
        ax.plot([], [], color="tab:red", label="type I (det B = 0, boundary)")
        ax.plot([], [], color="tab:blue", ls="--", label="type II (det A = 0)")


def _trajectory(ax, poses):
    if poses is not None:
        p = np.atleast_2d(poses)
        ax.plot(p[:, 0] * 1e3, p[:, 1] * 1e3, color="k", lw=1.5, label="trajectory")


def _base(ax, params):
    if params is not None:
        A = params.geometry.base_array * 1e3
        ax.plot(A[:, 0], A[:, 1], "k^", ms=7, label="base joints $A_i$")


def _finish(ax, ws, title):
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal")
    ax.set_title(f"{title}, phi = {np.degrees(ws.phi_rad):.1f} deg, mode {list(ws.mode)}")
    ax.legend(loc="upper right", fontsize=7)


def plot_workspace(ws, trajectory=None, params=None, ax=None):
    """The reachable region at fixed orientation with the singularity loci."""
    if ax is None:
        ax = new_figure((6.4, 6.0), layout=None).subplots()
    fig = ax.figure
    ax.contourf(ws.x_m * 1e3, ws.y_m * 1e3, ws.reachable.astype(float), levels=[0.5, 1.5],
                colors=["#dbe9f6"])
    _loci(ax, ws)
    _base(ax, params)
    _trajectory(ax, trajectory)
    _finish(ax, ws, "Workspace")
    return fig, ax


def plot_dexterity(ws, trajectory=None, params=None, ax=None):
    """Dexterity (inverse condition number of the homogenized J) over the workspace."""
    if ax is None:
        ax = new_figure((7.2, 6.0), layout=None).subplots()
    fig = ax.figure
    mesh = ax.imshow(np.ma.masked_invalid(ws.dexterity), origin="lower", cmap="viridis",
                     vmin=0.0, vmax=1.0, extent=_extent(ws.x_m, ws.y_m), interpolation="nearest")
    fig.colorbar(mesh, ax=ax, label="dexterity 1/cond(J)")
    _loci(ax, ws)
    _base(ax, params)
    _trajectory(ax, trajectory)
    _finish(ax, ws, "Dexterity")
    return fig, ax


def plot_orientation_workspace(ow, trajectory=None, ax=None):
    """Measure of the reachable orientation set at each (x, y)."""
    if ax is None:
        ax = new_figure((7.2, 6.0), layout=None).subplots()
    fig = ax.figure
    rng = np.degrees(ow.range_rad)
    mesh = ax.imshow(np.ma.masked_equal(rng, 0.0), origin="lower", cmap="magma", vmin=0.0,
                     vmax=360.0, extent=_extent(ow.x_m, ow.y_m), interpolation="nearest")
    fig.colorbar(mesh, ax=ax, label="reachable orientations (deg)")
    _trajectory(ax, trajectory)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal")
    ax.set_title(f"Orientation workspace, mode {list(ow.mode)}")
    if trajectory is not None:
        ax.legend(loc="upper right", fontsize=7)
    return fig, ax


def save_figure(fig, stem, formats=("png", "pdf")):
    """Write ``stem.png``, ``stem.pdf`` ... and close the figure; returns the paths."""
    paths = []
    for fmt in formats:
        path = f"{stem}.{fmt}"
        fig.savefig(path, dpi=150, bbox_inches="tight")
        paths.append(path)
    if fig.canvas.manager is not None:  # a pyplot figure (axes the caller made): release it
        import matplotlib.pyplot as plt

        plt.close(fig)
    return paths
