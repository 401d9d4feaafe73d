"""Point-to-point motion (rrr_analysis.optimal.point_to_point) against references of its own:
the minimum-energy motion of a short move against the linear-quadratic optimum solved in
numpy, the copper loss of a step against a quadrature and a hand-written RK4, the
straight-line guess against the quintic, the inverse-dynamics guess against finite
differences of the inverse kinematics, the bang-coast-bang start of the minimum-time search
against its formula, the search's steps and records, the plumbing of the options, and every
refusal's message in whole."""

import dataclasses
import importlib
import time

import casadi as ca
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import rrr_analysis as rrr
from rrr_analysis import kinematics as kin
from rrr_analysis.optimal import DEMO_GOAL, DEMO_START, OCPInfeasibleError, point_to_point
from rrr_analysis.optimal.ocp import OCPSolveError

# the module (its name in rrr_analysis.optimal is the function's)
p2p = importlib.import_module("rrr_analysis.optimal.point_to_point")

#: a short move near home whose normalized determinants both grow from the start (so that
#: margins set to the start's own values hold there with equality and bind nowhere else)
HOME = (0.5, 0.35, 0.0)
NEAR = (0.49, 0.345, 0.02)
#: a move on which the second joint angle crosses +-pi (from 3.138 to -3.038 rad)
ACROSS = ((0.89, 0.536, -0.18), (0.87, 0.516, -0.18))
MODE = (1, 1, 1)


def measures(pose, params=None):
    """The kinematics model's measures at one pose, as flat arrays (the values the checks of
    the end poses see)."""
    km = kin.model(params)
    out = km.measures(pose=ca.DM(np.asarray(pose, float)), mode=ca.DM(MODE))
    return {k: np.asarray(v, dtype=float).ravel() for k, v in out.items()}


# -- the straight line -----------------------------------------------------------------------


def test_the_straight_line_is_the_quintic_blend_between_the_poses():
    start, goal = np.array([0, 1, 2]), np.array([4, -1, 2])  # integers: floats come out
    line = p2p.straight_line(start, goal, 4)
    tau = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5  # 0, 0.103515625, 0.5, 0.896484375, 1
    np.testing.assert_allclose(s, [0, 0.103515625, 0.5, 0.896484375, 1], rtol=0, atol=1e-15)
    assert line.shape == (5, 3) and line.dtype == float
    np.testing.assert_allclose(line, start + s[:, None] * (goal - start), rtol=0, atol=1e-14)
    np.testing.assert_array_equal(line[0], start)
    np.testing.assert_array_equal(line[-1], goal)
    # rest to rest: the blend's first two derivatives vanish at both ends
    fine = p2p.straight_line((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), 1000)[:, 0]
    h = 1e-3
    assert abs(fine[1] - fine[0]) / h < 1e-4 and abs(fine[-1] - fine[-2]) / h < 1e-4
    assert abs(fine[2] - 2 * fine[1] + fine[0]) / h**2 < 0.1


# -- the margins and the end poses -----------------------------------------------------------


def test_the_margins_default_to_0_05_on_both_determinants_and_merge_a_dict():
    assert p2p.DEFAULT_SINGULARITY_MARGIN == 0.05
    assert p2p._margins(None) == {"delta_I": 0.05, "delta_II": 0.05}
    assert p2p._margins(0.2) == {"delta_I": 0.2, "delta_II": 0.2}
    assert p2p._margins(0) == {"delta_I": 0.0, "delta_II": 0.0}
    assert p2p._margins({}) == {"delta_I": 0.05, "delta_II": 0.05}
    assert p2p._margins({"delta_II": 0.1}) == {"delta_I": 0.05, "delta_II": 0.1}
    assert p2p._margins({"delta_I": 0.3}) == {"delta_I": 0.3, "delta_II": 0.05}
    both = p2p._margins({"delta_I": 1, "delta_II": np.float32(0.5)})
    assert both == {"delta_I": 1.0, "delta_II": 0.5}
    assert all(type(v) is float for v in both.values())


@pytest.mark.parametrize("value, message", [
    ({"delta": 0.1, "Delta_II": 0.2},
     "singularity_margin: unknown key 'delta' (known: delta_I, delta_II)"),
    ({"delta_i": 0.1}, "singularity_margin: unknown key 'delta_i' (known: delta_I, delta_II)"),
    ({"delta_II": -1}, "singularity_margin.delta_II = -1: must be a number >= 0"),
    ({"delta_I": "0.1"}, "singularity_margin.delta_I = '0.1': must be a number >= 0"),
    (-0.5, "singularity_margin.delta_I = -0.5: must be a number >= 0"),
    (np.nan, "singularity_margin.delta_I = nan: must be a number >= 0"),
])
def test_a_bad_margin_is_refused_with_its_whole_message(value, message):
    with pytest.raises(rrr.ConfigError) as info:
        p2p._margins(value)
    assert str(info.value) == message
    with pytest.raises(rrr.ConfigError) as info:  # the same through point_to_point
        point_to_point(HOME, NEAR, duration_s=0.1, singularity_margin=value)
    assert str(info.value) == message


def test_an_end_pose_exactly_at_its_margins_is_accepted():
    """The margins are ``|det| >= delta``: equality is allowed, a hair more is not."""
    km, mode = kin.model(), np.asarray(MODE, float)
    pose = np.asarray(HOME)
    m = measures(HOME)
    a, b = abs(m["det_A_n"][0]), abs(m["det_B_n"][0])
    out = p2p._check_end("start", pose, km, mode, {"delta_I": b, "delta_II": a})
    np.testing.assert_array_equal(out["det_A_n"], m["det_A_n"])
    np.testing.assert_array_equal(out["margin"], m["margin"])
    assert out["margin"].shape == (3,) and out["det_B_n"].shape == (1,)
    # the workspace's edge is in it: a chain stretched out (reach margin exactly 0)
    edge = np.array([1.126519951443241, 0.40197807425086646, 0.0])
    at_edge = p2p._check_end("goal", edge, km, mode, {"delta_I": 0.0, "delta_II": 0.0})
    assert at_edge["margin"][0] == 0.0 and at_edge["det_B_n"][0] == 0.0
    where = f"start = {pose.tolist()}"
    for margins, det, key, value, kind in (
            ({"delta_I": b, "delta_II": np.nextafter(a, 2)}, "det_A_n", "delta_II", a, "II"),
            ({"delta_I": np.nextafter(b, 1), "delta_II": a}, "det_B_n", "delta_I", b, "I")):
        with pytest.raises(rrr.ConfigError) as info:
            p2p._check_end("start", pose, km, mode, margins)
        assert str(info.value) == (f"{where}: inside the type {kind} singularity margin: "
                                   f"|{det}| = {value:.4g} < {key} = {margins[key]:.4g}")


