"""The LQR law's building blocks against independent definitions: the models' and the cost's
defaults, the sync weight at the joints, the reference's defect and state, the law's
defaults and name, the clipping and saturation flags, the anti-windup's gain, the step index
a scheduled law reads."""

import dataclasses
import warnings

import control
import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose, assert_array_equal

from rrr_analysis.controllers import ControlSettings, LQRSettings, Measurement
from rrr_analysis.controllers.law import LawContext, Reference
from rrr_analysis.controllers.lqr import (
    LQRLaw,
    augmented_model,
    cost_matrices,
    reference_defect,
    reference_state,
    stacked_model,
)
from rrr_analysis.dynamics import motor_matrices
from rrr_analysis.params import RobotParams

PAPER = RobotParams.paper()
MOTOR = PAPER.motor
DT = 0.01


def context(gear_ratio=1.0, v_max=24.0):
    return LawContext(params=PAPER, plant_name="decoupled", gear_ratio=gear_ratio, dt_s=DT,
                      control_period_s=DT, substeps=1, v_max_V=v_max, trajectory=None,
                      settings=ControlSettings())


def settings(**lqr):
    return ControlSettings(lqr=dataclasses.replace(LQRSettings(), **lqr))


def zoh():
    """(Ad (3, 3), Bd (3, 2)) of the motor by scipy's ZOH, not the package's."""
    A, B = motor_matrices(MOTOR)
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, np.eye(3), np.zeros((3, 2))), DT,
                                            method="zoh")
    return Ad, Bd


def augmented_by_hand(N):
    """One actuator's (A (4, 4), B (4, 1)): the ZOH motor and z += dt theta_m / N."""
    Ad, Bd = zoh()
    A = np.block([[Ad, np.zeros((3, 1))], [np.array([[DT / N, 0.0, 0.0, 1.0]])]])
    return A, np.vstack([Bd[:, :1], [[0.0]]])


def cost_by_hand(s, N, n, sync):
    """Q per actuator diag(q_angle/N^2, q_rate/N^2, q_current, q_integral), plus, with
    sync, sync_weight/N^2 times sum_{i<j} (e_i - e_j)^2 written out pair by pair."""
    Q = np.zeros((4 * n, 4 * n))
    for j in range(n):
        Q[4 * j:4 * j + 4, 4 * j:4 * j + 4] = np.diag(
            [s.q_angle / N**2, s.q_rate / N**2, s.q_current, s.q_integral])
    if sync:
        for i in range(n):
            for j in range(i + 1, n):
                c = np.zeros(4 * n)  # e_i - e_j on the motor angles, at the joints
                c[4 * i], c[4 * j] = 1.0 / N, -1.0 / N
                Q += s.sync_weight * np.outer(c, c)
    return Q, s.r_voltage * np.eye(n)


def test_augmented_and_stacked_models_default_to_the_unit_gear_ratio():
    A1, B1 = augmented_by_hand(1.0)
    A, B = augmented_model(MOTOR, DT)
    assert_allclose(A, A1, rtol=1e-9, atol=1e-12)
    assert_allclose(B, B1, rtol=1e-9, atol=1e-15)
    A, B = stacked_model(MOTOR, DT)
    assert_allclose(A, np.kron(np.eye(3), A1), rtol=1e-9, atol=1e-12)
    assert_allclose(B, np.kron(np.eye(3), B1), rtol=1e-9, atol=1e-15)


def test_cost_matrices_default_to_the_sync_cost_at_unit_gear_ratio():
    s = LQRSettings(sync_weight=3e5)
    Q, R = cost_matrices(s)
    Qh, Rh = cost_by_hand(s, 1.0, 3, sync=True)
    assert_allclose(Q, Qh, rtol=1e-12, atol=0)
    assert_allclose(R, Rh, rtol=1e-12, atol=0)


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("sync", [False, True])
def test_cost_weighs_the_joint_errors_on_the_geared_plant(n, sync):
    """N = 130: angle, rate and the pairwise sync weight all divided by N^2."""
    s = LQRSettings(q_current=2.0, sync_weight=3e5)
    Q, R = cost_matrices(s, 130.0, n=n, sync=sync)
    Qh, Rh = cost_by_hand(s, 130.0, n, sync)
    assert_allclose(Q, Qh, rtol=1e-12, atol=0)
    assert_allclose(R, Rh, rtol=1e-12, atol=0)


