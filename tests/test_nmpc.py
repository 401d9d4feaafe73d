"""The nonlinear MPC (rrr_analysis.controllers.nmpc): on both plants through simulate, its
records, its fallback, its prediction model, its tracking and its real-time iteration
against the full solve.  Short runs; its timing is measured in benchmarks/bench_nmpc.py."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import rrr_analysis as rrr
from rrr_analysis import kinematics as kin
from rrr_analysis.controllers import ControlSettings, LQRSettings, Measurement, NMPCSettings
from rrr_analysis.controllers.nmpc import NMPCLaw
from rrr_analysis.errors import ConfigError

DECOUPLED, MULTIBODY = "2", "3"  # the paper's disturbed case on each plant


def _law(**nmpc):
    return NMPCLaw(ControlSettings(nmpc=NMPCSettings(**nmpc)))


@pytest.mark.parametrize("case", [DECOUPLED, MULTIBODY])
def test_runs_on_both_plants_with_its_records(case):
    law = _law()
    r = rrr.simulate(case, law, duration_s=0.3)
    rec, n = r.internals, len(r.voltage)
    for key in ("solve_time_s", "solve_cpu_s", "solver_status", "qp_iterations", "sqp_iterations",
                "fallback", "predicted_cost"):
        assert rec[key].shape == (n,), key
        assert np.all(np.isfinite(rec[key])), key
    assert np.all(rec["solve_time_s"] > 0)
    assert np.all(rec["solver_status"] == 0) and not rec["fallback"].any()
    assert np.all(rec["sqp_iterations"] == 1)  # one iteration per sample
    # the limits hold: the amplifier's on the voltage, the motor's on the current
    assert np.max(np.abs(r.voltage)) <= 24.0 + 1e-9
    assert np.max(np.abs(r.current)) <= rrr.RobotParams.paper().motor.i_max_A + 1e-3
    assert law.preview == NMPCSettings().horizon


def test_a_failed_qp_falls_back_to_the_previous_plan_and_is_counted(monkeypatch):
    law = _law()
    plans, real = [], law._solve_qp
    calls = iter(range(10**6))

    def failing(*args):  # the QPs of steps 3 and 4 fail
        k = next(calls)
        out = real(*args)
        return (out[0], out[1], False, out[3]) if k in (3, 4) else out

    monkeypatch.setattr(law, "_solve_qp", failing)
    step = law.step

    def recording(*args):
        out = step(*args)
        plans.append(law._plan[1].copy())
        return out

    monkeypatch.setattr(law, "step", recording)
    r = rrr.simulate(DECOUPLED, law, duration_s=0.1)
    rec = r.internals
    assert rec["fallback"].tolist() == [0, 0, 0, 1, 1, 0, 0, 0, 0, 0]
    assert rec["solver_status"][3] == rec["solver_status"][4] == 2
    # step 2's plan, shifted: its second input at step 3, its third at step 4
    assert_allclose(r.voltage[3], plans[2][:, 1], rtol=0, atol=0)
    assert_allclose(r.voltage[4], plans[2][:, 2], rtol=0, atol=0)
    assert np.max(np.abs(r.voltage[3] - r.voltage[2])) > 1e-6  # not the last voltage held


def test_an_iteration_starved_full_solve_falls_back_every_step():
    law = _law(rti=False, solver="ipopt", max_iter=1)
    r = rrr.simulate(DECOUPLED, law, duration_s=0.04)
    rec = r.internals
    assert rec["fallback"].tolist() == [1, 1, 1, 1]
    assert rec["solver_status"].tolist() == [1, 1, 1, 1]  # stopped at max_iter
    # the first plan (the feedforward voltages) played on, one input per step
    assert_allclose(r.voltage, _feedforward_V(4), rtol=1e-9, atol=1e-12)


def _feedforward_V(n):
    """The decoupled plant's feedforward voltages Ra i + Kb w on the reference (N = 1)."""
    sc, m = rrr.get_scenario(DECOUPLED), rrr.RobotParams.paper().motor
    _, w, dw = kin.actuator_trajectory(*sc.trajectory.sample(np.arange(n) * sc.dt_s))
    i = (m.J * dw + m.b * w) / m.Kt
    return m.Ra * i + m.Kb * w