def _reach_margins(pose, params=None):
    """Each chain's reach margin [m], from the geometry in numpy: the distance d from its
    base joint to its platform joint must lie in [|l1 - l2|, l1 + l2]."""
    g = (params or rrr.RobotParams.paper()).geometry
    x, y, phi = pose
    R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    out = []
    for i in range(3):
        d = np.linalg.norm(np.array([x, y]) + R @ g.platform_array[i] - g.base_array[i])
        out.append(min(d - abs(g.link1[i] - g.link2[i]), g.link1[i] + g.link2[i] - d))
    return np.array(out)


@pytest.mark.parametrize("which", ["start", "goal"])
def test_an_unreachable_end_names_itself_its_chain_and_its_reach_margin(which):
    far = (-0.3, 0.2, 0.0)  # beyond the reach of the second chain, the one farthest
    reach = _reach_margins(far)
    k = int(np.argmin(reach))
    assert k == 1 and reach[k] < 0 and reach[0] > 0 and reach[2] > 0  # (the premise)
    args = {"start": HOME, "goal": NEAR, **{which: far}}
    with pytest.raises(rrr.ConfigError) as info:
        point_to_point(**args, duration_s=0.1)
    assert str(info.value) == (
        f"{which} = [-0.3, 0.2, 0.0]: unreachable in working mode [1, 1, 1]: chain 2 cannot "
        f"reach its platform joint (reach margin {reach[k] * 1e3:.4g} mm)")
    assert f"{reach[k] * 1e3:.4g}" == "-131.2"


@pytest.mark.parametrize("start, goal, which, det, key, kind, margins", [
    (HOME, NEAR, "start", "det_A_n", "delta_II", "II", {"delta_II": 1.7}),
    (NEAR, HOME, "goal", "det_A_n", "delta_II", "II", {"delta_II": 1.68}),
    (HOME, NEAR, "start", "det_B_n", "delta_I", "I", {"delta_I": 0.2256}),
    (NEAR, HOME, "goal", "det_B_n", "delta_I", "I", {"delta_I": 0.226}),
])
def test_an_end_inside_a_margin_is_named_with_its_determinant(start, goal, which, det, key,
                                                              kind, margins):
    """HOME: det_A_n 1.642, det_B_n 0.22546; NEAR: 1.711 and 0.2274."""
    pose = start if which == "start" else goal
    value = abs(measures(pose)[det][0])
    full = {"delta_I": 0.05, "delta_II": 0.05, **margins}
    with pytest.raises(rrr.ConfigError) as info:
        point_to_point(start, goal, duration_s=0.1, singularity_margin=margins)
    assert str(info.value) == (
        f"{which} = {list(pose)}: inside the type {kind} singularity margin: "
        f"|{det}| = {value:.4g} < {key} = {full[key]:.4g}")


def _beyond_the_locus():
    """The pose of the demonstration line deepest in det A < 0."""
    line = p2p.straight_line(DEMO_START, DEMO_GOAL, 200)
    return line[np.argmin(kin.singularity_measures(line).det_A_normalized)]


def test_ends_on_either_side_of_the_type_II_locus_are_refused_with_both_values():
    goal = _beyond_the_locus()
    a, b = measures(DEMO_START)["det_A_n"][0], measures(goal)["det_A_n"][0]
    assert a > 0.05 and b < -0.05  # both outside the default margin, on opposite sides
    with pytest.raises(rrr.ConfigError) as info:
        point_to_point(DEMO_START, goal, duration_s=0.1)
    assert str(info.value) == (
        f"start = {list(DEMO_START)}, goal = {goal.tolist()}: det_A_n is {a:.4g} at the "
        f"start and {b:.4g} at the goal: every motion between them crosses a type II "
        "singularity")


def test_a_start_on_the_type_I_locus_is_refused_as_a_crossing():
    """With no margin, a start with a chain stretched out (the workspace's edge, det_B_n
    exactly 0) passes the end checks, but it is on no side of the type I locus."""
    edge = (1.126519951443241, 0.40197807425086646, 0.0)
    goal = (1.1, 0.4, 0.0)
    b = measures(goal)["det_B_n"][0]
    assert measures(edge)["det_B_n"][0] == 0.0 and b > 0.05
    assert measures(edge)["det_A_n"][0] > 0.05 and measures(goal)["det_A_n"][0] > 0.05
    with pytest.raises(rrr.ConfigError) as info:
        point_to_point(edge, goal, 0.1, singularity_margin=0)
    assert str(info.value) == (
        f"start = {list(edge)}, goal = {list(goal)}: det_B_n is 0 at the start and {b:.4g} "
        "at the goal: every motion between them crosses a type I singularity")


