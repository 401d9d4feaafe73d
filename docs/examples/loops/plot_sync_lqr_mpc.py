"""
LQR, SYNC-LQR and SYNC-MPC against NONSYNC
==========================================

Does coupling the actuators through their synchronization errors help, once each
actuator already has a good loop?  The registered laws of
:data:`rrr_analysis.LAWS <rrr_analysis.controllers.LAWS>` include optimal-feedback
answers to the paper's question: ``LQR`` (a discrete LQR with integral action per
motor), ``SYNC-LQR`` (one LQR on the three motors whose cost adds ``lqr.sync_weight``
times each pairwise error (e_i - e_j)^2) and their constrained MPC twins ``MPC`` and
``SYNC-MPC``.  This example runs them through
:func:`rrr_analysis.simulate` on the paper's case 2, beside NONSYNC, then sweeps the
synchronization weight with softer tracking weights, where the coupling has room to act.
"""

# %%
# Five laws on case 2
# -------------------
import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr

laws = ("NONSYNC", "LQR", "SYNC-LQR", "MPC", "SYNC-MPC")
runs = {law: rrr.simulate("2", rrr.make_law(law)) for law in laws}
print(f"{'law':9s} {'RMS platform (mm)':>18s} {'RMS sync (mrad)':>16s} {'max |V| (V)':>12s}")
for law, r in runs.items():
    m = r.metrics()
    print(f"{law:9s} {m['rms_platform_error_mm']:18.4f} {1e3 * m['rms_sync_error_rad']:16.3f} "
          f"{m['max_voltage_V']:12.3f}")
solve = 1e3 * np.asarray(runs["SYNC-MPC"].internals["solve_time_s"])
print(f"SYNC-MPC QP solve time: median {np.median(solve):.2f} ms, "
      f"99th percentile {np.percentile(solve, 99):.2f} ms, "
      f"{int(np.sum(runs['SYNC-MPC'].internals['fallback']))} fallbacks")

fig, ax = plt.subplots(figsize=(8, 3.8), constrained_layout=True)
for law, r in runs.items():
    ax.semilogy(r.t, 1e3 * np.max(np.abs(r.sync_error), axis=1), label=law)
ax.set(xlabel="t (s)", ylabel="max |e_i - e_j| (mrad)",
       title="Case 2: synchronization error of the optimal-feedback laws")
ax.legend(ncol=3, fontsize=8)
plt.show()

# %%
# With the default weights the coupling changes little: the per-motor loops are already
# tight.

r_lqr, r_sync = runs["LQR"].metrics(), runs["SYNC-LQR"].metrics()
print(f"SYNC-LQR / LQR, default weights: RMS sync error x"
      f"{r_sync['rms_sync_error_rad'] / r_lqr['rms_sync_error_rad']:.3f}")

# %%
# Softer tracking, stronger coupling
# ----------------------------------
# With ``lqr.q_angle = 100`` and no integral state, the sweep of ``lqr.sync_weight``
# (0 is the uncoupled LQR) shows what the coupling buys.
weights = [0.0, 1e2, 1e3, 1e4, 1e5]
soft = {"control.lqr.q_angle": 100.0, "control.lqr.q_integral": 0.0}
rows = []
for w in weights:
    m = rrr.simulate("2", "SYNC-LQR", **soft, **{"control.lqr.sync_weight": w}).metrics()
    rows.append((m["rms_platform_error_mm"], 1e3 * m["rms_sync_error_rad"]))
    print(f"sync_weight {w:8.0f}: RMS platform {rows[-1][0]:.3f} mm, "
          f"RMS sync {rows[-1][1]:.3f} mrad")
rows = np.array(rows)
print(f"from weight 0 to {weights[-1]:.0e} the RMS sync error falls by "
      f"{100 * (1 - rows[-1, 1] / rows[0, 1]):.0f} %")
assert rows[-1, 1] < rows[0, 1]

fig, ax = plt.subplots(figsize=(7, 3.8), constrained_layout=True)
x = np.array(weights[1:])
ax.semilogx(x, rows[1:, 1], "o-", label="RMS sync error (mrad)")
ax.semilogx(x, rows[1:, 0], "s-", label="RMS platform error (mm)")
ax.axhline(rows[0, 1], color="C0", ls=":", label="weight 0 (uncoupled): sync")
ax.axhline(rows[0, 0], color="C1", ls=":", label="weight 0 (uncoupled): platform")
ax.set(xlabel="lqr.sync_weight (-)", ylabel="RMS error (mrad, mm)",
       title="SYNC-LQR, soft tracking weights: the coupling at work")
ax.legend(fontsize=8)
plt.show()
