"""The linear MPC laws (MPC, SYNC-MPC): the LQR where no constraint is active, the
constraints, the solve records and the fallback, both plants."""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

import rrr_analysis as rrr
from rrr_analysis.controllers import ControlSettings, LQRSettings, Measurement, MPCSettings
from rrr_analysis.controllers.law import LawContext, Reference
from rrr_analysis.controllers.lqr import LQRLaw, reference_state
from rrr_analysis.controllers.mpc import MPCLaw
from rrr_analysis.dynamics import motor_zoh
from rrr_analysis.params import RobotParams

PAPER = RobotParams.paper()
DT = 0.01


def settings(lqr=None, **mpc):
    return ControlSettings(lqr=dataclasses.replace(LQRSettings(), **(lqr or {})),
                           mpc=dataclasses.replace(MPCSettings(), **mpc))


@pytest.mark.parametrize("sync", [False, True])
def test_mpc_without_active_constraints_is_the_lqr(sync):
    """Case 1 on the decoupled plant: the voltages stay below 1.2 V and the currents below
    7 mA, so no constraint is active; with the defect term off the MPC (Riccati terminal
    cost) predicts what the LQR assumes and must give its voltages."""
    s = settings(model_defect=False)
    lqr = rrr.simulate("1", LQRLaw(s, sync=sync), duration_s=1.0)
    mpc = rrr.simulate("1", MPCLaw(s, sync=sync), duration_s=1.0)
    assert np.abs(mpc.voltage).max() < 2.0 and not mpc.internals["fallback"].any()
    assert_allclose(mpc.voltage, lqr.voltage, rtol=0, atol=1e-8)


def test_the_defect_term_predicts_the_references_motion():
    """Case 1, the plant is the model: with the reference's defect in the prediction the
    MPC follows the circle once the offset is gone; without it (the LQR's assumption) the
    integral lags behind the circle's acceleration."""
    off = rrr.simulate("1", MPCLaw(settings(model_defect=False)), duration_s=2.0)
    on = rrr.simulate("1", MPCLaw(settings()), duration_s=2.0)
    late = off.t >= 1.0
    assert np.abs(on.tracking_error[late]).max() < 0.6 * np.abs(off.tracking_error[late]).max()
    assert on.metrics()["final_platform_error_mm"] < 0.01 * off.metrics()[
        "final_platform_error_mm"]


@pytest.mark.parametrize("sync", [False, True])
def test_mpc_on_a_reference_without_defect_is_the_lqr_and_holds_it(sync):
    """A constant-speed reference, the exact ZOH model as the plant, started on the
    reference plus a small offset: the defect is zero, so the defect term changes
    nothing."""
    m, n, H = PAPER.motor, 30, 8
    speed = np.array([3.0, -1.0, 0.5])
    t = np.arange(n + H + 1) * DT
    arrays = {"theta_m": 0.2 + np.outer(t, speed), "dtheta_m": np.tile(speed, (len(t), 1)),
              "ddtheta_m": np.zeros((len(t), 3))}
    s = settings(horizon=H)
    ctx = LawContext(params=PAPER, plant_name="decoupled", gear_ratio=1.0, dt_s=DT,
                     control_period_s=DT, substeps=1, v_max_V=24.0, trajectory=None,
                     settings=s)
    mpc, lqr = MPCLaw(s, sync=sync), LQRLaw(s, sync=sync)
    mpc.reset(ctx)
    lqr.reset(ctx)
    Ad, Bd = motor_zoh(m, DT)
    x_r, _ = reference_state(m, arrays["theta_m"], arrays["dtheta_m"], arrays["ddtheta_m"])
    x = x_r[0] + np.array([1e-3, 0.0, 0.0])  # a small offset, to exercise the feedback
    for k in range(n):
        meas = Measurement(x[:, 0], x[:, 1], x[:, 2])
        assert_allclose(mpc.plan_inputs(Reference(arrays, k, H))[2], 0.0, atol=1e-12)
        v, rec = mpc.step(k, t[k], Reference(arrays, k, H), meas)
        v_lqr, _ = lqr.step(k, t[k], Reference(arrays, k, 0), meas)
        assert_allclose(v, v_lqr, rtol=0, atol=1e-10)
        x = x @ Ad.T + np.outer(v, Bd[:, 0])
    assert np.abs(x[:, 0] - x_r[n, :, 0]).max() < 1e-3  # the offset is being removed


