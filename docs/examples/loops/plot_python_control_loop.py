"""
Closing a loop with python-control's own tools
==============================================

The toolkit's plants are CasADi models, but :meth:`rrr_analysis.Plant.nlsys` hands them to
python-control as a ``control.NonlinearIOSystem`` with named signals (inputs ``V1..3``,
``tau_L1..3``; outputs ``theta1..3``, ``theta_m1..3``, ``omega_m1..3``, ``i1..3``), so a
researcher can wire a controller with ``control.interconnect`` and simulate it with
``control.input_output_response`` like any other python-control system.  This example
closes a continuous PD loop on the decoupled plant that way, runs the same PD sampled at
the paper's 10 ms through :func:`rrr_analysis.simulate`, and compares the two through
:meth:`~rrr_analysis.SimulationResult.to_timeresponse` (a python-control
``TimeResponseData``) and :meth:`~rrr_analysis.SimulationResult.to_pandas`.
"""

# %%
# A PD loop in python-control
# ---------------------------
# V = Kp (r - theta) - Kd omega_m / N on each joint, a static system with named signals,
# connected to the plant by name.
import control
import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr

params = rrr.RobotParams.paper()
plant = rrr.make_plant("decoupled", params)
N = plant.gear_ratio
Kp, Kd = 10.0, 0.01  # V/rad, V s/rad
I3 = np.eye(3)
pd = control.ss(np.zeros((0, 0)), np.zeros((0, 9)), np.zeros((3, 0)),
                np.hstack([Kp * I3, -Kp * I3, -Kd / N * I3]),
                inputs=[f"r{j}" for j in (1, 2, 3)] + [f"theta{j}" for j in (1, 2, 3)]
                + [f"omega_m{j}" for j in (1, 2, 3)],
                outputs=["V1", "V2", "V3"], name="pd")
loop = control.interconnect(
    [plant.nlsys(), pd], inplist=["r1", "r2", "r3", "tau_L1", "tau_L2", "tau_L3"],
    outlist=["theta1", "theta2", "theta3", "V1", "V2", "V3"], name="pd_loop",
    ignore_outputs=[f"{s}{j}" for s in ("theta_m", "i") for j in (1, 2, 3)])
print(loop)

# %%
# The paper's reference, in joint space, over 0.5 s from the paper's start pose (30 mm
# off the circle), without disturbance.
duration = 0.5  # s: python-control integrates the fast electrical mode, which costs time
t, poses = rrr.paper_trajectory(duration_s=duration)
theta_ref = rrr.inverse_kinematics(poses, params)
start = rrr.get_scenario("1").initial_pose
x0 = np.zeros(9)
x0[:3] = N * rrr.inverse_kinematics(np.asarray(start), params)  # motor angles, at rest
U = np.vstack([theta_ref.T, np.zeros((3, len(t)))])
cont = control.input_output_response(loop, t, U, X0=x0, solve_ivp_method="LSODA",
                                     solve_ivp_kwargs={"rtol": 1e-6, "atol": 1e-9})
assert cont.success

# %%
# The same PD, sampled, through the toolkit's engine
# --------------------------------------------------
# A control law is an object with ``reset`` and ``step`` (the
# :class:`~rrr_analysis.ControlLaw` protocol); the voltage is held over each 10 ms period.


class SampledPD:
    preview = 0

    def reset(self, context):
        self.v_max = context.v_max_V

    def step(self, k, t, reference, measurement):
        v = Kp * (reference.theta_m - measurement.theta_m) / N - Kd / N * measurement.omega_m
        return np.clip(v, -self.v_max, self.v_max), {}


run = rrr.simulate("1", SampledPD(), duration_s=duration)
tr = run.to_timeresponse()  # python-control's own result type
print(f"to_timeresponse: {type(tr).__name__}, outputs {tr.output_labels}, "
      f"{tr.outputs.shape[1]} samples")
df = run.to_pandas()
print(df[["t_s", "theta1_rad", "theta1_ref_rad", "e1_rad", "V1_V"]].head())

# %%
# Continuous against sampled
# --------------------------
# The joint errors and joint 1's voltage from both over the first 0.1 s (the rest is
# the steady lag of a PD): python-control's continuous loop, and the engine's 10 ms
# loop read from its ``TimeResponseData``.
err_cont = theta_ref - cont.outputs[:3].T
err_samp = theta_ref - tr.outputs[:3].T
rms = lambda e: np.sqrt(np.mean(e[t >= 0.25] ** 2))  # noqa: E731, after the transient
print(f"RMS joint error after 0.25 s: continuous PD {1e3 * rms(err_cont):.2f} mrad, "
      f"sampled PD {1e3 * rms(err_samp):.2f} mrad")
gap = np.abs(cont.outputs[:3] - tr.outputs[:3]).max(axis=0)
print(f"largest difference between the two loops' joint angles: {1e3 * gap.max():.2f} mrad "
      f"at t = {t[np.argmax(gap)]:.2f} s (the transient); after 0.25 s "
      f"{1e3 * gap[t >= 0.25].max():.3f} mrad")

fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
for j in range(3):
    ax1.plot(t, 1e3 * err_cont[:, j], color=f"C{j}", label=f"joint {j + 1}, continuous")
    ax1.plot(tr.time, 1e3 * err_samp[:, j], color=f"C{j}", ls="--",
             label=f"joint {j + 1}, 10 ms")
ax1.set(ylabel="tracking error (mrad)", title="PD loop: python-control vs rrr.simulate")
ax1.legend(ncol=3, fontsize=7)
ax2.plot(t, cont.outputs[3], label="V1, continuous")
ax2.step(tr.time, tr.inputs[0], where="post", label="V1, held over 10 ms")
ax2.set(xlabel="t (s)", ylabel="voltage (V)", xlim=(0, 0.1))
ax2.legend()
plt.show()