def test_reference_defect_is_the_one_step_model_error():
    rng = np.random.default_rng(1)
    Ad, Bd = zoh()
    n = 5
    x_r, v_ff = rng.normal(size=(n + 1, 3)), rng.normal(size=n + 1)
    d = reference_defect(Ad, Bd, x_r, v_ff)
    expected = np.array([x_r[k + 1] - Ad @ x_r[k] - Bd[:, 0] * v_ff[k] for k in range(n)])
    assert d.shape == (n, 3)
    assert_allclose(d, expected, rtol=1e-12, atol=1e-12)


def test_reference_defect_is_zero_on_a_trajectory_of_the_model():
    """x_r driven through the ZOH model by the voltages v_ff: nothing left."""
    rng = np.random.default_rng(2)
    Ad, Bd = zoh()
    n = 6
    v_ff = rng.normal(scale=5.0, size=n + 1)
    x_r = np.zeros((n + 1, 3))
    x_r[0] = [0.1, 2.0, 0.3]
    for k in range(n):
        x_r[k + 1] = Ad @ x_r[k] + Bd[:, 0] * v_ff[k]
    assert_allclose(reference_defect(Ad, Bd, x_r, v_ff), 0.0, atol=1e-12)


def test_reference_state_computes_in_double_precision_from_single_precision_input():
    """float32 angles, rates and accelerations: the state and V_ff are float64 (the
    formula i_r = (J a + b w) / Kt, V_ff = Ra i_r + Kb w on the inputs' exact values)."""
    th, dth, ddth = (np.array(v, dtype=np.float32) for v in
                     ([0.3, -1.1, 2.7], [2.1, -0.7, 13.3], [50.3, -20.1, 0.7]))
    x_r, v_ff = reference_state(MOTOR, th, dth, ddth)
    a, w = ddth.astype(np.float64), dth.astype(np.float64)
    i_r = (MOTOR.J * a + MOTOR.b * w) / MOTOR.Kt
    assert x_r.dtype == np.float64 and v_ff.dtype == np.float64
    assert_allclose(x_r, np.stack([th.astype(np.float64), w, i_r], axis=-1), rtol=1e-15)
    assert_allclose(v_ff, MOTOR.Ra * i_r + MOTOR.Kb * w, rtol=1e-15)


