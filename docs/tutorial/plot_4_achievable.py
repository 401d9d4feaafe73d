"""
What is achievable
==================

How good could any controller be? On the toolkit's own CasADi plants, optimal control
answers that exactly: with the disturbance known in advance and the model exact, the best
open-loop voltages over the whole run bound every causal controller on the same plant,
sample time and limits. The same machinery gives the fastest motion along a path and a
rest-to-rest motion that keeps clear of singularities.
"""

# %%
# The tracking bound
# ------------------
# :func:`rrr_analysis.optimal.best_tracking` poses the whole 6 s run as one multiple-shooting
# problem on the plant's own step function (the same ZOH the simulator uses), with voltage,
# current and speed limits at every sample, and solves it with IPOPT. Its playback through
# :func:`rrr_analysis.simulate` reproduces the prediction.

import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr

bound = rrr.optimal.best_tracking("2")
best = bound.metrics()["rms_platform_error_mm"]
print(f"bound on case 2: RMS platform error {best:.3f} mm "
      f"({bound.stats['iterations']} IPOPT iterations, {bound.stats['status']})")
for law in rrr.CONTROLLERS:
    mm = rrr.simulate("2", law).metrics()["rms_platform_error_mm"]
    print(f"{law:8s} {mm:7.3f} mm = {mm / best:5.2f} x the bound")

# %%
# On the decoupled plant the bound is the 30 mm offset of the first sample alone
# (``30 / sqrt(601)`` mm): the motors reach the reference within one sample and stay on it.
# NONSYNC and SYNC2 are an order of magnitude away from it, SYNC1 about twice.

print(f"30 / sqrt(601) = {30 / np.sqrt(601):.3f} mm")
replay = bound.playback()
print(f"playback through simulate: {replay.metrics()['rms_platform_error_mm']:.3f} mm")

fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
ax.step(bound.t[:-1], bound.voltage, where="post", label=["motor 1", "motor 2", "motor 3"])
ax.legend()
ax.set(xlabel="t [s]", ylabel="voltage [V]", title="The optimal voltages, case 2")

# %%
# Time-optimal motion along a path
# --------------------------------
# :func:`rrr_analysis.optimal.time_optimal` takes any trajectory as a geometric path and
# finds the minimum time to traverse it from rest to rest within the motors' limits, on a
# free-final-time transcription. The decoupled model has no link inertia, so its times are
# short; the multibody plant's (the README gives them) are the ones to read.

fast = rrr.optimal.time_optimal(rrr.CircleTrajectory(), rrr.make_plant("decoupled"))
at_bound = {k: f"{v:.0%} of the intervals" for k, v in fast.active.items() if v > 0}
print(f"one revolution of the paper's circle: {1e3 * fast.duration_s:.2f} ms "
      f"(the paper takes 6 s); at their bound: {at_bound}")

# %%
# Rest-to-rest motion clear of singularities
# ------------------------------------------
# :data:`rrr_analysis.optimal.DEMO_START` and :data:`~rrr_analysis.optimal.DEMO_GOAL` are
# two poses whose straight line crosses the type II singularity locus. The minimum-energy
# move between them keeps both normalized Jacobian determinants above a margin.

move = rrr.optimal.point_to_point(rrr.optimal.DEMO_START, rrr.optimal.DEMO_GOAL, 0.1)
straight = np.linspace(rrr.optimal.DEMO_START, rrr.optimal.DEMO_GOAL, 50)
det_straight = [rrr.singularity_measures(p).det_A_normalized for p in straight]
det_move = [rrr.singularity_measures(p).det_A_normalized for p in move.pose]
print(f"straight line: det A_n from {min(det_straight):.3f} to {max(det_straight):.3f} "
      "(crosses zero)")
print(f"optimal move: min |det A_n| = {np.min(np.abs(det_move)):.3f}, "
      f"energy {move.stats['energy_J']:.2e} J")
path_figure = rrr.optimal.plot_path(move)  # figures outside pyplot: save with savefig
margin_figure = rrr.optimal.plot_margins(move)

plt.show()  # when run as a script: pyplot's figures; the toolkit's own are saved with savefig