@pytest.mark.parametrize("kwargs, message", [
    ({"objective": "fast"}, "objective = 'fast': choose from energy, time"),
    ({"objective": "Energy"}, "objective = 'Energy': choose from energy, time"),
    ({"duration_s": 0}, "duration_s = 0: must be a positive number (s)"),
    ({"duration_s": -0.5}, "duration_s = -0.5: must be a positive number (s)"),
    ({"duration_s": np.nan}, "duration_s = nan: must be a positive number (s)"),
    ({"duration_s": "1"}, "duration_s = '1': must be a positive number (s)"),
    ({"duration_s": False}, "duration_s = False: must be a positive number (s)"),
    ({"intervals": 2.0}, "intervals = 2.0: must be a whole number >= 2"),
    ({"intervals": 0}, "intervals = 0: must be a whole number >= 2"),
    ({"intervals": np.int64(1)}, "intervals = np.int64(1): must be a whole number >= 2"),
    ({"intervals": False}, "intervals = False: must be a whole number >= 2"),
    ({"rtol": -0.1}, "rtol = -0.1: must be a number in (0, 1)"),
    ({"rtol": 1.5}, "rtol = 1.5: must be a number in (0, 1)"),
    ({"rtol": "0.1"}, "rtol = '0.1': must be a number in (0, 1)"),
    ({"rtol": False}, "rtol = False: must be a number in (0, 1)"),
    ({"start": (0.5, 0.35)}, "start = (0.5, 0.35): expected 3 finite numbers (x m, y m, phi rad)"),
    ({"goal": None}, "goal = None: expected 3 finite numbers (x m, y m, phi rad)"),
    ({"goal": [0.5, 0.35, 0]}, "start = goal = [0.5, 0.35, 0.0]: there is nothing to move"),
])
def test_a_bad_option_is_refused_with_its_whole_message(kwargs, message):
    args = {"start": HOME, "goal": NEAR, "duration_s": 0.1, **kwargs}
    with pytest.raises(rrr.ConfigError) as info:
        point_to_point(**args)
    assert str(info.value) == message


def test_the_bounds_of_the_options_are_accepted(monkeypatch):
    """intervals = 2, a duration or rtol just inside their bounds, numpy numbers: accepted
    (the solve itself stubbed)."""
    seen = []
    for kwargs in ({"intervals": 2}, {"intervals": np.int32(3)}, {"duration_s": 1e-300},
                   {"duration_s": np.float32(0.5)}, {"duration_s": np.int64(1)},
                   {"objective": "time", "rtol": 0.999, "duration_s": 1e-6},
                   {"objective": "time", "rtol": 1e-12, "duration_s": 1.0}):
        seen.clear()
        monkeypatch.setattr(p2p._Move, "solve", _recording_solve(
            seen, kwargs["duration_s"] / 2 if kwargs.get("objective") == "time" else 0.0))
        point_to_point(HOME, NEAR, **{"duration_s": 0.1, **kwargs})
        assert seen
        assert seen[0]["move"].n == int(kwargs.get("intervals", 100))
        assert type(seen[0]["move"].n) is int


# -- the copper loss of a step ---------------------------------------------------------------


def _decoupled_matrices(motor):
    """The decoupled plant's A (9 x 9), B (9 x 6) from eqs. (5)-(6), by hand: states theta_m,
    omega_m, i (three of each), inputs V and tau_L."""
    m, eye, zero = motor, np.eye(3), np.zeros((3, 3))
    A = np.block([[zero, eye, zero],
                  [zero, -m.b / m.J * eye, m.Kt / m.J * eye],
                  [zero, -m.Kb / m.La * eye, -m.Ra / m.La * eye]])
    B = np.block([[zero, zero], [zero, -eye / m.J], [eye / m.La, zero]])
    return A, B


def _loss_matrix(A, B, Ra, dt, currents=slice(6, 9)):
    """W with E = z' W z, z = (x, u): the integral over dt of Ra |i(s)|^2, i(s) the currents
    of e^(F s) z (F the input-held system), by Gauss-Legendre quadrature on panels of at most
    0.1 ms (the electrical time constant is 0.25 ms)."""
    nx, nu = B.shape
    F = np.zeros((nx + nu, nx + nu))
    F[:nx, :nx], F[:nx, nx:] = A, B
    Q = np.zeros_like(F)
    Q[currents, currents] = Ra * np.eye(currents.stop - currents.start)
    panels = int(np.ceil(dt / 1e-4))
    nodes, weights = np.polynomial.legendre.leggauss(8)
    h = dt / panels
    step = scipy.linalg.expm(F * h)  # e^(F s) at panel j's nodes: e^(F j h) e^(F c)
    at_nodes = [scipy.linalg.expm(F * c) for c in (nodes + 1) * h / 2]
    W, Ej = np.zeros_like(F), np.eye(len(F))
    for _ in range(panels):
        for Ec, w in zip(at_nodes, weights * h / 2, strict=True):
            E = Ej @ Ec
            W += w * E.T @ Q @ E
        Ej = Ej @ step
    return W


@pytest.mark.parametrize("dt", [1e-5, 2e-3, 0.03])  # under, at and well over the time constants
def test_the_copper_loss_of_a_linear_step_is_the_quadratic_form_of_its_integral(dt):
    plant = rrr.make_plant("decoupled")
    mot = plant.params.motor
    A, B = _decoupled_matrices(mot)
    W = _loss_matrix(A, B, mot.Ra, dt)
    f = p2p.energy_step(plant, dt)
    assert f.name() == "copper_loss"
    assert f.name_in() == ["x", "u"] and f.name_out() == ["E_J"]
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = np.r_[rng.normal(size=3), 50 * rng.normal(size=3), rng.normal(size=3)]
        u = np.r_[5 * rng.normal(size=3), 1e-3 * rng.normal(size=3)]
        z = np.r_[x, u]
        want = z @ W @ z
        assert want > 0
        assert float(f(x=x, u=u)["E_J"]) == pytest.approx(want, rel=1e-9)
        assert float(f(x, u)) == pytest.approx(want, rel=1e-9)


class _StandInPlant:
    """A nonlinear stand-in for energy_step: states (a, i1, i2, i3, w, s), inputs (V1, V2,
    V3, tau); the currents decay through a nonlinear resistance; ``zoh`` refuses it, like the
    multibody plant's."""

    nx, nu = 6, 4
    params = rrr.RobotParams.paper()

    def state_index(self, name):
        return {"a": 0, "i1": 1, "i2": 2, "i3": 3, "w": 4, "s": 5}[name]

    def zoh(self, dt_s):
        raise ValueError("nonlinear")

    def default_substeps(self, dt_s):
        return int(np.ceil(dt_s / 0.004))  # 3 for 10 ms

    @staticmethod
    def rhs(x, u):
        i = x[1:4]
        di = -40.0 * i * (1 + x[4] ** 2) + 30.0 * u[0:3]
        return ca.vertcat(x[4], di, -5.0 * x[4] + u[3], x[0] * x[4]) if isinstance(
            x, (ca.SX, ca.MX)) else np.r_[x[4], di, -5.0 * x[4] + u[3], x[0] * x[4]]


