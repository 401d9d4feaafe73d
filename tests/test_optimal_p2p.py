"""Point-to-point motion: playback, limits and margins, the demonstration pair, the energy,
the minimum time's bracket, named errors, the singularity constraints on any problem."""

import casadi as ca
import numpy as np
import pytest

import rrr_analysis as rrr
from rrr_analysis import kinematics as kin
from rrr_analysis.optimal import (
    DEMO_GOAL,
    DEMO_START,
    OCPInfeasibleError,
    ShootingProblem,
    plot_margins,
    plot_path,
    point_to_point,
    resolve_limits,
)
from rrr_analysis.optimal.constraints import workspace_guard
from rrr_analysis.optimal.point_to_point import straight_line

#: few intervals keep the file fast; the transcription is the same at any number
N_INTERVALS = 30
#: different margins on the two determinants, so that mixing them up shows
MARGINS = {"delta_I": 0.02, "delta_II": 0.1}
TIME_RTOL = 1e-2


def numeric_dets(poses, theta, params=None):
    """det_A_n, det_B_n of poses with their joint angles, in numpy from the geometry (not
    the CasADi model): A_i = d/dpose, B_ii = d/dtheta_i of |C_i - B_i|^2 - l2^2, each row
    of A over 2 l2 and its moment over the characteristic length, B over 2 l1 l2."""
    g = (params or rrr.RobotParams.paper()).geometry
    base, plat = g.base_array, g.platform_array
    l1, l2, L = np.array(g.link1), np.array(g.link2), g.characteristic_length_m
    det_A, det_B = [], []
    for (x, y, phi), th in zip(np.atleast_2d(poses), np.atleast_2d(theta), strict=True):
        R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
        dR = np.array([[-np.sin(phi), -np.cos(phi)], [np.cos(phi), -np.sin(phi)]])
        rows, diag = [], []
        for i in range(3):
            e = np.array([x, y]) + R @ plat[i] - base[i] - l1[i] * np.array(
                [np.cos(th[i]), np.sin(th[i])])
            rows.append(np.r_[2 * e, 2 * e @ (dR @ plat[i]) / L] / (2 * l2[i]))
            diag.append(-2 * e @ (l1[i] * np.array([-np.sin(th[i]), np.cos(th[i])])))
        det_A.append(np.linalg.det(np.array(rows)))
        det_B.append(np.prod(diag) / np.prod(2 * l1 * l2))
    return np.array(det_A), np.array(det_B)


def test_the_numeric_determinants_are_the_models():
    poses = straight_line(DEMO_START, DEMO_GOAL, 4)
    theta = kin.inverse_kinematics(poses)
    m = kin.singularity_measures(poses)
    a, b = numeric_dets(poses, theta)
    np.testing.assert_allclose(a, m.det_A_normalized, rtol=1e-9)
    np.testing.assert_allclose(b, m.det_B_normalized, rtol=1e-9)


@pytest.fixture(scope="module")
def energy():
    return point_to_point(DEMO_START, DEMO_GOAL, duration_s=0.05, singularity_margin=MARGINS,
                          intervals=N_INTERVALS)


@pytest.fixture(scope="module")
def fastest():
    # a looser tolerance than the default 1e-3 (three bisections fewer), for time
    return point_to_point(DEMO_START, DEMO_GOAL, objective="time", intervals=N_INTERVALS,
                          rtol=TIME_RTOL)


def test_the_motion_plays_back_from_rest_to_rest(energy):
    run = energy.playback()
    assert np.max(np.abs(run.pose - energy.pose)) < 1e-6  # m
    assert energy.stats["status"] == "Solve_Succeeded" and energy.stats["iterations"] > 0
    np.testing.assert_allclose(run.pose[0], DEMO_START, atol=1e-9)
    np.testing.assert_allclose(run.pose[-1], DEMO_GOAL, atol=1e-9)
    for a in (run.omega_m[-1], run.current[-1]):  # at rest at the goal
        np.testing.assert_allclose(a, 0.0, atol=1e-8)
    assert energy.duration_s == pytest.approx(0.05) and len(energy.t) == N_INTERVALS + 1
    # a continuous motion, no jump between assemblies: the forward kinematics of each
    # sample's joint angles, from the previous sample's pose, is the next pose
    for k in range(1, len(run.t)):
        fk = kin.forward_kinematics(run.theta[k], run.pose[k - 1])
        np.testing.assert_allclose(fk, run.pose[k], atol=1e-9)


