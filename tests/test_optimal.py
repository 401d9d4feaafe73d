"""Optimal control: the tracking bound, playback, limits, errors, and a peer."""

import json

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

import rrr_analysis as rrr
from rrr_analysis.optimal import (
    OCPInfeasibleError,
    OCPSolveError,
    ShootingProblem,
    best_tracking,
    resolve_limits,
)


@pytest.fixture(scope="module")
def bound2():
    return best_tracking(rrr.get_scenario(2).replace(duration_s=1.0))


def test_the_bound_plays_back_as_predicted_and_beats_every_controller(bound2):
    run = bound2.playback()
    assert np.max(np.abs(run.pose - bound2.pose)) < 1e-6  # m
    assert bound2.stats["status"] == "Solve_Succeeded" and bound2.stats["iterations"] > 0
    # its cost is the metric the controllers report
    assert bound2.metrics()["rms_platform_error_mm"] == pytest.approx(np.sqrt(bound2.cost),
                                                                       rel=1e-9)
    sc = rrr.get_scenario(2).replace(duration_s=1.0)
    for law in ("NONSYNC", "SYNC1", "SYNC2"):
        m = rrr.simulate(sc, law).metrics()
        assert bound2.metrics()["rms_platform_error_mm"] < m["rms_platform_error_mm"], law
    # the 30 mm start offset is unavoidable: the bound is at least that sample's share
    assert bound2.cost >= 30.0 ** 2 / len(bound2.t) * (1 - 1e-9)


def test_the_bound_respects_tight_limits_and_says_which_were_active():
    sc = rrr.get_scenario(1).replace(duration_s=0.5)
    res = best_tracking(sc, limits={"i_max_A": 0.002, "v_max_V": 0.5})
    run = res.playback()
    assert np.max(np.abs(run.voltage)) <= 0.5 + 1e-9
    assert np.max(np.abs(run.current)) <= 0.002 * (1 + 1e-6)
    assert res.active["i_max_A"] > 0  # the current limit shapes the solution
    loose = best_tracking(sc)
    assert loose.cost < res.cost


def test_the_bound_on_the_multibody_plant_plays_back():
    """The multibody step with its compiled Jacobian (most of this test's time is the
    first compile of it) and a Gauss-Newton Hessian; fatrop, which needs the exact
    Hessian, is a named error."""
    sc = rrr.get_scenario(3).replace(duration_s=0.1)
    res = best_tracking(sc)
    run = res.playback()
    assert np.max(np.abs(run.pose - res.pose)) < 1e-6  # m
    assert res.stats["status"] == "Solve_Succeeded"
    assert res.cost <= rrr.simulate(sc, "NONSYNC").metrics()["rms_platform_error_mm"] ** 2
    with pytest.raises(OCPSolveError, match="fatrop could not solve this problem: it "
                                            "needs the exact Hessian"):
        best_tracking(sc, solver="fatrop")


@pytest.mark.slow
def test_the_bound_on_case_3_beats_every_controller():
    """Case 3 whole: 600 intervals of 20 RK4 substeps on the multibody plant."""
    sc = rrr.get_scenario(3)
    res = best_tracking(sc)
    assert np.max(np.abs(res.playback().pose - res.pose)) < 1e-6  # m
    rms = res.metrics()["rms_platform_error_mm"]
    assert rms == pytest.approx(np.sqrt(res.cost), rel=1e-9)
    for law in ("NONSYNC", "SYNC1", "SYNC2"):
        assert rms < rrr.simulate(sc, law).metrics()["rms_platform_error_mm"], law


def test_an_infeasible_problem_is_a_named_error():
    plant = rrr.make_plant("decoupled")
    n = 10
    x0 = plant.rest_state([0.5, 0.35, 0.0])
    lim = resolve_limits({"v_max_V": 1e-3}, plant.params.motor, 24.0)
    prob = ShootingProblem(plant, 0.01, n, x0, np.zeros((n, 3)), lim, pose=False)
    target = x0.copy()
    target[0] += 1.0  # a radian in 0.1 s on a millivolt
    prob.opti.subject_to(prob.X[:, n] == target)
    prob.opti.minimize(prob.U[0, 0] ** 2)
    with pytest.raises(OCPSolveError) as info:
        prob.solve()
    assert isinstance(info.value, OCPInfeasibleError)
    assert "nfeasible" in info.value.status
    assert info.value.active["v_max_V"] > 0  # the voltage limit is what makes it infeasible


