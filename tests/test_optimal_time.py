"""Time-optimal path following: playback, limits, an analytic bang-bang case, TOPP-RA, and
the errors."""

import dataclasses

import casadi as ca
import numpy as np
import pytest
import scipy.optimize

import rrr_analysis as rrr
from rrr_analysis.optimal import (
    FreeTimeProblem,
    OCPInfeasibleError,
    resolve_limits,
    time_optimal,
)
from rrr_analysis.optimal.time_optimal import _guess, _guess_duration, path_function

N_CIRCLE = 100


@pytest.fixture(scope="module")
def circle():
    """The paper's circle, one revolution rest to rest, on the decoupled plant."""
    return time_optimal(rrr.CircleTrajectory(), n_intervals=N_CIRCLE)


def test_the_time_optimal_circle_plays_back_as_predicted_within_the_limits(circle):
    run = circle.playback()
    assert np.max(np.abs(run.pose - circle.pose)) < 1e-6  # m (measured: about 1e-9)
    lim = circle.limits
    assert np.max(np.abs(run.voltage)) <= lim["v_max_V"] * (1 + 1e-9)
    assert np.max(np.abs(run.current)) <= lim["i_max_A"] * (1 + 1e-6)
    assert np.max(np.abs(run.omega_m)) <= lim["omega_max_rad_s"] * (1 + 1e-6)
    assert circle.active["i_max_A"] > 0  # the current limit sets the pace
    # on the circle at every sample, once round, from rest to rest
    c = rrr.CircleTrajectory()
    r = np.hypot(circle.pose[:, 0] - c.centre_m[0], circle.pose[:, 1] - c.centre_m[1])
    np.testing.assert_allclose(r, c.radius_m, atol=1e-9)
    np.testing.assert_allclose(circle.progress[[0, -1]], [0.0, 1.0], atol=1e-9)
    assert np.all(np.diff(circle.progress) >= -1e-9)
    np.testing.assert_allclose(run.pose[-1], run.pose[0], atol=1e-8)
    assert np.max(np.abs(run.omega_m[[0, -1]])) < 1e-6
    assert circle.duration_s == circle.cost == pytest.approx(circle.t[-1])
    assert circle.duration_s < 6.0 / 100  # more than a hundred times the paper's pace


def test_a_tighter_current_limit_takes_longer(circle):
    slow = time_optimal(rrr.CircleTrajectory(), n_intervals=N_CIRCLE,
                        limits={"i_max_A": 3.0})
    assert slow.duration_s > circle.duration_s * 1.2  # about sqrt(2) with half the current
    assert np.max(np.abs(slow.playback().current)) <= 3.0 * (1 + 1e-6)


def test_collocation_agrees_with_shooting(circle):
    coll = time_optimal(rrr.CircleTrajectory(), n_intervals=N_CIRCLE, method="collocation")
    assert coll.duration_s == pytest.approx(circle.duration_s, rel=2e-3)
    # the ODE's solution, not the simulator's step: it plays back to the collocation's
    # accuracy
    assert np.max(np.abs(coll.playback().pose - coll.pose)) < 1e-5


def test_fatrop_agrees_with_ipopt(circle):
    """The stages declared in order, fatrop's structure detection accepts the problem."""
    res = time_optimal(rrr.CircleTrajectory(), n_intervals=N_CIRCLE, solver="fatrop")
    assert res.stats["solver"] == "fatrop"
    assert res.duration_s == pytest.approx(circle.duration_s, rel=1e-4)  # measured 1.5e-5
    assert np.max(np.abs(res.playback().pose - res.pose)) < 1e-6


