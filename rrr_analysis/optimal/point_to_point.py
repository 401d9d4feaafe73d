"""Rest-to-rest motion between two poses, minimizing energy or time, clear of singularities.

:func:`point_to_point` moves the platform from ``start`` to ``goal`` (at rest at both: zero
motor speeds and currents) on a plant's own exact step (:class:`.ShootingProblem`: the
decoupled motors' ZOH, the multibody plant's RK4), within the limits (``|V|``, ``|i|``,
``|omega_m|``) and keeping the singularity margins (:mod:`.constraints`) and the workspace at every
sample.  The played-back run (:meth:`OCPResult.playback`) reproduces the motion to the
solver's tolerance.

Objectives
----------
``'energy'``
    The copper loss over the move, sum over the motors of the integral of Ra i^2, J
    (integrated between the samples too: :func:`energy_step`), in a fixed
    ``duration_s``.  ``duration_s=None``: :data:`DEFAULT_DURATION_FACTOR` times the
    minimum time (found first, as for ``'time'``, to :data:`DEFAULT_DURATION_RTOL`):
    energy falls without bound as the move is slowed, so a default has to be tied to
    what the plant can do.
``'time'``
    The shortest duration, by bisection on the duration of the fixed-duration problem
    (the energy objective, which makes each problem well posed), to a relative
    tolerance ``rtol`` (:data:`TIME_RTOL`): the result is the motion at the shortest
    duration found feasible, ``hi``, with ``lo`` (where the solver found no solution) at
    most ``rtol * hi`` below it.  Each trial is the same exact-step problem, so the
    motion plays back exactly; the bracket starts at a bang-coast-bang estimate of the
    motors' minimum time (or at ``duration_s`` when given) and grows or shrinks by a
    factor 1.25, then by factors of two.  A trial the solver does not solve (its status
    is in ``stats['trials']``: infeasible, as a rule) counts as too short.

The demonstration pair :data:`DEMO_START`, :data:`DEMO_GOAL`: the straight line between
them crosses a type II singularity; the optimal motion goes around it.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np
import scipy.linalg

from ..errors import ConfigError
from .constraints import _check_delta, workspace_guard
from .ocp import OCPInfeasibleError, OCPResult, OCPSolveError, ShootingProblem, resolve_limits

__all__ = ["point_to_point", "OBJECTIVES", "DEFAULT_SINGULARITY_MARGIN", "DEFAULT_INTERVALS",
           "DEFAULT_DURATION_FACTOR", "DEFAULT_DURATION_RTOL", "TIME_RTOL", "DEMO_START",
           "DEMO_GOAL", "straight_line", "energy_step"]

#: the objectives of :func:`point_to_point`
OBJECTIVES = ("energy", "time")
#: the default margin on both normalized determinants, ``|det A_n|`` and ``|det B_n|``
#: (dimensionless: det A_n is the determinant of the chains' unit force lines with the
#: moments over the characteristic length, about 1 where the robot is well conditioned
#: (up to 1.7 at phi = 0); det B_n the product of the sines of the elbow angles)
DEFAULT_SINGULARITY_MARGIN = 0.05
#: intervals of the transcription (the sample time is duration_s / intervals)
DEFAULT_INTERVALS = 100
#: ``duration_s=None`` with the energy objective: this many times the minimum time
DEFAULT_DURATION_FACTOR = 2.0
#: relative tolerance of the minimum time
TIME_RTOL = 1e-3
#: relative tolerance of the minimum time behind the default duration of ``'energy'``
DEFAULT_DURATION_RTOL = 1e-2

#: The start of the demonstration pair (x [m], y [m], phi [rad]), working mode
#: (+1, +1, +1), paper's robot (the goal: :data:`DEMO_GOAL`).
#: Found on the fixed-orientation map at phi = 0 (``fixed_orientation_map``, 201 x 201):
#: 6000 random pairs of grid poses (seed 0) with det_A_n >= 0.1, ``|det_B_n|`` >= 0.1 and a
#: reach margin > 20 mm at both ends, in the same connected region of {det_A_n >= 0.05,
#: ``|det_B_n|`` >= 0.05} (so a motion keeping the default margin exists even at phi = 0),
#: 50 to 350 mm apart, whose straight line keeps a reach margin > 5 mm and goes below
#: det_A_n = -0.02; of the 16 found, this one for the depth of its crossing (the shortest,
#: 198 mm, reaches only -0.036).  The line (267 mm) cuts the thin crescent of det A < 0
#: beside the upper unreachable hole: det_A_n goes from 0.21 through 0 to -0.14 and back
#: through 0 to 0.21 (det_B_n >= 0.18 all along).
DEMO_START = (0.684, 0.514, 0.0)
#: The goal of the demonstration pair (x [m], y [m], phi [rad]), working mode (+1, +1, +1),
#: paper's robot: the straight line from :data:`DEMO_START` (267 mm) crosses the type II
#: locus twice (det_A_n down to -0.14); see :data:`DEMO_START` for how the pair was found.
DEMO_GOAL = (0.801, 0.754, 0.0)


def _pose(name, value):
    from ..trajectories import _pose3

    return np.asarray(_pose3(name, value))


def _margins(value) -> dict:
    if value is None:
        value = DEFAULT_SINGULARITY_MARGIN
    if isinstance(value, dict):
        unknown = [k for k in value if k not in ("delta_I", "delta_II")]
        if unknown:
            raise ConfigError(f"singularity_margin: unknown key {unknown[0]!r} (known: "
                              "delta_I, delta_II)")
        out = {"delta_I": DEFAULT_SINGULARITY_MARGIN, "delta_II": DEFAULT_SINGULARITY_MARGIN,
               **value}
    else:
        out = {"delta_I": value, "delta_II": value}
    return {k: _check_delta(f"singularity_margin.{k}", v) for k, v in out.items()}


def _check_end(name, pose, km, mode, margins):
    """The measures at an end pose, or a ConfigError naming it and the reason."""
    out = {k: np.asarray(v, dtype=float).ravel()
           for k, v in km.measures(pose=ca.DM(pose), mode=ca.DM(mode)).items()}
    where = f"{name} = {pose.tolist()}"
    if out["margin"].min() < 0:
        k = int(np.argmin(out["margin"]))
        raise ConfigError(f"{where}: unreachable in working mode {mode.astype(int).tolist()}: "
                          f"chain {k + 1} cannot reach its platform joint (reach margin "
                          f"{out['margin'][k] * 1e3:.4g} mm)")
    for det, key, kind in (("det_A_n", "delta_II", "II"), ("det_B_n", "delta_I", "I")):
        if abs(out[det][0]) < margins[key]:
            raise ConfigError(f"{where}: inside the type {kind} singularity margin: "
                              f"|{det}| = {abs(out[det][0]):.4g} < {key} = {margins[key]:.4g}")
    return out


def straight_line(start, goal, n):
    """``n + 1`` poses (n + 1, 3) on the straight line from ``start`` to ``goal``, spaced
    as a rest-to-rest quintic in time (zero velocity and acceleration at both ends)."""
    s = np.linspace(0.0, 1.0, n + 1)[:, None]
    s = 10 * s**3 - 15 * s**4 + 6 * s**5
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    return start + s * (goal - start)


def _guess(plant, poses, duration_s, x0, v_max):
    """States and voltages that follow the pose path ``poses`` (n + 1, 3) in
    ``duration_s`` (the plant's inverse dynamics), to start the solver."""
    n = len(poses) - 1
    dt = duration_s / n
    vel = np.gradient(poses, dt, axis=0)
    acc = np.gradient(vel, dt, axis=0)
    xs, us = [], []
    for p, v, a in zip(poses, vel, acc, strict=True):
        x, u = plant.operating_point(p, v, a)
        xs.append(x)
        us.append(u[:3])
    xs, us = np.array(xs), np.clip(np.array(us[:-1]), -v_max, v_max)
    if not plant.measures_pose:  # motor angles: continuous, from the start's branch
        N = plant.gear_ratio
        th = np.unwrap(xs[:, 0:3] / N, axis=0)
        xs[:, 0:3] = N * (th - th[0]) + x0[0:3]
    xs[0] = x0
    xs[-1, 3:] = 0.0
    return xs, us


class _Move:
    """A validated point-to-point problem: the fixed-duration solve at any duration."""

    def __init__(self, plant, start, goal, margins, lim, n, solver):
        from .. import kinematics as kin

        self.plant, self.start, self.goal = plant, start, goal
        self.margins, self.limits, self.n, self.solver = margins, lim, n, solver
        self.mode = np.asarray(plant.settings["mode"], dtype=float)
        km = self.km = kin.model(plant.params)
        a = _check_end("start", start, km, self.mode, margins)
        b = _check_end("goal", goal, km, self.mode, margins)
        for det, kind in (("det_A_n", "II"), ("det_B_n", "I")):
            if np.sign(a[det][0]) != np.sign(b[det][0]):
                raise ConfigError(
                    f"start = {start.tolist()}, goal = {goal.tolist()}: {det} is "
                    f"{a[det][0]:.4g} at the start and {b[det][0]:.4g} at the goal: every "
                    f"motion between them crosses a type {kind} singularity")
        # the straight line is the first solve's guess, through the plant's inverse
        # dynamics, which are undefined where a chain cannot reach
        line = straight_line(start, goal, n)
        reach = km.evaluate(km.reach, pose=line)["margin"]
        k, chain = np.unravel_index(np.argmin(reach), reach.shape)
        if reach[k, chain] <= 0:
            raise ConfigError(
                f"start = {start.tolist()}, goal = {goal.tolist()}: the straight line between "
                f"them, the solver's first guess, leaves the workspace or touches its edge: "
                f"chain {chain + 1}'s reach margin is {1e3 * reach[k, chain] + 0.0:.3g} mm at "
                f"pose {np.round(line[k], 4).tolist()} (split the move at a pose that both "
                "halves reach in a straight line)")
        self.x0 = plant.rest_state(start)

    def solve(self, duration_s, poses=None, options=None) -> OCPResult:
        """The minimum-energy motion in ``duration_s`` from the pose path guess ``poses``
        (default: the straight line)."""
        plant, n, lim = self.plant, self.n, self.limits
        dt = duration_s / n
        prob = ShootingProblem(plant, dt, n, self.x0, np.zeros((n, 3)), lim, pose0=self.start)
        opti = prob.opti
        opti.subject_to(prob.pose[:, n] == ca.DM(self.goal))
        opti.subject_to(prob.measurement[3:9, n] == 0)  # at rest: no speed, no current
        prob.keep_in_workspace()
        prob.add_singularity_margin(self.margins["delta_I"], self.margins["delta_II"],
                                    at=self.start)
        poses = straight_line(self.start, self.goal, n) if poses is None else poses
        xs, us = _guess(plant, poses, duration_s, self.x0, lim["v_max_V"])
        prob.initial_guess(xs, us, poses)
        loss = energy_step(plant, dt).map(n)
        u = ca.vertcat(prob.U, ca.DM.zeros(3, n))
        energy = ca.sum2(loss(prob.X[:, :-1], u))
        # scaled to about 1 at the guess: the energy of a slow move is of the order of
        # micro-joules, and the solver's tolerances are absolute
        guess = np.hstack([us, np.zeros((n, 3))]).T
        scale = float(ca.sum2(loss(xs[:-1].T, guess))) or 1.0
        # the guess is inside the workspace (the straight line is checked in __init__, and
        # the search's guesses are feasible motions): no iterate leaves it (workspace_guard)
        opti.minimize(energy / scale + workspace_guard(prob.pose, plant.params, self.mode))
        # the guard's NaN outside is how IPOPT is told to cut its step: no warning
        options = {"show_eval_warnings": False, **(options or {})}
        states, V, P, cost, stats, active = prob.solve(self.solver, options)
        t = np.arange(n + 1) * dt
        limits = {**lim, **self.margins}
        return OCPResult(t=t, voltage=V, state=states, pose=P, duration_s=n * dt,
                         cost=cost * scale, stats={**stats, "energy_J": cost * scale},
                         limits=limits, active=active,
                         scenario=_scenario(plant, self.start, t, P, lim["v_max_V"]),
                         plant=plant, name="P2P-ENERGY")

    def time_estimate(self):
        """The motors' bang-coast-bang time for the straight line's joint displacements
        at the current and speed limits (no link inertia): where the bracket starts."""
        from .. import kinematics as kin

        mot, N, lim = self.plant.params.motor, self.plant.gear_ratio, self.limits
        th = kin.inverse_kinematics(np.array([self.start, self.goal]), self.plant.params,
                                    self.mode)
        d = N * np.abs(np.angle(np.exp(1j * (th[1] - th[0]))))
        a = mot.Kt * lim["i_max_A"] / mot.J
        w_v = (lim["v_max_V"] - mot.Ra * lim["i_max_A"]) / mot.Kb
        w = min(lim["omega_max_rad_s"], w_v if w_v > 0 else lim["v_max_V"] / mot.Kb)
        t = np.where(d < w**2 / a, 2 * np.sqrt(d / a), d / w + w / a)
        return float(max(t.max(), 1e-3))


#: the copper loss of a nonlinear plant: RK4 substeps per substep of its step
LOSS_REFINEMENT = 4


def energy_step(plant, dt_s) -> ca.Function:
    """``copper_loss(x, u) -> E_J``: the integral of Ra ``|i|``^2 over one interval of
    ``dt_s`` from the state ``x`` with the input ``u`` (V, tau_L) held, J.

    Exact for a linear plant (the decoupled motors: Van Loan's matrix exponential of the
    ZOH, a quadratic form in (x, u)); for a nonlinear one, an RK4 of the plant's own model
    with :data:`LOSS_REFINEMENT` times the step's substeps (the step's 0.5 ms does not
    resolve the 0.25 ms electrical transients: on a 14 mm move of the multibody plant in
    0.15 s, its copper loss came out 5 % above a CVODES playback; four times finer, 5e-5
    from it).  The samples alone
    would not do: the electrical and mechanical time constants (0.25 ms, 1.5 ms) are
    shorter than most intervals, and the current's transients between samples carry most
    of the loss.
    """
    ix = plant.state_index("i1")
    Ra = plant.params.motor.Ra
    x, u = ca.SX.sym("x", plant.nx), ca.SX.sym("u", plant.nu)
    try:
        plant.zoh(dt_s)
        linear = True
    except ValueError:
        linear = False
    if linear:
        A = np.asarray(ca.Function("a", [x, u], [ca.jacobian(plant.rhs(x, u), x)])(0, 0))
        B = np.asarray(ca.Function("b", [x, u], [ca.jacobian(plant.rhs(x, u), u)])(0, 0))
        nz = plant.nx + plant.nu
        F = np.zeros((nz, nz))
        F[:plant.nx, :plant.nx], F[:plant.nx, plant.nx:] = A, B
        Q = np.zeros((nz, nz))
        Q[ix:ix + 3, ix:ix + 3] = Ra * np.eye(3)
        # W(h) = int_0^h e^(F' s) Q e^(F s) ds by Van Loan over a short h (its exponential
        # grows like e^(|F| h): over a whole interval, 1e20 for 10 ms), then doubled:
        # W(2h) = W(h) + e^(F' h) W(h) e^(F h)
        k = max(0, int(np.ceil(np.log2(max(np.abs(F).sum(axis=1).max() * dt_s, 1e-300)))) + 1)
        h = dt_s / 2**k
        E = scipy.linalg.expm(np.block([[-F.T, Q], [np.zeros((nz, nz)), F]]) * h)
        Phi, W = E[nz:, nz:], E[nz:, nz:].T @ E[:nz, nz:]
        for _ in range(k):
            W, Phi = W + Phi.T @ W @ Phi, Phi @ Phi
        z = ca.vertcat(x, u)
        return ca.Function("copper_loss", [x, u], [z.T @ ca.DM(0.5 * (W + W.T)) @ z],
                           ["x", "u"], ["E_J"])
    xm, um = ca.MX.sym("x", plant.nx), ca.MX.sym("u", plant.nu)
    F = ca.integrator("copper_loss_rk4", "rk",
                      {"x": x, "u": u, "ode": plant.rhs(x, u),
                       "quad": Ra * ca.sumsqr(x[ix:ix + 3])},
                      0.0, dt_s, {"number_of_finite_elements":
                                  LOSS_REFINEMENT * plant.default_substeps(dt_s),
                                  "simplify": True})
    return ca.Function("copper_loss", [xm, um], [F(x0=xm, u=um)["qf"]], ["x", "u"], ["E_J"])


def _scenario(plant, start, t, poses, v_max):
    """The playback scenario: the optimal poses as the reference (the decoupled plant's
    forward kinematics starts from it), the limit as the amplifier's saturation."""
    from ..scenarios import Scenario
    from ..trajectories import SampledTrajectory

    sc = Scenario(dt_s=float(t[1]), duration_s=float(t[-1]),
                  trajectory=SampledTrajectory(tuple(t), tuple(map(tuple, poses))),
                  initial_pose=tuple(float(v) for v in start), plant=plant.name,
                  gear_ratio=plant.gear_ratio, key="point_to_point",
                  title="point-to-point motion")
    return sc.replace(**{"control.v_max_V": float(v_max)})


#: the most steps the bracket of the minimum time grows or shrinks by
_MAX_HALVINGS = 12


def _minimum_time(move, first_s, rtol):
    """Bisection on the duration: (the result at the shortest feasible duration, lo, hi,
    the log of the trials)."""
    log = []

    def trial(T, poses):
        start = time.perf_counter()
        try:
            r = move.solve(T, poses)
        except OCPSolveError as exc:
            log.append({"duration_s": T, "feasible": False, "status": exc.status,
                        "iterations": exc.stats.get("iterations"),
                        "wall_s": time.perf_counter() - start})
            return None
        log.append({"duration_s": T, "feasible": True, "status": r.stats["status"],
                    "iterations": r.stats["iterations"],
                    "wall_s": time.perf_counter() - start})
        return r

    T = first_s
    best = trial(T, None)
    lo = hi = None
    if best is None:
        for j in range(_MAX_HALVINGS):
            # the estimate is usually close below the minimum: a first small step
            lo, T = T, (1.25 if j == 0 else 2.0) * T
            best = trial(T, None)
            if best is not None:
                hi = T
                break
        else:
            raise OCPInfeasibleError(f"point_to_point: no feasible duration up to {T:.4g} s "
                                     f"(the solver's statuses: "
                                     f"{sorted({e['status'] for e in log})})", "infeasible",
                                     {"trials": log})
    else:
        hi = T
        for j in range(_MAX_HALVINGS):
            T = hi / (1.25 if j == 0 else 2.0)
            r = trial(T, best.pose)
            if r is None:
                lo = T
                break
            hi, best = T, r
        else:
            raise OCPSolveError(f"point_to_point: still feasible at {hi:.4g} s after "
                                f"{_MAX_HALVINGS} halvings", "no bracket", {"trials": log})
    while hi - lo > rtol * hi:
        T = 0.5 * (lo + hi)
        r = trial(T, best.pose)
        if r is None:
            lo = T
        else:
            hi, best = T, r
    return best, lo, hi, log


def point_to_point(start, goal, duration_s=None, objective="energy", singularity_margin=None,
                   limits=None, *, plant=None, params=None, intervals=DEFAULT_INTERVALS,
                   solver="ipopt", rtol=TIME_RTOL) -> OCPResult:
    """Plan the rest-to-rest motion between two poses of least energy or least time.

    From ``start`` to ``goal``, at rest at both (zero motor speeds and currents), within
    the limits (``|V|``, ``|i|``, ``|omega_m|``), the singularity margins and the workspace at every
    sample, on the plant's own exact step (see the module
    ``rrr_analysis.optimal.point_to_point`` for the objectives and the minimum-time
    search).

    Parameters
    ----------
    start, goal : array_like
        Poses (x [m], y [m], phi [rad]), shape (3,), reachable in the plant's working
        mode and outside the margins.
    duration_s : float, optional
        ``'energy'``: the duration of the move [s] (default None: ``DEFAULT_DURATION_FACTOR``
        = 2 times the minimum time, found first to 1 %).  ``'time'``: where the search
        starts [s] (default None: the motors' bang-coast-bang estimate).
    objective : {"energy", "time"}, optional
        The copper loss, the integral of Ra i^2 over the move [J] (default), or the
        duration [s].
    singularity_margin : float or dict, optional
        The margin on both normalized determinants [-], or ``{'delta_I': ...,
        'delta_II': ...}`` (``|det B_n|`` >= delta_I, ``|det A_n|`` >= delta_II; a key left out,
        or None, takes the default ``DEFAULT_SINGULARITY_MARGIN`` = 0.05).
    limits : dict, optional
        Any of ``v_max_V`` [V], ``i_max_A`` [A], ``omega_max_rad_s`` [rad/s] (default
        None: 24 V and the motor's; see :func:`~rrr_analysis.optimal.resolve_limits`).
    plant : Plant, optional
        Any plant (default None: the decoupled plant of ``params``).
    params : RobotParams, optional
        The robot of the default plant (default None: the paper's).
    intervals : int, optional
        Intervals of the transcription (default 100, >= 2); the sample time is
        ``duration / intervals``.
    solver : {"ipopt", "fatrop"}, optional
        The NLP solver (default ``'ipopt'``).
    rtol : float, optional
        Relative tolerance of the minimum time [-] (default ``TIME_RTOL`` = 1e-3).

    Returns
    -------
    OCPResult
        Named ``'P2P-ENERGY'`` or ``'P2P-TIME'``; ``cost``: the energy [J] or the
        duration [s]; ``stats``: the solver's statistics
        of the final solve, ``energy_J``, ``objective`` and, where a minimum time was
        searched, ``minimum_duration_s``, ``bracket_s`` (lo, hi), ``trials`` (every
        solve: duration, feasible, status, iterations, wall time) and ``wall_s`` of the
        whole search; ``limits``: the limits and the margins; ``active``: which were at
        their bound.

    Raises
    ------
    ConfigError
        An unreachable start or goal, one inside a margin, start and goal on opposite
        sides of a singularity, a straight line between them that leaves the workspace,
        an unknown objective, a duration that is not positive,
        a bad margin, limit or number of intervals (the message names the input).
    OCPInfeasibleError
        When the duration is too short for the limits.
    OCPSolveError
        When the solver fails otherwise.

    Notes
    -----
    The first solve starts from the straight line between the poses (a quintic in time)
    and the plant's inverse dynamics along it; the minimum-time search and the solve at
    the default duration start from the last feasible motion instead.  A move whose
    straight line leaves the workspace, or touches its edge, is refused (a ConfigError
    naming the chain and the pose), since the inverse dynamics are undefined there.
    While the guess is inside the workspace the objective carries
    ``rrr_analysis.optimal.constraints.workspace_guard``, so that no iterate leaves it.

    Examples
    --------
    The demonstration pair in 0.2 s on 20 intervals (the default 100 take a few seconds):
    the straight line crosses a type II singularity, the optimal motion goes around it,
    touching the margin.

    >>> from rrr_analysis.optimal import DEMO_GOAL, DEMO_START, point_to_point
    >>> res = point_to_point(DEMO_START, DEMO_GOAL, duration_s=0.2, intervals=20)
    >>> res.name, res.stats["status"], len(res.t)
    ('P2P-ENERGY', 'Solve_Succeeded', 21)
    >>> round(res.cost * 1e3, 4)  # copper loss [mJ]
    0.4016
    >>> res.active["delta_II"] > 0  # some samples at the type II margin
    True

    ``objective='time'`` bisects on the duration, about ten such solves on the default
    100 intervals: half a minute, too slow to run here (``+SKIP``; it finds about 15.2 ms):

    >>> fastest = point_to_point(DEMO_START, DEMO_GOAL, objective="time")  # doctest: +SKIP
    >>> fastest.stats["bracket_s"]  # (infeasible, feasible) durations [s]  # doctest: +SKIP
    """
    from ..dynamics import make_plant
    from ..params import RobotParams

    if objective not in OBJECTIVES:
        raise ConfigError(f"objective = {objective!r}: choose from {', '.join(OBJECTIVES)}")
    if duration_s is not None and (
            isinstance(duration_s, bool)
            or not isinstance(duration_s, (int, float, np.integer, np.floating))
            or not np.isfinite(duration_s) or not duration_s > 0):
        raise ConfigError(f"duration_s = {duration_s!r}: must be a positive number (s)")
    if isinstance(intervals, bool) or not isinstance(intervals, (int, np.integer)) \
            or intervals < 2:
        raise ConfigError(f"intervals = {intervals!r}: must be a whole number >= 2")
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 0 < rtol < 1:
        raise ConfigError(f"rtol = {rtol!r}: must be a number in (0, 1)")
    start, goal = _pose("start", start), _pose("goal", goal)
    if np.array_equal(start, goal):
        raise ConfigError(f"start = goal = {start.tolist()}: there is nothing to move")
    margins = _margins(singularity_margin)
    if plant is None:
        plant = make_plant("decoupled", params if params is not None else RobotParams.paper())
    from ..scenarios import Scenario

    lim = resolve_limits(limits, plant.params.motor, Scenario().control.v_max_V)
    move = _Move(plant, start, goal, margins, lim, int(intervals), solver)
    if objective == "energy" and duration_s is not None:
        res = move.solve(float(duration_s))
        res.stats["objective"] = "energy"
        return res
    t0 = time.perf_counter()
    first = float(duration_s) if objective == "time" and duration_s is not None \
        else move.time_estimate()
    if objective == "energy":  # a default duration needs no more than a rough minimum
        rtol = max(rtol, DEFAULT_DURATION_RTOL)
    best, lo, hi, log = _minimum_time(move, first, rtol)
    search = {"minimum_duration_s": hi, "bracket_s": (lo, hi), "rtol": rtol, "trials": log}
    if objective == "time":
        best.cost, best.name = hi, "P2P-TIME"
        best.stats.update(search, objective="time", wall_s=time.perf_counter() - t0,
                          final_wall_s=best.stats["wall_s"])
        return best
    res = move.solve(DEFAULT_DURATION_FACTOR * hi, best.pose)
    res.stats.update(search, objective="energy", wall_s=time.perf_counter() - t0,
                     final_wall_s=res.stats["wall_s"])
    return res