def _rk4_loss(plant, x0, u, dt, steps):
    """The classic RK4 in numpy of the state and the loss Ra |i|^2 together, in ``steps``."""
    Ra, ix = plant.params.motor.Ra, plant.state_index("i1")

    def f(z):
        x = z[:-1]
        return np.r_[np.asarray(plant.rhs(x, u), float).ravel(), Ra * np.sum(x[ix:ix + 3]**2)]

    z, h = np.r_[x0, 0.0], dt / steps
    for _ in range(steps):
        k1 = f(z)
        k2 = f(z + h / 2 * k1)
        k3 = f(z + h / 2 * k2)
        k4 = f(z + h * k3)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z[-1]


def test_the_copper_loss_of_a_nonlinear_step_is_an_rk4_four_times_finer_than_its_substeps():
    plant, dt = _StandInPlant(), 0.01
    x0, u = np.array([0.3, 0.8, -0.5, 0.2, 1.5, 0.0]), np.array([0.4, -0.2, 0.1, 2.0])
    f = p2p.energy_step(plant, dt)
    assert f.name() == "copper_loss"
    assert f.name_in() == ["x", "u"] and f.name_out() == ["E_J"]
    got = float(f(x=x0, u=u)["E_J"])
    steps = p2p.LOSS_REFINEMENT * plant.default_substeps(dt)
    assert steps == 12
    assert got == pytest.approx(_rk4_loss(plant, x0, u, dt, steps), rel=1e-12)
    # the step count shows: one more or one fewer is far off at this tolerance
    for other in (steps - 1, steps + 1, plant.default_substeps(dt)):
        assert abs(got / _rk4_loss(plant, x0, u, dt, other) - 1) > 1e-8
    # and it is the integral: against an adaptive solve of the ODE
    Ra = plant.params.motor.Ra

    def ode(t, z):
        return np.r_[plant.rhs(z[:-1], u), Ra * np.sum(z[1:4] ** 2)]

    ref = scipy.integrate.solve_ivp(ode, (0, dt), np.r_[x0, 0.0], method="Radau", rtol=1e-11,
                                    atol=1e-14).y[-1, -1]
    assert got == pytest.approx(ref, rel=1e-4)


# -- the initial guess -----------------------------------------------------------------------