def test_bang_bang_rest_to_rest_matches_the_switching_equation():
    """One motor, La -> 0 (1e-7 H: an electrical time constant of 0.3 us), |V| <= 24 V,
    rest to rest through 1 rad.  With La = 0 the motor is first order,
    w' = -a w + c V; the optimum is +V until t1, -V until T, where
    angle = w_inf (t1 - ln(2 - exp(-a t1)) / a) and T = t1 + ln(2 - exp(-a t1)) / a."""
    p0 = rrr.RobotParams.paper()
    params = dataclasses.replace(p0, motor=dataclasses.replace(p0.motor, La=1e-7))
    plant = rrr.make_plant("decoupled", params)
    m, v_max, angle, n = params.motor, 24.0, 1.0, 100
    a = (m.b + m.Kt * m.Kb / m.Ra) / m.J
    w_inf = m.Kt * v_max / (m.Ra * m.J * a)
    t1 = scipy.optimize.brentq(
        lambda t: w_inf * (t - np.log(2 - np.exp(-a * t)) / a) - angle, 1e-9, 10.0)
    T_exact = t1 + np.log(2 - np.exp(-a * t1)) / a

    lim = resolve_limits({"i_max_A": 1e4, "omega_max_rad_s": 1e5}, m, v_max)
    goal = np.zeros(9)
    goal[0] = angle
    T_guess = 1.3 * T_exact
    # the current is algebraic as La -> 0: at the end it is left free
    prob = FreeTimeProblem(plant, n, np.zeros(9), lim, goal=goal, free_goal=(6, 7, 8),
                           pose=False, duration_guess_s=T_guess)
    Ad, Bd = rrr.motor_zoh(m, T_guess / n)
    U = np.where(np.arange(n) < 0.6 * n, v_max, -v_max)
    x = [np.zeros(3)]
    for v in U:
        x.append(Ad @ x[-1] + Bd[:, 0] * v)
    X = np.zeros((n + 1, 9))
    X[:, [0, 3, 6]] = x
    prob.initial_guess(X, np.c_[U, 0 * U, 0 * U], T_guess)
    prob.opti.minimize(prob.T / T_guess)
    _, V, _, T, *_ = prob.solve()
    assert T == pytest.approx(T_exact, rel=1e-3)  # measured: 5e-5
    # one switch, from +V to -V
    assert np.all(V[: int(t1 / T * n) - 1, 0] > v_max * (1 - 1e-6))
    assert np.all(V[int(t1 / T * n) + 1:, 0] < -v_max * (1 - 1e-6))


