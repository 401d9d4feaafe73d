"""
The sliding-mode loop in python-control
=======================================

The paper's SMC (eq. (12), di/dt neglected) is, once the reference terms are moved into a
feedforward, a static state feedback V = F x + G r on each motor's state x = (theta, w, i).
Broken at the plant input, the loop L = -F (sI - A)^-1 B is an ordinary LTI system, and
python-control answers the questions a control researcher asks of it: where are the
closed-loop poles of the loop sampled at the paper's 10 ms, and how much gain can the
loop lose or gain before it goes unstable?  This example builds the loop with
``rrr_analysis.analysis.smc.smc_loop``, samples it with python-control's own
``sample_system``, draws its Bode and Nyquist plots, and checks the margins against
``rrr_analysis.analysis.smc.loop_analysis`` (what ``rrr-smc-analysis`` and
:func:`rrr_analysis.full_analysis` report).
"""

# %%
# The loop, continuous and sampled
# --------------------------------
import control
import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr
from rrr_analysis.analysis import smc

params = rrr.RobotParams.paper()
dt = 0.01  # s, the paper's control period
loop = smc.smc_loop(params.motor)  # designed on and acting on the nominal motor
L = control.ss(loop.A, loop.B, -loop.F, 0, inputs="V", outputs="-V_fb")
Ld = control.sample_system(L, dt, method="zoh")
gm, pm, _, w_pc, w_gc, _ = control.stability_margins(Ld)
print(f"design poles -C, -K: {loop.design_poles} 1/s")
poles = smc.closed_loop_poles(loop, dt)
print("sampled closed-loop poles (s-equivalents ln z / dt): "
      + ", ".join(f"{p.real:.2f}{p.imag:+.2f}j" for p in poles) + " 1/s")
print(f"sampled loop: gain margin {gm:.4f} ({20 * np.log10(gm):.3f} dB) at "
      f"{w_pc:.3f} rad/s, phase margin {pm:.2f} deg at {w_gc:.4f} rad/s")
assert 1 < gm < 1.05  # barely above 1
report = smc.loop_analysis(loop, dt)
assert np.isclose(gm, report["sampled_margins"]["gain_margin"], rtol=1e-6)
print(f"loop_analysis agrees: gain margin {report['sampled_margins']['gain_margin']:.4f}; "
      f"continuous loop: {report['margins']['gain_margin']:.4f}")

# %%
# Bode and Nyquist
# ----------------
# The continuous loop and the ZOH loop at 10 ms; the sampled loop's frequency response
# ends at the Nyquist frequency pi / dt.
omega = np.logspace(-3, np.log10(np.pi / dt) - 1e-3, 600)
fig = plt.figure(figsize=(9, 5.5))
control.bode_plot([L, Ld], omega, label=["continuous", f"ZOH, dt = {dt * 1e3:.0f} ms"],
                  display_margins=False, title="Open SMC loop broken at the motor voltage")
fig.axes[0].set_ylabel("|L| (-)")
fig.axes[1].set_ylabel("phase of L (deg)")
fig.axes[1].set_xlabel("frequency (rad/s)")
plt.show()

# %%
# The gain margin is barely above 1: the Nyquist curve passes within
# ``stability_margin`` of the critical point -1.  The curve is drawn for positive
# frequencies up to pi / dt (solid) and mirrored for negative ones (dashed); the right
# panel zooms on the critical point.
w_ny = np.logspace(-3, np.log10(np.pi / dt) - 1e-3, 4000)
Lj = np.squeeze(control.frequency_response(Ld, w_ny).complex)
fig, axes = plt.subplots(1, 2, figsize=(11, 5), constrained_layout=True)
for ax, (xlim, ylim) in zip(axes, [((-1.6, 0.4), (-1.0, 1.0)),
                                   ((-1.08, -0.92), (-0.08, 0.08))], strict=True):
    ax.plot(Lj.real, Lj.imag, color="C0", label="L(exp(j w dt)), w > 0")
    ax.plot(Lj.real, -Lj.imag, ls="--", color="C0", alpha=0.5, label="w < 0")
    ax.plot([-1], [0], "r+", ms=12, mew=2, label="-1")
    ax.plot([-1 / gm], [0], "kx", ms=8, label=f"phase crossover, -1/{gm:.4f}")
    ax.set(xlim=xlim, ylim=ylim, xlabel="Re L (-)", ylabel="Im L (-)", aspect="equal")
axes[0].set_title("Nyquist plot of the sampled SMC loop")
axes[1].set_title("Close to the critical point")
axes[1].legend(loc="lower left", fontsize=8)
plt.show()
print(f"least distance of the sampled loop from -1: "
      f"{report['sampled_margins']['stability_margin']:.4f}")

# %%
# What the thin margin means: motor mismatch
# ------------------------------------------
# The law cancels the back-EMF with the nominal Kb.  A true motor whose Kb is a few per
# cent lower loses the loop: ``smc.mismatch_loop`` builds the
# loop on the true motor, and the sampled spectral radius crosses 1.
factors = np.linspace(0.95, 1.05, 201)
radius = np.array([smc.sampled_spectral_radius(smc.mismatch_loop(params, "Kb", f), dt)
                   for f in factors])
limit = factors[np.argmax(radius < 1)]
print(f"the sampled loop is stable for a true Kb from {limit:.4f} x nominal on "
      f"(grid of 0.0005)")
assert 0.95 < limit < 1  # a few per cent
fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
ax.plot(factors, radius)
ax.axhline(1.0, color="r", lw=0.8)
ax.axvline(limit, color="k", ls=":", label=f"limit ~ {limit:.4f}")
ax.set(xlabel="true Kb / nominal Kb (-)", ylabel="spectral radius max |z| (-)",
       title="Sampled SMC loop under back-EMF mismatch")
ax.legend()
plt.show()
