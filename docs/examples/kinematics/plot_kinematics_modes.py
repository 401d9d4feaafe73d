"""
Inverse and forward kinematics: working modes and assembly modes
================================================================

A 3-RRR has two kinds of multiplicity.  One pose of the platform has up to 2^3 = 8
inverse-kinematic solutions, the *working modes* (each elbow to the left or right of the
line A_i C_i); one set of actuated angles has up to 6 *assembly modes*, the real roots of
the forward kinematics.  A controller that measures only the motor angles relies on the
platform staying in one assembly, so it matters how many there are and how far apart
they lie.  This example draws all eight working modes of the paper's start pose with
:func:`rrr_analysis.inverse_kinematics_full`, then every assembly of the working mode's
angles with :func:`rrr_analysis.forward_kinematics_all`, and counts assemblies over a
sample of the workspace.
"""

# %%
# Drawing a robot
# ---------------
# The base joints A_i and the platform joints c_i (in the platform frame) come from the
# robot's :class:`~rrr_analysis.Geometry`; the elbows B_i follow from the actuated angles.
import itertools

import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr

params = rrr.RobotParams.paper()
geo = params.geometry
A = np.array(geo.base)
c_local = np.array(geo.platform)
l1 = np.array(geo.link1)


def draw(ax, pose, theta, color="C0", alpha=1.0, label=None):
    """Links 1 (A->B), links 2 (B->C) and the platform triangle of one configuration."""
    x, y, phi = pose
    R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    C = np.array([x, y]) + c_local @ R.T
    B = A + l1[:, None] * np.c_[np.cos(theta), np.sin(theta)]
    for i in range(3):
        ax.plot(*np.c_[A[i], B[i]], color=color, lw=2.5, alpha=alpha)
        ax.plot(*np.c_[B[i], C[i]], color=color, lw=1.2, alpha=alpha)
    ax.fill(C[:, 0], C[:, 1], color=color, alpha=0.3 * alpha, label=label)
    ax.plot(A[:, 0], A[:, 1], "k^", ms=6)
    ax.plot(B[:, 0], B[:, 1], "o", color=color, ms=3, alpha=alpha)


# %%
# Eight working modes of one pose
# -------------------------------
# The paper's initial pose (0.5 m, 0.35 m, 0 rad).  The toolkit's default mode is
# (+1, +1, +1).
pose = np.array([0.5, 0.35, 0.0])
modes = list(itertools.product((1, -1), repeat=3))
fig, axes = plt.subplots(2, 4, figsize=(12, 6), sharex=True, sharey=True,
                         constrained_layout=True)
for ax, mode in zip(axes.flat, modes, strict=True):
    ik = rrr.inverse_kinematics_full(pose, params, mode=mode)
    m = rrr.singularity_measures(pose, params, mode=mode)
    draw(ax, pose, ik.theta, color="C3" if mode == (1, 1, 1) else "C0")
    ax.set_title(f"mode {mode}\ncond(J) = {float(m.condition_number):.2f}", fontsize=9)
    ax.set_aspect("equal")
    print(f"mode {mode}: theta = {np.round(np.degrees(ik.theta), 1)} deg, "
          f"det A_n = {float(m.det_A_normalized):+.3f}, "
          f"det B_n = {float(m.det_B_normalized):+.3f}")
for ax in axes[-1]:
    ax.set_xlabel("x (m)")
for ax in axes[:, 0]:
    ax.set_ylabel("y (m)")
fig.suptitle("The eight inverse-kinematic solutions of the pose (0.5 m, 0.35 m, 0)")
plt.show()

# %%
# Every assembly of the working mode's angles
# -------------------------------------------
# The same three motor angles close the loops in more than one way.  Each assembly is
# checked for its working mode (:func:`~rrr_analysis.working_mode`) and kind
# (:func:`~rrr_analysis.classify_pose`); Newton from a nearby guess
# (:func:`~rrr_analysis.forward_kinematics`) finds the one the robot is in.
theta = rrr.inverse_kinematics(pose, params)
assemblies = rrr.forward_kinematics_all(theta, params)
newton = rrr.forward_kinematics(theta, guess=pose + 0.01, params=params)
print(f"{len(assemblies)} assemblies for theta = {np.round(np.degrees(theta), 1)} deg")
fig, ax = plt.subplots(figsize=(6, 5.5), constrained_layout=True)
for k, q in enumerate(assemblies):
    mode = tuple(int(v) for v in rrr.working_mode(q, theta, params))
    gap = np.linalg.norm(q[:2] - pose[:2])
    print(f"  assembly {k}: x = {q[0]:.4f} m, y = {q[1]:.4f} m, "
          f"phi = {np.degrees(q[2]):+.2f} deg, mode {mode}, "
          f"{rrr.classify_pose(q, params)}, {1e3 * gap:.1f} mm from the start pose")
    draw(ax, q, theta, color=f"C{k}", label=f"assembly {k}: phi = {np.degrees(q[2]):+.1f} deg")
assert len(assemblies) == 2
working = np.argmin(np.linalg.norm(assemblies - pose, axis=1))
assert np.allclose(assemblies[working], newton, atol=1e-9)
print(f"Newton from the guess lands on assembly {working}")
ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal",
       title="Forward kinematics: all assemblies of one theta")
ax.legend(fontsize=8, loc="upper right")
plt.show()

# %%
# How many assemblies, over the workspace
# ---------------------------------------
# For the start pose the answer is two.  Over the whole workspace it is not always: 600 poses are
# drawn at random in the base's box with any orientation; the reachable ones
# (:func:`~rrr_analysis.classify_pose`) are taken to their mode (+1, +1, +1) angles and
# back through the forward kinematics (one batched call).
rng = np.random.default_rng(0)
n = 600
sample = np.c_[rng.uniform(0.0, 1.0, n), rng.uniform(-0.1, 0.9, n),
               rng.uniform(-np.pi, np.pi, n)]
sample = sample[rrr.classify_pose(sample, params) != "unreachable"]
print(f"{len(sample)} of {n} poses reachable in mode (+1, +1, +1)")
thetas = rrr.inverse_kinematics(sample, params)
counts = np.array([len(s) for s in rrr.forward_kinematics_all(thetas, params)])
values, freq = np.unique(counts, return_counts=True)
for v, f in zip(values, freq, strict=True):
    print(f"{v} assemblies: {f} of {len(counts)} poses")
assert counts.min() >= 1 and counts.max() <= 6
fig, ax = plt.subplots(figsize=(6, 3), constrained_layout=True)
ax.bar(values, freq)
ax.set(xlabel="number of real assemblies", ylabel="poses", xticks=range(0, 7),
       title=f"Assembly modes over {len(counts)} reachable random poses")
plt.show()