def test_the_torque_limited_circle_agrees_with_toppra():
    """Half the circle, rest to rest, joint torques |N Kt i| <= N Kt i_max on the multibody
    plant without electrics (the currents as inputs) and without viscous friction (TOPP's
    constraints are a(s) s'' + b(s) s'^2 + c(s); friction b N^2 theta' is not of that
    form): the toolkit's free-time collocation against TOPP-RA on the same path."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    p0 = rrr.RobotParams.paper()
    params = dataclasses.replace(p0, motor=dataclasses.replace(p0.motor, b=0.0))
    plant = rrr.make_plant("multibody", params)
    path_f = path_function(rrr.CircleTrajectory(), (0.0, 3.0))
    lim = resolve_limits({"omega_max_rad_s": 1e6}, params.motor, 24.0)
    n = 60
    T_guess = _guess_duration(plant, path_f, n, lim, "current")
    X, U, S, _ = _guess(plant, path_f, n, T_guess, 0.0, 0.0, drive="current")
    prob = FreeTimeProblem(plant, n, X[0], lim, goal=X[-1], drive="current",
                           method="collocation", duration_guess_s=T_guess, path=path_f)
    prob.initial_guess(X, U, T_guess, S)
    prob.opti.minimize(prob.T / T_guess)
    # the exact Hessian, compiled: 0.9 s (L-BFGS: 2.6 s)
    T_ocp = prob.solve()[3]

    # the currents that give an acceleration: the model is affine in them
    x = ca.SX.sym("x", 9)
    acc = plant.rhs(x, ca.DM.zeros(6))[3:6]
    G = ca.jacobian(acc, x[6:9])
    free = ca.substitute(acc, x[6:9], ca.DM.zeros(3))
    a = ca.SX.sym("a", 3)
    currents = ca.Function("currents", [x[0:6], a], [ca.solve(G, a - free)])

    def inv_dyn(q, qd, qdd):
        return np.asarray(currents(np.concatenate([q, qd]), qdd)).ravel()

    ss = np.linspace(0.0, 1.0, 801)
    path = toppra.SplineInterpolator(ss, np.asarray(path_f.map(len(ss))(ss)).T)
    i_max = lim["i_max_A"]
    pc = toppra.constraint.JointTorqueConstraint(
        inv_dyn, np.array([[-i_max, i_max]] * 3), np.zeros(3),
        discretization_scheme=toppra.constraint.DiscretizationType.Interpolation)
    algo = toppra.algorithm.TOPPRA([pc], path, gridpoints=np.linspace(0.0, 1.0, 1001),
                                   parametrizer="ParametrizeConstAccel")
    T_toppra = algo.compute_trajectory(0, 0).duration
    assert T_ocp == pytest.approx(T_toppra, rel=1e-2)  # measured: 6e-5


def test_an_impossible_start_speed_is_a_named_error():
    # 3 m/s along the circle: the motors would turn faster than 1 rad/s at the start
    with pytest.raises(OCPInfeasibleError) as info:
        time_optimal(rrr.CircleTrajectory(), n_intervals=20, start_speed_m_s=3.0,
                     limits={"omega_max_rad_s": 1.0})
    assert "nfeasib" in info.value.status


@pytest.mark.parametrize("kwargs, match", [
    ({"path": object()}, "path = <object"),
    ({"n_intervals": 0}, "n_intervals = 0"),
    ({"n_intervals": 2.5}, "n_intervals = 2.5"),
    ({"method": "euler"}, "method = 'euler'"),
    ({"start_speed_m_s": -1.0}, "start_speed_m_s = -1.0"),
    ({"span_s": (1.0, 1.0)}, "span_s"),
    ({"limits": {"i_max": 1.0}}, "unknown limit 'i_max'"),
])
def test_bad_input_is_a_config_error_naming_it(kwargs, match):
    args = {"path": rrr.CircleTrajectory(), "n_intervals": 10, **kwargs}
    with pytest.raises(rrr.ConfigError, match=match):
        time_optimal(**args)


def test_a_path_off_the_workspace_is_named():
    far = rrr.CircleTrajectory(centre_m=(3.0, 3.0))
    with pytest.raises(rrr.UnreachablePoseError):
        time_optimal(far, n_intervals=10)


def test_a_moving_start_is_not_played_back():
    res = time_optimal(rrr.CircleTrajectory(), n_intervals=30, start_speed_m_s=0.1,
                       end_speed_m_s=0.1)
    assert res.duration_s > 0
    w0 = res.state[0, 3:6]
    assert np.max(np.abs(w0)) > 0  # it starts moving
    with pytest.raises(rrr.ConfigError, match="start_speed_m_s"):
        res.playback()


@pytest.mark.slow
def test_the_multibody_circle_plays_back():
    """Slow: about 8 s, and 3 s more in the tests' empty cache to compile the right-hand
    side with its derivatives.  Collocation solves the ODE, not the
    simulator's RK4: the pose agrees (measured 9e-8 m), the currents at the samples less
    well (the 0.25 ms electrical mode within 2 ms intervals: 6.54 A played back against the
    6 A limit)."""
    res = time_optimal(rrr.CircleTrajectory(), rrr.make_plant("multibody"), n_intervals=200,
                       method="collocation")
    run = res.playback()
    assert np.max(np.abs(run.pose - res.pose)) < 1e-6
    assert np.max(np.abs(run.voltage)) <= 24.0 * (1 + 1e-9)
    assert np.max(np.abs(res.state[:, 6:9])) <= 6.0 * (1 + 1e-6)
    assert np.max(np.abs(run.current)) <= 6.0 * 1.15
    assert res.active["v_max_V"] > 0
    assert 0.3 < res.duration_s < 0.6  # measured 0.424 s: 14 times the paper's pace


@pytest.mark.parametrize("name, dt, x_start", [
    ("decoupled", 2e-4, [0.1, -0.2, 0.3, 50.0, -20.0, 10.0, 1.0, -2.0, 0.5]),
    ("multibody", 3e-3, [0.52, 0.36, 0.02, 0.1, -0.05, 0.2, 1.0, -2.0, 0.5]),
])
def test_the_shooting_step_is_the_simulators(name, dt, x_start):
    """One interval of the free-time shooting (dt symbolic) against the simulator's own
    step at the same dt (and, multibody, the same RK4 substeps)."""
    plant = rrr.make_plant(name)
    lim = resolve_limits(None, plant.params.motor, 24.0)
    prob = FreeTimeProblem(plant, 1, x_start, lim, pose=False, duration_guess_s=dt)
    V = np.array([5.0, -3.0, 12.0])
    mine = np.asarray(prob.stage(x_start, V, dt)).ravel()
    sim = plant.stepper(dt, prob.substeps).step(np.asarray(x_start), np.r_[V, 0, 0, 0])
    np.testing.assert_allclose(mine, sim, rtol=1e-12, atol=1e-12)
