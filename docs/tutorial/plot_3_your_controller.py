"""
Your own controller
===================

A control law is any object with ``reset(context)`` and ``step(k, t, reference,
measurement)`` (the :class:`rrr_analysis.ControlLaw` protocol): no base class and nothing to
register. The engine calls ``reset`` once per run with what the law may know (the nominal
robot, the period, the amplifier's limit: a :class:`rrr_analysis.LawContext`), then ``step``
once per period with the reference and the measurement at the motor shafts; ``step``
returns the three voltages to hold and a record of anything worth keeping.

This page writes a law in about 30 lines, designed on the *sampled* motor (which the
paper's SMC is not), runs it through the paper's cases beside NONSYNC, registers it by
name, and runs it on the multibody plant unchanged.
"""

# %%
# The law
# -------
# At the paper's 10 ms sample the motor's electrical and mechanical transients (about 1 ms)
# are over within one period: to the controller the motor is an integrator,
# ``theta[k+1] ~ theta[k] + dt * g * v[k]`` with ``g`` its steady-state speed per volt. A
# proportional law that removes a fraction ``alpha`` of the error per period is then
# ``v = alpha * e / (dt * g)``. To it we add the voltage that holds the reference's speed
# (feedforward) and a cross-coupling term that pushes each motor towards the others'
# errors (synchronization, the paper's idea).

import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr


class SampledPD:
    """Deadbeat-style P law on the sampled motor, feedforward, cross-coupled sync."""

    preview = 0  # reference samples needed after the current one

    def __init__(self, alpha=0.6, sync=0.3):
        self.alpha, self.sync = alpha, sync

    def reset(self, context):
        m = context.motor
        self.g = m.Kt / (m.Ra * m.b + m.Kt * m.Kb)  # steady-state speed per volt [rad/(V s)]
        self.kp = self.alpha / (context.dt_s * self.g)  # [V/rad]
        self.v_max = context.v_max_V

    def step(self, k, t, reference, measurement):
        e = reference.theta_m - measurement.theta_m  # motor-shaft errors [rad]
        coupled = e - e.mean()  # how far each motor lags the others
        v = reference.dtheta_m / self.g + self.kp * (e + self.sync * coupled)
        return np.clip(v, -self.v_max, self.v_max), {"sync_term_V": self.kp * self.sync
                                                      * coupled}


# %%
# Running it
# ----------
# :func:`rrr_analysis.simulate` takes the law object itself. Compare it with NONSYNC on the
# four cases: case 1 ideal; cases 2 to 4 add the load torques; case 3 runs on the multibody
# plant, whose links and platform load the motors through the closed chain; case 4's motors
# differ from the nominal ones the laws are designed on (J x 1.2, Kt x 0.8, Ra x 1.2).

print("case  NONSYNC [mm]  SampledPD [mm]  (RMS platform error)")
for case in rrr.CASES:
    a = rrr.simulate(case, "NONSYNC").metrics()["rms_platform_error_mm"]
    b = rrr.simulate(case, SampledPD()).metrics()["rms_platform_error_mm"]
    print(f"{case:>4s}  {a:12.3f}  {b:14.3f}")

# %%
# The records of ``step`` land in ``internals`` (stacked per period), and the result plots
# itself.

run = rrr.simulate("2", SampledPD())
print("sync term, shape", run.internals["sync_term_V"].shape,
      f"max {np.abs(run.internals['sync_term_V']).max():.4f} V")
fig = run.plot("errors")

# %%
# How much does the coupling do?
# ------------------------------
# Sweep the sync gain on case 2 and watch the RMS synchronization error (the spread of the
# joint errors) against the RMS platform error.

gains = [0.0, 0.3, 1.0, 3.0]
rows = [rrr.simulate("2", SampledPD(sync=s)).metrics() for s in gains]
fig, ax = plt.subplots(figsize=(5, 3.5), layout="constrained")
ax.plot(gains, [1e3 * r["rms_sync_error_rad"] for r in rows], "o-", label="sync error [mrad]")
ax.plot(gains, [r["rms_platform_error_mm"] for r in rows], "s-", label="platform error [mm]")
ax.set_xscale("symlog", linthresh=0.3)
ax.set(xlabel="sync gain [-]", ylabel="RMS error", title="Case 2: what cross-coupling buys")
ax.legend()
for s, r in zip(gains, rows, strict=True):
    print(f"sync {s:3.1f}: sync error {1e3 * r['rms_sync_error_rad']:.3f} mrad, "
          f"platform error {r['rms_platform_error_mm']:.3f} mm")

# %%
# By name, like the paper's laws
# ------------------------------
# :func:`rrr_analysis.register_law` takes a factory of the scenario's
# :class:`rrr_analysis.ControlSettings`; the law can then be named wherever a law is (in
# :func:`rrr_analysis.simulate`, :func:`rrr_analysis.simulate_batch`, a study's ``laws``).

rrr.register_law("SAMPLED-PD", lambda settings: SampledPD())
multibody = rrr.simulate("2", "SAMPLED-PD", rrr.make_plant("multibody"))
print(f"on the multibody plant: {multibody.metrics()['rms_platform_error_mm']:.3f} mm")

plt.show()  # when run as a script: pyplot's figures; the toolkit's own are saved with savefig