def test_voltage_limit_holds_and_the_mpc_does_at_least_as_well_as_the_saturated_lqr():
    """Case 3 (multibody): the 30 mm offset needs more than 24 V for the first samples."""
    lqr = rrr.simulate("3", "SYNC-LQR", duration_s=1.0)
    mpc = rrr.simulate("3", "SYNC-MPC", duration_s=1.0)
    assert lqr.saturated.any() and mpc.saturated.any()  # the limit binds
    assert np.abs(mpc.voltage_track).max() <= 24.0 + 1e-9  # the law's own output
    assert mpc.metrics()["rms_platform_error_mm"] <= lqr.metrics()["rms_platform_error_mm"]


def test_current_limit_holds_on_the_exact_model():
    """i_max = 3 mA on the decoupled plant (the LQR draws 6.6 mA in case 1)."""
    params = dataclasses.replace(PAPER, motor=dataclasses.replace(PAPER.motor,
                                                                  i_max_A=3e-3))
    lqr = rrr.simulate("1", "LQR", params, duration_s=0.5)
    mpc = rrr.simulate("1", "MPC", params, duration_s=0.5)
    assert np.abs(lqr.current).max() > 5e-3
    assert np.abs(mpc.current).max() <= 3e-3 + 1e-9
    free = rrr.simulate("1", MPCLaw(settings(current_limit=False)), params, duration_s=0.5)
    assert np.abs(free.current).max() > 5e-3


def test_the_plan_respects_both_limits_against_a_fast_changing_reference():
    """Law level, a reference whose feedforward voltage and current change fast (constant
    jerk), limits that bind: the solver's plan, rolled out on the model with the defects,
    stays within |V| <= v_max and |i| <= i_max at every predicted step, and touches them."""
    m, H, n = PAPER.motor, 10, 12
    params = dataclasses.replace(PAPER, motor=dataclasses.replace(m, i_max_A=8e-3))
    t = np.arange(n + H + 1) * DT
    jerk = np.array([60.0, -40.0, 20.0])  # rad/s^3: i_r changes by 0.27 mA per step
    arrays = {"theta_m": np.outer(t**3, jerk) / 6, "dtheta_m": np.outer(t**2, jerk) / 2,
              "ddtheta_m": np.outer(t, jerk)}
    s = settings(horizon=H)
    v_max = 1.5
    ctx = LawContext(params=params, plant_name="decoupled", gear_ratio=1.0, dt_s=DT,
                     control_period_s=DT, substeps=1, v_max_V=v_max, trajectory=None,
                     settings=s)
    law = MPCLaw(s, sync=True)
    law.reset(ctx)
    Ad, Bd = motor_zoh(m, DT)
    x = np.zeros((3, 3)) + np.array([0.5, 0.0, 0.0])  # 0.5 rad behind: the limits bind
    touched_v = touched_i = False
    for k in range(n):
        v, rec = law.step(k, t[k], Reference(arrays, k, H), Measurement(*x.T))
        assert not rec["fallback"]
        p = law.prediction
        xe = p["x0"].reshape(3, 4)[:, :3]
        for j in range(H):
            u = p["voltages"][j] - p["v_ff"][j]
            xe = xe @ Ad.T + np.outer(u, Bd[:, 0]) - p["defects"][j].reshape(3, 4)[:, :3]
            current = xe[:, 2] + p["x_r"][j + 1, :, 2]
            assert np.all(np.abs(current) <= params.motor.i_max_A + 1e-9)
            touched_i |= bool(np.any(np.abs(current) > params.motor.i_max_A - 1e-6))
        assert np.all(np.abs(p["voltages"]) <= v_max + 1e-9)
        touched_v |= bool(np.any(np.abs(p["voltages"]) > v_max - 1e-6))
        x = x @ Ad.T + np.outer(v, Bd[:, 0])
    assert touched_v and touched_i


