"""
Your own robot
==============

Everything in the toolkit takes a :class:`rrr_analysis.RobotParams`: the geometry (base
joints, link lengths, platform joints, working mode), the motors and the masses. The
paper's robot is one of them. This page builds another from TOML, maps its workspace and
its singularities, checks a reference against it, and runs the paper's controllers on it.
"""

# %%
# A robot in TOML
# ---------------
# Every key is optional and overrides the paper's value; a wrong key, type or value is a
# :class:`rrr_analysis.ConfigError` that names it. Here: a larger base (1.2 m side), longer
# links, a smaller platform, and a different motor (a higher-resistance motor with equal
# torque and back-EMF constants, as an ideal DC motor has in SI units).

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr

ROBOT = """
[geometry]
base     = [[0.0, 0.0], [1.2, 0.0], [0.6, 1.0392304845413265]]
link1    = [0.5, 0.5, 0.5]
link2    = [0.7, 0.7, 0.7]
platform = [[-0.12990381, -0.075], [0.12990381, -0.075], [0.0, 0.15]]
[motor]
Kt = 0.05
Kb = 0.05
Ra = 1.2
La = 2e-4
J  = 2.0e-5
b  = 1.0e-5
[masses]
link1 = 1.0
link2 = 1.4
platform = 1.2
"""

path = Path(tempfile.mkdtemp()) / "robot.toml"
path.write_text(ROBOT)
robot = rrr.RobotParams.from_toml(path)
print(robot.motor)
assert rrr.RobotParams.from_toml(path) == robot  # frozen and hashable: models cache on it

# %%
# A wrong value is caught at once, with its key:

try:
    rrr.RobotParams.from_dict({"geometry": {"link1": [0.5, -0.5, 0.5]}})
except rrr.ConfigError as error:
    print("ConfigError:", error)

# %%
# Its workspace and singularities
# -------------------------------
# The map at a fixed orientation gives, at every point, whether all three chains reach it
# and the normalized determinants of the two Jacobians: type I singularities where
# ``det B_n`` vanishes, type II where ``det A_n`` does.

paper_map = rrr.fixed_orientation_map(phi_rad=0.0, resolution=120)
robot_map = rrr.fixed_orientation_map(robot, phi_rad=0.0, resolution=120)
print(f"reachable area at phi = 0: paper {paper_map.reachable_area_m2:.3f} m^2, "
      f"this robot {robot_map.reachable_area_m2:.3f} m^2")
print(f"share of the reachable area near type II (|det A_n| < 0.01): "
      f"paper {paper_map.type_II_fraction():.3f}, this robot {robot_map.type_II_fraction():.3f}")

fig, axes = plt.subplots(1, 2, figsize=(9, 4), sharey=True, layout="constrained")
maps = {"the paper's robot": paper_map, "your robot": robot_map}
for ax, (name, grid) in zip(axes, maps.items(), strict=True):
    detA = np.where(grid.reachable, np.abs(grid.det_A_normalized), np.nan)
    mesh = ax.pcolormesh(grid.x_m, grid.y_m, detA, shading="auto", vmin=0, vmax=2)  # [iy, ix]
    ax.contour(grid.x_m, grid.y_m, np.where(grid.reachable, grid.det_A_normalized, np.nan),
               levels=[0.0], colors="r")
    ax.set(title=name, xlabel="x [m]", aspect="equal")
axes[0].set_ylabel("y [m]")
fig.colorbar(mesh, ax=axes, label="|det A_n| [-]; red: type II locus")

# %%
# A reference of its own
# ----------------------
# The paper's circle is centred on the paper's workspace. For this robot, centre it on the
# new base's centroid and check it: inside the workspace, and how far from a singularity.

centre = np.mean(np.asarray(robot.geometry.base), axis=0)
circle = rrr.CircleTrajectory(centre_m=tuple(centre), radius_m=0.05)
scenario = rrr.get_scenario("2").replace(trajectory=circle,
                                         initial_pose=(centre[0] + 0.08, centre[1], 0.0))
check = scenario.check_workspace(robot)
print(f"inside: {check.inside_workspace}, crosses a singularity: {check.crosses_singularity}, "
      f"nearest singularity {1e3 * check.min_distance_m:.0f} mm away")

# %%
# Its controllers
# ---------------
# The laws read the nominal motor from the robot they are given, so the SMC's equivalent
# control of eq. (12) is this motor's. Run the paper's three on the new robot, on the
# decoupled plant (the paper's model) and on the closed-chain multibody plant.

for plant in ("decoupled", "multibody"):
    for law in rrr.CONTROLLERS:
        run = rrr.simulate(scenario.replace(plant=plant), law, params=robot)
        m = run.metrics()
        print(f"{plant:9s} {law:8s} RMS platform error {m['rms_platform_error_mm']:7.2f} mm, "
              f"max voltage {m['max_voltage_V']:6.2f} V")

fig, ax = plt.subplots(figsize=(5, 4.5), layout="constrained")
ax.plot(*run.pose_ref[:, :2].T, "k--", label="reference")
ax.plot(*run.pose[:, :2].T, label=f"{run.controller}, multibody plant")
ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="Your robot on its circle")
ax.legend()

plt.show()  # when run as a script: pyplot's figures; the toolkit's own are saved with savefig