def test_the_demo_line_crosses_type_II_and_the_optimum_keeps_the_margins(energy):
    line = straight_line(DEMO_START, DEMO_GOAL, 200)
    a_line, _ = numeric_dets(line, kin.inverse_kinematics(line))
    assert a_line[0] > 0 and a_line[-1] > 0 and a_line.min() < -0.1  # crosses twice
    run = energy.playback()
    a, b = numeric_dets(run.pose, run.theta)  # the played-back poses and joint angles
    assert a.min() >= MARGINS["delta_II"] - 1e-8
    assert b.min() >= MARGINS["delta_I"] - 1e-8
    assert energy.active["delta_II"] > 0  # the margin shapes the motion
    assert energy.active["delta_II"] == pytest.approx(
        np.mean(a <= MARGINS["delta_II"] * (1 + 1e-6)))
    assert energy.limits["delta_II"] == MARGINS["delta_II"]


def test_the_energy_is_the_integral_of_Ra_i2_between_the_samples(energy):
    """Played back at a 200th of the sample time (the same held voltages), the copper
    loss by the trapezoidal rule on the fine samples: the current's transients between
    the samples are part of it."""
    m = 200
    fine = rrr.simulate(energy.scenario.replace(dt_s=energy.t[1] / m),
                        rrr.OpenLoopLaw(np.repeat(energy.voltage, m, axis=0)), energy.plant)
    Ra = energy.plant.params.motor.Ra
    loss = np.trapezoid(Ra * np.sum(fine.current**2, axis=1), fine.t)
    assert energy.cost == pytest.approx(loss, rel=1e-4)
    assert energy.stats["energy_J"] == energy.cost


def test_limits_hold_when_played_back_and_the_active_ones_are_named(fastest):
    run = fastest.playback()
    lim = fastest.limits
    assert np.max(np.abs(run.pose - fastest.pose)) < 1e-6
    assert np.max(np.abs(run.voltage)) <= lim["v_max_V"] + 1e-9
    assert np.max(np.abs(run.current)) <= lim["i_max_A"] * (1 + 1e-6)
    assert np.max(np.abs(run.omega_m)) <= lim["omega_max_rad_s"] * (1 + 1e-6)
    a, b = numeric_dets(run.pose, run.theta)
    assert min(a.min(), b.min()) >= 0.05 - 1e-8  # the default margin on both
    assert fastest.active["i_max_A"] > 0  # the current limit is what sets the time


def test_the_minimum_time_is_bracketed_and_a_shorter_duration_is_infeasible(fastest):
    lo, hi = fastest.stats["bracket_s"]
    assert fastest.duration_s == fastest.cost == hi == fastest.stats["minimum_duration_s"]
    assert 0 < hi - lo <= TIME_RTOL * hi
    assert fastest.name == "P2P-TIME" and fastest.stats["objective"] == "time"
    trials = fastest.stats["trials"]
    assert any(not e["feasible"] and e["duration_s"] == lo for e in trials)
    # from the straight line again: feasible at the duration found, not just below it
    again = point_to_point(DEMO_START, DEMO_GOAL, duration_s=hi, intervals=N_INTERVALS)
    assert again.duration_s == pytest.approx(hi)
    with pytest.raises(OCPInfeasibleError) as info:  # too short for the limits
        point_to_point(DEMO_START, DEMO_GOAL, duration_s=lo * (1 - 1e-3),
                       intervals=N_INTERVALS)
    assert "nfeasible" in info.value.status


def _beyond_the_locus():
    """The pose of the demo line deepest in det A < 0."""
    line = straight_line(DEMO_START, DEMO_GOAL, 200)
    return line[np.argmin(kin.singularity_measures(line).det_A_normalized)]


@pytest.mark.parametrize("kwargs, match", [
    ({"start": (2.0, 2.0, 0.0)}, r"start = \[2.0, 2.0, 0.0\]: unreachable .*chain"),
    ({"goal": (0.5, 0.35)}, r"goal = \(0.5, 0.35\): expected 3 finite numbers"),
    ({"singularity_margin": 0.3}, r"start = .*inside the type II singularity margin"),
    ({"singularity_margin": {"delta_I": 0.3}}, r"start = .*inside the type I singularity"),
    ({"goal": "beyond"}, r"det_A_n is .* every motion between them crosses a type II"),
    ({"objective": "fast"}, r"objective = 'fast': choose from energy, time"),
    ({"duration_s": 0.0}, r"duration_s = 0.0: must be a positive number"),
    ({"duration_s": -1}, r"duration_s = -1: must be a positive number"),
    ({"singularity_margin": -0.1}, r"singularity_margin.delta_I = -0.1"),
    ({"singularity_margin": {"delta": 0.1}}, r"singularity_margin: unknown key 'delta'"),
    ({"limits": {"i_max": 1.0}}, r"unknown limit 'i_max'"),
    ({"goal": DEMO_START}, r"start = goal = .*nothing to move"),
])
def test_bad_inputs_are_named(kwargs, match):
    args = {"start": DEMO_START, "goal": DEMO_GOAL, "duration_s": 0.05, **kwargs}
    if args["goal"] == "beyond":
        args["goal"] = _beyond_the_locus()
    with pytest.raises(rrr.ConfigError, match=match):
        point_to_point(**args)


