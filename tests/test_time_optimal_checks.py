"""Time-optimal traversal, piece by piece: the path's span and function against their
formulas, the progress profile and the first guess against their definitions, the duration
guess against the limits it keeps, and what time_optimal passes to the problem and solver,
and returns."""

import dataclasses
import importlib
import re

import casadi as ca
import numpy as np
import pytest
import scipy.interpolate

import rrr_analysis as rrr
from rrr_analysis.optimal.time_optimal import (
    TimeOptimalResult,
    _guess,
    _guess_duration,
    _speed_profile,
    path_function,
    path_span,
    time_optimal,
)

#: the module (the package's time_optimal is its function)
to_module = importlib.import_module("rrr_analysis.optimal.time_optimal")
#: the ratio of neighbouring durations the duration guess scans (1401 from 1e-4 to 1e3 s)
GRID_RATIO = 10.0 ** (7 / 1400)


def _limits(**kw):
    m = rrr.RobotParams.paper().motor
    out = {"v_max_V": 24.0, "i_max_A": m.i_max_A, "omega_max_rad_s": m.omega_max_rad_s}
    out.update(kw)
    return out


def _profile(a, b):
    """The quintic progress s(tau) on [0, 1], 0 -> 1, slopes a, b, no curvature at the
    ends: scipy's Hermite interpolant on those six conditions."""
    return scipy.interpolate.BPoly.from_derivatives([0.0, 1.0], [[0.0, a, 0.0], [1.0, b, 0.0]])


def _circle_pose(c, t):
    w, r = c.omega_rad_s, c.radius_m
    t = np.asarray(t, float)
    return np.stack([c.centre_m[0] + r * np.cos(w * t), c.centre_m[1] + r * np.sin(w * t),
                     np.full_like(t, c.phi_rad)], 1)


def _quintic_pose(q, t):
    tau = (np.asarray(t, float) - q.t_start_s) / q.duration_s
    d = np.asarray(q.goal) - np.asarray(q.start)
    return np.asarray(q.start) + d * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)[:, None]


def _eval(f, s):
    s = np.atleast_1d(np.asarray(s, float))
    return np.array([np.asarray(f(v)).ravel() for v in s])


