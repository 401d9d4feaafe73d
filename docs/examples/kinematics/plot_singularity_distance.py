"""
Distance to the nearest singularity along the circle
====================================================

A determinant tells whether a pose is singular; it does not tell how far the robot is
from trouble, in millimetres, which is what a designer choosing a reference or a
disturbance budget needs.  :func:`rrr_analysis.distance_to_singularity` gives, for each
pose, the Euclidean distance (at the pose's own orientation) to the nearest type I pose
(a chain stretched or folded: the workspace boundary) and type II pose (the platform
uncontrollable).  This example follows both distances, the normalized determinants and
the condition number along the paper's circle, then rotates the platform and asks which
orientations keep the circle clear.
"""

# %%
# Along the paper's circle
# ------------------------
# 61 poses, one every 0.1 s of the 6 s reference.
import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr

params = rrr.RobotParams.paper()
t, poses = rrr.paper_trajectory()
t, poses = t[::10], poses[::10]
d_I, d_II = rrr.distance_to_singularity(poses, params)
m = rrr.singularity_measures(poses, params)
k = np.argmin(np.minimum(d_I, d_II))
print(f"nearest singular pose: {1e3 * min(d_I[k], d_II[k]):.1f} mm at t = {t[k]:.1f} s "
      f"({'type I' if d_I[k] <= d_II[k] else 'type II'}); "
      f"the type II locus stays {1e3 * d_II.min():.1f} mm away or more")
print(f"cond(J) between {m.condition_number.min():.2f} and {m.condition_number.max():.2f}")

fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True,
                               constrained_layout=True)
ax1.plot(t, 1e3 * d_I, label="type I (boundary)")
ax1.plot(t, 1e3 * d_II, label="type II")
ax1.set(ylabel="distance (mm)", title="Distance to the nearest singular pose, phi = 0")
ax1.legend()
ax2.plot(t, np.abs(m.det_A_normalized), label="|det A_n| (type II at 0)")
ax2.plot(t, np.abs(m.det_B_normalized), label="|det B_n| (type I at 0)")
ax2.plot(t, m.condition_number, label="cond(J diag(1, 1, 1/L))")
ax2.set(xlabel="t (s)", ylabel="measure (-)")
ax2.legend(fontsize=8)
plt.show()

# %%
# Rotating the platform
# ---------------------
# The same circle flown at a constant orientation phi between -0.8 and 0.8 rad.  For each,
# the smallest distance of each kind over the circle and the worst condition number.  A
# pose outside the workspace has no distance (NaN), and the whole orientation counts as
# infeasible.
phis = np.linspace(-0.8, 0.8, 17)
rows = []
for phi in phis:
    q = poses.copy()
    q[:, 2] = phi
    inside = rrr.classify_pose(q, params) != "unreachable"
    if not inside.all():
        rows.append((phi, np.nan, np.nan, np.nan))
        continue
    dI, dII = rrr.distance_to_singularity(q, params)
    rows.append((phi, dI.min(), dII.min(), rrr.singularity_measures(q, params)
                 .condition_number.max()))
rows = np.array(rows)
for phi, a, b, c in rows:
    print(f"phi = {phi:+.2f} rad: type I {1e3 * a:6.1f} mm, type II {1e3 * b:6.1f} mm, "
          f"max cond {c:5.2f}")
worst = rows[np.nanargmax(rows[:, 3])]
q = poses.copy()
q[:, 2] = worst[0]
det_A_worst = rrr.singularity_measures(q, params).det_A_normalized
det_worst = np.abs(det_A_worst).min()
print(f"det A_n along the circle at that orientation: {det_A_worst.min():+.3f} to "
      f"{det_A_worst.max():+.3f}")
print(f"worst conditioning at phi = {worst[0]:+.2f} rad: cond(J) up to {worst[3]:.1f} and "
      f"|det A_n| down to {det_worst:.3f}, yet the nearest type II pose at that "
      f"orientation is {1e3 * worst[2]:.0f} mm away")
assert np.isclose(worst[0], -0.5) and worst[3] > 10 and worst[2] > 0.1
assert det_A_worst.max() < 0 or det_A_worst.min() > 0  # no sign change: no type II pose
best = rows[np.nanargmax(np.fmin(rows[:, 1], rows[:, 2]))]
print(f"largest clearance within the sweep at phi = {best[0]:+.2f} rad: "
      f"{1e3 * min(best[1], best[2]):.1f} mm")
assert rows[phis == 0.0, 1] == d_I.min()

fig, ax = plt.subplots(figsize=(7, 3.8), constrained_layout=True)
ax.plot(rows[:, 0], 1e3 * rows[:, 1], "o-", label="type I")
ax.plot(rows[:, 0], 1e3 * rows[:, 2], "s-", label="type II")
ax.axvline(0.0, color="gray", lw=0.8, ls=":")
ax.set(xlabel="platform orientation phi (rad)", ylabel="min distance on the circle (mm)",
       title="Clearance of the paper's circle against its orientation")
ax.legend(loc="upper left")
ax_c = ax.twinx()
ax_c.semilogy(rows[:, 0], rows[:, 3], "k--", lw=1.0)
ax_c.set_ylabel("max cond(J) (-), dashed")
plt.show()

# %%
# A distance at fixed orientation measures only that orientation: near phi = -0.5 rad,
# det A keeps one sign along the circle but comes close to 0, the exact type II poses of
# that orientation stay far, and the Jacobian is nonetheless ill-conditioned.  Read the
# distances beside the condition number, not alone.
