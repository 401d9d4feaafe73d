"""SYNC-LQR on the multibody plant: the time-varying LQR scheduled along the trajectory."""

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

import rrr_analysis as rrr
from rrr_analysis.controllers import ControlSettings, LQRSettings
from rrr_analysis.controllers.lqr import cost_matrices
from rrr_analysis.controllers.tvlqr import ScheduledLQRLaw, riccati_backward, schedule
from rrr_analysis.trajectories import CircleTrajectory


@pytest.fixture(scope="module")
def plant():
    return rrr.make_plant("multibody")


@pytest.fixture(scope="module")
def sched(plant):
    return schedule(plant, CircleTrajectory(), 0.01, 4)


def test_backward_riccati_converges_to_the_stationary_gain():
    """With constant matrices, the gain far from the end is python-control's dlqr gain."""
    rng = np.random.default_rng(1)
    A = np.eye(4) + 0.1 * rng.standard_normal((4, 4))
    B = rng.standard_normal((4, 2))
    Q, R = np.diag([1.0, 2.0, 3.0, 4.0]), np.diag([0.5, 1.5])
    n = 400
    K = riccati_backward(np.repeat(A[None], n + 1, 0), np.repeat(B[None], n + 1, 0),
                         np.repeat(Q[None], n + 1, 0), R, np.zeros((4, 4)))
    K_inf = control.dlqr(A, B, Q, R)[0]
    assert_allclose(K[0], K_inf, rtol=1e-8, atol=1e-10)
    # the last gain sees the zero terminal cost: one step of the recursion from P = 0
    assert_allclose(K[-1], np.linalg.solve(R + B.T @ Q @ B * 0, B.T @ (Q * 0) @ A), atol=1e-12)


def test_schedule_is_the_linearized_step_of_the_plant(plant, sched):
    """Ad, Bd of the schedule against central differences of the simulator's own step
    (RK4 over the period) at the operating point.  The ZOH of the linearization and the
    sensitivity of the flow differ by the change of the linearization over the period
    along the moving reference: 1 % (A), 2 % (B) of each row's largest entry."""
    symp = plant.symbolic_step(0.01)
    step = lambda x, v: np.asarray(symp.step(x, np.r_[v, 0, 0, 0], symp.constants)).ravel()  # noqa: E731
    k = 2
    x0, v0 = sched["x_r"][k], sched["v_ff"][k]
    nx = plant.nx
    h = 1e-6
    Ad_fd = np.column_stack([(step(x0 + h * e, v0) - step(x0 - h * e, v0)) / (2 * h)
                             for e in np.eye(nx)])
    Bd_fd = np.column_stack([(step(x0, v0 + 1e-4 * e) - step(x0, v0 - 1e-4 * e)) / 2e-4
                             for e in np.eye(3)])
    A, B = sched["A"][k], sched["B"][k]
    scale = np.abs(Ad_fd).max(axis=1, keepdims=True) + 1e-12
    assert_allclose(A[:nx, :nx] / scale, Ad_fd / scale, atol=1.2e-2)
    bscale = np.abs(Bd_fd).max(axis=1, keepdims=True) + 1e-12
    assert_allclose(B[:nx] / bscale, Bd_fd / bscale, atol=2.5e-2)
    # the integral row: z integrates the joint angles' change with the pose, dt J
    from rrr_analysis.kinematics import inverse_jacobian

    J = inverse_jacobian(x0[:3])
    assert_allclose(A[nx:, :3], 0.01 * J, rtol=1e-6, atol=1e-9)
    assert_allclose(A[nx:, nx:], np.eye(3))


def test_operating_points_hold_the_reference(plant, sched):
    """The feedforward voltage at the operating point makes the plant's rhs give the
    reference acceleration (the inverse dynamics is right)."""
    pose, vel, acc = CircleTrajectory().sample(np.arange(5) * 0.01)
    for k in range(5):
        xdot = plant.evaluate_rhs(sched["x_r"][k], np.r_[sched["v_ff"][k], 0, 0, 0])
        assert_allclose(sched["x_r"][k][:3], pose[k], atol=1e-15)
        assert_allclose(xdot[3:6], acc[k], rtol=1e-6, atol=1e-9)