class _Timed:
    """A trajectory of our own: a straight line over ``duration_s``."""

    def __init__(self, duration_s):
        self.duration_s = duration_s

    def sample(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        pose = np.stack([0.5 + 0.01 * t, 0.35 + 0.005 * t**2, 0.02 * t], 1)
        return pose, np.zeros_like(pose), np.zeros_like(pose)

    def __repr__(self):
        return "_Timed()"


class _Untimed(_Timed):
    def __init__(self):
        self.duration_s = None

    def __repr__(self):
        return "_Untimed()"


# -- path_span ------------------------------------------------------------------------------

def test_the_span_of_each_kind_of_trajectory():
    circle = rrr.CircleTrajectory(omega_rad_s=-2.0)  # clockwise: one revolution is pi s
    assert path_span(circle) == (0.0, np.pi)
    quintic = rrr.QuinticTrajectory((0.5, 0.35, 0.0), (0.52, 0.35, 0.0), duration_s=2.0,
                                    t_start_s=0.5)
    assert path_span(quintic) == (0.5, 2.5)
    sampled = rrr.SampledTrajectory((0.2, 0.9, 1.7), ((0.5, 0.35, 0.0), (0.51, 0.36, 0.0),
                                                      (0.52, 0.35, 0.0)))
    assert path_span(sampled) == (0.2, 1.7)
    span = path_span(_Timed(3))  # an int duration: from 0, as floats
    assert span == (0.0, 3.0) and all(type(v) is float for v in span)
    span = path_span(circle, (1, 2))  # a span given wins, as floats
    assert span == (1.0, 2.0) and all(type(v) is float for v in span)
    assert path_span(_Untimed(), [0.5, 0.75]) == (0.5, 0.75)


@pytest.mark.parametrize("path, span, message", [
    (3.0, None, "path = 3.0: expected a trajectory object (with sample(t))"),
    (type("NoSample", (), {"sample": 1.0, "__repr__": lambda self: "NoSample()"})(), None,
     "path = NoSample(): expected a trajectory object (with sample(t))"),
    (rrr.CircleTrajectory(omega_rad_s=0.0), None,
     "path: a circle with omega_rad_s = 0 does not move"),
    (_Untimed(), None,
     "path = _Untimed(): give span_s = (t0, t1), the part of it to take as the path"),
    (rrr.CircleTrajectory(), 5.0, "span_s = 5.0: expected (t0, t1), s"),
    (rrr.CircleTrajectory(), ("a", "b"), "span_s = ('a', 'b'): expected (t0, t1), s"),
    (rrr.CircleTrajectory(), (0.0, 1.0, 2.0), "span_s = (0.0, 1.0, 2.0): expected (t0, t1), s"),
    (rrr.CircleTrajectory(), (1.0, 1.0), "span_s = (1.0, 1.0): expected finite t0 < t1, s"),
    (rrr.CircleTrajectory(), (2.0, 1.0), "span_s = (2.0, 1.0): expected finite t0 < t1, s"),
    (rrr.CircleTrajectory(), (np.nan, 1.0), "span_s = (nan, 1.0): expected finite t0 < t1, s"),
    (rrr.CircleTrajectory(), (0.0, np.inf), "span_s = (0.0, inf): expected finite t0 < t1, s"),
    (rrr.CircleTrajectory(), (-np.inf, 0.0),
     "span_s = (-inf, 0.0): expected finite t0 < t1, s"),
])
def test_a_bad_path_or_span_is_a_config_error_with_its_reason(path, span, message):
    with pytest.raises(rrr.ConfigError) as info:
        path_span(path, span)
    assert str(info.value) == message
    # said once: no chained conversion error shown
    assert info.value.__context__ is None or info.value.__suppress_context__


# -- path_function --------------------------------------------------------------------------

def test_a_circle_path_is_the_circle_formula_over_its_span():
    c = rrr.CircleTrajectory(centre_m=(0.45, 0.33), radius_m=0.02, omega_rad_s=-1.3,
                             phi_rad=0.1)
    s = np.array([0.0, 0.3, 0.77, 1.0])
    np.testing.assert_allclose(_eval(path_function(c, (0.4, 2.9)), s),
                               _circle_pose(c, 0.4 + s * 2.5), rtol=0, atol=1e-15)
    # one revolution by default: back to the start, the opposite point half-way
    f = path_function(c)
    np.testing.assert_allclose(_eval(f, [0.0, 0.5, 1.0]),
                               _circle_pose(c, [0.0, np.pi / 1.3, 2 * np.pi / 1.3]),
                               rtol=0, atol=1e-15)


def test_a_quintic_path_is_its_closed_form_within_its_motion():
    q = rrr.QuinticTrajectory((0.5, 0.35, 0.0), (0.53, 0.37, 0.2), duration_s=2.0,
                              t_start_s=0.5)
    s = np.array([0.0, 0.2, 0.5, 0.9, 1.0])
    np.testing.assert_allclose(_eval(path_function(q, (0.9, 2.1)), s),
                               _quintic_pose(q, 0.9 + s * 1.2), rtol=0, atol=1e-15)
    # the whole motion (the default span, its ends included) in closed form: the quintic's
    # fourth derivative, d (720 tau - 360) / T^4 per unit tau, where a cubic spline's is 0
    f = path_function(q)
    sym = ca.SX.sym("s")
    d4 = f(sym)
    for _ in range(4):
        d4 = ca.jacobian(d4, sym)
    d4 = ca.Function("d4", [sym], [d4])
    d = np.asarray(q.goal) - np.asarray(q.start)
    for at in (0.25, 0.8):
        np.testing.assert_allclose(np.asarray(d4(at)).ravel(), d * (720 * at - 360),
                                   rtol=1e-9, atol=1e-12)
    f = path_function(q, (0.5, 1.5))  # from its start exactly
    d4 = ca.Function("d4", [sym], [ca.jacobian(ca.jacobian(ca.jacobian(ca.jacobian(
        f(sym), sym), sym), sym), sym)])
    np.testing.assert_allclose(np.asarray(d4(0.25)).ravel(), d * (720 * 0.125 - 360) / 16,
                               rtol=1e-9, atol=1e-12)
    f = path_function(q, (1.5, 2.5))  # to its end exactly
    d4 = ca.Function("d4", [sym], [ca.jacobian(ca.jacobian(ca.jacobian(ca.jacobian(
        f(sym), sym), sym), sym), sym)])
    np.testing.assert_allclose(np.asarray(d4(0.25)).ravel(), d * (720 * 0.625 - 360) / 16,
                               rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("span", [(0.0, 2.5), (0.5, 3.0)])
def test_a_span_beyond_a_quintics_motion_holds_its_end_poses(span):
    """Before its start and after its end the quintic is at rest: the path is the sampled
    trajectory there, not the polynomial carried on."""
    q = rrr.QuinticTrajectory((0.5, 0.35, 0.0), (0.53, 0.37, 0.2), duration_s=2.0,
                              t_start_s=0.5)
    s = np.array([0.0, 0.1, 0.33, 0.5, 0.71, 0.95, 1.0])
    t = span[0] + s * (span[1] - span[0])
    np.testing.assert_allclose(_eval(path_function(q, span), s), q.sample(t)[0], rtol=0,
                               atol=1e-9)


def test_a_sampled_path_is_a_spline_through_the_trajectory():
    traj = rrr.SampledTrajectory((0.2, 0.5, 1.1, 1.7),
                                 ((0.5, 0.35, 0.0), (0.51, 0.36, 0.05), (0.52, 0.34, -0.05),
                                  (0.5, 0.33, 0.1)))
    # and close to its ends, where a spline through the poses held beyond them would ring
    s = np.r_[np.linspace(0.0, 1.0, 37), 4e-4, 0.9996, 0.99995]
    np.testing.assert_allclose(_eval(path_function(traj), s), traj.sample(0.2 + 1.5 * s)[0],
                               rtol=0, atol=1e-9)
    # a span of its own
    np.testing.assert_allclose(_eval(path_function(traj, (0.5, 1.1)), s),
                               traj.sample(0.5 + 0.6 * s)[0], rtol=0, atol=1e-9)
    # any trajectory with a duration, over (0, duration)
    other = _Timed(2.0)
    np.testing.assert_allclose(_eval(path_function(other), s), other.sample(2.0 * s)[0],
                               rtol=0, atol=1e-9)


def test_the_path_function_takes_s_and_gives_pose_by_name():
    c = rrr.CircleTrajectory()
    for path in (c, rrr.SampledTrajectory((0.0, 1.0, 2.0), ((0.5, 0.35, 0.0),
                                                             (0.51, 0.36, 0.0),
                                                             (0.52, 0.35, 0.0)))):
        f = path_function(path)
        assert f.name_in() == ["s"] and f.name_out() == ["pose"]
        out = f(s=0.25)["pose"]
        np.testing.assert_allclose(np.asarray(out).ravel(), np.asarray(f(0.25)).ravel())
    np.testing.assert_allclose(np.asarray(path_function(c)(s=0.25)["pose"]).ravel(),
                               _circle_pose(c, [1.5])[0], atol=1e-15)


# -- the progress profile and the first guess -----------------------------------------------

@pytest.mark.parametrize("a, b", [(0.0, 0.0), (0.7, 0.0), (0.0, 1.9), (2.5, 0.4)])
def test_the_speed_profile_is_the_quintic_of_its_end_conditions(a, b):
    c = _speed_profile(a, b)
    assert c.shape == (6,)
    ref = _profile(a, b)
    tau = np.linspace(0.0, 1.0, 11)
    for k in range(3):
        np.testing.assert_allclose(np.polyval(np.polyder(c, k), tau), ref.derivative(k)(tau)
                                   if k else ref(tau), rtol=0, atol=1e-12)
    if a == b == 0:  # the rest-to-rest profile 10 tau^3 - 15 tau^4 + 6 tau^5
        np.testing.assert_allclose(c, [6, -15, 10, 0, 0, 0], atol=1e-12)


def _circle_motion(c, span, n, T, sd0, sd1):
    """Progress, poses, velocities and accelerations of the circle traversed in T along the
    progress profile, by hand."""
    t0, t1 = span
    prof = _profile(sd0 * T, sd1 * T)
    tau = np.linspace(0.0, 1.0, n + 1)
    s, sd, sdd = prof(tau), prof.derivative(1)(tau) / T, prof.derivative(2)(tau) / T**2
    w, r, L = c.omega_rad_s, c.radius_m, t1 - t0
    ang = w * (t0 + s * L)
    pose = _circle_pose(c, t0 + s * L)
    rate = w * L * sd  # d(angle)/dt
    vel = np.stack([-r * np.sin(ang) * rate, r * np.cos(ang) * rate, 0 * s], 1)
    acc_t = w * L * sdd
    acc = np.stack([-r * np.sin(ang) * acc_t - r * np.cos(ang) * rate**2,
                    r * np.cos(ang) * acc_t - r * np.sin(ang) * rate**2, 0 * s], 1)
    return s, pose, vel, acc


@pytest.mark.parametrize("sd0, sd1", [(0.0, 0.0), (3.0, 0.0), (1.5, 6.0)])
def test_the_first_guess_follows_the_path_by_the_motors_inverse_dynamics(sd0, sd1):
    """On a plant in a working mode of its own (the robot's is all +1)."""
    plant = rrr.make_plant("decoupled", gear_ratio=2.0, mode=(-1, 1, -1))
    c = rrr.CircleTrajectory(radius_m=0.02, omega_rad_s=1.2)
    span, n, T = (0.3, 1.4), 8, 0.05
    s, pose, vel, acc = _circle_motion(c, span, n, T, sd0, sd1)
    states, inputs, progress, poses = _guess(plant, path_function(c, span), n, T, sd0, sd1)
    np.testing.assert_allclose(progress, s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(poses, pose, rtol=0, atol=1e-14)
    ref = [plant.operating_point(pose[k], vel[k], acc[k]) for k in range(n + 1)]
    x = np.array([q[0] for q in ref])
    V = np.array([q[1][:3] for q in ref])
    assert states.shape == (n + 1, 9) and inputs.shape == (n, 3)
    np.testing.assert_allclose(states, x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(inputs, V[:-1], rtol=1e-9, atol=1e-9)
    # the current drive: no electrical state, the currents are the inputs
    states, inputs, progress, poses = _guess(plant, path_function(c, span), n, T, sd0, sd1,
                                             drive="current")
    assert states.shape == (n + 1, 6) and inputs.shape == (n, 3)
    np.testing.assert_allclose(states, x[:, :6], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(inputs, x[:-1, 6:9], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(progress, s, rtol=0, atol=1e-12)


def test_the_first_guess_on_the_multibody_plant_is_its_operating_point():
    plant = rrr.make_plant("multibody")
    q = rrr.QuinticTrajectory((0.5, 0.35, 0.0), (0.52, 0.36, 0.1), duration_s=1.0)
    n, T, sd0, sd1 = 4, 0.2, 0.5, 0.0
    prof = _profile(sd0 * T, sd1 * T)
    tau = np.linspace(0.0, 1.0, n + 1)
    s, sd, sdd = prof(tau), prof.derivative(1)(tau) / T, prof.derivative(2)(tau) / T**2
    d = np.asarray(q.goal) - np.asarray(q.start)
    pose = _quintic_pose(q, s)
    vel = d * ((30 * s**2 - 60 * s**3 + 30 * s**4) * sd)[:, None]
    acc = d * ((60 * s - 180 * s**2 + 120 * s**3) * sd**2
               + (30 * s**2 - 60 * s**3 + 30 * s**4) * sdd)[:, None]
    ref = [plant.operating_point(pose[k], vel[k], acc[k]) for k in range(n + 1)]
    x = np.array([r[0] for r in ref])
    V = np.array([r[1][:3] for r in ref])
    f = path_function(q)
    states, inputs, progress, poses = _guess(plant, f, n, T, sd0, sd1)
    np.testing.assert_allclose(progress, s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(poses, pose, rtol=0, atol=1e-14)
    np.testing.assert_allclose(states, x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(inputs, V[:-1], rtol=1e-9, atol=1e-9)
    states, inputs, _, _ = _guess(plant, f, n, T, sd0, sd1, drive="current")
    np.testing.assert_allclose(states, x[:, :6], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(inputs, x[:-1, 6:9], rtol=1e-9, atol=1e-9)


# -- the duration guess -------------------------------------------------------------------

def _excess(plant, f, n, T, lim, drive):
    """How far over its limits the rest-to-rest guess in T goes, worst of all (<= 1: within);
    the voltages Ra i + Kb w recomputed from its speeds and currents."""
    x = _guess(plant, f, n, T, 0.0, 0.0)[0]
    m = plant.params.motor
    w, i = x[:, 3:6], x[:, 6:9]
    out = max(np.abs(i).max() / lim["i_max_A"], np.abs(w).max() / lim["omega_max_rad_s"])
    if drive == "voltage":
        out = max(out, np.abs(m.Ra * i + m.Kb * w).max() / lim["v_max_V"])
    return out


@pytest.mark.parametrize("lim, drive, binding", [
    (_limits(), "voltage", "i_max_A"),
    (_limits(i_max_A=1.5), "voltage", "i_max_A"),
    (_limits(omega_max_rad_s=20.0), "voltage", "omega_max_rad_s"),
    (_limits(v_max_V=0.5), "voltage", "v_max_V"),
    (_limits(v_max_V=0.5), "current", "i_max_A"),  # no voltage limit on current drive
])
def test_the_duration_guess_is_the_shortest_the_guess_keeps_within_the_limits(lim, drive,
                                                                              binding):
    plant = rrr.make_plant("decoupled")
    q = rrr.QuinticTrajectory((0.5, 0.35, 0.0), (0.53, 0.36, 0.1), duration_s=1.0)
    f, n = path_function(q), 12
    T = _guess_duration(plant, f, n, lim, drive)
    assert type(T) is float
    assert _excess(plant, f, n, T, lim, drive) <= 1 + 1e-9
    assert _excess(plant, f, n, T / GRID_RATIO * (1 + 1e-9), lim, drive) > 1
    for longer in np.geomspace(T, 1e3, 12)[1:]:  # and every longer one
        assert _excess(plant, f, n, longer, lim, drive) <= 1 + 1e-9
    # the limit that sets it: the others alone would allow a shorter one
    others = {k: (v if k == binding else 1e12) for k, v in lim.items()}
    assert _guess_duration(plant, f, n, others, drive) == T
    loose = {k: (1e12 if k == binding else v) for k, v in lim.items()}
    assert _guess_duration(plant, f, n, loose, drive) < T


def test_the_duration_guess_keeps_the_voltage_of_a_motor_with_strong_friction():
    """With b = 0.01 N m s/rad the friction's current b w / Kt drops Ra b / Kt = 0.1 V per
    rad/s, as much as the back-emf Kb: the voltage Ra i + Kb w is far from symmetric
    between speeding up and braking."""
    p = rrr.RobotParams.paper()
    params = dataclasses.replace(p, motor=dataclasses.replace(p.motor, b=0.01))
    plant = rrr.make_plant("decoupled", params)
    f = path_function(rrr.QuinticTrajectory((0.5, 0.35, 0.0), (0.53, 0.36, 0.1), 1.0))
    lim = _limits(v_max_V=0.5)
    T = _guess_duration(plant, f, 12, lim, "voltage")
    assert _excess(plant, f, 12, T, lim, "voltage") <= 1 + 1e-9
    assert _excess(plant, f, 12, T / GRID_RATIO * (1 + 1e-9), lim, "voltage") > 1


def test_the_duration_guess_stays_in_its_range_from_0_1_ms_to_1000_s():
    plant = rrr.make_plant("decoupled")
    f = path_function(rrr.QuinticTrajectory((0.5, 0.35, 0.0), (0.53, 0.36, 0.1), 1.0))
    loose = _limits(v_max_V=1e12, i_max_A=1e12, omega_max_rad_s=1e12)
    assert _guess_duration(plant, f, 6, loose, "voltage") == pytest.approx(1e-4, rel=1e-12)
    tight = _limits(v_max_V=1e-12, i_max_A=1e-12, omega_max_rad_s=1e-12)
    assert _guess_duration(plant, f, 6, tight, "voltage") == pytest.approx(1e3, rel=1e-12)


# -- time_optimal: what it poses, what it returns -----------------------------------------

class _Stop(Exception):
    """Raised by the problem spy to end a run once its problem is posed."""


@pytest.fixture
def posed(monkeypatch):
    """Records the FreeTimeProblem time_optimal builds (its arguments, the guess it starts
    from, its objective, the solve it asks for) and the NLP solver's construction;
    ``posed["stop"] = True`` ends the run as the problem is built; with ``posed["fake"]``
    (and ``posed["fake_progress"]``) the problem is a stand-in (7 substeps) whose solve
    returns that solution."""
    rec = {"stop": False, "guesses": [], "solvers": []}
    real = to_module.FreeTimeProblem

    class Spy(real):
        def __init__(self, *args, **kwargs):
            rec["args"], rec["kwargs"] = args, kwargs
            if rec["stop"]:
                raise _Stop
            rec["problem"] = self
            if "fake" in rec:  # what time_optimal reads of a problem, no more
                self.opti = ca.Opti()
                self.T, self.S, self.substeps = self.opti.variable(), "S", 7
                return
            super().__init__(*args, **kwargs)

        def initial_guess(self, *args, **kwargs):
            rec["guesses"].append((args, kwargs))
            if "fake" not in rec:
                super().initial_guess(*args, **kwargs)

        def solve(self, *args, **kwargs):
            rec["solve"] = (args, kwargs)
            if "fake" in rec:  # a made-up solution, not solved for
                return rec["fake"]
            out = super().solve(*args, **kwargs)
            rec["objective"] = float(self.value(self.opti.f))
            return out

        def value(self, expr):
            if "fake" in rec and expr is self.S:
                return rec["fake_progress"]
            return super().value(expr)

    real_solver = ca.Opti.solver

    def solver(opti, name, opts=None, *rest):
        rec["solvers"].append((name, dict(opts or {})))
        return real_solver(opti, name, opts or {}, *rest)

    monkeypatch.setattr(to_module, "FreeTimeProblem", Spy)
    monkeypatch.setattr(ca.Opti, "solver", solver)
    return rec


QUINTIC = dict(start=(0.51, 0.34, 0.05), goal=(0.53, 0.35, 0.1), duration_s=1.0)


def test_a_rest_to_rest_traversal_is_posed_from_its_guess_and_returned_whole(posed):
    plant = rrr.make_plant("decoupled", gear_ratio=2.0)
    q = rrr.QuinticTrajectory(**QUINTIC)
    n, N = 20, 2.0
    motor = plant.params.motor
    res = time_optimal(q, plant, {"v_max_V": 20.0}, n, options={"ipopt.max_iter": 300})
    lim = {"v_max_V": 20.0, "i_max_A": motor.i_max_A, "omega_max_rad_s": motor.omega_max_rad_s}

    # the problem: from rest at the path's start to rest at its end, on the path
    args, kw = posed["args"], posed["kwargs"]
    assert args[0] is plant and args[1] == n and args[3] == lim
    rest = np.zeros(6)
    start = np.r_[N * rrr.inverse_kinematics(q.start, plant.params), rest]
    goal = np.r_[N * rrr.inverse_kinematics(q.goal, plant.params), rest]
    np.testing.assert_allclose(args[2], start, rtol=0, atol=1e-12)
    np.testing.assert_allclose(kw["goal"], goal, rtol=0, atol=1e-12)
    # no current at either end
    np.testing.assert_array_equal(np.r_[args[2][6:9], kw["goal"][6:9]], np.zeros(6))
    assert list(kw["free_start"]) == [] and list(kw["free_goal"]) == []
    assert kw["method"] == "shooting" and kw["substeps"] is None
    s = np.linspace(0.0, 1.0, 9)
    np.testing.assert_allclose(_eval(kw["path"], s), _quintic_pose(q, s), atol=1e-15)
    # started from the rest-to-rest guess at the shortest duration it keeps the limits in
    T_guess = kw["duration_guess_s"]
    f = path_function(q)
    assert _excess(plant, f, n, T_guess, lim, "voltage") <= 1 + 1e-9
    assert _excess(plant, f, n, T_guess / GRID_RATIO * (1 + 1e-9), lim, "voltage") > 1
    (g_states, g_inputs, g_T, g_progress, g_poses), g_kw = posed["guesses"][-1]
    assert g_kw == {} and g_T == T_guess
    ref = _guess(plant, f, n, T_guess, 0.0, 0.0)
    for mine, want in zip((g_states, g_inputs, g_progress, g_poses), ref, strict=True):
        np.testing.assert_allclose(mine, want, rtol=0, atol=0)
    # the objective: the duration in units of the guess; the solver as asked, with the
    # options given
    assert posed["solve"] == (("ipopt", {"ipopt.max_iter": 300}), {})
    assert posed["objective"] == pytest.approx(res.duration_s / T_guess, rel=1e-12)
    (name, opts), = posed["solvers"]
    assert name == "ipopt" and opts["ipopt.max_iter"] == 300

    # the result
    T = res.duration_s
    assert isinstance(res, TimeOptimalResult) and type(T) is float
    assert res.cost == T and res.name == "TIME-OPTIMAL" and res.plant is plant
    assert res.limits == lim
    np.testing.assert_allclose(res.t, np.linspace(0.0, T, n + 1), rtol=0, atol=0)
    assert res.voltage.shape == (n, 3) and res.state.shape == (n + 1, 9)
    assert res.stats["solver"] == "ipopt" and set(res.active) == set(lim)
    assert res.start_speed_m_s == 0.0 and res.end_speed_m_s == 0.0
    # on the path at its progress, from 0 to 1 and never back; from rest to rest
    assert res.progress.shape == (n + 1,)
    np.testing.assert_allclose(res.pose, _quintic_pose(q, res.progress), rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.progress[[0, -1]], [0.0, 1.0], rtol=0, atol=1e-9)
    assert np.all(np.diff(res.progress) >= -1e-9)
    np.testing.assert_allclose(res.state[[0, -1]], [start, goal], rtol=0, atol=1e-8)
    assert np.max(np.abs(res.voltage)) <= 20.0 * (1 + 1e-9)
    # the playback scenario: the optimal poses at the samples, one interval a period
    sc = res.scenario
    assert sc.dt_s == pytest.approx(T / n, rel=1e-15) and sc.duration_s == T
    assert sc.trajectory.t_s == tuple(res.t) and sc.trajectory.poses == tuple(map(tuple,
                                                                                  res.pose))
    assert sc.initial_pose == tuple(res.pose[0]) and sc.plant == "decoupled"
    assert sc.gear_ratio == 2.0 and sc.substeps is None and sc.key == "time-optimal"
    assert sc.control.v_max_V == 20.0
    # its playback: the voltages through simulate, open loop, named after the problem
    law = rrr.OpenLoopLaw(res.voltage)
    law.name = "TIME-OPTIMAL"
    direct = rrr.simulate(sc, law, plant)
    run = res.playback()
    assert run is res.playback() and run.controller == "TIME-OPTIMAL"
    for key in ("t", "pose", "theta", "omega_m", "current", "voltage"):
        np.testing.assert_array_equal(getattr(run, key), getattr(direct, key))
    assert np.max(np.abs(run.pose - res.pose)) < 1e-7  # m


def test_the_defaults_are_the_decoupled_plant_its_motors_limits_24_V_and_200_intervals(
        posed):
    posed["stop"] = True
    c = rrr.CircleTrajectory()
    with pytest.raises(_Stop):
        time_optimal(c)
    plant, n, x0, lim = posed["args"]
    assert plant.name == "decoupled" and plant.gear_ratio == 1.0
    assert plant.params == rrr.RobotParams.paper() and n == 200
    m = plant.params.motor
    assert lim == {"v_max_V": 24.0, "i_max_A": m.i_max_A, "omega_max_rad_s": m.omega_max_rad_s}
    kw = posed["kwargs"]
    assert kw["method"] == "shooting" and kw["substeps"] is None
    # one revolution of the circle
    s = np.linspace(0.0, 1.0, 7)
    np.testing.assert_allclose(_eval(kw["path"], s), _circle_pose(c, 6.0 * s), atol=1e-15)
    # a whole number of numpy's is a number of intervals too; the options reach the problem
    with pytest.raises(_Stop):
        time_optimal(c, n_intervals=np.int64(7), limits={"i_max_A": 2}, method="collocation",
                     substeps=3)
    assert posed["args"][1] == 7 and type(posed["args"][1]) is int
    assert posed["args"][3]["i_max_A"] == 2.0
    assert posed["kwargs"]["method"] == "collocation" and posed["kwargs"]["substeps"] == 3


@pytest.mark.parametrize("kwargs, message", [
    ({"n_intervals": 0}, "n_intervals = 0: expected a whole number >= 1"),
    ({"n_intervals": -3}, "n_intervals = -3: expected a whole number >= 1"),
    ({"n_intervals": 2.5}, "n_intervals = 2.5: expected a whole number >= 1"),
    ({"n_intervals": True}, "n_intervals = True: expected a whole number >= 1"),
    ({"n_intervals": "3"}, "n_intervals = '3': expected a whole number >= 1"),
    ({"start_speed_m_s": -0.5}, "start_speed_m_s = -0.5: expected a number >= 0, m/s"),
    ({"start_speed_m_s": True}, "start_speed_m_s = True: expected a number >= 0, m/s"),
    ({"start_speed_m_s": "0.1"}, "start_speed_m_s = '0.1': expected a number >= 0, m/s"),
    ({"start_speed_m_s": np.nan}, "start_speed_m_s = nan: expected a number >= 0, m/s"),
    ({"start_speed_m_s": None}, "start_speed_m_s = None: expected a number >= 0, m/s"),
    ({"end_speed_m_s": np.inf}, "end_speed_m_s = inf: expected a number >= 0, m/s"),
    ({"end_speed_m_s": -1}, "end_speed_m_s = -1: expected a number >= 0, m/s"),
    ({"end_speed_m_s": False}, "end_speed_m_s = False: expected a number >= 0, m/s"),
    ({"start_speed_m_s": 0.2},
     "start_speed_m_s = 0.2: the path does not translate at its start"),
    ({"end_speed_m_s": 0.2}, "end_speed_m_s = 0.2: the path does not translate at its end"),
    ({"span_s": (0.3, 1.0), "end_speed_m_s": 0.2},
     "end_speed_m_s = 0.2: the path does not translate at its end"),
    ({"span_s": (0.0, 0.6), "start_speed_m_s": 0.3},
     "start_speed_m_s = 0.3: the path does not translate at its start"),
    ({"path": rrr.CircleTrajectory(radius_m=0.0), "end_speed_m_s": 0.1},
     "end_speed_m_s = 0.1: the path does not translate at its end"),
])
def test_a_bad_count_or_speed_is_a_config_error_naming_it(posed, kwargs, message):
    """A quintic starts and ends at rest: no speed along it there."""
    posed["stop"] = True
    args = {"path": rrr.QuinticTrajectory(**QUINTIC), "n_intervals": 10, **kwargs}
    with pytest.raises(rrr.ConfigError) as info:
        time_optimal(**args)
    assert str(info.value) == message
    assert "args" not in posed  # refused before any problem


@pytest.mark.parametrize("kwargs", [
    {"n_intervals": 1},
    {"span_s": (0.3, 1.0), "start_speed_m_s": 0.2},  # it translates at the start
    {"span_s": (0.0, 0.6), "end_speed_m_s": 0.3},  # at the end
    {"start_speed_m_s": 0, "end_speed_m_s": 0.0},  # at rest: whole numbers too
    # from a quarter turn of the circle: along -x only, with no y component at all
    {"path": rrr.CircleTrajectory(), "span_s": (1.5, 7.5), "start_speed_m_s": 0.1},
])
def test_a_speed_where_the_path_translates_is_accepted(posed, kwargs):
    posed["stop"] = True
    with pytest.raises(_Stop):
        time_optimal(**{"path": rrr.QuinticTrajectory(**QUINTIC), "n_intervals": 10, **kwargs})


def _joint_rates(params, pose, pose_dot, h=1e-6):
    """d theta / dt of the pose moving at pose_dot, by central differences of the inverse
    kinematics."""
    pose, pose_dot = np.asarray(pose, float), np.asarray(pose_dot, float)
    ik = rrr.inverse_kinematics(np.stack([pose - h * pose_dot, pose + h * pose_dot]), params)
    return (ik[1] - ik[0]) / (2 * h)


def test_moving_ends_start_and_end_at_their_speeds_along_the_path(posed):
    """Along a straight line the pose moves as d / |d_xy| times the speed, d the line's
    direction (with the orientation's change per metre); the currents at a moving end are
    the solver's."""
    q = rrr.QuinticTrajectory(**QUINTIC)
    span, v0, v1, n = (0.3, 0.8), 0.2, 0.1, 20
    res = time_optimal(q, n_intervals=n, span_s=span, start_speed_m_s=v0, end_speed_m_s=v1)
    params = res.plant.params
    d = np.asarray(q.goal) - np.asarray(q.start)
    unit = d / np.hypot(d[0], d[1])
    p0, p1 = _quintic_pose(q, list(span))
    kw = posed["kwargs"]
    assert list(kw["free_start"]) == [6, 7, 8] and list(kw["free_goal"]) == [6, 7, 8]
    for k, p, v in ((0, p0, v0), (-1, p1, v1)):
        np.testing.assert_allclose(res.pose[k], p, rtol=0, atol=1e-10)
        np.testing.assert_allclose(res.state[k, 0:3], rrr.inverse_kinematics(p, params),
                                   rtol=0, atol=1e-9)
        np.testing.assert_allclose(res.state[k, 3:6], _joint_rates(params, p, v * unit),
                                   rtol=1e-6, atol=1e-9)
    # the currents are free at both ends: the start accelerates, the end brakes, at the limit
    i_max = res.limits["i_max_A"]
    assert np.max(np.abs(res.state[0, 6:9])) == pytest.approx(i_max, rel=1e-6)
    assert np.max(np.abs(res.state[-1, 6:9])) == pytest.approx(i_max, rel=1e-6)
    assert res.start_speed_m_s == 0.2 and res.end_speed_m_s == 0.1
    assert type(res.start_speed_m_s) is float
    # the simulator starts at rest
    with pytest.raises(rrr.ConfigError) as info:
        res.playback()
    assert str(info.value) == ("start_speed_m_s = 0.2: the simulator starts at rest, so a "
                               "moving start cannot be played back")
    # a moving end alone is played back
    run = dataclasses.replace(res, start_speed_m_s=0.0).playback()
    assert run.pose.shape == res.pose.shape


def test_one_moving_end_frees_its_currents_and_the_other_rests(posed):
    """Along the circle at 0.1 m/s (a progress rate of 0.53 per second): +y at its start
    (x = cx + r), the same at its end."""
    posed["stop"] = True
    c = rrr.CircleTrajectory()
    p0 = _circle_pose(c, [0.0])[0]
    rates = _joint_rates(rrr.RobotParams.paper(), p0, [0.0, 0.1, 0.0])
    with pytest.raises(_Stop):
        time_optimal(c, n_intervals=10, start_speed_m_s=0.1)
    x0, kw = posed["args"][2], posed["kwargs"]
    np.testing.assert_allclose(x0[3:6], rates, rtol=1e-6)
    assert list(kw["free_start"]) == [6, 7, 8] and list(kw["free_goal"]) == []
    np.testing.assert_array_equal(kw["goal"][6:9], np.zeros(3))  # at rest: no current
    with pytest.raises(_Stop):
        time_optimal(c, n_intervals=10, end_speed_m_s=0.1)
    x0, kw = posed["args"][2], posed["kwargs"]
    np.testing.assert_allclose(kw["goal"][3:6], rates, rtol=1e-6)
    assert list(kw["free_start"]) == [] and list(kw["free_goal"]) == [6, 7, 8]
    np.testing.assert_array_equal(x0[6:9], np.zeros(3))


def test_the_duration_guess_keeps_the_voltage_limit_too(posed):
    """At 0.5 V the voltage sets the guess: the shortest duration whose rest-to-rest guess
    keeps all three limits."""
    posed["stop"] = True
    plant = rrr.make_plant("decoupled")
    q = rrr.QuinticTrajectory(**QUINTIC)
    with pytest.raises(_Stop):
        time_optimal(q, plant, {"v_max_V": 0.5}, n_intervals=10)
    T = posed["kwargs"]["duration_guess_s"]
    lim, f = _limits(v_max_V=0.5), path_function(q)
    assert _excess(plant, f, 10, T, lim, "voltage") <= 1 + 1e-9
    assert _excess(plant, f, 10, T / GRID_RATIO * (1 + 1e-9), lim, "voltage") > 1


def test_the_result_defaults_are_no_progress_and_rest_at_both_ends():
    res = TimeOptimalResult(t=np.zeros(2), voltage=np.zeros((1, 3)), state=np.zeros((2, 9)),
                            pose=np.zeros((2, 3)), duration_s=1.0, cost=1.0, stats={},
                            limits={}, active={}, scenario=None, plant=None)
    assert res.progress is None and res.start_speed_m_s == 0.0 and res.end_speed_m_s == 0.0
    assert res.name == "OPTIMAL"
    moving = dataclasses.replace(res, start_speed_m_s=1e-9)
    with pytest.raises(rrr.ConfigError, match=re.escape("start_speed_m_s = 1e-09: ")):
        moving.playback()


def test_a_path_that_leaves_the_workspace_between_its_ends_is_refused_first(posed):
    """Both ends of one revolution are at (0.5, 0.35); the 0.2 m circle leaves the reach
    of the robot past its first tenth: the first pose out of 401 along the path is named,
    before any guess."""
    c = rrr.CircleTrajectory(centre_m=(0.3, 0.35), radius_m=0.2)
    grid = _circle_pose(c, np.linspace(0.0, 2 * np.pi / c.omega_rad_s, 401))
    first = None
    for k, p in enumerate(grid):
        try:
            rrr.inverse_kinematics(p)
        except rrr.UnreachablePoseError:
            first = k
            break
    assert first is not None and first > 20
    with pytest.raises(rrr.UnreachablePoseError) as info:
        time_optimal(c, n_intervals=10)
    assert info.value.index == first
    assert "args" not in posed


def test_fatrop_and_collocation_are_the_solver_and_transcription_asked_for(posed):
    q = rrr.QuinticTrajectory(**QUINTIC)
    res = time_optimal(q, n_intervals=20, solver="fatrop")
    assert res.stats["solver"] == "fatrop" and posed["solvers"][-1][0] == "fatrop"
    assert posed["solve"][0] == ("fatrop", None)
    coll = time_optimal(q, n_intervals=20, method="collocation")
    assert posed["kwargs"]["method"] == "collocation"
    # the same optimum to the solvers' tolerance and the collocation's accuracy
    assert coll.duration_s == pytest.approx(res.duration_s, rel=1e-4)
    # collocation solves the ODE, not the simulator's step: its playback differs more
    assert np.max(np.abs(coll.playback().pose - coll.pose)) > 1e-8
    assert np.max(np.abs(res.playback().pose - res.pose)) < 1e-8


def test_a_multibody_traversal_rests_without_current_and_plays_back_with_its_substeps(posed):
    """Under gravity the multibody plant at rest draws current; the traversal starts and
    ends without any all the same.  Its solution (made up here, on a stand-in problem: the
    multibody solve takes long) is returned as the solver gives it, on a scenario with the
    problem's substeps."""
    plant = rrr.make_plant("multibody", gravity_m_s2=(0.0, -9.81))
    q = rrr.QuinticTrajectory(**QUINTIC)
    n, T = 6, 0.0123
    x_rest = _guess(plant, path_function(q), n, 0.05, 0.0, 0.0)[0]
    assert np.min(np.abs(x_rest[[0, -1], 6:9])) > 1e-4  # the guess holds against gravity
    rng = np.random.default_rng(1)
    X, V = rng.normal(size=(n + 1, 9)), rng.normal(size=(n, 3))
    P = np.asarray(q.start) + np.linspace(0.0, 1.0, n + 1)[:, None] * 0.01
    stats, active = {"solver": "ipopt", "status": "made up"}, {"i_max_A": 0.5}
    progress = np.linspace(0.0, 1.0, n + 1)[None, :] ** 2
    posed["fake"], posed["fake_progress"] = (X, V, P, T, 99.0, stats, active), progress
    res = time_optimal(q, plant, n_intervals=n, substeps=2)
    args, kw = posed["args"], posed["kwargs"]
    np.testing.assert_allclose(args[2][0:3], q.start, rtol=0, atol=1e-12)
    np.testing.assert_allclose(kw["goal"][0:3], q.goal, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.r_[args[2][3:9], kw["goal"][3:9]], np.zeros(12))
    assert kw["substeps"] == 2 and kw["duration_guess_s"] == posed["guesses"][-1][0][2]
    assert res.state is X and res.voltage is V and res.pose is P
    assert res.duration_s == T and res.cost == T
    assert res.stats is stats and res.active is active
    np.testing.assert_array_equal(res.progress, progress.ravel())
    np.testing.assert_array_equal(res.t, np.linspace(0.0, T, n + 1))
    sc = res.scenario
    assert sc.plant == "multibody" and sc.gear_ratio == plant.gear_ratio and sc.substeps == 7
    assert sc.dt_s == pytest.approx(T / n, rel=1e-15) and sc.duration_s == T
    assert sc.initial_pose == tuple(P[0]) and sc.trajectory.poses == tuple(map(tuple, P))
    assert sc.trajectory.t_s == tuple(res.t) and sc.key == "time-optimal"
    assert sc.control.v_max_V == 24.0
    # a start at rest has no current whatever the end
    posed["stop"] = True
    with pytest.raises(_Stop):
        time_optimal(q, plant, n_intervals=n, span_s=(0.0, 0.6), end_speed_m_s=0.1)
    np.testing.assert_array_equal(posed["args"][2][3:9], np.zeros(6))
    assert np.max(np.abs(posed["kwargs"]["goal"][3:6])) > 0  # moving at the end
    with pytest.raises(_Stop):  # and an end at rest whatever the start
        time_optimal(q, plant, n_intervals=n, span_s=(0.3, 1.0), start_speed_m_s=0.1)
    np.testing.assert_array_equal(posed["kwargs"]["goal"][6:9], np.zeros(3))


def test_the_workspace_is_the_plants_own_robots(posed):
    """With links of 0.9 m the robot reaches x = -0.3 m, out of the paper's robot's reach."""
    posed["stop"] = True
    p = rrr.RobotParams.paper()
    big = dataclasses.replace(p, geometry=dataclasses.replace(p.geometry,
                                                                link2=(0.9, 0.9, 0.9)))
    q = rrr.QuinticTrajectory((-0.35, 0.3, 0.0), (-0.3, 0.3, 0.0), duration_s=1.0)
    with pytest.raises(rrr.UnreachablePoseError):
        rrr.inverse_kinematics(q.goal, p)
    with pytest.raises(_Stop):
        time_optimal(q, rrr.make_plant("decoupled", big), n_intervals=10)
    np.testing.assert_allclose(posed["args"][2][0:3], rrr.inverse_kinematics(q.start, big),
                               rtol=0, atol=1e-12)