@pytest.mark.parametrize("path", [
    ACROSS,  # the second joint angle crosses +-pi
    ((0.561, 0.412, 0.009), (0.535, 0.358, -0.061)),  # the third passes pi from the second
])
def test_the_guess_follows_the_path_by_the_motors_inverse_dynamics(path):
    """On a plant geared 2:1: the shaft angles continuous from the start's, the speeds and
    currents of the path's finite differences through the inverse kinematics
    (i = (J N theta'' + b N theta') / Kt, V = Ra i + Kb N theta', clipped both ways), at rest
    at the end, the start's state first."""
    N, T, n = 2.0, 0.05, 8
    plant = rrr.make_plant("decoupled", gear_ratio=N)
    mot = plant.params.motor
    poses = p2p.straight_line(*path, n)
    x0 = plant.rest_state(path[0]) + np.r_[np.zeros(3), 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]

    dt = T / n
    vel = np.empty_like(poses)  # numpy's second-order central differences, one-sided ends
    vel[1:-1] = (poses[2:] - poses[:-2]) / (2 * dt)
    vel[0], vel[-1] = (poses[1] - poses[0]) / dt, (poses[-1] - poses[-2]) / dt
    acc = np.empty_like(vel)
    acc[1:-1] = (vel[2:] - vel[:-2]) / (2 * dt)
    acc[0], acc[-1] = (vel[1] - vel[0]) / dt, (vel[-1] - vel[-2]) / dt
    h = 1e-4  # the joint rates along the local parabola of the path, by finite differences
    th, th_d, th_dd = [], [], []
    for p, v, a in zip(poses, vel, acc, strict=True):
        q = kin.inverse_kinematics(np.array([p - h * v + h**2 / 2 * a, p,
                                             p + h * v + h**2 / 2 * a]))
        q = np.unwrap(q, axis=0)
        th.append(q[1])
        th_d.append((q[2] - q[0]) / (2 * h))
        th_dd.append((q[2] - 2 * q[1] + q[0]) / h**2)
    th, th_d, th_dd = np.unwrap(np.array(th), axis=0), np.array(th_d), np.array(th_dd)
    i = (mot.J * N * th_dd + mot.b * N * th_d) / mot.Kt
    V = mot.Ra * i + mot.Kb * N * th_d
    v_max = 0.5 * min(V[:-1].max(), -V[:-1].min())  # clipping on both sides
    assert np.any(np.abs(V[:-1]) < v_max)

    xs, us = p2p._guess(plant, poses, T, x0, v_max)
    assert xs.shape == (n + 1, 9) and us.shape == (n, 3)
    np.testing.assert_array_equal(xs[0], x0)
    np.testing.assert_allclose(xs[1:, 0:3], N * (th[1:] - th[0]) + x0[0:3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(xs[1:-1, 3:6], N * th_d[1:-1], rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(xs[1:-1, 6:9], i[1:-1], rtol=1e-4, atol=1e-6)
    np.testing.assert_array_equal(xs[-1, 3:], 0.0)
    np.testing.assert_allclose(us, np.clip(V[:-1], -v_max, v_max), rtol=1e-4, atol=1e-6)


# -- the minimum-time search on a stand-in ---------------------------------------------------


class _Result:
    """What the search reads of a solve's result."""

    def __init__(self, T, wall_s=0.25):
        self.pose = np.full((2, 3), T)
        self.stats = {"status": "Solve_Succeeded", "iterations": 5, "wall_s": wall_s}
        self.duration_s, self.cost, self.name = T, T, "P2P-ENERGY"


class _Move:
    """A stand-in move: feasible from ``t_min`` s on; records each solve (T, the guess)."""

    def __init__(self, t_min):
        self.t_min, self.calls = t_min, []

    def solve(self, T, poses=None):
        self.calls.append((T, poses))
        if T < self.t_min:
            raise OCPInfeasibleError("too short", "Infeasible_Problem_Detected",
                                     {"iterations": 7})
        return _Result(T)


def test_the_search_grows_by_1_25_then_doubles_and_bisects_from_the_feasible_guesses():
    move = _Move(3.0)
    before = time.perf_counter()
    best, lo, hi, log = p2p._minimum_time(move, 1.0, 0.1)
    elapsed = time.perf_counter() - before
    Ts = [T for T, _ in move.calls]
    np.testing.assert_allclose(Ts[:4], [1.0, 1.25, 2.5, 5.0])  # 1.25, then factors of two
    assert [T for T, _ in move.calls] == [e["duration_s"] for e in log]
    # bisection until hi - lo <= rtol hi: (2.5, 5) -> 3.75 ok -> 3.125 ok -> 2.8125 no
    np.testing.assert_allclose(Ts[4:], [3.75, 3.125, 2.8125])
    assert (lo, hi) == (2.8125, 3.125) and hi - lo <= 0.1 * hi
    assert best.pose[0, 0] == hi
    # no guess while nothing is feasible, then the shortest feasible motion's poses
    assert all(p is None for _, p in move.calls[:4])
    assert move.calls[4][1][0, 0] == 5.0 and move.calls[5][1][0, 0] == 3.75
    assert move.calls[6][1][0, 0] == 3.125
    for e in log:
        assert 0 <= e["wall_s"] <= elapsed
        assert e["feasible"] == (e["duration_s"] >= 3.0)
        want = ("Solve_Succeeded", 5) if e["feasible"] else ("Infeasible_Problem_Detected", 7)
        assert (e["status"], e["iterations"]) == want
        assert set(e) == {"duration_s", "feasible", "status", "iterations", "wall_s"}


def test_the_search_shrinks_by_1_25_then_halves_from_the_last_feasible_motion():
    move = _Move(0.3)
    best, lo, hi, log = p2p._minimum_time(move, 1.0, 0.3)
    Ts = [T for T, _ in move.calls]
    np.testing.assert_allclose(Ts, [1.0, 0.8, 0.4, 0.2, 0.3, 0.25])
    assert move.calls[0][1] is None
    np.testing.assert_allclose([p[0, 0] for _, p in move.calls[1:]], [1.0, 0.8, 0.4, 0.4, 0.3])
    np.testing.assert_allclose([lo, hi], [0.25, 0.3])
    assert best.pose[0, 0] == hi


def test_the_search_stops_when_the_bracket_is_exactly_rtol_wide():
    """hi - lo <= rtol * hi ends it: (0.5, 1.0) at rtol 0.5 needs no trial more."""
    move = _Move(0.6)
    best, lo, hi, log = p2p._minimum_time(move, 1.25, 0.5)
    assert [T for T, _ in move.calls] == [1.25, 1.0, 0.5]
    assert (lo, hi) == (0.5, 1.0)


def test_a_failed_search_carries_its_trials_and_a_status():
    move = _Move(np.inf)
    with pytest.raises(OCPInfeasibleError) as info:
        p2p._minimum_time(move, 1.0, 1e-3)
    assert info.value.status == "infeasible"
    trials = info.value.stats["trials"]
    assert set(info.value.stats) == {"trials"}
    assert [e["duration_s"] for e in trials] == [T for T, _ in move.calls]
    assert len(trials) == 1 + p2p._MAX_HALVINGS and not any(e["feasible"] for e in trials)
    move = _Move(0.0)
    with pytest.raises(OCPSolveError) as info:
        p2p._minimum_time(move, 1.0, 1e-3)
    assert info.value.status == "no bracket"
    assert set(info.value.stats) == {"trials"}
    trials = info.value.stats["trials"]
    assert len(trials) == 1 + p2p._MAX_HALVINGS and all(e["feasible"] for e in trials)
    assert str(info.value) == (f"point_to_point: still feasible at {trials[-1]['duration_s']:.4g}"
                               f" s after {p2p._MAX_HALVINGS} halvings")


# -- point_to_point's plumbing, its solves stubbed -------------------------------------------


def _recording_solve(seen, t_min=1e-4):
    """A stand-in for _Move.solve: feasible from t_min s on; records the move and the call."""

    def solve(self, duration_s, poses=None, options=None):
        seen.append({"move": self, "T": duration_s, "poses": poses})
        if duration_s < t_min:
            raise OCPInfeasibleError("too short", "Infeasible_Problem_Detected",
                                     {"iterations": 7})
        return _Result(duration_s, wall_s=0.25)

    return solve


def _bang_coast_bang(start, goal, limits=None, params=None, N=1.0):
    """The motors' minimum time at the limits, each joint's displacement alone: full current
    up, the top speed (the voltage's, at full current, if the speed limit is above it),
    full current down."""
    mot = (params or rrr.RobotParams.paper()).motor
    lim = {"v_max_V": 24.0, "i_max_A": mot.i_max_A, "omega_max_rad_s": mot.omega_max_rad_s,
           **(limits or {})}
    th = kin.inverse_kinematics(np.array([start, goal]), params)
    d = N * np.abs(np.angle(np.exp(1j * (th[1] - th[0]))))
    a = mot.Kt * lim["i_max_A"] / mot.J
    w_v = (lim["v_max_V"] - mot.Ra * lim["i_max_A"]) / mot.Kb
    w = min(lim["omega_max_rad_s"], w_v if w_v > 0 else lim["v_max_V"] / mot.Kb)
    t = []
    for dj in d:
        if dj < w**2 / a:  # no time at the top speed: up, then down
            t.append(2 * np.sqrt(dj / a))
        else:
            t.append(2 * w / a + (dj - w**2 / a) / w)
    return max(max(t), 1e-3), d, w, a


@pytest.mark.parametrize("case, limits", [
    ("short", None),  # default limits: no coast
    ("coast", {"omega_max_rad_s": 20.0}),  # the speed limit makes two joints coast
    ("voltage", {"v_max_V": 1.0}),  # 1 V < Ra i_max: the top speed is V / Kb
    ("voltage-zero", {"v_max_V": 0.632, "i_max_A": 2.0}),  # V = Ra i_max exactly
    ("voltage-low", {"v_max_V": 0.316 * 2 + 0.5 * 0.0946, "i_max_A": 2.0}),  # w_v = 0.5
])
def test_the_search_starts_at_the_bang_coast_bang_time(monkeypatch, case, limits):
    seen = []
    monkeypatch.setattr(p2p._Move, "solve", _recording_solve(seen))
    point_to_point(HOME, NEAR, objective="time", limits=limits, rtol=0.5)
    want, d, w, a = _bang_coast_bang(HOME, NEAR, limits)
    coasting = d >= w**2 / a
    assert {"short": 0, "coast": 1, "voltage": 2, "voltage-zero": 2,
            "voltage-low": 3}[case] == coasting.sum()
    assert seen[0]["T"] == pytest.approx(want, rel=1e-12)
    assert seen[0]["poses"] is None


def test_the_bang_coast_bang_time_takes_the_plants_robot_mode_gear_and_wrap():
    """A longer first link, the working mode (1, 1, -1), a gear of 3, and a joint angle
    crossing +-pi between start and goal: the displacement is the wrapped one."""
    seen = []
    paper = rrr.RobotParams.paper()
    params = dataclasses.replace(paper, geometry=dataclasses.replace(
        paper.geometry, link1=(0.42, 0.42, 0.42)))
    plant = rrr.make_plant("decoupled", params, gear_ratio=3.0)
    for start, goal, plant_ in ((*ACROSS, plant), (HOME, NEAR, plant)):
        seen.clear()
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(p2p._Move, "solve", _recording_solve(seen))
            point_to_point(start, goal, objective="time", plant=plant_, rtol=0.5)
        want, d, *_ = _bang_coast_bang(start, goal, params=params, N=3.0)
        assert np.all(d < 3 * 0.2)  # the wrap: no 2 pi in the displacement
        assert seen[0]["T"] == pytest.approx(want, rel=1e-12)
    # the paper's robot gives another time (so the robot is the plant's)
    assert _bang_coast_bang(HOME, NEAR, N=3.0)[0] != pytest.approx(want, rel=1e-6)
    mirrored = rrr.make_plant("decoupled", mode=(1, 1, -1))
    seen.clear()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(p2p._Move, "solve", _recording_solve(seen))
        point_to_point(HOME, NEAR, objective="time", plant=mirrored, rtol=0.5)
    th = kin.inverse_kinematics(np.array([HOME, NEAR]), mode=(1, 1, -1))
    d = np.abs(np.angle(np.exp(1j * (th[1] - th[0]))))
    a = paper.motor.Kt * paper.motor.i_max_A / paper.motor.J
    assert seen[0]["T"] == pytest.approx(2 * np.sqrt(d.max() / a), rel=1e-12)
    assert _bang_coast_bang(HOME, NEAR)[0] != pytest.approx(seen[0]["T"], rel=1e-6)


def test_a_tiny_move_starts_the_search_at_a_millisecond(monkeypatch):
    seen = []
    monkeypatch.setattr(p2p._Move, "solve", _recording_solve(seen))
    point_to_point(HOME, (0.5 + 1e-7, 0.35, 0.0), objective="time", rtol=0.5)
    assert _bang_coast_bang(HOME, (0.5 + 1e-7, 0.35, 0.0))[0] == 1e-3
    assert seen[0]["T"] == 1e-3


def test_the_time_objective_reports_the_search(monkeypatch):
    seen = []
    monkeypatch.setattr(p2p._Move, "solve", _recording_solve(seen, t_min=0.3))
    before = time.perf_counter()
    res = point_to_point(HOME, NEAR, objective="time", duration_s=1.0, rtol=1e-3)
    elapsed = time.perf_counter() - before
    assert seen[0]["T"] == 1.0  # the given duration starts the search
    lo, hi = res.stats["bracket_s"]
    assert lo < 0.3 <= hi and hi - lo <= 1e-3 * hi
    assert res.cost == hi and res.duration_s == hi and res.name == "P2P-TIME"
    assert res.stats["minimum_duration_s"] == hi and res.stats["rtol"] == 1e-3
    assert res.stats["objective"] == "time"
    assert [e["duration_s"] for e in res.stats["trials"]] == [c["T"] for c in seen]
    assert res.stats["final_wall_s"] == 0.25  # the final solve's own
    assert 0 <= res.stats["wall_s"] <= elapsed  # the whole search's
    assert res.stats["status"] == "Solve_Succeeded"


def test_the_default_energy_duration_is_twice_the_minimum_from_its_motion(monkeypatch):
    seen = []
    monkeypatch.setattr(p2p._Move, "solve", _recording_solve(seen, t_min=0.3))
    before = time.perf_counter()
    res = point_to_point(HOME, NEAR, rtol=0.05)  # coarser than 1e-2: kept
    elapsed = time.perf_counter() - before
    want, *_ = _bang_coast_bang(HOME, NEAR)
    assert seen[0]["T"] == pytest.approx(want, rel=1e-12)  # the estimate starts it
    lo, hi = res.stats["bracket_s"]
    assert res.stats["rtol"] == 0.05 and lo < 0.3 <= hi and hi - lo <= 0.05 * hi
    assert res.stats["minimum_duration_s"] == hi
    final = seen[-1]
    assert final["T"] == 2 * hi and final["poses"][0, 0] == hi  # from the fastest motion
    assert res.duration_s == 2 * hi and res.name == "P2P-ENERGY"
    assert res.stats["objective"] == "energy"
    assert len(res.stats["trials"]) == len(seen) - 1
    assert res.stats["final_wall_s"] == 0.25
    assert 0 <= res.stats["wall_s"] <= elapsed


def test_the_options_reach_the_move(monkeypatch):
    seen = []
    monkeypatch.setattr(p2p._Move, "solve", _recording_solve(seen))
    res = point_to_point(HOME, NEAR, 0.1)  # the defaults
    move = seen[0]["move"]
    assert seen[0]["T"] == 0.1 and type(seen[0]["T"]) is float
    assert res.stats["objective"] == "energy" and len(seen) == 1
    assert move.plant.name == "decoupled" and move.plant.params == rrr.RobotParams.paper()
    assert move.solver == "ipopt" and move.n == 100 and p2p.DEFAULT_INTERVALS == 100
    assert move.margins == {"delta_I": 0.05, "delta_II": 0.05}
    mot = rrr.RobotParams.paper().motor
    assert move.limits == {"v_max_V": 24.0, "i_max_A": mot.i_max_A,
                           "omega_max_rad_s": mot.omega_max_rad_s}
    np.testing.assert_array_equal(move.start, HOME)
    np.testing.assert_array_equal(move.goal, NEAR)
    np.testing.assert_array_equal(move.mode, [1.0, 1.0, 1.0])
    np.testing.assert_allclose(move.x0, np.r_[kin.inverse_kinematics(HOME), np.zeros(6)])

    seen.clear()  # a robot of one's own, for the default plant
    paper = rrr.RobotParams.paper()
    params = dataclasses.replace(paper, motor=dataclasses.replace(paper.motor, i_max_A=3.0))
    point_to_point(HOME, NEAR, 0.1, singularity_margin={"delta_I": 0.1}, params=params,
                   limits={"v_max_V": 12}, intervals=np.int64(7), solver="fatrop")
    move = seen[0]["move"]
    assert move.plant.name == "decoupled" and move.plant.params == params
    assert move.limits == {"v_max_V": 12.0, "i_max_A": 3.0,
                           "omega_max_rad_s": paper.motor.omega_max_rad_s}
    assert move.n == 7 and type(move.n) is int and move.solver == "fatrop"
    assert move.margins == {"delta_I": 0.1, "delta_II": 0.05}

    seen.clear()  # a plant of one's own is used as it is
    plant = rrr.make_plant("decoupled", gear_ratio=2.0)
    point_to_point(HOME, NEAR, 0.1, plant=plant, params=params)
    assert seen[0]["move"].plant is plant
    assert seen[0]["move"].limits["i_max_A"] == paper.motor.i_max_A  # the plant's motor


# -- real solves -----------------------------------------------------------------------------


def _minimum_energy(motor, dt, n, th0, th1):
    """The least copper loss of one motor from rest at th0 to rest at th1 in n held voltages
    of dt (no limit binding): an equality-constrained quadratic program, by its KKT system."""
    A, B = _decoupled_matrices(motor)
    A, B = A[0::3, 0::3], B[0::3, 0:1]  # motor 1's (theta, omega, i) and V
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 4))]]) * dt)
    Ad, Bd = E[:3, :3], E[:3, 3:]
    W = _loss_matrix(A, B, motor.Ra, dt, currents=slice(2, 3))
    x0, xn = np.array([th0, 0.0, 0.0]), np.array([th1, 0.0, 0.0])
    P, G = np.eye(3), np.zeros((3, n))  # x_k = P x0 + G u
    H, g, c = np.zeros((n, n)), np.zeros(n), 0.0
    for k in range(n):
        a, M = np.r_[P @ x0, 0.0], np.vstack([G, np.eye(n)[k]])  # z_k = a + M u
        H, g, c = H + M.T @ W @ M, g + M.T @ W @ a, c + a @ W @ a
        P, G = Ad @ P, Ad @ G
        G[:, k] += Bd[:, 0]
    K = np.block([[2 * H, G.T], [G, np.zeros((3, 3))]])
    u = np.linalg.solve(K, np.r_[-2 * g, xn - P @ x0])[:n]
    return u @ H @ u + 2 * g @ u + c, u