def test_stage_cost_is_the_decoupled_cost_at_the_joints():
    """With the joint angles equal to the state's first three (J = I), the angle block of
    the multibody cost is the decoupled cost's (same q_angle, same pairwise sync form)."""
    s = LQRSettings(q_angle=3.0, sync_weight=7.0, q_rate=2.0, q_integral=5.0)
    C = np.zeros((3, 9))
    C[:, :3] = np.eye(3)
    Q = ScheduledLQRLaw.stage_cost(C, s, sync=True)
    Qd, _ = cost_matrices(s, gear_ratio=1.0, sync=True)
    angle = [0, 4, 8]
    assert_allclose(Q[:3, :3], Qd[np.ix_(angle, angle)])
    assert_allclose(Q[3:6, 3:6], Qd[np.ix_([1, 5, 9], [1, 5, 9])])
    assert_allclose(Q[9:, 9:], Qd[np.ix_([3, 7, 11], [3, 7, 11])])
    assert_allclose(ScheduledLQRLaw.stage_cost(C, s, sync=False)[:3, :3], 3.0 * np.eye(3))


def test_measured_state_recovers_the_platform_rate(plant):
    """pose' from the motor speeds through the kinematic Jacobian is the state's pose'."""
    law = ScheduledLQRLaw(ControlSettings())
    law.params, law.mode, law.N = plant.params, plant.settings["mode"], plant.gear_ratio
    x = np.r_[0.52, 0.36, 0.01, 0.02, -0.03, 0.1, 0.5, -0.2, 0.1]
    y = plant.evaluate_output(x, np.zeros(6))
    om = y[[plant.output_index(f"omega_m{i}") for i in (1, 2, 3)]]
    meas = rrr.controllers.Measurement(None, om, x[6:], x[:3])
    assert_allclose(law.measured_state(meas), x, rtol=1e-10, atol=1e-12)


def test_sync_lqr_on_the_multibody_plant_tracks():
    """Through simulate: SYNC-LQR is scheduled on the multibody plant, holds the voltage
    limit, and tracks far better than NONSYNC, in platform and in sync error."""
    law = rrr.make_law("SYNC-LQR")
    r = rrr.simulate("3", law, duration_s=1.0)
    base = rrr.simulate("3", "NONSYNC", duration_s=1.0).metrics()
    m = r.metrics()
    assert law.scheduled and law.K.shape == (100, 3, 12)
    assert np.abs(r.voltage).max() <= 24.0 + 1e-12
    assert m["rms_platform_error_mm"] < 0.5 * base["rms_platform_error_mm"]
    assert m["rms_sync_error_rad"] < 0.5 * base["rms_sync_error_rad"]
    assert m["final_platform_error_mm"] < 0.05
    assert_allclose(r.voltage_track + r.voltage_sync, law_voltage(r), atol=1e-12)


def law_voltage(r):
    """The law's unsaturated voltage is v_track + v_sync; where unsaturated it is applied."""
    v = r.voltage.copy()
    return np.where(r.saturated, r.voltage_track + r.voltage_sync, v)


def test_sync_lqr_needs_the_run_length_on_the_multibody_plant(plant):
    from rrr_analysis.controllers import LawContext
    from rrr_analysis.errors import ConfigError

    ctx = LawContext(params=plant.params, plant_name="multibody", gear_ratio=130.0,
                     dt_s=0.01, control_period_s=0.01, substeps=1, v_max_V=24.0,
                     trajectory=CircleTrajectory(), settings=ControlSettings(),
                     plant_factory=lambda: plant)
    with pytest.raises(ConfigError, match="n_steps"):
        ScheduledLQRLaw(ControlSettings()).reset(ctx)


def test_the_sync_weight_couples_the_actuators_on_the_multibody_plant():
    """With a soft tracking weight the pairwise sync cost does what it says: the RMS sync
    error of the run from the 30 mm offset halves (measured: 41.7 -> 21.9 mrad)."""
    def run(w):
        law = ScheduledLQRLaw(ControlSettings.from_dict(
            {"lqr": {"sync_weight": w, "q_angle": 1e2, "q_integral": 0.0}}))
        return rrr.simulate("3", law, duration_s=1.0)

    plain, coupled = run(0.0), run(1e5)
    assert np.all(plain.voltage_sync == 0)
    assert np.abs(coupled.voltage_sync).max() > 0.1
    sync = [r.metrics()["rms_sync_error_rad"] * 1e3 for r in (plain, coupled)]
    assert sync[1] < 0.7 * sync[0]
    assert sync == pytest.approx([41.7, 21.9], rel=0.01)  # the README quotes them
