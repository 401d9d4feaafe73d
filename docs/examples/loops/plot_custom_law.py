"""
Writing your own control law
============================

Comparing a new idea with the paper's laws should not mean rewriting a simulator.  Any
object with ``reset(context)`` and ``step(k, t, reference, measurement)`` (the
:class:`rrr_analysis.ControlLaw` protocol) runs through :func:`rrr_analysis.simulate`
on either plant, with the same scenarios, disturbances, saturation and metrics as the
built-in laws.  This example writes a PD law with a model feedforward (the steady-state
voltage of eqs. (5)-(6) along the reference, no inverse dynamics of the mechanism), runs
it on the paper's case 2 beside NONSYNC, registers it by name with
:func:`rrr_analysis.register_law`, and reads its recorded internals.
"""

# %%
# The law
# -------
# V = (Ra / Kt) (J th_r'' + b th_r') + Kb th_r' + Kp e + Kd e',  e = th_r - th, at the
# motor shaft; the motor's nominal parameters come from the run's
# :class:`~rrr_analysis.LawContext`.  The derivative gain stays small: the loop is
# sampled at 10 ms and the motor, all back-EMF damping, reacts within a sample.
import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr


class FeedforwardPD(rrr.ControlLaw):
    preview = 0  # reads no reference sample ahead

    def __init__(self, kp=10.0, kd=0.01):  # V/rad, V s/rad
        self.kp, self.kd = kp, kd

    def reset(self, context):
        m = context.motor  # the nominal motor: the law's model
        self.ra_kt, self.J, self.b, self.Kb = m.Ra / m.Kt, m.J, m.b, m.Kb
        self.v_max = context.v_max_V

    def step(self, k, t, reference, measurement):
        e = reference.theta_m - measurement.theta_m
        de = reference.dtheta_m - measurement.omega_m
        v_ff = (self.ra_kt * (self.J * reference.ddtheta_m + self.b * reference.dtheta_m)
                + self.Kb * reference.dtheta_m)
        v = np.clip(v_ff + self.kp * e + self.kd * de, -self.v_max, self.v_max)
        return v, {"v_ff": v_ff, "saturated": np.abs(v) >= self.v_max}


# %%
# Against NONSYNC on case 2
# -------------------------
# The same law without its feedforward shows what the model buys.


class PlainPD(FeedforwardPD):
    def step(self, k, t, reference, measurement):
        v, rec = super().step(k, t, reference, measurement)
        return np.clip(v - rec["v_ff"], -self.v_max, self.v_max), rec


runs = {"NONSYNC": rrr.simulate("2", "NONSYNC"),
        "FF-PD": rrr.simulate("2", FeedforwardPD()),
        "PD alone": rrr.simulate("2", PlainPD())}
for name, r in runs.items():
    m = r.metrics()
    print(f"{name:9s}: RMS platform error {m['rms_platform_error_mm']:7.3f} mm, after the "
          f"transient max {m['max_platform_error_after_transient_mm']:7.3f} mm, "
          f"RMS sync error {1e3 * m['rms_sync_error_rad']:7.3f} mrad, "
          f"max |V| {m['max_voltage_V']:.3f} V")
ff = runs["FF-PD"].internals["v_ff"]
print(f"recorded feedforward: shape {ff.shape}, up to {np.abs(ff).max():.4f} V")
assert (runs["FF-PD"].metrics()["rms_platform_error_mm"]
        < runs["NONSYNC"].metrics()["rms_platform_error_mm"])

fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
for name, r in runs.items():
    ax1.semilogy(r.t, 1e3 * r.platform_error_m, label=name)
ax1.set(ylabel="|p - p_ref| (mm)", title="Case 2: a short custom law against the paper's SMC")
ax1.legend()
r = runs["FF-PD"]
ax2.step(r.t[:-1], r.voltage[:, 0], where="post", label="V1, FF-PD")
ax2.step(r.t[:-1], ff[:, 0], where="post", ls="--", label="its feedforward")
ax2.set(xlabel="t (s)", ylabel="voltage (V)")
ax2.legend()
plt.show()

# %%
# By name, like the built-in laws
# -------------------------------
# A factory of :class:`~rrr_analysis.ControlSettings` registers the law; ``rrr-report
# --controllers`` and studies can then use it too.
rrr.register_law("FF-PD", lambda settings: FeedforwardPD())
again = rrr.simulate("2", "FF-PD")
assert np.array_equal(again.theta, runs["FF-PD"].theta)
print("the registered law reproduces the object's run bitwise")