@pytest.fixture
def short_move():
    """HOME to NEAR in 0.1 s on 10 intervals, the margins at the start's own determinants
    (holding with equality there, binding nowhere else), and the reference optimum."""
    m = measures(HOME)
    margins = {"delta_I": abs(m["det_B_n"][0]), "delta_II": abs(m["det_A_n"][0])}
    res = point_to_point(HOME, NEAR, 0.1, singularity_margin=margins, intervals=10)
    motor = rrr.RobotParams.paper().motor
    th = kin.inverse_kinematics(np.array([HOME, NEAR]))
    ref = [_minimum_energy(motor, 0.01, 10, th[0, j], th[1, j]) for j in range(3)]
    return res, margins, sum(e for e, _ in ref), np.array([u for _, u in ref]).T


def test_the_minimum_energy_move_is_the_linear_quadratic_optimum(short_move):
    res, margins, energy, voltage = short_move
    assert res.stats["status"] == "Solve_Succeeded"
    assert res.cost == pytest.approx(energy, rel=1e-9)
    assert res.stats["energy_J"] == res.cost and res.stats["objective"] == "energy"
    np.testing.assert_allclose(res.voltage, voltage, rtol=0, atol=1e-9)
    assert res.voltage.shape == (10, 3) and res.state.shape == (11, 9)
    np.testing.assert_allclose(res.t, np.arange(11) * 0.01, rtol=0, atol=1e-15)
    assert res.duration_s == pytest.approx(0.1, rel=1e-15) and res.name == "P2P-ENERGY"
    np.testing.assert_allclose(res.pose[0], HOME, atol=1e-12)
    np.testing.assert_allclose(res.pose[-1], NEAR, atol=1e-12)
    np.testing.assert_allclose(res.state[-1, 3:], 0.0, atol=1e-9)  # at rest at the goal
    assert all(v == 0 for k, v in res.active.items() if k in ("v_max_V", "i_max_A"))


