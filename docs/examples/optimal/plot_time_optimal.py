"""
Time-optimal motion along the circle
====================================

How fast could the robot fly the paper's circle if the only limits were its amplifiers
and motors?  :func:`rrr_analysis.optimal.time_optimal` takes any trajectory as a
geometric path and finds the minimum time to traverse it from rest to rest, with the
motors' electrics and the voltage, current and speed limits, on a free-final-time
transcription (multiple shooting on the simulator's own exact ZOH step, the period a
variable).  This example solves one revolution on the decoupled plant, reads which limit
is active where, and plays the voltages back through :func:`rrr_analysis.simulate`.
The decoupled plant has no link or platform inertia (only the rotors), so its time is a
property of the motors, not of the mechanism; the README's table gives the multibody
figure, whose collocation solve takes tens of seconds.
"""

# %%
# One revolution, rest to rest
# ----------------------------
import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr

circle = rrr.CircleTrajectory()  # the paper's: 30 mm radius, 6 s a revolution
plant = rrr.make_plant("decoupled")
fast = rrr.optimal.time_optimal(circle, plant, n_intervals=200)
paper_period = 2 * np.pi / circle.omega_rad_s
print(f"IPOPT: {fast.stats['status']}, {fast.stats['iterations']} iterations, "
      f"{fast.stats['wall_s']:.2f} s")
print(f"minimum time {1e3 * fast.duration_s:.2f} ms, "
      f"{paper_period / fast.duration_s:.0f} x faster than the paper's {paper_period:.0f} s")
print("limits:", fast.limits)
print("share of samples at each limit:",
      {k: round(v, 3) for k, v in fast.active.items()})
replay = fast.playback()
print(f"played back through rrr.simulate: max |i| = {np.abs(replay.current).max():.4f} A, "
      f"RMS platform error {1e3 * replay.metrics()['rms_platform_error_mm']:.3g} um")
assert np.abs(replay.current).max() <= fast.limits["i_max_A"] * (1 + 1e-6)

# %%
# Progress and speed along the path
# ---------------------------------
# ``progress`` is the fraction of the path reached at each sample; its rate times the
# circumference is the platform's speed.
length = 2 * np.pi * circle.radius_m
speed = np.gradient(fast.progress, fast.t) * length
print(f"peak platform speed {speed.max():.2f} m/s at t = {1e3 * fast.t[speed.argmax()]:.2f} ms "
      f"(the paper's: {circle.radius_m * circle.omega_rad_s * 1e3:.1f} mm/s)")
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True,
                               constrained_layout=True)
ax1.plot(1e3 * fast.t, fast.progress)
ax1.set(ylabel="path progress (-)", title="Time-optimal revolution of the circle")
ax2.plot(1e3 * fast.t, speed)
ax2.set(xlabel="t (ms)", ylabel="platform speed (m/s)")
plt.show()

# %%
# Against the limits
# ------------------
# Each motor's voltage, current and shaft speed as a fraction of its limit: the optimum
# rides the current limit (the torque), and the voltage and speed never bind.
x = fast.state  # theta_m1..3, omega_m1..3, i1..3
fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
series = [(fast.voltage, fast.limits["v_max_V"], "V / v_max", True),
          (x[:, 6:9], fast.limits["i_max_A"], "i / i_max", False),
          (x[:, 3:6], fast.limits["omega_max_rad_s"], "omega_m / omega_max", False)]
for ax, (values, limit, label, held) in zip(axes, series, strict=True):
    for j in range(3):
        if held:
            ax.step(1e3 * fast.t[:-1], values[:, j] / limit, where="post", label=f"motor {j + 1}")
        else:
            ax.plot(1e3 * fast.t, values[:, j] / limit, label=f"motor {j + 1}")
    ax.axhline(1, color="r", lw=0.8)
    ax.axhline(-1, color="r", lw=0.8)
    ax.set(ylabel=f"{label} (-)", ylim=(-1.1, 1.1))
axes[0].legend(ncol=3, fontsize=8)
axes[0].set_title("Inputs and states against their limits")
axes[-1].set_xlabel("t (ms)")
plt.show()
for name, (values, limit, _, _) in zip(("voltage", "current", "speed"), series, strict=True):
    print(f"max |{name}| / limit: {np.abs(values).max() / limit:.3f}")
assert np.abs(fast.voltage).max() < fast.limits["v_max_V"]
assert np.abs(x[:, 3:6]).max() < fast.limits["omega_max_rad_s"]
