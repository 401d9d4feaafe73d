"""The minimum time to traverse a geometric path, with the motors' electrics and limits.

A path is a trajectory object taken as geometry only: ``path(s)`` is its pose at time
``t0 + s (t1 - t0)``, s in [0, 1], over its span ``(t0, t1)`` (a circle: one revolution;
a quintic: its motion; sampled poses: their times).  :func:`time_optimal` finds the fastest
traversal the plant can follow within its voltage, current and speed limits, from rest to
rest or between given speeds along the path, on :class:`~.continuous.FreeTimeProblem`
(multiple shooting on the simulator's own step by default).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .continuous import FreeTimeProblem
from .ocp import OCPResult, resolve_limits

__all__ = ["time_optimal", "path_function", "path_span", "TimeOptimalResult",
           "PAPER_REVOLUTION_S"]

#: The paper's circle: one revolution in 6 s [s] (w = pi/3 rad/s).
PAPER_REVOLUTION_S = 6.0
#: samples of a path without a closed form, for its spline
_PATH_SAMPLES = 2001


@dataclass
class TimeOptimalResult(OCPResult):
    """The minimum-time traversal of a path: an :class:`OCPResult` with the path progress.

    Returned by :func:`time_optimal`; ``cost`` and ``duration_s`` are the minimum time
    [s], ``t`` the ``n_intervals + 1`` samples of ``duration_s / n_intervals``.  A run from
    a moving start cannot be played back (the simulator starts at rest).

    Parameters
    ----------
    t : numpy.ndarray
        Sample times, shape (n + 1,) [s], from 0 to the minimum time.
    voltage : numpy.ndarray
        Motor voltages held over each interval, shape (n, 3) [V].
    state : numpy.ndarray
        Predicted plant states, shape (n + 1, nx), in the plant's ``state_names`` order
        and units (decoupled: theta_m [rad], omega_m [rad/s], i [A]).
    pose : numpy.ndarray
        Predicted platform poses (x [m], y [m], phi [rad]) on the path, shape (n + 1, 3).
    duration_s : float
        The minimum time [s].
    cost : float
        The objective at the optimum: the minimum time again [s].
    stats : dict
        The solver's statistics: ``solver``, ``status``, ``iterations``, ``wall_s`` [s].
    limits : dict
        The limits the motion respects (``v_max_V`` [V], ``i_max_A`` [A],
        ``omega_max_rad_s`` [rad/s]).
    active : dict
        Per limit, the fraction [-] of its constraints at the bound (a minimum time is
        limited by at least one of them).
    scenario : Scenario
        The playback scenario: the optimal poses as the reference, ``dt_s`` the interval.
    plant : Plant
        The plant the problem was posed on.
    name : str, optional
        ``'TIME-OPTIMAL'`` as :func:`time_optimal` returns it (the field's default is
        ``'OPTIMAL'``).
    progress : numpy.ndarray, optional
        The path progress s at the samples, shape (n + 1,) [-], non-decreasing from 0 to
        1 (the pose at sample k is ``path(s_k)``).  Default None.
    start_speed_m_s : float, optional
        The platform's translational speed along the path at the start [m/s] (default 0:
        at rest).
    end_speed_m_s : float, optional
        The same at the end [m/s] (default 0: at rest).

    Examples
    --------
    The fastest 50 mm straight move (a quintic's path, 10 intervals), played back:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> path = rrr.QuinticTrajectory((0.5, 0.35, 0.0), (0.55, 0.35, 0.0), duration_s=1.0)
    >>> res = rrr.optimal.time_optimal(path, n_intervals=10)
    >>> round(res.duration_s * 1e3, 2)  # ms
    7.54
    >>> len(res.progress), round(float(res.progress[-1]), 6)  # s from 0 to 1
    (11, 1.0)
    >>> run = res.playback()
    >>> bool(np.abs(run.pose - res.pose).max() < 1e-6)  # m
    True
    """

    progress: np.ndarray = None
    start_speed_m_s: float = 0.0
    end_speed_m_s: float = 0.0

    def playback(self):
        """Run the optimal voltages through :func:`rrr_analysis.simulate` open loop.

        As :meth:`OCPResult.playback`, for a traversal that starts at rest.

        Returns
        -------
        SimulationResult
            The simulated run (cached), which agrees with ``pose`` to the solver's
            tolerance.

        Raises
        ------
        ConfigError
            When ``start_speed_m_s`` is not zero: the simulator starts at rest.
        """
        if self.start_speed_m_s != 0.0:
            raise ConfigError(f"start_speed_m_s = {self.start_speed_m_s!r}: the simulator "
                              "starts at rest, so a moving start cannot be played back")
        return super().playback()


def path_span(path, span_s=None) -> tuple:
    """The span (t0, t1), s, of a trajectory taken as a path: ``span_s``, else one
    revolution of a :class:`~rrr_analysis.trajectories.CircleTrajectory`, the motion of a
    :class:`~rrr_analysis.trajectories.QuinticTrajectory`, the sample times of a
    :class:`~rrr_analysis.trajectories.SampledTrajectory`, or ``(0, path.duration_s)``.

    Raises
    ------
    ConfigError
        For an object without ``sample(t)``, or no span to take.
    """
    from ..trajectories import CircleTrajectory, QuinticTrajectory, SampledTrajectory

    if not callable(getattr(path, "sample", None)):
        raise ConfigError(f"path = {path!r}: expected a trajectory object (with sample(t))")
    if span_s is None:
        if isinstance(path, CircleTrajectory):
            if path.omega_rad_s == 0:
                raise ConfigError("path: a circle with omega_rad_s = 0 does not move")
            span_s = (0.0, 2 * np.pi / abs(path.omega_rad_s))
        elif isinstance(path, QuinticTrajectory):
            span_s = (path.t_start_s, path.t_start_s + path.duration_s)
        elif isinstance(path, SampledTrajectory):
            span_s = (path.t_s[0], path.t_s[-1])
        elif isinstance(getattr(path, "duration_s", None), (int, float)):
            span_s = (0.0, float(path.duration_s))
        else:
            raise ConfigError(f"path = {path!r}: give span_s = (t0, t1), the part of it to "
                              "take as the path")
    try:
        t0, t1 = (float(v) for v in span_s)
    except (TypeError, ValueError):
        raise ConfigError(f"span_s = {span_s!r}: expected (t0, t1), s") from None
    if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
        raise ConfigError(f"span_s = {span_s!r}: expected finite t0 < t1, s")
    return t0, t1


def path_function(path, span_s=None) -> ca.Function:
    """``path(s) -> pose`` (m, m, rad), s in [0, 1], as a CasADi Function: closed form
    (SX) for a circle and a quintic, else a cubic B-spline through
    :data:`_PATH_SAMPLES` samples of the trajectory over its span."""
    from ..trajectories import CircleTrajectory, QuinticTrajectory

    t0, t1 = path_span(path, span_s)
    s = ca.SX.sym("s")
    t = t0 + s * (t1 - t0)
    if isinstance(path, CircleTrajectory):
        w, r = path.omega_rad_s, path.radius_m
        pose = ca.vertcat(path.centre_m[0] + r * ca.cos(w * t),
                          path.centre_m[1] + r * ca.sin(w * t), path.phi_rad)
    elif isinstance(path, QuinticTrajectory) and t0 >= path.t_start_s \
            and t1 <= path.t_start_s + path.duration_s:
        tau = (t - path.t_start_s) / path.duration_s
        d = ca.DM(np.asarray(path.goal) - np.asarray(path.start))
        pose = ca.DM(path.start) + d * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    else:
        grid = np.linspace(0.0, 1.0, _PATH_SAMPLES)
        poses = path.sample(t0 + grid * (t1 - t0))[0]
        spline = ca.interpolant("path_spline", "bspline", [grid], poses.ravel(order="C"))
        pose = spline(s)
    return ca.Function("path", [s], [pose], ["s"], ["pose"])


def _speed_profile(a, b):
    """Coefficients (highest first) of the quintic s(tau) on [0, 1] from 0 to 1 with
    slopes a, b and zero curvature at the ends."""
    M = np.array([[0, 0, 0, 0, 0, 1], [0, 0, 0, 0, 1, 0], [0, 0, 0, 2, 0, 0],
                  [1, 1, 1, 1, 1, 1], [5, 4, 3, 2, 1, 0], [20, 12, 6, 2, 0, 0]], float)
    return np.linalg.solve(M, [0.0, a, 0.0, 1.0, b, 0.0])


def _guess(plant, path_f, n, duration_s, sd0, sd1, drive="voltage"):
    """States, inputs, progress and poses of a traversal of the path in ``duration_s``
    along a smooth progress profile, by the inverse dynamics (La di/dt neglected)."""
    from .. import kinematics as kin

    tau = np.linspace(0.0, 1.0, n + 1)
    c = _speed_profile(sd0 * duration_s, sd1 * duration_s)
    s = np.polyval(c, tau)
    sd = np.polyval(np.polyder(c), tau) / duration_s
    sdd = np.polyval(np.polyder(c, 2), tau) / duration_s**2
    sym = ca.SX.sym("s")
    p = path_f(sym)
    dp = ca.jacobian(p, sym)
    f = ca.Function("path_rates", [sym], [p, dp, ca.jacobian(dp, sym)])
    P, dP, ddP = (np.asarray(v).reshape(3, -1).T for v in f.map(n + 1)(s))
    vel = dP * sd[:, None]
    acc = ddP * sd[:, None] ** 2 + dP * sdd[:, None]
    mot, N = plant.params.motor, plant.gear_ratio
    if plant.measures_pose:
        pts = [plant.operating_point(P[k], vel[k], acc[k]) for k in range(n + 1)]
        x = np.array([q[0] for q in pts])
        V = np.array([q[1][:3] for q in pts])
        i = x[:, 6:9]
        states = x if drive == "voltage" else x[:, :6]
    else:
        th, thd, thdd = kin.actuator_trajectory(P, vel, acc, params=plant.params,
                                                mode=plant.settings["mode"])
        w = N * thd
        i = (mot.J * N * thdd + mot.b * w) / mot.Kt
        V = mot.Ra * i + mot.Kb * w
        states = np.hstack([N * th, w, i]) if drive == "voltage" else np.hstack([N * th, w])
    inputs = (V if drive == "voltage" else i)[:-1]
    return states, inputs, s, P


def _guess_duration(plant, path_f, n, lim, drive):
    """The shortest duration at which the rest-to-rest guess of :func:`_guess` keeps
    within the limits: its currents scale as a / T^2 + b / T (inertia and Coriolis terms,
    friction), speeds as 1 / T, voltages as Ra i + Kb w."""
    mot = plant.params.motor
    x1 = _guess(plant, path_f, n, 1.0, 0.0, 0.0)[0]
    x2 = _guess(plant, path_f, n, 2.0, 0.0, 0.0)[0]
    w1 = x1[:, 3:6]
    i1, i2 = x1[:, 6:9], x2[:, 6:9]
    # i1 = a + b, i2 = a / 4 + b / 2, per sample and motor
    a = np.linalg.solve(np.array([[1.0, 1.0], [0.25, 0.5]]),
                        np.stack([i1.ravel(), i2.ravel()]))
    T = np.geomspace(1e-4, 1e3, 1401)[:, None]
    i_T = a[0] / T**2 + a[1] / T
    w_T = w1.ravel() / T
    worst = np.max(np.abs(i_T), axis=1) / lim["i_max_A"]
    worst = np.maximum(worst, np.max(np.abs(w_T), axis=1) / lim["omega_max_rad_s"])
    if drive == "voltage":
        V_T = mot.Ra * i_T + mot.Kb * w_T
        worst = np.maximum(worst, np.max(np.abs(V_T), axis=1) / lim["v_max_V"])
    over = np.flatnonzero(worst > 1)
    k = over[-1] + 1 if over.size else 0
    return float(T[min(k, len(T) - 1), 0])


def time_optimal(path, plant=None, limits=None, n_intervals=200, solver="ipopt", *,
                 start_speed_m_s=0.0, end_speed_m_s=0.0, span_s=None, method="shooting",
                 substeps=None, options=None) -> TimeOptimalResult:
    """Find the minimum time to traverse a geometric path within the motors' limits.

    A free-final-time problem with the motors' electrical dynamics (the paper's eqs.
    (5)-(6)) and their voltage, current and speed limits.

    The path is the trajectory's pose at ``t0 + s (t1 - t0)``, s in [0, 1] (see
    ``path_span``): the paper's circle as a path is one revolution.  The pose at every
    sample lies on the path, at a progress s that never goes back.  The motion starts and
    ends at rest (zero velocity and current) unless a speed along the path is given; a
    moving end's currents are free.

    Parameters
    ----------
    path : trajectory object
        Anything with ``sample(t)`` returning poses (x [m], y [m], phi [rad]):
        :class:`~rrr_analysis.trajectories.CircleTrajectory`,
        :class:`~rrr_analysis.trajectories.QuinticTrajectory`,
        :class:`~rrr_analysis.trajectories.SampledTrajectory`, ...  Only its geometry
        counts, not its timing.
    plant : Plant, optional
        Default None: the decoupled plant on the paper's robot (the scenarios' default
        model).
    limits : dict, optional
        Any of ``v_max_V`` [V] (default: the scenarios' 24 V), ``i_max_A`` [A],
        ``omega_max_rad_s`` [rad/s] (the motor's), see :func:`~rrr_analysis.optimal.resolve_limits`.
    n_intervals : int, optional
        Equal intervals of the traversal (default 200); the voltages are held over each.
        Intervals much longer than the electrical time constant La / Ra (0.25 ms) converge
        poorly: on the decoupled circle (23 ms), 100 and 200 intervals take 20-45 IPOPT
        iterations, 50 took 209 and at ``i_max_A = 3`` did not converge.
    solver : {"ipopt", "fatrop"}, optional
        The NLP solver (default ``'ipopt'``; fatrop solves 100 intervals of the decoupled
        circle but not 200, see ``rrr_analysis.optimal.continuous``).
    start_speed_m_s, end_speed_m_s : float, optional
        The platform's speed along the path (its translational speed) at the ends [m/s]
        (default 0: at rest, zero current).  A moving end's currents are free.
    span_s : (float, float), optional
        The part ``(t0, t1)`` of the trajectory taken as the path [s] (default None: one
        revolution of a circle, a quintic's motion, a sampled trajectory's times; see
        ``path_span``).
    method : {"shooting", "collocation"}, optional
        The transcription (default ``'shooting'``), see ``rrr_analysis.optimal.continuous``.
        Shooting steps exactly as the simulator does, so the playback reproduces the
        prediction to the solver's tolerance (measured on the decoupled circle: 9e-9 m on
        100 intervals, 6e-10 m on 200); collocation solves the ODE to its accuracy (1.5e-8 m
        there; 9e-8 m for the multibody circle on 200 intervals, whose played-back currents
        at the samples, though, reach 6.54 A against the 6 A limit: the 0.25 ms electrical
        mode is not resolved by 2 ms intervals). On the multibody plant shooting needs RK4
        substeps of 0.5 ms, about 20 right-hand sides per interval: collocation is the
        practical choice there (6-8 s on 200 intervals with its compiled derivatives, see
        ``rrr_analysis.optimal.continuous``).
    substeps : int, optional
        The multibody plant's RK4 substeps per interval (default: enough for
        ``rrr_analysis.dynamics.RK4_SUBSTEP_S`` at the first guess); the playback runs
        with the same.
    options : dict, optional
        Options for the NLP solver (``casadi.Opti.solver``).

    Returns
    -------
    TimeOptimalResult
        ``duration_s`` (= ``cost``): the minimum time, s; ``voltage`` held over each of
        the ``n_intervals`` intervals of ``duration_s / n_intervals``.

    Raises
    ------
    ConfigError
        For a path that is not a trajectory, a bad ``n_intervals``, speed or limit.
    UnreachablePoseError
        When the path leaves the workspace.
    OCPInfeasibleError, OCPSolveError
        When no traversal within the limits exists (e.g. a start speed the limits cannot
        brake) or the solver fails, with its status and the limits at their bound.

    Examples
    --------
    The paper's circle as a path, on the decoupled plant, with 20 intervals (fast, to a
    looser tolerance than the default 200: about 0.8 s):

    >>> import rrr_analysis as rrr
    >>> res = rrr.optimal.time_optimal(rrr.CircleTrajectory(), n_intervals=20)
    >>> round(res.duration_s * 1e3, 1)  # ms for one revolution
    22.7
    >>> round(6.0 / res.duration_s)  # times faster than the paper's 6 s revolution
    265
    >>> res.active["i_max_A"] > 0  # the current limit binds
    True
    """
    from .. import kinematics as kin
    from ..dynamics import make_plant
    from ..scenarios import ControlSettings, Scenario
    from ..trajectories import SampledTrajectory

    t0, t1 = path_span(path, span_s)
    if isinstance(n_intervals, bool) or not isinstance(n_intervals, (int, np.integer)) \
            or n_intervals < 1:
        raise ConfigError(f"n_intervals = {n_intervals!r}: expected a whole number >= 1")
    n = int(n_intervals)
    speeds = {}
    for name, value in (("start_speed_m_s", start_speed_m_s), ("end_speed_m_s",
                                                                end_speed_m_s)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not np.isfinite(value) or value < 0:
            raise ConfigError(f"{name} = {value!r}: expected a number >= 0, m/s")
        speeds[name] = float(value)
    plant = plant if plant is not None else make_plant("decoupled")
    lim = resolve_limits(limits, plant.params.motor, ControlSettings().v_max_V)
    path_f = path_function(path, (t0, t1))

    # the path must be inside the workspace (raises UnreachablePoseError if not)
    grid = np.linspace(0.0, 1.0, 401)
    kin.inverse_kinematics(np.asarray(path_f.map(len(grid))(grid)).T, plant.params,
                           plant.settings["mode"])
    s = ca.SX.sym("s")
    tangent = ca.Function("tangent", [s], [ca.jacobian(path_f(s), s)])
    sd = []
    for name, at in (("start_speed_m_s", 0.0), ("end_speed_m_s", 1.0)):
        dp = np.asarray(tangent(at)).ravel()
        v = speeds[name]
        if v > 0 and np.hypot(dp[0], dp[1]) < 1e-12:
            raise ConfigError(f"{name} = {v!r}: the path does not translate at its "
                              f"{'start' if at == 0 else 'end'}")
        sd.append(v / np.hypot(dp[0], dp[1]) if v > 0 else 0.0)

    T_guess = _guess_duration(plant, path_f, n, lim, "voltage")
    states, inputs, progress, poses = _guess(plant, path_f, n, T_guess, sd[0], sd[1])
    x0, goal = states[0].copy(), states[-1].copy()
    currents = [6, 7, 8]
    if sd[0] == 0:
        x0[currents] = 0.0
    if sd[1] == 0:
        goal[currents] = 0.0
    prob = FreeTimeProblem(plant, n, x0, lim, goal=goal,
                           free_start=currents if sd[0] > 0 else (),
                           free_goal=currents if sd[1] > 0 else (), method=method,
                           substeps=substeps, duration_guess_s=T_guess, path=path_f)
    # the goal is the path's end: its pose, or its joint angles on the turn the guess
    # (unwrapped along the path) ends on
    prob.initial_guess(states, inputs, T_guess, progress, poses)
    prob.opti.minimize(prob.T / T_guess)  # scaled: of order one for the solver's tolerance
    X, V, P, T, _, stats, active = prob.solve(solver, options)
    S = np.asarray(prob.value(prob.S)).ravel()
    t = np.linspace(0.0, T, n + 1)
    sc = Scenario(dt_s=T / n, duration_s=T,
                  trajectory=SampledTrajectory(tuple(t), tuple(map(tuple, P))),
                  initial_pose=tuple(P[0]), plant=plant.name, gear_ratio=plant.gear_ratio,
                  substeps=prob.substeps if plant.measures_pose else None,
                  key="time-optimal").replace(**{"control.v_max_V": lim["v_max_V"]})
    return TimeOptimalResult(t=t, voltage=V, state=X, pose=P, duration_s=T, cost=T,
                             stats=stats, limits=lim, active=active, scenario=sc, plant=plant,
                             name="TIME-OPTIMAL", progress=S,
                             start_speed_m_s=speeds["start_speed_m_s"],
                             end_speed_m_s=speeds["end_speed_m_s"])
