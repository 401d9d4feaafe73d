"""
Singularity-aware point-to-point motion
=======================================

The straight line between two reachable poses may cross a singularity: there the
platform gains a degree of freedom the motors cannot hold, and a trajectory planner
must go around.  :func:`rrr_analysis.optimal.point_to_point` moves the platform from
rest to rest with the least copper loss (or in the least time), with both normalized
determinants held above a margin.  This example takes the library's demonstration pair
:data:`~rrr_analysis.optimal.point_to_point.DEMO_START` ->
:data:`~rrr_analysis.optimal.point_to_point.DEMO_GOAL`,
whose straight line crosses the type II locus, plans minimum-energy moves of two
durations on the decoupled plant, and checks the margins along their playback.
"""

# %%
# The straight line first
# -----------------------
import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr
from rrr_analysis import optimal

start, goal = np.array(optimal.DEMO_START), np.array(optimal.DEMO_GOAL)
s = np.linspace(0.0, 1.0, 201)
line = start + s[:, None] * (goal - start)
det_line = rrr.singularity_measures(line).det_A_normalized
print(f"straight line {start} -> {goal}: det A_n from {det_line.min():+.3f} to "
      f"{det_line.max():+.3f}; it changes sign: {bool(det_line.min() < 0 < det_line.max())}")

# %%
# Two minimum-energy moves
# ------------------------
# The default margin holds ``|det A_n|`` and ``|det B_n|`` above 0.05.
moves = {T: optimal.point_to_point(start, goal, duration_s=T) for T in (0.1, 0.2)}
assert moves[0.1].limits["delta_II"] == moves[0.1].limits["delta_I"] == 0.05
for T, mv in moves.items():
    played = mv.playback()  # through rrr.simulate
    m = rrr.singularity_measures(played.pose)
    print(f"{1e3 * T:.0f} ms: {mv.stats['status']} in {mv.stats['iterations']} iterations "
          f"({mv.stats['wall_s']:.2f} s), copper loss {1e3 * mv.stats['energy_J']:.4f} mJ, "
          f"min |det A_n| along the playback {np.abs(m.det_A_normalized).min():.4f}, "
          f"share of samples at the type II margin {mv.active['delta_II']:.3f}")
    assert np.abs(m.det_A_normalized).min() >= mv.limits["delta_II"] * (1 - 1e-6)
ratio = moves[0.1].stats["energy_J"] / moves[0.2].stats["energy_J"]
print(f"halving the duration costs {ratio:.1f} x the energy")
# the two paths, compared at the same fraction of their motion
frac = np.linspace(0, 1, 101)
paths = [np.c_[[np.interp(frac, mv.t / mv.t[-1], mv.pose[:, i]) for i in range(2)]].T
         for mv in moves.values()]
print(f"the two paths differ by at most {1e3 * np.abs(paths[0] - paths[1]).max():.2f} mm "
      f"at the same fraction of the motion")

# %%
# The paths over the type II map
# ------------------------------
# The map at the pair's orientation, phi = 0, zoomed on the pair.
grid = rrr.fixed_orientation_map(phi_rad=0.0, resolution=150,
                                 bounds=(0.6, 0.9, 0.45, 0.8))
X, Y = np.meshgrid(1e3 * grid.x_m, 1e3 * grid.y_m)
fig, ax = plt.subplots(figsize=(6.5, 6), constrained_layout=True)
mesh = ax.pcolormesh(X, Y, grid.det_A_normalized, cmap="RdBu", vmin=-0.5, vmax=0.5,
                     shading="auto")
fig.colorbar(mesh, ax=ax, label="normalized det A (-)")
ax.contour(X, Y, grid.det_A_normalized, levels=[0.0], colors="k", linewidths=1.5)
ax.plot(1e3 * line[:, 0], 1e3 * line[:, 1], "k--", label="straight line")
for (T, mv), style in zip(moves.items(), [dict(lw=5, alpha=0.5), dict(lw=1.5)],
                         strict=True):
    ax.plot(1e3 * mv.pose[:, 0], 1e3 * mv.pose[:, 1], **style,
            label=f"min energy, {1e3 * T:.0f} ms")
ax.plot(1e3 * start[0], 1e3 * start[1], "ko", label="start")
ax.plot(1e3 * goal[0], 1e3 * goal[1], "kx", ms=10, label="goal")
ax.set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal",
       title="Going around the type II locus (black)")
ax.legend(fontsize=8, loc="lower right")
plt.show()

# %%
# The margins along the motion
# ----------------------------
fig, ax = plt.subplots(figsize=(8, 3.8), constrained_layout=True)
ax.plot(s, det_line, "k--", label="straight line")
for T, mv in moves.items():
    tau = mv.t / mv.t[-1]
    ax.plot(tau, rrr.singularity_measures(mv.pose).det_A_normalized,
            label=f"min energy, {1e3 * T:.0f} ms")
for sign in (1, -1):
    ax.axhline(sign * moves[0.1].limits["delta_II"], color="r", lw=0.8, ls=":")
ax.axhline(0, color="k", lw=0.5)
ax.set(xlabel="fraction of the motion (-)", ylabel="normalized det A (-)",
       title="Type II measure along the moves (red: the margin)")
ax.legend(fontsize=8)
plt.show()