def test_the_result_carries_its_margins_limits_and_playback_scenario(short_move):
    res, margins, *_ = short_move
    mot = rrr.RobotParams.paper().motor
    assert res.limits == {"v_max_V": 24.0, "i_max_A": mot.i_max_A,
                          "omega_max_rad_s": mot.omega_max_rad_s, **margins}
    # each margin holds with equality at the start, and only there
    assert res.active["delta_I"] == pytest.approx(1 / 11)
    assert res.active["delta_II"] == pytest.approx(1 / 11)
    sc = res.scenario
    assert sc.dt_s == pytest.approx(0.01, rel=1e-12) and sc.duration_s == pytest.approx(0.1)
    assert sc.initial_pose == HOME and sc.plant == "decoupled" and sc.gear_ratio == 1.0
    assert sc.key == "point_to_point" and sc.title == "point-to-point motion"
    assert sc.control.v_max_V == 24.0
    np.testing.assert_allclose(sc.trajectory.t_s, res.t, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sc.trajectory.poses, res.pose, rtol=0, atol=1e-15)
    run = res.playback()
    assert np.max(np.abs(run.pose - res.pose)) < 1e-9


def test_the_playback_scenario_saturates_at_the_voltage_limit():
    plant = rrr.make_plant("decoupled", gear_ratio=2.0)
    t = np.arange(5) * 0.02
    poses = p2p.straight_line(NEAR, HOME, 4)  # (HOME is a scenario's default start)
    sc = p2p._scenario(plant, np.array(NEAR), t, poses, 7)
    assert sc.control.v_max_V == 7.0 and sc.gear_ratio == 2.0 and sc.plant == "decoupled"
    assert sc.dt_s == 0.02 and sc.duration_s == 0.08
    assert sc.initial_pose == NEAR and all(type(v) is float for v in sc.initial_pose)
    assert sc.trajectory.t_s == tuple(t) and sc.trajectory.poses == tuple(map(tuple, poses))
    multibody = rrr.make_plant("multibody")  # (building it is cheap; nothing is solved)
    sc = p2p._scenario(multibody, np.array(NEAR), t, poses, 7)
    assert sc.plant == "multibody" and sc.gear_ratio == multibody.gear_ratio == 130.0