def test_limits_and_solvers_are_checked():
    motor = rrr.RobotParams.paper().motor
    assert resolve_limits(None, motor, 24.0) == {"v_max_V": 24.0, "i_max_A": 6.0,
                                                 "omega_max_rad_s": pytest.approx(1047.2,
                                                                                  abs=0.1)}
    with pytest.raises(rrr.ConfigError, match="unknown limit 'i_max'"):
        resolve_limits({"i_max": 1.0}, motor, 24.0)
    with pytest.raises(rrr.ConfigError, match="limits.v_max_V = -1"):
        resolve_limits({"v_max_V": -1}, motor, 24.0)
    with pytest.raises(rrr.ConfigError, match="solver = 'snopt'"):
        best_tracking(rrr.get_scenario(1).replace(duration_s=0.05), solver="snopt")


def test_minimum_energy_rest_to_rest_matches_python_control():
    """One motor, rest to rest through 1 rad in 50 intervals of 10 ms, minimum sum of
    Ra i^2 dt: the toolkit's multiple shooting against control.optimal.solve_ocp on the same
    discrete-time model."""
    import control
    import control.optimal as opt

    plant = rrr.make_plant("decoupled")
    motor = plant.params.motor
    n, dt = 50, 0.01
    lim = resolve_limits(None, motor, 24.0)
    prob = ShootingProblem(plant, dt, n, np.zeros(9), np.zeros((n, 3)), lim, pose=False)
    target = np.zeros(9)
    target[0] = 1.0
    prob.opti.subject_to(prob.X[:, n] == target)
    scale = 1e6  # the energy is of the order of 1e-7 J: scaled, so that both solvers'
    # tolerances mean the same (SLSQP's ftol is absolute)
    prob.opti.minimize(scale * motor.Ra * dt * (prob.X[6, :-1] @ prob.X[6, :-1].T))
    *_, cost, stats, _ = prob.solve()

    Ad, Bd = rrr.motor_zoh(motor, dt)
    sys = control.ss(Ad, Bd[:, :1], np.eye(3), 0, dt)
    Q = np.diag([0.0, 0.0, scale * motor.Ra * dt])
    peer = opt.solve_ocp(sys, np.arange(n + 1) * dt, [0, 0, 0], opt.quadratic_cost(
        sys, Q, np.zeros((1, 1))), terminal_constraints=[
        opt.state_range_constraint(sys, [1.0, 0, 0], [1.0, 0, 0])],
        minimize_options={"ftol": 1e-12, "maxiter": 2000})
    assert peer.success
    peer_cost = float(np.sum(scale * motor.Ra * dt * peer.states[2, :-1] ** 2))
    assert cost == pytest.approx(peer_cost, rel=1e-4)


def test_an_open_loop_law_replays_a_closed_loop_run_exactly():
    run = rrr.simulate(2, "SYNC2", duration_s=1.0)
    replay = rrr.simulate(2, rrr.OpenLoopLaw(run.voltage), duration_s=1.0)
    np.testing.assert_array_equal(replay.theta, run.theta)
    np.testing.assert_array_equal(replay.voltage, run.voltage)
    longer = rrr.simulate(2, rrr.OpenLoopLaw(run.voltage[:50]), duration_s=1.0)
    np.testing.assert_array_equal(longer.voltage[50:], 0.0)  # zero after the sequence
    for bad in (np.zeros((5, 2)), np.full((5, 3), np.nan), [1, 2, 3]):
        with pytest.raises(rrr.ConfigError, match="voltages"):
            rrr.OpenLoopLaw(bad)


