"""The LQR and SYNC-LQR laws: gains, feedforward, anti-windup, both plants."""

import dataclasses

import control
import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose

import rrr_analysis as rrr
from rrr_analysis.controllers import ControlSettings, LQRSettings, make_law
from rrr_analysis.controllers.law import LawContext, Reference
from rrr_analysis.controllers.lqr import LQRLaw, reference_state
from rrr_analysis.dynamics import motor_matrices, motor_zoh
from rrr_analysis.params import RobotParams

PAPER = RobotParams.paper()
DT = 0.01


def context(gear_ratio=1.0, v_max=24.0, settings=None):
    return LawContext(params=PAPER, plant_name="decoupled", gear_ratio=gear_ratio, dt_s=DT,
                      control_period_s=DT, substeps=1, v_max_V=v_max, trajectory=None,
                      settings=settings or ControlSettings())


def settings(**lqr):
    return ControlSettings(lqr=dataclasses.replace(LQRSettings(), **lqr))


@pytest.mark.parametrize("N", [1.0, 130.0])
def test_gain_is_dlqr_on_an_independently_written_model(N):
    m = PAPER.motor
    A, B = motor_matrices(m)
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B[:, :1], np.eye(3), np.zeros((3, 1))), DT,
                                            method="zoh")
    # the integral of the joint angle error, rectangle rule
    Aa = np.block([[Ad, np.zeros((3, 1))], [np.array([[DT / N, 0, 0, 1]])]])
    Ba = np.vstack([Bd, [[0.0]]])
    s = LQRSettings()
    Q = np.diag([s.q_angle / N**2, s.q_rate / N**2, s.q_current, s.q_integral])
    K1, _, _ = control.dlqr(Aa, Ba, Q, s.r_voltage)
    law = LQRLaw(settings(), sync=False)
    law.reset(context(N))
    assert_allclose(law.K, np.kron(np.eye(3), K1), rtol=1e-6, atol=1e-12)


def test_sync_lqr_with_zero_weight_is_lqr():
    s = settings(sync_weight=0.0)
    lqr, sync = LQRLaw(s, sync=False), LQRLaw(s, sync=True)
    for law in (lqr, sync):
        law.reset(context(130.0))
    assert_allclose(sync.K, lqr.K, rtol=1e-9, atol=1e-9 * np.abs(lqr.K).max())
    a = rrr.simulate("2", lqr, duration_s=0.5)
    b = rrr.simulate("2", sync, duration_s=0.5)
    assert_allclose(b.voltage, a.voltage, rtol=1e-9, atol=1e-12)


def test_sync_weight_couples_the_gain():
    law = LQRLaw(settings(sync_weight=1e7), sync=True)
    law.reset(context(1.0))
    assert np.abs(law.K[0, 4]) > 1e-3 * np.abs(law.K[0, 0])  # motor 1 reads motor 2's error


def test_reference_state_is_an_equilibrium_of_the_continuous_motor():
    """With the voltage V_ff the motor's eqs. (5)-(6) give exactly the reference's rates
    (constant acceleration: i_r constant)."""
    m = PAPER.motor
    A, B = motor_matrices(m)
    th, dth, ddth = 0.3, 2.0, 50.0
    x_r, v_ff = reference_state(m, th, dth, ddth)
    assert_allclose(A @ x_r + B[:, 0] * v_ff, [dth, ddth, 0.0], atol=1e-9)


@pytest.mark.parametrize("sync", [False, True])
def test_feedforward_holds_a_reference_the_model_can_follow(sync):
    """Plant = the exact ZOH model, started on a constant-speed reference: zero error."""
    m = PAPER.motor
    n, speed = 50, np.array([3.0, -1.0, 0.5])
    t = np.arange(n + 1) * DT
    theta = 0.2 + np.outer(t, speed)
    arrays = {"theta_m": theta, "dtheta_m": np.tile(speed, (n + 1, 1)),
              "ddtheta_m": np.zeros((n + 1, 3))}
    law = LQRLaw(settings(), sync=sync)
    law.reset(context(1.0))
    Ad, Bd = motor_zoh(m, DT)
    x_r, _ = reference_state(m, arrays["theta_m"], arrays["dtheta_m"], arrays["ddtheta_m"])
    x = x_r[0].copy()  # (3 motors, 3 states)
    for k in range(n):
        meas = rrr.controllers.Measurement(x[:, 0], x[:, 1], x[:, 2])
        v, rec = law.step(k, t[k], Reference(arrays, k, 0), meas)
        x = x @ Ad.T + np.outer(v, Bd[:, 0])
    assert_allclose(x, x_r[n], rtol=1e-12, atol=1e-12)
    assert_allclose(law.z, 0.0, atol=1e-15)


