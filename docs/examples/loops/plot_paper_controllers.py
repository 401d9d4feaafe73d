"""
The paper's three controllers on the disturbed case
===================================================

The paper compares a per-actuator sliding-mode controller (NONSYNC), a fuzzy
synchronization controller (SYNC1) and the SMC with a PID neural network on the
synchronization errors (SYNC2) under load torques on all three actuators (its case 2).
This example runs all three through :func:`rrr_analysis.simulate` on the decoupled plant
and compares the tracking error of each actuator, the pairwise synchronization errors
e_i - e_(i+1) that SYNC1 and SYNC2 are designed to shrink, and the platform's position
error, with the numbers of :meth:`~rrr_analysis.SimulationResult.metrics`.
"""

# %%
# Three runs
# ----------
import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr

scenario = rrr.get_scenario("2")
print(f"case 2: {rrr.CASES['2'].description}")
laws = ("NONSYNC", "SYNC1", "SYNC2")
runs = {law: rrr.simulate(scenario, law) for law in laws}
keys = ("rms_platform_error_mm", "final_platform_error_mm", "rms_sync_error_rad",
        "max_voltage_V", "energy_J")
print(f"{'law':8s}" + "".join(f"{k:>26s}" for k in keys))
for law, r in runs.items():
    m = r.metrics()
    print(f"{law:8s}" + "".join(f"{m[k]:26.4g}" for k in keys))
best = min(laws, key=lambda law: runs[law].metrics()["rms_platform_error_mm"])
print(f"lowest RMS platform error: {best}")

# %%
# The built-in plots
# ------------------
# :meth:`~rrr_analysis.SimulationResult.plot` draws one kind of signal on given axes:
# here the joint tracking errors of each law, on a shared scale.
fig, axes = plt.subplots(1, 3, figsize=(12, 3.5), sharey=True, constrained_layout=True)
for ax, (law, r) in zip(axes, runs.items(), strict=True):
    r.plot("errors", ax=ax)
    ax.set_title(law)
fig.suptitle("Case 2: joint tracking errors e_i = theta_ref,i - theta_i")
plt.show()

# %%
# Synchronization and platform errors
# -----------------------------------
# :attr:`~rrr_analysis.SimulationResult.sync_error` holds (e1 - e2, e2 - e3, e3 - e1);
# its largest magnitude over the three pairs is drawn, beside the platform's position
# error.
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
for law, r in runs.items():
    ax1.plot(r.t, 1e3 * np.max(np.abs(r.sync_error), axis=1), label=law)
    ax2.plot(r.t, 1e3 * r.platform_error_m, label=law)
ax1.set(ylabel="max |e_i - e_j| (mrad)", title="Synchronization error")
ax2.set(xlabel="t (s)", ylabel="|p - p_ref| (mm)", title="Platform position error",
        yscale="log")
ax1.legend()
plt.show()

# %%
# What the numbers say
# --------------------
# Each law's RMS errors against NONSYNC's.  Under the paper's gains the PID network of
# SYNC2 does not shrink the synchronization error of the SMC it rides on, while SYNC1's
# fuzzy PD does; the gains, not the coupling, are the difference (the tuned laws,
# ``NONSYNC-TUNED`` and ``SYNC2-TUNED`` in
# :data:`rrr_analysis.LAWS <rrr_analysis.controllers.LAWS>`, are compared in
# :doc:`../optimal/plot_tracking_bound`).
ref = runs["NONSYNC"].metrics()
for law in ("SYNC1", "SYNC2"):
    m = runs[law].metrics()
    platform = m["rms_platform_error_mm"] / ref["rms_platform_error_mm"]
    sync = m["rms_sync_error_rad"] / ref["rms_sync_error_rad"]
    print(f"{law}: RMS platform error x{platform:.2f}, RMS sync error x{sync:.2f} "
          f"of NONSYNC's")
assert runs["SYNC1"].metrics()["rms_sync_error_rad"] < ref["rms_sync_error_rad"]
assert runs["SYNC2"].metrics()["rms_sync_error_rad"] >= ref["rms_sync_error_rad"]