def test_a_solve_starts_from_the_inverse_dynamics_of_its_guess_path(monkeypatch):
    """The solver's initial guess: the given pose path (by default the straight line) and the
    plant's inverse dynamics along it, voltages within the limit."""
    seen = []

    class Recording(p2p.ShootingProblem):
        def initial_guess(self, states, voltages, poses=None):
            seen.append((np.array(states), np.array(voltages), np.array(poses)))
            super().initial_guess(states, voltages, poses)

    monkeypatch.setattr(p2p, "ShootingProblem", Recording)
    plant = rrr.make_plant("decoupled")
    lim = p2p.resolve_limits({"v_max_V": 0.1}, plant.params.motor, 24.0)
    move = p2p._Move(plant, np.array(HOME), np.array(NEAR), p2p._margins(0.01), lim, 6,
                     "ipopt")
    line = p2p.straight_line(HOME, NEAR, 6)
    bent = line + np.sin(np.linspace(0, np.pi, 7))[:, None] * np.array([0.002, -0.002, 0.01])
    x0 = plant.rest_state(HOME)
    for poses, want in ((None, line), (bent, bent)):
        seen.clear()
        move.solve(0.1, poses)
        xs, us = p2p._guess(plant, want, 0.1, x0, 0.1)
        (states, voltages, guess), = seen
        np.testing.assert_array_equal(guess, want)
        np.testing.assert_array_equal(states, xs)
        np.testing.assert_array_equal(voltages, us)
        assert np.max(np.abs(voltages)) == 0.1  # clipped at the limit


def test_the_workspace_guard_is_the_plants_robot():
    """A robot with longer first links (0.45 m) moving where the paper's robot cannot reach
    (0.5 m up from the top base joint): solved, inside its own workspace."""
    paper = rrr.RobotParams.paper()
    params = dataclasses.replace(paper, geometry=dataclasses.replace(
        paper.geometry, link1=(0.45, 0.45, 0.45)))
    start, goal = (0.445, 1.0093, -0.3824), (0.4582, 0.9913, -0.3824)
    line = p2p.straight_line(start, goal, 10)
    assert min(_reach_margins(p, paper).min() for p in line) < -0.01  # (the premise)
    res = point_to_point(start, goal, 0.1, intervals=10, params=params)
    assert res.stats["status"] == "Solve_Succeeded"
    assert min(_reach_margins(p, params).min() for p in res.pose) > 0.02
    np.testing.assert_allclose(res.pose[-1], goal, atol=1e-9)


@pytest.mark.parametrize("start, goal, margin, chain, k", [
    # both ends reachable; chain 3 misses the middle of the line between them
    ((0.5303, 0.4568, -0.0209), (0.3971, 0.4933, 0.1597), None, 3, None),
    # chain 3 misses by -0.669 mm: the printed margin's third digit tells m from 1e3 mm
    ((0.5303, 0.4568, -0.0209), (0.3933, 0.4914, 0.1598), None, 3, None),
    # a start exactly on chain 1's reach limit, with no singularity margin to keep it off
    ((1.1278725531845024, 0.3976743473809418, 0.0), (1.10, 0.40, 0.0), {"delta_I": 0}, 1, 0),
])
def test_a_move_whose_straight_line_leaves_the_workspace_is_refused_before_any_solve(
        monkeypatch, start, goal, margin, chain, k):
    """The straight line is the first solve's guess, through inverse dynamics that are
    undefined where a chain cannot reach: the move is refused up front, naming the chain,
    its margin and the pose (it used to fail inside the guess or in CasADi)."""
    p2p = importlib.import_module("rrr_analysis.optimal.point_to_point")

    def never(*args, **kwargs):
        raise AssertionError("a solve was set up")

    monkeypatch.setattr(p2p, "ShootingProblem", never)
    km = kin.model(rrr.RobotParams.paper())
    s = np.linspace(0, 1, 11)[:, None]
    line = np.array(start) + (10 * s**3 - 15 * s**4 + 6 * s**5) * (np.subtract(goal, start))
    reach = km.evaluate(km.reach, pose=line)["margin"][:, chain - 1]
    k = int(np.argmin(reach)) if k is None else k
    assert reach[k] <= 0
    with pytest.raises(rrr.ConfigError) as err:
        point_to_point(start, goal, 0.2, intervals=10, singularity_margin=margin)
    assert str(err.value) == (
        f"start = {list(start)}, goal = {list(goal)}: the straight line between them, the "
        "solver's first guess, leaves the workspace or touches its edge: chain "
        f"{chain}'s reach margin is {1e3 * reach[k] + 0.0:.3g} mm at pose "
        f"{np.round(line[k], 4).tolist()} (split the move at a pose that both halves reach "
        "in a straight line)")