@pytest.mark.parametrize("rti", [True, False])
def test_the_voltage_is_weighted_about_the_feedforward(rti):
    law = NMPCLaw(ControlSettings(lqr=LQRSettings(r_voltage=1e9),
                                  nmpc=NMPCSettings(rti=rti, solver="ipopt" if not rti
                                                    else "sqpmethod")))
    r = rrr.simulate(DECOUPLED, law, duration_s=0.1)
    # the voltage weight dominates: the voltages stay at the feedforward (the angle error
    # of the first sample, 30 mm, moves them by little)
    ff = _feedforward_V(10)
    assert np.max(np.abs(r.voltage - ff)) < 0.05 * np.max(np.abs(ff))


def test_the_condensed_plan_satisfies_the_linearized_dynamics():
    law = _law(horizon=8)
    sc = rrr.get_scenario(MULTIBODY)
    rrr.simulate(sc, law, duration_s=0.1)
    X, U = law._plan
    n, N = law.preview, rrr.make_plant("multibody").gear_ratio
    pose, vel, acc = sc.trajectory.sample((10 + np.arange(n + 1)) * sc.dt_s)
    th, dth, ddth = kin.actuator_trajectory(pose, vel, acc)
    refs = np.hstack([N * th, N * dth, pose, vel, acc, N * ddth]).T
    U = U + 0.5  # away from the optimum: a step to take
    (Xn, Un), *_ = law._iteration(X, U, refs)
    out = law._lin(X, U, np.zeros(3), refs)
    d, A, B = (np.asarray(out[i]) for i in range(3))
    dX, dU = Xn - X, Un - U
    assert np.max(np.abs(dU)) > 1e-3
    for k in range(n):
        lin = d[:, k] + A[:, 9 * k:9 * k + 9] @ dX[:, k] + B[:, 3 * k:3 * k + 3] @ dU[:, k]
        assert_allclose(dX[:, k + 1], lin, rtol=1e-9, atol=1e-12)


def test_the_angle_error_is_the_same_on_every_turn_of_the_reference():
    # the inverse kinematics folds the joint angles into (-pi, pi]; the reference follows
    # the measured (unwrapped) angles onto any turn
    law = _law()
    sc = rrr.get_scenario(MULTIBODY)
    r = rrr.simulate(sc, law, duration_s=0.05)
    X, U = law._plan
    n, N = law.preview, r.settings["gear_ratio"]
    pose, vel, acc = sc.trajectory.sample((5 + np.arange(n + 1)) * sc.dt_s)
    th, dth, ddth = kin.actuator_trajectory(pose, vel, acc)
    refs = np.hstack([N * th, N * dth, pose, vel, acc, N * ddth]).T
    turned = refs.copy()
    turned[0:3] += 2 * np.pi * N * np.array([[1], [-1], [2]])
    res = [np.asarray(law._lin(X, U, np.zeros(3), q)[3]) for q in (refs, turned)]
    assert np.max(np.abs(res[0][:3])) > 1e-3  # an error there to compare
    assert_allclose(res[1], res[0], rtol=0, atol=1e-8)


@pytest.mark.parametrize("case, substeps, tol", [(MULTIBODY, None, 1e-13),
                                                  (MULTIBODY, 16, 5e-4),
                                                  (DECOUPLED, None, 1e-13)])
def test_the_prediction_is_the_plants_own_step(case, substeps, tol):
    law = _law(model_substeps=substeps)
    sc = rrr.get_scenario(case)
    rrr.simulate(sc, law, duration_s=0.01)  # reset: the law builds its model
    plant = rrr.make_plant(sc.plant)
    x0, u0 = rrr.trajectory_operating_point(plant, 0.7)
    rng = np.random.default_rng(1)
    U = u0[:3] + rng.uniform(-2, 2, size=(law.preview, 3))
    stepper = plant.stepper(sc.dt_s)
    truth = [x0]
    for u in U:
        truth.append(stepper.step(truth[-1], np.concatenate([u, np.zeros(3)])))
    pred = law.predict(x0, U)
    scale = np.max(np.abs(np.asarray(truth)), axis=0) + 1e-12
    # each state relative to its largest value over the horizon (16 substeps: currents
    # within 1e-4 of it, against 0.5 with 14: see NMPCSettings.model_substeps)
    assert_allclose(pred / scale, np.asarray(truth) / scale, rtol=0, atol=tol)
    if substeps is not None:  # the setting is the model's, not ignored
        assert np.max(np.abs(pred - np.asarray(truth))) > 1e-12
    # the state from a measurement: pose measured, its rate from omega_m, currents
    th_m, w_m, cur, pose, _ = stepper.measure(truth[-1], None)
    assert_allclose(law.state(Measurement(th_m, w_m, cur, pose)), truth[-1], rtol=1e-9,
                    atol=1e-12)