def test_a_result_summarizes_for_json_and_plots_its_solution_against_the_limits(bound2):
    """to_dict: plain JSON of the result's numbers, copies of its dicts; plot: the held
    voltages and the playback's currents with the limits dashed at +/-, and the playback's
    platform error in mm."""
    d = bound2.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert d["cost"] == bound2.cost and d["duration_s"] == bound2.duration_s
    assert d["limits"] == bound2.limits and d["stats"] == bound2.stats
    d["limits"]["i_max_A"] = -1.0
    assert bound2.limits["i_max_A"] == 6.0  # a copy: the result is unchanged
    run = bound2.playback()
    volt, cur, err = bound2.plot().axes
    for ax, data, limit in ((volt, bound2.voltage, "v_max_V"), (cur, run.current, "i_max_A")):
        curves = [ln for ln in ax.lines if ln.get_linestyle() == "-"]
        assert_allclose(np.array([ln.get_ydata() for ln in curves]).T, data, rtol=0, atol=0)
        dashed = sorted(ln.get_ydata()[0] for ln in ax.lines if ln.get_linestyle() == "--")
        assert dashed == [-bound2.limits[limit], bound2.limits[limit]]
    assert_allclose(err.lines[0].get_ydata(), run.platform_error_m * 1e3, rtol=0, atol=0)
    assert err.get_ylabel() == "platform error (mm)"


def test_fatrop_finds_the_optimum_ipopt_finds(bound2):
    res = best_tracking(rrr.get_scenario(2).replace(duration_s=1.0), solver="fatrop")
    assert res.stats["solver"] == "fatrop" and res.stats["iterations"] > 0
    assert res.cost == pytest.approx(bound2.cost, rel=1e-8)
    # the optimum's voltages are not unique (the orientation is free within its band):
    # the poses are, to the solvers' tolerances, and fatrop's play back as predicted
    assert np.max(np.abs(res.pose[:, :2] - bound2.pose[:, :2])) < 1e-6  # m
    assert np.max(np.abs(res.playback().pose - res.pose)) < 1e-6


def test_a_solver_that_cannot_start_is_a_named_error():
    """A constraint that couples two samples breaks the stages fatrop needs."""
    plant = rrr.make_plant("decoupled")
    n = 10
    lim = resolve_limits(None, plant.params.motor, 24.0)
    prob = ShootingProblem(plant, 0.01, n, plant.rest_state([0.5, 0.35, 0.0]),
                           np.zeros((n, 3)), lim, pose=False)
    prob.opti.subject_to(prob.X[0, 2] == prob.X[0, 8])
    prob.opti.minimize(prob.U[0, 0] ** 2)
    with pytest.raises(OCPSolveError, match="fatrop could not solve this problem: Fatrop"):
        prob.solve("fatrop")
    prob.solve("ipopt")  # which does not mind


def test_the_multibody_steps_jacobian_is_casadis():
    """The hand-chained Jacobian an optimal control problem compiles with the multibody
    step, against CasADi's own derivative of the same step (both on CasADi's virtual
    machine: nothing compiled here)."""
    from rrr_analysis.dynamics import _multibody_step_jacobian, _multibody_symbolic

    plant = rrr.make_plant("multibody")
    p, s = plant.params, plant.settings
    key = (p.geometry, p.masses, plant.gear_ratio, s["gravity_m_s2"], s["mode"], 0.01, 20)
    step, jac = _multibody_symbolic(*key)[0], _multibody_step_jacobian(*key)
    x = np.array([0.5, 0.35, 0.02, 0.01, -0.02, 0.1, 0.1, -0.2, 0.3])
    u = np.array([1.0, -2.0, 3.0, 1e-5, -2e-5, 0.0])
    c = plant.symbolic_step(0.01).constants
    theirs, ours = step.jacobian()(x, u, c, 0), jac(x, u, c, 0)
    for a, b in zip(theirs[:2], ours[:2], strict=True):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=0,
                                   atol=1e-12 * np.max(np.abs(np.asarray(a))))
    assert ours[2].nnz() == 0  # the motor parameters are constants, never variables


