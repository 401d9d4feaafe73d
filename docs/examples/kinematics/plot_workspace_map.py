"""
Workspace and singularity map at a fixed orientation
====================================================

Before any controller is tuned, a researcher wants to know whether the reference motion
is feasible at all: is the paper's circle inside the reachable set of the working mode
(+1, +1, +1), and how far does it stay from the two kinds of singularity?  This example
maps the reachable region, the normalized determinants of the two Jacobians and the
dexterity (inverse condition number) at the circle's orientation, phi = 0, with
:func:`rrr_analysis.fixed_orientation_map`, draws the circle over it and checks the
sampled trajectory with :func:`rrr_analysis.check_trajectory`.
"""

# %%
# The map
# -------
# A 200 x 200 grid over the default bounds (the box of every pose some chain can reach).
# The measures are NaN where a pose is unreachable.
import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr

params = rrr.RobotParams.paper()
grid = rrr.fixed_orientation_map(params, phi_rad=0.0, resolution=200)
summary = grid.summary()
print(f"reachable area at phi = 0: {grid.reachable_area_m2:.3f} m^2 "
      f"({grid.reachable.sum()} of {grid.reachable.size} cells)")
print(f"share of the reachable area with |det A_n| < 0.01 (near type II): "
      f"{100 * grid.type_II_fraction():.2f} %")
print(f"best dexterity on the map: {summary['max_dexterity']:.3f}")

# %%
# The paper's circle and its check
# --------------------------------
# :func:`~rrr_analysis.paper_trajectory` samples the reference at the control period
# (601 poses over 6 s); the check evaluates both determinants and the condition number at
# every sample and the distance to the nearest singular pose of each kind.
t, poses = rrr.paper_trajectory()
check = rrr.check_trajectory(t, poses, params)
print(f"trajectory inside the workspace and clear of singularities: {check.ok}")
print(f"min |det A_n| = {check.min_abs_det_A_normalized:.3f}, "
      f"min |det B_n| = {check.min_abs_det_B_normalized:.3f}, "
      f"max cond(J) = {check.max_condition_number:.2f}")
print(f"nearest singular pose: {check.distances_text()}, at t = "
      f"{check.min_distance_time_s:.2f} s")
assert check.ok

# %%
# Drawn together
# --------------
# Left: det A_n, whose zero contour (black) is the type II locus, where the platform
# gains a degree of freedom.  Right: the dexterity, which falls to 0 at both loci; the
# edge of the coloured region is the type I locus (a chain stretched or folded).
X, Y = np.meshgrid(grid.x_m, grid.y_m)
base = np.array(params.geometry.base)
fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), constrained_layout=True)
panels = [(grid.det_A_normalized, "normalized det A (type II at 0)", "RdBu"),
          (grid.dexterity, "dexterity 1 / cond(J)", "viridis")]
for ax, (field, label, cmap) in zip(axes, panels, strict=True):
    if cmap == "RdBu":
        lim = np.nanmax(np.abs(field))
        mesh = ax.pcolormesh(X, Y, field, cmap=cmap, vmin=-lim, vmax=lim, shading="auto")
        ax.contour(X, Y, np.nan_to_num(field, nan=np.nan), levels=[0.0], colors="k",
                   linewidths=1.0)
    else:
        mesh = ax.pcolormesh(X, Y, field, cmap=cmap, vmin=0, vmax=1, shading="auto")
    fig.colorbar(mesh, ax=ax, label=label)
    ax.plot(poses[:, 0], poses[:, 1], color="orange", lw=2.0, label="paper's circle")
    ax.plot(base[:, 0], base[:, 1], "k^", ms=8, label="base joints $A_i$")
    ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal")
    ax.legend(loc="lower right", fontsize=8)
axes[0].set_title("Type II singularity map, phi = 0")
axes[1].set_title("Dexterity, phi = 0")
plt.show()