def test_a_problem_of_ones_own_takes_the_margins_and_reports_them():
    """The constraints on a ShootingProblem built by hand: held still at a pose near the
    type II locus, the margin is what stops a move towards it."""
    plant = rrr.make_plant("decoupled")
    n, dt = 10, 0.01
    start = np.asarray(DEMO_START)
    lim = resolve_limits(None, plant.params.motor, 24.0)
    prob = ShootingProblem(plant, dt, n, plant.rest_state(start), np.zeros((n, 3)), lim,
                           pose0=start)
    floors = prob.add_singularity_margin(delta_II=0.2)  # at: the first node's guess
    prob.keep_in_workspace()
    assert set(floors) == {"delta_II"}
    toward = _beyond_the_locus()  # pull the last pose into the singular region
    guard = workspace_guard(prob.pose, plant.params)  # no iterate outside the workspace
    prob.opti.minimize(1e3 * ca.sumsqr(prob.pose[:, n] - toward) + guard)
    # IPOPT's monotone barrier wanders here (the floor meets the guard's evaluation
    # errors): 336 or 2,238 iterations as rounding goes; the adaptive one takes about 45
    *_, P, _, _, active = prob.solve(options={"ipopt.mu_strategy": "adaptive"})
    a = kin.singularity_measures(P).det_A_normalized
    assert a.min() >= 0.2 - 1e-8 and active["delta_II"] > 0
    assert set(active) >= {"workspace", "delta_II", "i_max_A"}
    joint_space = ShootingProblem(plant, dt, n, plant.rest_state(start), np.zeros((n, 3)),
                                  lim, pose=False)
    with pytest.raises(rrr.ConfigError, match="no pose"):
        joint_space.keep_in_workspace()


def test_the_path_plots_over_the_workspace_map_with_its_margins(energy):
    fig = plot_path(energy, resolution=60)
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert {"P2P-ENERGY path", "start", "end", "reference"} <= set(labels)
    fig = plot_margins(energy)
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert "det A_n (type II), motion" in labels and "det B_n (type I), straight line" in labels
    # the motion keeps its margin, which is drawn
    curve = fig.axes[0].get_lines()[0].get_ydata()
    assert curve.min() >= MARGINS["delta_II"] - 1e-8
    assert any(np.allclose(ln.get_ydata(), MARGINS["delta_II"]) for ln in fig.axes[0].get_lines())


@pytest.mark.slow
def test_the_default_duration_is_twice_the_minimum_time():
    res = point_to_point(DEMO_START, DEMO_GOAL, intervals=N_INTERVALS)
    T = res.stats["minimum_duration_s"]
    assert res.duration_s == pytest.approx(2 * T)
    fastest = point_to_point(DEMO_START, DEMO_GOAL, duration_s=T, intervals=N_INTERVALS)
    assert res.cost < fastest.cost  # slower costs less


@pytest.mark.slow
def test_the_multibody_plant_moves_from_rest_to_rest():
    """Slow (a minute): the multibody transcription's derivatives run on CasADi's virtual
    machine, and its RK4 substeps grow with the duration, so a short move (14 mm)."""
    plant = rrr.make_plant("multibody")
    goal = np.asarray(DEMO_START) + (0.01, 0.01, 0.0)
    res = point_to_point(DEMO_START, goal, duration_s=0.15, intervals=10, plant=plant)
    run = res.playback()
    assert np.max(np.abs(run.pose - res.pose)) < 1e-6
    np.testing.assert_allclose(run.pose[-1], goal, atol=1e-9)
    np.testing.assert_allclose(run.current[-1], 0.0, atol=1e-8)
    assert np.max(np.abs(run.current)) <= res.limits["i_max_A"] * (1 + 1e-6)
    a, b = numeric_dets(run.pose, run.theta)
    assert min(a.min(), b.min()) >= 0.05 - 1e-8
    m = 100  # the copper loss against a playback at a 100th of the sample time
    fine = rrr.simulate(res.scenario.replace(dt_s=res.t[1] / m),
                        rrr.OpenLoopLaw(np.repeat(res.voltage, m, axis=0)), plant)
    Ra = plant.params.motor.Ra
    loss = np.trapezoid(Ra * np.sum(fine.current**2, axis=1), fine.t)
    assert res.cost == pytest.approx(loss, rel=1e-2)
