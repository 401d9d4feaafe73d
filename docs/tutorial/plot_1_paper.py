"""
Reproducing the paper from scratch
==================================

This page walks through the paper, *Synchronization controller for a 3-RRR parallel
manipulator* (Nguyen, Ha, Dinh, Marco, IJPEM 2018), one layer at a time: the robot of its
Table 1, the kinematics and the singularities, the workspace and the reference circle,
the DC motors and the closed-chain dynamics, the three controllers (NONSYNC, SYNC1,
SYNC2) through its test cases, the analysis of the sliding-mode loop, the learning-rate
condition of eq. (34), and finally the paper's own claims judged from the runs.

Every number printed below is computed when this page is built.
"""

# %%
# The robot
# ---------
# :meth:`rrr_analysis.RobotParams.paper` holds Table 1 (motor constants, link lengths and
# masses) and the base and platform geometry the paper draws but does not tabulate (an
# equilateral base of side 1 m and a platform of circumradius 0.2 m; see "Theory" for the
# choices). A pose is ``(x [m], y [m], phi [rad])`` of the platform's centre in the base
# frame.

import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr

params = rrr.RobotParams.paper()
print(params.motor)
print("links l1, l2:", params.geometry.link1, params.geometry.link2, "m")

# %%
# Inverse kinematics gives the three actuated angles of a pose (closed form, in the
# working mode ``(+1, +1, +1)``); the full solution adds the passive angles, so the robot
# can be drawn.


def draw_robot(ax, pose, params, **style):
    """Draw the three RRR chains and the platform at a pose (a helper of this page)."""
    geo = params.geometry
    sol = rrr.inverse_kinematics_full(pose, params=params)
    base = np.asarray(geo.base)
    elbow = base + np.c_[np.cos(sol.theta), np.sin(sol.theta)] * np.asarray(geo.link1)[:, None]
    c, s = np.cos(pose[2]), np.sin(pose[2])
    tip = pose[:2] + np.asarray(geo.platform) @ np.array([[c, s], [-s, c]])
    for a, b, p in zip(base, elbow, tip, strict=True):
        ax.plot(*np.c_[a, b, p], "-o", ms=3, **style)
    ax.fill(*tip.T, alpha=0.3, **style)
    return sol


pose = np.array([0.5, 0.35, 0.0])
fig, ax = plt.subplots(figsize=(5, 4.5), layout="constrained")
sol = draw_robot(ax, pose, params, color="C0")
ax.set(xlabel="x [m]", ylabel="y [m]", title="The paper's robot at (0.5 m, 0.35 m, 0 rad)",
       aspect="equal")
print("theta [rad]:", np.round(sol.theta, 4))

# %%
# Forward kinematics solves the loop-closure equations for the pose: Newton's method from a
# guess gives the nearest assembly, and :func:`rrr_analysis.forward_kinematics_all` every
# real assembly mode (the roots of a polynomial in the platform angle).

theta = sol.theta
print("FK from a nearby guess:", np.round(rrr.forward_kinematics(theta, guess=pose + 0.01), 6))
assemblies = rrr.forward_kinematics_all(theta)
print(f"{len(assemblies)} real assembly modes for these joint angles")

# %%
# Jacobians and singularities
# ---------------------------
# Differentiating the loop closure gives ``A pose_dot + B theta_dot = 0``. Where ``det B``
# vanishes the robot loses a degree of freedom (type I, a leg stretched or folded); where
# ``det A`` vanishes it gains one (type II, the platform can move with the motors locked).
# The normalized determinants are dimensionless, so their thresholds mean the same on any
# robot.

A, B = rrr.jacobians(pose, theta)
m = rrr.singularity_measures(pose)
print(f"det A_n = {m.det_A_normalized:.3f}, det B_n = {m.det_B_normalized:.3f}, "
      f"cond(J) = {m.condition_number:.3f}, pose is {rrr.classify_pose(pose)}")

# %%
# The workspace and the reference circle
# --------------------------------------
# At a fixed orientation, the map shows where every chain reaches and how close each point
# is to a singularity. The paper's reference is a circle about (0.5, 0.35) m, once around in
# 6 s, sampled at 10 ms; its cases start the platform 30 mm away from it.

grid = rrr.fixed_orientation_map(phi_rad=0.0, resolution=120)
t, poses = rrr.paper_trajectory()
check = rrr.check_trajectory(t, poses)
print(rrr.get_scenario("1").trajectory)
print(f"reachable area {grid.reachable_area_m2:.3f} m^2; circle inside: "
      f"{check.inside_workspace}, crosses a singularity: {check.crosses_singularity}, "
      f"nearest singularity {1e3 * check.min_distance_m:.1f} mm away")

fig, ax = plt.subplots(figsize=(5.5, 4.5), layout="constrained")
detA = np.where(grid.reachable, grid.det_A_normalized, np.nan)
mesh = ax.pcolormesh(grid.x_m, grid.y_m, np.abs(detA), shading="auto", cmap="viridis")  # [iy, ix]
fig.colorbar(mesh, label="|det A_n| [-] (0: type II singular)")
ax.plot(poses[:, 0], poses[:, 1], "r-", lw=2, label="the paper's circle")
ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="Workspace at phi = 0")
ax.legend(loc="upper right", fontsize=8)

