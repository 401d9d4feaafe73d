"""
The tracking bound: the best any controller could do
====================================================

An RMS error means little without a yardstick.  :func:`rrr_analysis.optimal.best_tracking`
solves the whole run as one optimal-control problem (multiple shooting on the simulator's
own step, voltage, current and speed limits, the disturbance known in advance and the
model exact), so no causal controller on the same plant, sample time and limits can
track better.  This example computes the bound on the paper's case 2 (decoupled plant),
checks that its voltages played back through :func:`rrr_analysis.simulate` give the
predicted error, and measures the paper's laws, their tuned versions and the LQR
against it.
"""

# %%
# The bound
# ---------
import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr

bound = rrr.optimal.best_tracking("2")
b_rms = bound.metrics()["rms_platform_error_mm"]
print(f"IPOPT: {bound.stats['status']} in {bound.stats['iterations']} iterations, "
      f"{bound.stats['wall_s']:.2f} s")
print(f"bound: RMS platform error {b_rms:.4f} mm")
print("share of samples at each limit:", bound.active)
replay = bound.playback()  # the optimal voltages through rrr.simulate (an OpenLoopLaw)
assert np.isclose(replay.metrics()["rms_platform_error_mm"], b_rms, rtol=1e-6)
e0 = 1e3 * np.linalg.norm(replay.pose[0, :2] - replay.pose_ref[0, :2])
after = 1e3 * replay.platform_error_m[1:].max()
print(f"the bound's platform error after the first sample: at most {after:.2e} mm")
print(f"initial offset {e0:.2f} mm; that sample alone gives an RMS of "
      f"{e0 / np.sqrt(len(replay.t)):.4f} mm over {len(replay.t)} samples")

# %%
# The laws against it
# -------------------
laws = ("NONSYNC", "SYNC1", "SYNC2", "NONSYNC-TUNED", "SYNC2-TUNED", "LQR")
runs = {law: rrr.simulate("2", law) for law in laws}
ratio = {law: r.metrics()["rms_platform_error_mm"] / b_rms for law, r in runs.items()}
for law in laws:
    print(f"{law:14s} RMS platform error {runs[law].metrics()['rms_platform_error_mm']:7.3f}"
          f" mm = {ratio[law]:6.2f} x the bound")
assert min(ratio.values()) >= 1 - 1e-9  # nothing beats the bound

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4), constrained_layout=True,
                               gridspec_kw={"width_ratios": [2, 1]})
for law in ("NONSYNC", "SYNC1", "NONSYNC-TUNED"):
    ax1.semilogy(runs[law].t, 1e3 * runs[law].platform_error_m, label=law)
floor = 1e-6  # mm: the bound's error is drawn clipped at this floor
ax1.semilogy(replay.t, np.maximum(1e3 * replay.platform_error_m, floor), "k", lw=2,
             label=f"bound (OPTIMAL), clipped at {floor:g} mm")
ax1.set(xlabel="t (s)", ylabel="|p - p_ref| (mm)", ylim=(1e-6, 100),
        title="Case 2: platform error against the bound")
ax1.legend(fontsize=8)
ax2.barh(list(laws), [ratio[law] for law in laws])
ax2.axvline(1.0, color="k", lw=1)
ax2.set(xscale="log", xlabel="RMS platform error / bound (-)",
        title="How far from the best possible")
plt.show()

# %%
# What the optimum does
# ---------------------
# The bound's voltages beside the tuned SMC's: both remove the initial offset within a
# few samples, the optimum with the disturbance known in advance.
for name, r in (("bound", replay), ("NONSYNC-TUNED", runs["NONSYNC-TUNED"])):
    k = int(np.argmax(1e3 * r.platform_error_m < 0.1))
    print(f"{name}: platform error first below 0.1 mm at sample {k} (t = {r.t[k]:.2f} s)")
    assert k <= 5
fig, ax = plt.subplots(figsize=(8, 3.5), constrained_layout=True)
ax.step(bound.t[:-1], bound.voltage[:, 0], where="post", label="V1, bound")
ax.step(runs["NONSYNC-TUNED"].t[:-1], runs["NONSYNC-TUNED"].voltage[:, 0], where="post",
        ls="--", label="V1, NONSYNC-TUNED")
ax.set(xlabel="t (s)", ylabel="voltage (V)", xlim=(0, 0.2),
       title="The first 0.2 s of the optimal and tuned voltages")
ax.legend()
plt.show()