def test_solve_records_time_the_solve_within_the_step_and_count_iterations():
    """Per step: the solve's wall time within the step's, its thread's CPU time within its
    wall time (one thread: no more CPU than wall clock), and the iterations as the plugin
    reports them: daqp reports none (-1, as documented), qrqp a count >= 1."""
    r = rrr.simulate("2", "SYNC-MPC", duration_s=0.5)
    rec = r.internals
    assert rec["solve_time_s"].shape == (50,) and np.all(rec["solve_time_s"] > 0)
    assert np.all(rec["step_time_s"] >= rec["solve_time_s"])
    # a thread's CPU time can be accounted coarsely (CI, loaded: more than 10 us over a
    # solve's wall time): within a few ms of it, not the thread's whole CPU time
    assert np.all(rec["solve_cpu_s"] <= rec["solve_time_s"] + 5e-3)
    assert np.sum(rec["solve_cpu_s"]) <= 2 * np.sum(rec["solve_time_s"]) + 5e-3
    assert not rec["fallback"].any()
    assert np.all(rec["iterations"] == -1)
    qrqp = rrr.simulate("2", MPCLaw(settings(solver="qrqp"), sync=True), duration_s=0.1)
    assert np.all(qrqp.internals["iterations"] >= 1)


def test_a_failed_solve_applies_the_previous_plans_next_voltage_and_is_counted():
    sc = rrr.get_scenario("3").replace(duration_s=0.3)
    fail_at = {5, 6, 12}
    plans, original = {}, MPCLaw._solve

    class Failing(MPCLaw):
        def _solve(self, *args):
            k = self.calls = getattr(self, "calls", -1) + 1
            plans[k] = None if self._plan is None else self._plan.copy()
            w, ok, status, iters = original(self, *args)
            return (w, False, "forced", iters) if k in fail_at else (w, ok, status, iters)

    law = Failing(sc.control, sync=True)
    r = rrr.simulate(sc, law)
    assert law.fallbacks == 3
    assert_allclose(np.flatnonzero(r.internals["fallback"]), sorted(fail_at))
    assert_allclose(r.voltage[5], plans[5][1])
    assert_allclose(r.voltage[6], plans[5][2])  # two failures in a row: the plan goes on
    assert r.internals["solver_status"][5] == "forced"


def test_an_iteration_limit_that_stops_every_solve_falls_back_every_step():
    law = MPCLaw(settings(max_iter=1, horizon=10), sync=False)
    r = rrr.simulate("3", law, duration_s=0.3)  # runs on the LQR's voltages
    assert law.fallbacks == 30 and r.internals["fallback"].all()
    assert r.metrics()["final_platform_error_mm"] < 5.0


@pytest.mark.parametrize("case", ["2", "3"])
@pytest.mark.parametrize("name", ["MPC", "SYNC-MPC"])
def test_laws_run_through_simulate_on_both_plants(case, name):
    r = rrr.simulate(case, name, duration_s=0.5)
    assert r.metrics()["final_platform_error_mm"] < 1.0
    assert not r.internals["fallback"].any()


def test_sync_weight_lowers_the_sync_error_under_the_disturbance():
    """Softer per-actuator loops than the defaults (see test_lqr), case 2 started on the
    reference: the cross-coupling lowers the sync error."""
    s = settings(lqr={"q_angle": 1e4, "q_integral": 1e2, "sync_weight": 1e7}, horizon=10)
    base = rrr.get_scenario("2")
    pose0 = tuple(float(p) for p in base.trajectory.sample(np.array([0.0]))[0][0])
    sc = base.replace(initial_pose=pose0, duration_s=1.5, control=s)
    plain = rrr.simulate(sc, MPCLaw(s, sync=False)).metrics()
    synced = rrr.simulate(sc, MPCLaw(s, sync=True)).metrics()
    assert synced["rms_sync_error_rad"] < 0.7 * plain["rms_sync_error_rad"]


def test_settings_reject_bad_values():
    with pytest.raises(ValueError, match="condensed"):
        MPCSettings(condensed="yes")
    with pytest.raises(ValueError, match="solver"):
        MPCSettings(solver="gurobi")


@pytest.mark.parametrize("solver, condensed", [("hpipm", True), ("daqp", False),
                                               ("qpoases", False), ("qrqp", False)])
def test_a_solver_that_cannot_take_the_qp_form_is_refused_by_name(solver, condensed):
    """hpipm needs the sparse QP, the dense active-set solvers the condensed one: refused
    with both settings named, before any run (the conic plugin would fail inside)."""
    from rrr_analysis.errors import ConfigError

    with pytest.raises(ConfigError, match=rf"solver = '{solver}' with condensed = "
                                          rf"{str(condensed).lower()}"):
        rrr.simulate("2", "MPC", duration_s=0.05, **{"control.mpc.solver": solver,
                                                     "control.mpc.condensed": condensed})