def test_tracks_better_than_nonsync_on_the_multibody_plant():
    nmpc = rrr.simulate(MULTIBODY, _law(), duration_s=0.6).metrics()
    nonsync = rrr.simulate(MULTIBODY, "NONSYNC", duration_s=0.6).metrics()
    assert nmpc["rms_platform_error_mm"] < 0.5 * nonsync["rms_platform_error_mm"]
    assert nmpc["final_platform_error_mm"] < 0.01  # on the reference within 0.6 s
    assert nmpc["rms_sync_error_rad"] < nonsync["rms_sync_error_rad"]


def test_real_time_iteration_is_close_to_the_full_solve():
    rti = rrr.simulate(MULTIBODY, _law(), duration_s=0.25)
    full = rrr.simulate(MULTIBODY, _law(rti=False, solver="sqpmethod"), duration_s=0.25)
    assert np.all(full.internals["solver_status"] == 0)
    assert full.internals["sqp_iterations"].max() > 1  # it did iterate
    assert np.max(np.abs(rti.pose - full.pose)[:, :2]) < 3e-4  # m
    assert np.max(np.abs(rti.voltage - full.voltage)) < 1.0  # V, of 24
    assert np.max(np.abs(rti.voltage - full.voltage)[10:]) < 0.05


@pytest.mark.parametrize("solver", ["ipopt", "sqpmethod", "fatrop"])
def test_on_the_linear_plant_one_iteration_is_the_full_solve(solver):
    # one Gauss-Newton iteration solves a linear-quadratic problem exactly: the condensed
    # QP must give the NLP solver's optimum
    rti = rrr.simulate(DECOUPLED, _law(), duration_s=0.1)
    full = rrr.simulate(DECOUPLED, _law(rti=False, solver=solver), duration_s=0.1)
    assert np.all(full.internals["solver_status"] == 0)
    assert_allclose(rti.voltage, full.voltage, rtol=0, atol=1e-8)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="qp_solver"):
        NMPCSettings(qp_solver="hpipm")
    with pytest.raises(ValueError, match="model_substeps"):
        NMPCSettings(model_substeps=0)
    with pytest.raises(ConfigError, match="rti"):
        _law(solver="ipopt")
    with pytest.raises(ConfigError, match="fatrop"):
        rrr.simulate(MULTIBODY, _law(rti=False, solver="fatrop"), duration_s=0.01)


@pytest.mark.parametrize("rti", [True, False])
def test_the_current_limit_holds_when_it_binds(rti):
    import dataclasses

    params = rrr.RobotParams.paper()
    params = dataclasses.replace(params, motor=dataclasses.replace(params.motor, i_max_A=1.5))
    free = rrr.simulate(MULTIBODY, _law(), duration_s=0.15)
    assert np.max(np.abs(free.current)) > 3.0  # unconstrained, the transient needs more
    r = rrr.simulate(MULTIBODY, _law(rti=rti), params, duration_s=0.15)
    assert not r.internals["fallback"].any()
    # at the samples, where it is constrained; the real-time iteration's first plan is
    # linearized about the feedforward, far from it (3 % over), every later one about the
    # previous plan; the full solve holds it to its tolerance
    assert np.max(np.abs(r.current[1])) <= 1.5 * (1.05 if rti else 1 + 1e-6)
    assert np.max(np.abs(r.current[2:])) <= 1.5 * (1 + 1e-3)
    assert np.sum(np.abs(r.current[2:]) > 1.5 * 0.999) >= 5  # it did bind


@pytest.mark.parametrize("substeps", [1, 8, 14])
def test_a_prediction_model_too_coarse_for_rk4_is_refused(substeps):
    """Substeps at or past RK4's stability limit on the electrical pole: a ConfigError
    naming the setting and the least count that works (15 at 10 ms), not a solver failure."""
    with pytest.raises(ConfigError, match=rf"control\.nmpc\.model_substeps = {substeps}: "
                                          r".*use at least 15"):
        rrr.simulate(MULTIBODY, _law(model_substeps=substeps), duration_s=0.02)
