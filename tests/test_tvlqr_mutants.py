"""SYNC-LQR on the multibody plant against definitions written out here: the stage cost
at the joints, the backward Riccati recursion from the stationary solution at the last
operating point, each actuator's integral gain, the platform rate read through the
context's robot and working mode, and the gain held past the end of the schedule."""

import dataclasses
import re

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

import rrr_analysis as rrr
from rrr_analysis.controllers import ControlSettings, LawContext, LQRSettings
from rrr_analysis.controllers.tvlqr import ScheduledLQRLaw, riccati_backward, schedule
from rrr_analysis.errors import ConfigError
from rrr_analysis.trajectories import CircleTrajectory

DT = 0.01


@pytest.fixture(scope="module")
def plant():
    return rrr.make_plant("multibody")


def _context(plant, n_steps, trajectory=None):
    return LawContext(params=plant.params, plant_name="multibody",
                      gear_ratio=plant.gear_ratio, dt_s=DT, control_period_s=DT, substeps=1,
                      v_max_V=24.0, trajectory=trajectory or CircleTrajectory(),
                      settings=ControlSettings(), plant_factory=lambda: plant,
                      n_steps=n_steps)


@pytest.fixture(scope="module")
def sync_law(plant):
    """SYNC-LQR (the default weights, sync_weight 1e6) reset for a 3-period run."""
    law = ScheduledLQRLaw(ControlSettings())
    law.reset(_context(plant, 3))
    return law


@pytest.fixture(scope="module")
def sched3(plant):
    return schedule(plant, CircleTrajectory(), DT, 3)


def _stage_cost_by_hand(C_theta, s, sync):
    """Q = blockdiag(J' W J, q_rate J' J, q_current I, q_integral I), J = d theta / d pose,
    W = q_angle I (+ sync_weight (3 I - 1 1'), the sum over the pairs of (e_i - e_j)^2)."""
    J = C_theta[:, :3]
    W = s.q_angle * np.eye(3)
    if sync:
        W = W + s.sync_weight * (3 * np.eye(3) - np.ones((3, 3)))
    return scipy.linalg.block_diag(J.T @ W @ J, s.q_rate * J.T @ J, s.q_current * np.eye(3),
                                   s.q_integral * np.eye(3))


def _gains_by_hand(A, B, Q, R):
    """K[k], k = 0..n-1, of the finite-horizon LQR over the points 0..n: P[n] the stationary
    solution of the DARE at the last point (scipy), then backwards
    K[k] = (R + B'P B)^-1 B'P A, P <- Q[k] + A'P A - A'P B K[k]."""
    n = len(A) - 1
    P = scipy.linalg.solve_discrete_are(A[n], B[n], Q[n], R)
    K = [None] * n
    for k in range(n - 1, -1, -1):
        K[k] = np.linalg.solve(R + B[k].T @ P @ B[k], B[k].T @ P @ A[k])
        P = Q[k] + A[k].T @ P @ A[k] - A[k].T @ P @ B[k] @ K[k]
    return np.array(K)


def _assert_rows_close(K, K_ref, rtol):
    """Entries within rtol of their row's largest (the columns mix m, rad and A)."""
    scale = np.abs(K_ref).max(axis=-1, keepdims=True)
    assert_allclose(K / scale, K_ref / scale, rtol=0, atol=rtol)


def test_stage_cost_includes_the_sync_cost_by_default():
    """stage_cost's documented default is sync=True: the pairwise term is in the angle block
    (against the cost written out, on a J with all entries different)."""
    s = LQRSettings(q_angle=3.0, sync_weight=7.0, q_rate=2.0, q_current=0.5, q_integral=5.0)
    C = np.arange(1.0, 28.0).reshape(3, 9) / 10 + np.eye(3, 9)
    assert_allclose(ScheduledLQRLaw.stage_cost(C, s), _stage_cost_by_hand(C, s, True),
                    rtol=1e-13, atol=1e-13)
    assert_allclose(ScheduledLQRLaw.stage_cost(C, s, sync=False),
                    _stage_cost_by_hand(C, s, False), rtol=1e-13, atol=1e-13)