# %%
# The plants
# ----------
# The paper controls each motor as an independent DC motor with a load torque, eqs. (5)-(6):
# the *decoupled* plant, driving the joint directly (gear ratio 1, as in the paper). The
# toolkit also has the closed-chain *multibody* plant, the links' and platform's inertia
# coupled through the constraints; its motors drive the joints through a gear (ratio 130
# by default, the inertia match on the trajectory; ``gear_ratio`` sets it), which is why its
# voltages are much larger than the decoupled plant's. The motor's exact zero-order-hold
# discretization is what the sampled controllers see.

A_motor = rrr.motor_matrices(params.motor)[0]
poles = np.sort(np.linalg.eigvals(A_motor).real)
print("poles of one motor, state (theta, omega, i) [1/s]:", np.round(poles, 1))
print("time constants [ms]:", np.round(-1e3 / poles[:2], 3))
Ad, Bd = rrr.motor_zoh(params.motor, 0.01)
print("eigenvalues of its 10 ms ZOH step:", np.round(np.sort(np.linalg.eigvals(Ad).real), 6))
# %%
# Both of the motor's transients die within one 10 ms sample: at the paper's sample time the
# motor is, to the controller, almost a pure integrator (one eigenvalue at 1, the others
# near 0). This is why the SMC, designed in continuous time, does a fraction of what it was
# designed for (see the loop analysis below).

print("task-space inertia of the closed chain at the pose [kg; kg m; kg m^2 for phi-phi]:")
print(np.round(rrr.mass_matrix(pose), 3))

# %%
# The three controllers
# ---------------------
# NONSYNC is the sliding-mode controller of eq. (12) per motor; SYNC1 adds a fuzzy (ANFIS)
# synchronization term, SYNC2 a PID neural network whose learning rate follows eq. (34).
# :func:`rrr_analysis.simulate` runs a law through a scenario on the scenario's plant. The
# paper has two test cases, an ideal one and one with load torques; the toolkit adds two of
# its own, the same disturbance on the multibody plant (case 3) and with the motors
# differing from the model the laws are designed on (case 4):

for key in rrr.CASES:
    print(f"case {key}: {rrr.get_scenario(key).title}")

runs = {law: rrr.simulate("2", law) for law in rrr.CONTROLLERS}
for law, run in runs.items():
    mt = run.metrics()
    print(f"{law:8s} RMS platform error {mt['rms_platform_error_mm']:6.2f} mm, "
          f"RMS sync error {1e3 * mt['rms_sync_error_rad']:6.1f} mrad")

fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
for law, run in runs.items():
    ax.plot(run.t, 1e3 * run.platform_error_m, label=law)
ax.set(xlabel="t [s]", ylabel="platform error [mm]", yscale="log",
       title="Case 2: the three controllers")
ax.legend()

# %%
# The sliding-mode loop in python-control
# ---------------------------------------
# The SMC designed in continuous time is run at the paper's 10 ms sample. The sampled loop
# around one motor has a tiny gain margin: the design is close to instability, and its
# closed-loop poles are far from the designed -2 and -10 1/s.

loop = rrr.full_analysis(params, tracking=False)["loop"]
margins = loop["sampled_margins"]
print(f"sampled loop: gain margin {margins['gain_margin']:.4f}, "
      f"phase margin {margins['phase_margin_deg']:.1f} deg")
print("designed poles [1/s]:", loop["design_poles_per_s"])
print("sampled closed-loop poles, s-equivalent [1/s]:",
      np.round([complex(*p) for p in loop["sampled_poles_s_equivalent_per_s"]], 2))

# %%
# So the paper's SMC, designed in continuous time, is at 10 ms a different and nearly
# unstable loop. This, more than any missing synchronization, is what the comparison of the
# controllers measures: the next pages show a law designed on the sampled motor, and the
# optimal-feedback laws, tracking an order of magnitude better than NONSYNC.
#
# The learning-rate condition of eq. (34)
# ---------------------------------------
# Eq. (34) picks SYNC2's learning rate so that the Lyapunov function V2 cannot increase. Its
# prediction is an identity of the formula; what the run realizes means something only
# beside baselines (NONSYNC, and SYNC2 without learning).

report, run = rrr.lyapunov_check(2)
print(f"realized dV2 <= 0 on {report.realized_nonpositive_fraction:.1%} of the steps")

# %%
# The paper's claims
# ------------------
# The comparison report judges the paper's claims of section 4 from the metrics of the
# runs, each against the case without its cause. ``rrr-report --case all`` writes the same
# report from the command line; :func:`rrr_analysis.report.build.build_report` is the
# function behind it. Most claims fail: SYNC2 tracks worse than NONSYNC because eq. (34)
# drives the PIDNN's hidden weights to their guard (see "Theory"), and at the paper's sample
# time none of the three laws settles within the 1 mm band.

import json  # noqa: E402
import tempfile  # noqa: E402

from rrr_analysis.report.build import build_report  # noqa: E402

with tempfile.TemporaryDirectory() as out:
    build_report(out, formats=("html",))
    claims = json.load(open(f"{out}/metrics.json"))["claims"]
for claim in claims:
    verdict = {True: "HOLDS", False: "FAILS", None: "not judged"}[claim["verdict"]]
    print(f"{verdict:10s} {claim['claim']}\n{'':10s} ({claim['evidence']})")

plt.show()  # when run as a script (the figures made with pyplot)