def test_anti_windup_holds_the_integral_only_while_it_pushes_into_the_limit():
    law = LQRLaw(settings(), sync=False)
    law.reset(context(1.0))
    kz = law._kz[0]
    e = np.array([1e-3, 1e-3, 1e-3])
    push = np.sign(-kz * e[0])  # the sign of the voltage change integrating e would cause
    law.integrate(e, np.array([push, -push, push]) * 30.0, np.array([True, True, False]))
    assert law.z[0] == 0.0  # saturated, integrating would push further: held
    assert law.z[1] == pytest.approx(DT * 1e-3)  # saturated the other way: integrates
    assert law.z[2] == pytest.approx(DT * 1e-3)  # not saturated
    off = LQRLaw(settings(anti_windup=False), sync=False)
    off.reset(context(1.0))
    off.integrate(e, np.full(3, push * 30.0), np.ones(3, dtype=bool))
    assert_allclose(off.z, DT * 1e-3)


@pytest.mark.parametrize("case", ["2", "3"])
@pytest.mark.parametrize("name", ["LQR", "SYNC-LQR"])
def test_laws_run_through_simulate_on_both_plants(case, name):
    r = rrr.simulate(case, name, duration_s=0.5)
    m = r.metrics()
    assert np.isfinite(m["rms_platform_error_mm"])
    assert m["final_platform_error_mm"] < 1.0  # the 30 mm initial offset is gone
    assert np.all(np.abs(r.voltage) <= 24.0)
    assert r.internals["integral"].shape == (50, 3)
    ok = ~r.saturated
    assert_allclose((r.voltage_track + r.voltage_sync)[ok], r.voltage[ok], atol=1e-12)

@pytest.mark.parametrize("name, sync", [("LQR", False), ("SYNC-LQR", True)])
def test_make_law_builds_the_registered_laws_with_the_settings_given(name, sync):
    """By name, the law built by hand: the per-actuator or the coupled one, with the
    settings given reaching its gain (the voltages, not the stored setting, are compared:
    the two laws differ here, and so do the default and the given q_angle)."""
    def run(law):
        return rrr.simulate("2", law, duration_s=0.3).voltage

    given = {"q_angle": 1e4, "sync_weight": 1e7}
    by_name = run(make_law(name, {"lqr": given}))
    assert_allclose(by_name, run(LQRLaw(settings(**given), sync=sync)), rtol=0, atol=0)
    other = run(LQRLaw(settings(**given), sync=not sync))
    assert np.abs(by_name - other).max() > 1e-3  # the other law of the pair differs
    assert np.abs(by_name - run(make_law(name))).max() > 1e-3  # the settings were used


def disturbed_on_the_reference(**kw):
    """Case 2 started on the reference: the sync error is the disturbance's alone."""
    sc = rrr.get_scenario("2")
    pose0 = tuple(float(p) for p in sc.trajectory.sample(np.array([0.0]))[0][0])
    return sc.replace(initial_pose=pose0, duration_s=1.5, **kw)


def test_sync_weight_lowers_the_sync_error_under_the_disturbance():
    """Softer per-actuator loops than the defaults (which settle in a few samples and leave
    the synchronization term almost nothing to do): the cross-coupling halves the error."""
    soft = settings(q_angle=1e4, q_integral=1e2, sync_weight=1e7)
    sc = disturbed_on_the_reference(control=soft)
    plain = rrr.simulate(sc, LQRLaw(soft, sync=False)).metrics()
    synced = rrr.simulate(sc, LQRLaw(soft, sync=True)).metrics()
    assert synced["rms_sync_error_rad"] < 0.7 * plain["rms_sync_error_rad"]