def test_riccati_backward_is_the_textbook_recursion_on_a_time_varying_system():
    """Gains of a 2-state, 1-input system whose matrices change every step, against the
    recursion written out (P_final given)."""
    rng = np.random.default_rng(3)
    n = 4
    A = np.eye(2) + 0.3 * rng.standard_normal((n + 1, 2, 2))
    B = rng.standard_normal((n + 1, 2, 1))
    Q = np.array([np.diag([1.0 + k, 2.0]) for k in range(n + 1)])
    R = np.array([[0.7]])
    P_final = np.array([[3.0, 0.5], [0.5, 1.0]])
    K = riccati_backward(A, B, Q, R, P_final)
    P, K_ref = P_final, []
    for k in range(n - 1, -1, -1):
        Kk = np.linalg.solve(R + B[k].T @ P @ B[k], B[k].T @ P @ A[k])
        P = Q[k] + A[k].T @ P @ A[k] - A[k].T @ P @ B[k] @ Kk
        K_ref.insert(0, Kk)
    assert K.shape == (n, 1, 2)
    assert_allclose(K, np.array(K_ref), rtol=1e-12, atol=1e-14)


def test_riccati_backward_refuses_a_non_square_state_matrix():
    """The gains have one column per state (A's rows): a non-square A is refused, not
    turned into gains, even over a single step (where nothing else would notice)."""
    A = np.ones((2, 2, 3))
    B = np.ones((2, 2, 1))
    Q = np.repeat(np.eye(3)[None], 2, 0)
    with pytest.raises(ValueError):
        riccati_backward(A, B, Q, np.eye(1), np.eye(2))


def test_schedule_samples_the_trajectory_only_at_the_law_periods(plant):
    """schedule reads the trajectory at t = k dt, k = 0..n, and nowhere else (a trajectory
    known only over the run, like a recorded one, must not be asked for more)."""
    circle, asked = CircleTrajectory(), []

    class Recorded:
        def sample(self, t):
            asked.append(np.array(t, dtype=float))
            return circle.sample(t)

    schedule(plant, Recorded(), DT, 2)
    assert_allclose(np.concatenate(asked), [0.0, DT, 2 * DT], rtol=0, atol=1e-15)


@pytest.mark.parametrize("sync", [True, False], ids=["SYNC-LQR", "no-sync"])
def test_reset_gains_are_the_riccati_recursion_from_the_last_point(plant, sched3, sync):
    """K (with the sync cost if sync) and K_track (without it) after reset: the
    backward recursion over the schedule's points 0..3 from the stationary solution of
    the last point's (A, B, Q), all recomputed here.  The last point's model differs from
    its neighbours' by ~1e-5 (B) to ~1e-3 (A, Q) of the gains: the tolerance is 1e-9."""
    law = ScheduledLQRLaw(ControlSettings(), sync=sync)
    law.reset(_context(plant, 3))
    s = law.settings.lqr
    assert s.sync_weight > 0  # the default, so that sync matters
    R = s.r_voltage * np.eye(3)
    A, B, C = sched3["A"], sched3["B"], sched3["C_theta"]
    K_sync = _gains_by_hand(A, B, [_stage_cost_by_hand(c, s, sync) for c in C], R)
    K_plain = _gains_by_hand(A, B, [_stage_cost_by_hand(c, s, False) for c in C], R)
    _assert_rows_close(law.K, K_sync, 1e-9)
    _assert_rows_close(law.K_track, K_plain, 1e-9)
    if sync:  # the two costs give different gains: the checks above tell them apart
        assert np.abs(K_sync - K_plain).max() > 1e-3 * np.abs(K_plain).max()


def test_integral_gains_are_each_actuators_own_integral_gain(sync_law):
    """gains(k)'s kz (the anti-windup's) is K[k][i, 9 + i]: actuator i's gain on its own
    joint's integral state (the state is pose, pose', i, z)."""
    for k in range(3):
        K_track, K, kz = sync_law.gains(k)
        assert_allclose(K, sync_law.K[k], rtol=0, atol=0)
        assert_allclose(K_track, sync_law.K_track[k], rtol=0, atol=0)
        assert_allclose(kz, [K[0, 9], K[1, 10], K[2, 11]], rtol=0, atol=0)
        assert np.all(kz != 0)