def test_law_defaults_to_the_per_actuator_lqr_with_the_default_settings():
    """LQRLaw(): no sync cost (the gain is block diagonal, dlqr of one actuator) and the
    default ControlSettings."""
    law = LQRLaw()
    assert law.sync is False and law.settings == ControlSettings()
    law.reset(context(130.0))
    s = LQRSettings()
    K1, _, _ = control.dlqr(*augmented_by_hand(130.0),
                            *cost_by_hand(s, 130.0, 1, sync=False))
    assert_allclose(law.K, np.kron(np.eye(3), K1), rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("sync, name", [(False, "LQR"), (True, "SYNC-LQR")])
def test_law_name_says_whether_it_synchronizes(sync, name):
    law = LQRLaw(sync=sync)
    assert law.name == name
    assert repr(law) == f"LQRLaw(sync={sync})"


@pytest.mark.parametrize("sync_weight", [0.0, 1e7, np.inf])
def test_per_actuator_lqr_does_not_read_the_sync_weight(sync_weight):
    """The sync weight is SYNC-LQR's only: any value (inf too, which LQRSettings accepts)
    leaves the LQR's gain the default one."""
    ref = LQRLaw(settings(), sync=False)
    ref.reset(context(1.0))
    law = LQRLaw(settings(sync_weight=sync_weight), sync=False)
    law.reset(context(1.0))
    assert_array_equal(law.K, ref.K)
    assert_array_equal(law.K_track, ref.K_track)


def accelerating_reference():
    speed, acc = np.array([3.0, -1.0, 0.5]), np.array([40.0, -25.0, 5.0])
    t = np.arange(3) * DT
    return {"theta_m": 0.2 + np.outer(t, speed) + 0.5 * np.outer(t**2, acc),
            "dtheta_m": speed + np.outer(t, acc), "ddtheta_m": np.tile(acc, (3, 1))}


def test_step_records_the_feedforward_voltage():
    arrays = accelerating_reference()
    law = LQRLaw(settings(), sync=False)
    law.reset(context(1.0))
    k = 1
    w, a = arrays["dtheta_m"][k], arrays["ddtheta_m"][k]
    v_ff = MOTOR.Ra * (MOTOR.J * a + MOTOR.b * w) / MOTOR.Kt + MOTOR.Kb * w
    meas = Measurement(arrays["theta_m"][k] + 0.01, w, np.zeros(3))
    _, rec = law.step(k, k * DT, Reference(arrays, k, 0), meas)
    assert_allclose(rec["v_ff_V"], v_ff, rtol=1e-12)


@pytest.mark.parametrize("v_ff, clipped, saturated", [
    ([30.0, -30.0, 5.0], [24.0, -24.0, 5.0], [True, True, False]),
    # exactly at the limit is not beyond it: not saturated (the integral runs)
    ([24.0, -24.0, 0.0], [24.0, -24.0, 0.0], [False, False, False]),
])
def test_feedback_clips_at_both_limits_and_flags_only_beyond_them(v_ff, clipped, saturated):
    """With a zero error state the unclipped voltage is the feedforward itself."""
    law = LQRLaw(settings(), sync=False)
    law.reset(context(1.0, v_max=24.0))
    e = np.full(3, 1e-3)
    v, rec = law.feedback(0, np.zeros(12), np.array(v_ff), e)
    assert_array_equal(v, clipped)
    assert_array_equal(rec["saturated"], saturated)
    free = ~np.array(saturated)  # the integral runs where not saturated
    assert_allclose(rec["integral"][free], DT * e[free], rtol=1e-12, atol=0)


def test_anti_windup_reads_the_integral_gain_not_the_current_gain():
    """q_current 1e6 on N = 130: the current gain and the integral gain have opposite
    signs, so the direction held while saturated tells which one the law used.  The
    integral gain is dlqr's on the independently written model."""
    s = LQRSettings(q_current=1e6)
    K1, _, _ = control.dlqr(*augmented_by_hand(130.0), *cost_by_hand(s, 130.0, 1, False))
    K1 = np.asarray(K1)
    assert np.sign(K1[0, 2]) != np.sign(K1[0, 3])  # the case this test needs
    law = LQRLaw(settings(q_current=1e6), sync=False)
    law.reset(context(130.0))
    e = np.full(3, 1e-3)
    push = np.sign(-K1[0, 3] * e[0])  # the voltage change integrating e would cause
    law.integrate(e, np.array([push, -push, push]) * 30.0, np.array([True, True, False]))
    assert_allclose(law.z, [0.0, DT * 1e-3 / 130.0, DT * 1e-3 / 130.0], rtol=1e-12, atol=0)


def test_anti_windup_of_a_zero_error_warns_nothing():
    """At rest on the reference with the voltage saturated (dz = 0): no division by the
    increment, no RuntimeWarning, the integral unchanged."""
    law = LQRLaw(settings(), sync=False)
    law.reset(context(1.0))
    law.z = np.array([0.5, -0.5, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        law.integrate(np.zeros(3), np.array([30.0, -30.0, 30.0]), np.ones(3, dtype=bool))
    assert_array_equal(law.z, [0.5, -0.5, 0.0])


def test_step_passes_its_index_to_the_gains_a_scheduled_law_picks():
    """A subclass overriding gains(k) (as the scheduled LQR does) gets the step's k."""
    class Scheduled(LQRLaw):
        def gains(self, k):
            seen.append(k)
            return super().gains(k)

    seen = []
    arrays = accelerating_reference()
    law = Scheduled(settings(), sync=False)
    law.reset(context(1.0))
    for k in (0, 2):
        meas = Measurement(arrays["theta_m"][k], arrays["dtheta_m"][k], np.zeros(3))
        law.step(k, k * DT, Reference(arrays, k, 0), meas)
    assert seen == [0, 2]