def test_the_multibody_rhs_derivatives_are_casadis():
    """The Jacobian, gradient and Hessian a collocation problem compiles with the multibody
    right-hand side, against CasADi's own derivatives of it (on CasADi's virtual machine:
    nothing compiled here); those with respect to the motor parameters are empty."""
    from rrr_analysis.dynamics import _multibody_rhs_derivatives

    plant = rrr.make_plant("multibody")
    p, s = plant.params, plant.settings
    f, *ours = _multibody_rhs_derivatives(p.geometry, p.masses, plant.gear_ratio,
                                          s["gravity_m_s2"], s["mode"])
    adj = f.reverse(1)
    theirs = [f.jacobian(), adj, adj.jacobian()]
    x = np.array([0.5, 0.35, 0.02, 0.01, -0.02, 0.1, 0.1, -0.2, 0.3])
    args = [x, np.array([1.0, -2.0, 3.0]), plant.symbolic_step(0.01).constants, 0,
            np.linspace(-1.0, 1.0, 9), 0, 0, 0]
    for mine, ref in zip(ours, theirs, strict=True):
        assert mine.name() == ref.name()
        assert mine.name_in() == ref.name_in() and mine.name_out() == ref.name_out()
        a = ref(*args[:ref.n_in()])
        b = mine(*args[:mine.n_in()])
        for name, ra, rb in zip(ref.name_out(), a, b, strict=True):
            if "motor" in name:
                assert rb.nnz() == 0  # constants, never variables
                continue
            ra, rb = np.asarray(ca.DM(ra)), np.asarray(ca.DM(rb))
            np.testing.assert_allclose(rb, ra, rtol=0,
                                       atol=1e-12 * max(np.max(np.abs(ra)), 1.0))


def test_both_warm_starts_reach_the_same_bound():
    """The joint-space QP start and the NONSYNC start: one optimal path (to the solver's
    tolerance), whatever the start; the orientation, free within its tolerance and not in
    the objective, need not be the same."""
    sc = rrr.get_scenario(2).replace(duration_s=0.6)
    a = best_tracking(sc, warm_start="joint-space")
    b = best_tracking(sc, warm_start="NONSYNC")
    assert a.cost == pytest.approx(b.cost, rel=1e-7)
    np.testing.assert_allclose(a.pose[:, :2], b.pose[:, :2], atol=1e-7)
    with pytest.raises(rrr.ConfigError, match="warm_start = 'QP'"):
        best_tracking(sc, warm_start="QP")


def test_a_signal_during_a_solve_stops_it_at_the_next_iteration(monkeypatch):
    """A Ctrl-C recorded by a command's signal handler (or one that lands in the solver's
    iteration callback) ends IPOPT at its next iteration as KeyboardInterrupt, not as a
    failed solve, and not after the solve has run to its end."""
    import signal

    from rrr_analysis import _interrupt

    sc = rrr.get_scenario(1).replace(duration_s=0.2)
    seen = []
    check = _interrupt.check

    def counting():
        seen.append(1)
        check()

    monkeypatch.setattr(_interrupt, "check", counting)
    best_tracking(sc)  # no signal: the callback runs at every iteration
    assert len(seen) >= 2
    monkeypatch.setattr(_interrupt, "_requested", signal.SIGINT)
    seen.clear()
    with pytest.raises(KeyboardInterrupt):
        best_tracking(sc)
    assert len(seen) == 1  # stopped at its first iteration


def test_the_bound_starts_from_the_joint_space_qp_when_nonsync_diverges(monkeypatch):
    """An SMC gain K of 2000 destabilizes the sampled loop (NONSYNC diverges at 0.09 s):
    the bound still starts from a trajectory that tracks (the joint-space QP), and finds
    the same optimum as when told to start there."""
    import rrr_analysis.optimal.problems as P

    sc = rrr.get_scenario(1).replace(duration_s=0.5, **{"control.smc.K": 2000.0})
    with pytest.raises(rrr.SimulationDivergedError):
        rrr.simulate(sc, "NONSYNC")
    calls = []
    qp = P._joint_space_voltages
    monkeypatch.setattr(P, "_joint_space_voltages", lambda *a: calls.append(1) or qp(*a))
    default = best_tracking(sc)
    assert calls == [1]
    told = best_tracking(sc, warm_start="joint-space")
    assert default.cost == pytest.approx(told.cost, rel=1e-9)
    assert default.playback().metrics()["rms_platform_error_mm"] < 30.0