def _measurement(plant, x):
    """The sensors' reading of state x, from the plant's own outputs."""
    y = plant.evaluate_output(x, np.zeros(6))
    pick = lambda name: y[[plant.output_index(f"{name}{i}") for i in (1, 2, 3)]]  # noqa: E731
    return rrr.Measurement(pick("theta_m"), pick("omega_m"), x[6:], x[:3])


def test_measured_state_reads_the_rate_with_the_contexts_robot_and_mode():
    """With a robot other than the paper's (longer actuated links) in a working mode other
    than its own default (chain 1 elbow flipped), reset keeps both and the platform rate
    from the motor speeds is the state's: the paper's robot or the default mode give
    another kinematic Jacobian."""
    params = dataclasses.replace(rrr.RobotParams.paper(),
                                 geometry=rrr.Geometry(link1=(0.45, 0.45, 0.45)))
    plant = rrr.make_plant("multibody", params, mode=(-1, 1, 1))
    assert params.geometry.mode == (1, 1, 1)
    law = ScheduledLQRLaw(ControlSettings())
    law.reset(dataclasses.replace(_context(plant, 1), params=params))
    x = np.r_[law.x_r[0][:3] + [0.01, -0.005, 0.02], 0.02, -0.03, 0.1, 0.5, -0.2, 0.1]
    assert_allclose(law.measured_state(_measurement(plant, x)), x, rtol=1e-10, atol=1e-12)


def test_step_past_the_schedule_holds_the_last_gain(plant, sync_law):
    """A step beyond the 3 periods the law planned for uses the last period's operating
    point and gain (k = 2): V = clip(V_ff[2] - K[2] (x - x_r[2], z)), written out."""
    law = sync_law
    law.z = np.zeros(3)
    x = law.x_r[2] + np.r_[1e-5, -2e-5, 1e-5, 1e-4, 0, -1e-4, 0.01, 0, -0.01]
    meas = _measurement(plant, x)
    ref = rrr.Reference({"theta_m": np.repeat(meas.theta_m[None], 20, 0)}, 0, 0)
    dx = np.r_[x - law.x_r[2], np.zeros(3)]
    v = law.v_ff[2] - law.K[2] @ dx
    assert np.abs(v).max() < 24.0  # unsaturated, so the clip is the identity
    for k in (3, 10):
        law.z = np.zeros(3)
        voltage, record = law.step(k, k * DT, ref, meas)
        assert_allclose(voltage, v, rtol=1e-9, atol=1e-9)
        assert_allclose(record["v_track_V"], law.v_ff[2] - law.K_track[2] @ dx,
                        rtol=1e-9, atol=1e-9)


def test_missing_run_length_message_says_what_the_law_needs(plant):
    """The error a user reads when the context has no n_steps, word for word."""
    ctx = dataclasses.replace(_context(plant, 3), n_steps=None)
    msg = ("law 'SYNC-LQR': on the multibody plant it plans over the whole run and needs "
           "the context's n_steps")
    with pytest.raises(ConfigError, match=f"^{re.escape(msg)}$"):
        ScheduledLQRLaw(ControlSettings()).reset(ctx)


def test_on_the_decoupled_plant_it_is_the_time_invariant_sync_lqr():
    """Off the multibody plant nothing is scheduled: the run is LQRLaw(sync=True)'s, voltage
    for voltage, with its constant 12-state gain."""
    law, plain = ScheduledLQRLaw(ControlSettings()), rrr.controllers.LQRLaw(sync=True)
    runs = [rrr.simulate(1, a, duration_s=0.05) for a in (law, plain)]
    assert not law.scheduled and repr(law) == "ScheduledLQRLaw(sync=True)"
    assert_allclose(law.K, plain.K, rtol=0, atol=0)
    assert_allclose(runs[0].voltage, runs[1].voltage, rtol=0, atol=0)
    assert np.abs(runs[0].voltage).max() > 0.1  # the law acts
