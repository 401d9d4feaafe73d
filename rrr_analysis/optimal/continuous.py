"""Free-final-time optimal control: the transcription of time-optimal and point-to-point
problems on the toolkit's plants.

The horizon is ``n`` intervals of one length ``dt = T / n``, ``T`` a decision variable, with
the inputs held over each interval, so that a solution plays back through
:func:`rrr_analysis.simulate` at ``dt_s = T / n``.  The simulator's own discrete step
takes ``dt`` as a number, so the transcription builds its own, with ``dt`` symbolic:

- ``method='shooting'`` (default): multiple shooting on the step the simulator takes, in
  SX.  For the decoupled plant (linear) the exact zero-order hold, ``expm`` of the
  augmented motor matrix by scaling and squaring with a Taylor polynomial of degree
  :data:`TAYLOR_ORDER` (relative error below 1e-15 once the scaled matrix is under 1/2 in
  norm); the three motors are identical, so one 4 x 4 exponential per interval serves
  all three.  For the multibody plant, classical RK4 with ``substeps`` substeps per
  interval, the formula of the simulator's RK4 (played back with the same ``substeps``).
  The played-back run then agrees with the prediction to rounding (about 1e-12 m).
- ``method='collocation'``: Radau IIA collocation of ``degree`` (default 3: order 5,
  L-stable, for the electrical mode La / Ra = 0.25 ms, much faster than any interval) on the
  continuous right-hand side ``plant.rhs``.  The solution is that of the ODE, not of the
  simulator's step: it plays back to the collocation's accuracy (measured in the tests).

``drive='voltage'`` (default) has the voltages as inputs and the full plant with its
electrics; ``drive='current'`` drops the electrics (ideal current amplifiers: the currents
are the inputs, La = 0 and no voltage limit), the torque-limited problem of path
parametrization (TOPP) methods, ``|N Kt i|`` <= N Kt i_max at each joint.

Variables and constraints are declared in the order fatrop's structure detection reads:
node k's states (x, the duration T[, the path progress s]) as one variable, interval k's
controls (u[, the collocation states][, the progress increment w]) as one, then node
k + 1's; each interval's gap-closing constraint ``z_{k+1} = F(z_k, c_k)`` (with
``T_{k+1} = T_k``, ``s_{k+1} = s_k + w_k``) first, then the constraints of the node it
leaves, and the last node's at the end (no more equality constraints there than it has
states: a goal replaces the path's end).  fatrop then takes the problems, at
``fatrop.tol`` 1e-6 (it stops short of 1e-8); measured on the decoupled circle, it solves
100 intervals (22 iterations, 1.0 s, as fast as IPOPT) but not 200 (status 1 after 42
iterations with shooting, 921 with collocation), where IPOPT is the solver.

Solving: the decoupled plant's NLP is expanded into scalar expressions.  The multibody
plant's is not (expanded with its second derivatives it does not fit in memory at 200
intervals).  With shooting each interval calls one SX Function, differentiated on CasADi's
virtual machine.  With collocation every collocation point calls the plant's right-hand
side compiled with its Jacobian and the Hessian of ``lam . xdot``
(:meth:`~rrr_analysis.dynamics.MultibodyPlant.collocation_rhs`), and every node the
measurement compiled likewise: the NLP's derivatives are compiled code joined by CasADi's
sparse products.  Measured (a two-core machine): the multibody circle with electrics,
collocation on 200 intervals, 7.1-8.2 s from the on-disk cache (52 iterations, 0.424 s per
revolution), against 26 s to 75 s on the virtual machine; the first time in a cache,
compiling the right-hand side's library takes about 3.4 s more (one library for every
motor, per geometry, masses, gear ratio, gravity and working mode; built with -O0: at -O1
gcc's register allocation on the 50,000-operation Hessian takes 33-44 s, for a circle of
6.0-7.7 s).  On 50 intervals
(8.8 ms, 35 times La / Ra) IPOPT does not converge (on the virtual machine "infeasible"
after 512 iterations; compiled, the rounding differs: 2000 iterations without an end).
The torque-limited half circle on 60 intervals: 0.9 s (13 s on the virtual machine).
IPOPT's L-BFGS Hessian (``options={"ipopt.hessian_approximation": "limited-memory"}``)
takes that one 2.6 s, and on the circle with electrics (on the virtual machine) it ended
in a false "infeasible" on 50 intervals and did not finish within 15 minutes on 200: the
exact Hessian stays the default.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from ..dynamics import RK4_SUBSTEP_S, DecoupledPlant
from ..errors import ConfigError
from .ocp import OCPSolveError, ShootingProblem, tie_pose_to_joints

__all__ = ["FreeTimeProblem", "METHODS", "DRIVES", "TAYLOR_ORDER", "expm_sx"]

#: the transcriptions of :class:`FreeTimeProblem`
METHODS = ("shooting", "collocation")
#: the inputs of :class:`FreeTimeProblem`: voltages (with the electrics) or currents
DRIVES = ("voltage", "current")
#: degree of the Taylor polynomial of :func:`expm_sx` (error (1/2)^13 / 13! < 2e-14)
TAYLOR_ORDER = 12


def expm_sx(M, squarings, order=TAYLOR_ORDER):
    """exp(M) of a symbolic square matrix by scaling and squaring: a Taylor polynomial of
    ``order`` (Horner's scheme) at M / 2^squarings, squared ``squarings`` times.  Accurate
    to rounding while the norm of M / 2^squarings stays under 1/2."""
    n = M.shape[0]
    eye = ca.DM.eye(n)
    A = M / 2.0**squarings
    E = eye
    for k in range(order, 0, -1):
        E = eye + (A @ E) / k
    for _ in range(squarings):
        E = E @ E
    return E


def _call(f, *args):
    """``f(*args)``, with an MX Function's body in place rather than called: the NLP's
    derivatives then have no wrappers to go through (an SX Function is called)."""
    if not (f.is_a("MXFunction") and any(isinstance(a, ca.MX) for a in args)):
        return f.call(list(args))
    return f.call([ca.MX(a) for a in args], True, False)


def _check_int(name, value, low):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ConfigError(f"{name} = {value!r}: expected a whole number >= {low}")
    return int(value)


@functools.lru_cache(maxsize=8)
def _motor_matrices(plant, drive):
    """(A, B) of one motor of the decoupled plant (3 x 3, 3 x 1 with the electrics;
    2 x 2, 2 x 1 without: the current is the input)."""
    m = plant.params.motor
    if drive == "voltage":
        A = np.array([[0.0, 1.0, 0.0], [0.0, -m.b / m.J, m.Kt / m.J],
                      [0.0, -m.Kb / m.La, -m.Ra / m.La]])
        return A, np.array([[0.0], [0.0], [1.0 / m.La]])
    return np.array([[0.0, 1.0], [0.0, -m.b / m.J]]), np.array([[0.0], [m.Kt / m.J]])


class FreeTimeProblem:
    """Free-final-time transcription: time-optimal and point-to-point problems of your own.

    ``n`` equal intervals of ``dt = T / n`` on ``plant``, the duration ``T`` a decision
    variable, from ``x0`` (to ``goal``, if given), within ``limits``, no load torques; the
    inputs are held over each interval, so a solution plays back through
    :func:`rrr_analysis.simulate` at ``dt_s = T / n``.  The constructor adds the dynamics,
    the ends, the limits and (with ``path``) the path; add the objective (e.g.
    ``prob.opti.minimize(prob.T)``) and any constraint of your own, then :meth:`solve`.
    :func:`~rrr_analysis.optimal.time_optimal` is built on it.

    Parameters
    ----------
    plant : Plant
        The plant (:func:`rrr_analysis.make_plant`): the decoupled plant (exact ZOH of the
        paper's eqs. (5)-(6) with a symbolic ``dt``) or the multibody plant (RK4).
    n : int
        Intervals (>= 1).
    x0 : array_like
        The start state, shape (nx,) (of the drive's model: the plant's state, nx = 9,
        with ``'voltage'``; its first six entries, without the currents, with
        ``'current'``), in the plant's units [rad, rad/s, A on the decoupled plant].
    limits : dict
        From :func:`~rrr_analysis.optimal.resolve_limits` (``v_max_V`` [V], ``i_max_A``
        [A], ``omega_max_rad_s`` [rad/s]).
    goal : array_like, optional
        The end state, shape (nx,), in the units of ``x0`` [rad, rad/s, A]; None
        (default) leaves the end to the caller's constraints.
    free_start : sequence of int, optional
        State indices left free at the start (their ``x0`` value is the solver's start),
        e.g. a moving start's currents.  Default ``()``.
    free_goal : sequence of int, optional
        State indices left free at the end.  Default ``()``.
    method : {"shooting", "collocation"}, optional
        Multiple shooting on the simulator's step (default) or Radau IIA collocation on
        the continuous right-hand side.
    drive : {"voltage", "current"}, optional
        Voltages as inputs with the electrics (default), or ideal current amplifiers (the
        currents are the inputs, no voltage limit).
    substeps : int, optional
        RK4 substeps per interval (multibody shooting); default None: enough for
        substeps of at most ``rrr_analysis.dynamics.RK4_SUBSTEP_S`` at
        ``duration_guess_s``.
    degree : int, optional
        Radau collocation degree (default 3: order 5).
    duration_guess_s : float, optional
        The start of the duration [s], and the scaling of the squarings and substeps
        (default 1.0).  A solution over 4 times longer is refused by :meth:`solve` on the
        decoupled plant (the exponential's accuracy): give a guess of the right order.
    path : casadi.Function, optional
        ``path(s) -> pose`` on s in [0, 1] (poses x [m], y [m], phi [rad]): adds a
        path-progress state ``S`` (1, n + 1) from 0 to 1, non-decreasing
        (``S_{k+1} = S_k + W_k``, ``W_k >= 0``), with the pose at every node on the path
        (the multibody plant's pose state; the decoupled plant's joint angles the path
        pose's inverse kinematics in the working mode).  Default None.
    pose : bool, optional
        For the decoupled plant: pose variables tied to the joint angles by the inverse
        kinematics (started at ``pose0``; default True); False leaves the pose out (joint
        space).  The multibody plant's pose is its state.
    pose0 : array_like, optional
        The pose of ``x0`` (x [m], y [m], phi [rad]), shape (3,): the start of the
        decoupled plant's pose variables, required there with ``pose=True`` and no
        ``path``.  Default None.

    Attributes
    ----------
    opti : casadi.Opti
        The problem: add the objective and constraints to it.
    X : casadi.MX
        The states at the nodes, shape (nx, n + 1).
    U : casadi.MX
        The inputs over the intervals, shape (3, n): voltages [V] or currents [A].
    T : casadi.MX
        The duration [s] (the first node's copy; all are equal).
    dt : casadi.MX
        The interval ``T / n`` [s].
    measurement : casadi.MX
        Motor angles [rad], speeds [rad/s] and currents [A], shape (9, n + 1) (with
        ``'current'``, the current of the interval a node starts, the last interval's at
        the end).
    pose : casadi.MX or casadi.DM
        Platform poses (x [m], y [m], phi [rad]), shape (3, n + 1) (zeros with
        ``pose=False``).
    S, W : casadi.MX or None
        The path progress (1, n + 1) and its increments (1, n), with a ``path``.

    Raises
    ------
    ConfigError
        For an unknown ``method`` or ``drive``, ``n``, ``degree`` or ``substeps`` not a
        whole number >= 1, a non-positive ``duration_guess_s``, an ``x0`` or ``goal`` of
        the wrong size, or no ``pose0`` where the pose variables need it.

    Examples
    --------
    The fastest rest-to-rest turn of motor 1 by 1 rad (the others held), in joint space on
    the decoupled plant, 20 intervals:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> from rrr_analysis.optimal import FreeTimeProblem, resolve_limits
    >>> plant = rrr.make_plant("decoupled")
    >>> limits = resolve_limits(None, plant.params.motor, 24.0)
    >>> x0 = plant.rest_state((0.5, 0.35, 0.0))
    >>> goal = x0.copy()
    >>> goal[0] += 1.0  # theta_m1 [rad]
    >>> prob = FreeTimeProblem(plant, 20, x0, limits, goal=goal, pose=False,
    ...                        duration_guess_s=0.02)
    >>> prob.opti.minimize(prob.T)
    >>> X, U, P, T, cost, stats, active = prob.solve()
    >>> round(T * 1e3, 2), stats["status"]  # ms
    (16.84, 'Solve_Succeeded')
    >>> round(float(prob.value(prob.dt)) * 1e3, 3)  # ms per interval
    0.842
    >>> active["i_max_A"] > 0  # the current limit sets the time
    True
    """

    #: what :meth:`ShootingProblem.solve`, which this class solves through, reads: the
    #: exact Hessian, and no rows for fatrop's ``equality`` option (its detection finds them)
    gauss_newton = False
    _equality = None

    def __init__(self, plant, n, x0, limits, *, goal=None, free_start=(), free_goal=(),
                 method="shooting", drive="voltage", substeps=None, degree=3,
                 duration_guess_s=1.0, path=None, pose=True, pose0=None):
        if method not in METHODS:
            raise ConfigError(f"method = {method!r}: choose from {', '.join(METHODS)}")
        if drive not in DRIVES:
            raise ConfigError(f"drive = {drive!r}: choose from {', '.join(DRIVES)}")
        n = _check_int("n_intervals", n, 1)
        degree = _check_int("degree", degree, 1)
        if not (isinstance(duration_guess_s, (int, float)) and duration_guess_s > 0):
            raise ConfigError(f"duration_guess_s = {duration_guess_s!r}: must be positive")
        self.plant, self.n, self.limits = plant, n, limits
        self.method, self.drive, self.degree = method, drive, degree
        self.linear = isinstance(plant, DecoupledPlant)
        nx = 9 if drive == "voltage" else 6
        self.nx, self.nu = nx, 3
        x0 = np.asarray(x0, dtype=float).ravel()
        if x0.shape != (nx,) or not np.all(np.isfinite(x0)):
            raise ConfigError(f"x0: expected {nx} finite numbers, got {x0.shape}")
        h_guess = duration_guess_s / n
        if substeps is None:
            substeps = max(1, int(np.ceil(h_guess / RK4_SUBSTEP_S - 1e-9)))
        self.substeps = _check_int("substeps", substeps, 1)
        if self.linear:  # squarings for a scaled norm under 1/2 up to 4 times the guess
            A, B = _motor_matrices(plant, drive)
            self._norm = np.linalg.norm(np.block([[A, B], [np.zeros((1, A.shape[1] + 1))]]),
                                        1)
            self.squarings = max(0, int(np.ceil(np.log2(max(4 * self._norm * h_guess / 0.5,
                                                                1.0)))))
        self.path = path
        # the decoupled plant's NLP expands into scalar expressions; the multibody plant's
        # would not fit (hundreds of right-hand sides, their second derivatives): its
        # intervals call one SX Function, differentiated once
        self.expand = self.linear
        self.stage = self._stage_function()
        self.meas_f = self._measure_function()

        opti = self.opti = ca.Opti()
        free_start, free_goal = set(free_start), set(free_goal)
        if goal is not None:
            goal = np.asarray(goal, dtype=float).ravel()
            if goal.shape != (nx,) or not np.all(np.isfinite(goal)):
                raise ConfigError(f"goal: expected {nx} finite numbers, got {goal.shape}")
        if not plant.measures_pose and pose and path is None and pose0 is None:
            raise ConfigError("pose0: the decoupled plant's pose variables need a start "
                              "(the pose of x0)")
        v, i, w = limits["v_max_V"], limits["i_max_A"], limits["omega_max_rad_s"]
        ik = None
        if path is not None and not plant.measures_pose:
            from .. import kinematics as kin

            ik = kin.model(plant.params).ik
        xs, us, Ts, Ss, Ws, Zs, meas, poses = [], [], [], [], [], [], [], []
        ns = nx + 1 + (path is not None)  # a node's states: x, T[, S]
        nc = 3 + (nx * degree if method == "collocation" else 0) + (path is not None)
        nodes, intervals = [], []

        def node():
            z = opti.variable(ns)
            nodes.append(z)
            return z[:nx], z[nx], (z[nx + 1] if path is not None else None)

        def constrain_node(k, x_k, T_k, S_k, u_k):
            """Node k's constraints (with interval k's inputs, k < n): the ends, the path,
            the limits."""
            xs.append(x_k)
            Ts.append(T_k)
            if k == 0:
                fixed = [j for j in range(nx) if j not in free_start]
                opti.subject_to(x_k[fixed] == ca.DM(x0[fixed]))
                opti.subject_to(T_k >= 0)
                if S_k is not None:
                    opti.subject_to(S_k == 0)
            if k == n and goal is not None:
                fixed = [j for j in range(nx) if j not in free_goal]
                opti.subject_to(x_k[fixed] == ca.DM(goal[fixed]))
            if S_k is not None:
                Ss.append(S_k)
                p_k = path(S_k)
                poses.append(p_k)
                if k == n and goal is not None and not free_goal & {0, 1, 2}:
                    pass  # the goal's pose or angles are the path's end already (and
                    # fatrop counts the equality constraints of a stage)
                elif plant.measures_pose:
                    opti.subject_to(x_k[0:3] == p_k)
                else:  # the joint angles of the path's pose in the working mode
                    d = x_k[0:3] / plant.gear_ratio - ik(pose=p_k, mode=ca.DM(
                        plant.settings["mode"]))["theta"]
                    opti.subject_to(ca.atan2(ca.sin(d), ca.cos(d)) == 0)
                if k == n:
                    opti.subject_to(S_k == 1)
            # the current of the interval the node starts (with drive='current'; the last
            # node's is not a variable of its stage: zero, and unconstrained)
            m_k = self.meas_f(x_k, u_k if u_k is not None else ca.DM.zeros(3))
            meas.append(m_k if u_k is not None or drive == "voltage"
                        else ca.vertcat(m_k[0:6], us[-1]))
            if drive == "voltage":
                if u_k is not None:
                    opti.subject_to(opti.bounded(-v, u_k, v))
                opti.subject_to(opti.bounded(-i, m_k[6:9], i))
            elif u_k is not None:
                opti.subject_to(opti.bounded(-i, u_k, i))
            opti.subject_to(opti.bounded(-w, m_k[3:6], w))

        # fatrop reads the stages from the order: each interval's gap-closing constraint
        # first, then the constraints of the node it leaves, the last node's at the end
        x_k, T_k, S_k = node()
        for k in range(n):
            c = opti.variable(nc)  # the interval's controls: u[, Z][, W]
            intervals.append(c)
            u_k = c[:3]
            Z = ca.reshape(c[3:3 + nx * degree], nx, degree) if method == "collocation" \
                else None
            W_k = c[nc - 1] if S_k is not None else None
            dt = T_k / n
            if method == "shooting":
                x_end = self.stage(x_k, u_k, dt)
            else:
                defect, x_end = _call(self.stage, x_k, Z, u_k, dt)
                Zs.append(Z)
            z_next = ca.vertcat(x_end, T_k, *([S_k + W_k] if S_k is not None else []))
            x_n, T_n, S_n = node()
            opti.subject_to(nodes[-1] == z_next)  # the gap: one constraint per interval
            if method == "collocation":
                opti.subject_to(defect == 0)
            if W_k is not None:
                Ws.append(W_k)
                opti.subject_to(W_k >= 0)
            constrain_node(k, x_k, T_k, S_k, u_k)
            us.append(u_k)
            x_k, T_k, S_k = x_n, T_n, S_n
        constrain_node(n, x_k, T_k, S_k, None)
        self._nodes, self._intervals, self._Z = nodes, intervals, Zs
        self.X, self.U = ca.horzcat(*xs), ca.horzcat(*us)
        self.T = Ts[0]
        self.dt = self.T / n
        self.S = ca.horzcat(*Ss) if Ss else None
        self.W = ca.horzcat(*Ws) if Ws else None
        self.measurement = ca.horzcat(*meas)
        omega = self.measurement[3:6, :]
        if drive == "voltage":
            self._bounds = {"v_max_V": (self.U, v), "i_max_A": (self.measurement[6:9, :], i),
                            "omega_max_rad_s": (omega, w)}
        else:
            self._bounds = {"i_max_A": (self.U, i), "omega_max_rad_s": (omega, w)}
        self.initial_guess(np.tile(x0, (n + 1, 1)), np.zeros((n, 3)), duration_guess_s)

        if plant.measures_pose:
            self.pose = self.X[0:3, :]
        elif path is not None:
            self.pose = ca.horzcat(*poses)
        elif not pose:
            self.pose = ca.DM.zeros(3, n + 1)
        else:  # the pose is not a state: variables whose IK gives the joint angles
            self.pose = opti.variable(3, n + 1)
            tie_pose_to_joints(opti, plant, self.pose, self.X[0:3, :])
            opti.set_initial(self.pose, np.tile(np.asarray(pose0, float)[:, None], n + 1))

    # -- the model ---------------------------------------------------------------------

    def _rhs(self):
        """The continuous right-hand side ``f(x, u)`` of the drive's model: SX, or MX on
        the multibody plant's compiled right-hand side (compiled derivatives too) for
        collocation."""
        compiled = self.method == "collocation" and not self.linear
        sym = ca.MX if compiled else ca.SX
        x, u = sym.sym("x", self.nx), sym.sym("u", 3)
        if compiled:
            def rhs(x, v):
                return _call(self.plant.collocation_rhs(), x, v)[0]
        else:
            def rhs(x, v):
                return self.plant.rhs(x, ca.vertcat(v, ca.DM.zeros(3)))
        if self.drive == "voltage":
            xdot = rhs(x, u)
        else:  # the currents are inputs: the state's first six rates
            xdot = rhs(ca.vertcat(x, u), ca.DM.zeros(3))[0:6]
        return ca.Function("free_time_rhs", [x, u], [xdot], ["x", "u"], ["xdot"])

    def _stage_function(self):
        """One interval: ``step(x, u, dt) -> x_next`` (shooting) or ``(x, Z, u, dt) ->
        (defects, x_end)`` (collocation), an SX Function."""
        nx = self.nx
        x, u, dt = ca.SX.sym("x", nx), ca.SX.sym("u", 3), ca.SX.sym("dt")
        if self.method == "shooting" and self.linear:
            A, B = _motor_matrices(self.plant, self.drive)
            m = A.shape[0]
            aug = ca.SX.zeros(m + 1, m + 1)
            aug[:m, :m], aug[:m, m] = ca.DM(A) * dt, ca.DM(B) * dt
            E = expm_sx(aug, self.squarings)
            Ad, Bd = E[:m, :m], E[:m, m]
            # the state is (angles, speeds[, currents]) by kind: motor j at j, j + 3, ...
            rows = [[j + 3 * r for r in range(m)] for j in range(3)]
            nxt = ca.SX.zeros(nx)
            for j in range(3):
                nxt[rows[j]] = Ad @ x[rows[j]] + Bd * u[j]
            return ca.Function("free_time_zoh", [x, u, dt], [nxt], ["x", "u", "dt"],
                               ["x_next"])
        f = self._rhs()
        if self.method == "shooting":
            h = dt / self.substeps
            xk = x
            for _ in range(self.substeps):  # classical RK4, as the simulator's
                k1 = f(xk, u)
                k2 = f(xk + h / 2 * k1, u)
                k3 = f(xk + h / 2 * k2, u)
                k4 = f(xk + h * k3, u)
                xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            return ca.Function("free_time_rk4", [x, u, dt], [xk], ["x", "u", "dt"],
                               ["x_next"])
        d = self.degree
        tau = np.append(0.0, ca.collocation_points(d, "radau"))
        C = np.zeros((d + 1, d + 1))  # C[r, j]: derivative of basis r at point j
        for r in range(d + 1):
            others = [tau[q] for q in range(d + 1) if q != r]
            poly = np.poly1d(others, r=True) / np.prod([tau[r] - q for q in others])
            C[r] = np.polyder(poly)(tau)
        if not self.linear:  # on the compiled right-hand side
            x, u, dt = ca.MX.sym("x", nx), ca.MX.sym("u", 3), ca.MX.sym("dt")
        Z = type(x).sym("Z", nx, d)
        pts = ca.horzcat(x, Z)
        defects = [pts @ ca.DM(C[:, j]) - dt * _call(f, Z[:, j - 1], u)[0] for j in range(1, d + 1)]
        return ca.Function("free_time_radau", [x, Z, u, dt],
                           [ca.vertcat(*defects), Z[:, d - 1]],
                           ["x", "Z", "u", "dt"], ["defect", "x_end"])

    def _measure_function(self):
        """``measure(x, u) -> (theta_m, omega_m, i)`` (9), SX; the multibody plant's
        compiled with its first and second derivatives."""
        x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", 3)
        if self.linear:
            m = x if self.drive == "voltage" else ca.vertcat(x, u)
        else:
            full = x if self.drive == "voltage" else ca.vertcat(x, u)
            y = self.plant.output(full, ca.DM.zeros(6))
            m = y[3:12]
        f = ca.Function("free_time_measure", [x, u], [m], ["x", "u"], ["measurement"])
        if self.linear:
            return f
        from .._compile import compiled

        adj = f.reverse(1)
        return compiled(f, f.jacobian(), adj, adj.jacobian())

    # -- solving -----------------------------------------------------------------------

    def initial_guess(self, states, inputs, duration_s, progress=None, poses=None):
        """Start the solver from a trajectory (the initial guess of the variables).

        Collocation points start on the straight line between the nodes.

        Parameters
        ----------
        states : array_like
            States at the nodes, shape (n + 1, nx), in the units of ``x0`` [rad, rad/s,
            A on the decoupled plant].
        inputs : array_like
            Inputs over the intervals, shape (n, 3): voltages [V] or currents [A].
        duration_s : float
            The guess of the duration [s].
        progress : array_like, optional
            The path progress at the nodes, shape (n + 1,) [-], in [0, 1] (with a
            ``path``; default None: evenly spaced).
        poses : array_like, optional
            Poses (x [m], y [m], phi [rad]) at the nodes, shape (n + 1, 3): the guess of
            the decoupled plant's pose variables (default None keeps ``pose0``).
        """
        states, inputs = np.asarray(states, float), np.asarray(inputs, float)
        has_path = self.path is not None
        if has_path:
            progress = np.linspace(0.0, 1.0, self.n + 1) if progress is None \
                else np.asarray(progress, float)
        for k, z in enumerate(self._nodes):
            self.opti.set_initial(z, np.r_[states[k], duration_s,
                                           [progress[k]] if has_path else []])
        tau = np.asarray(ca.collocation_points(self.degree, "radau"))
        for k, c in enumerate(self._intervals):
            parts = [inputs[k]]
            if self.method == "collocation":  # on the straight line between the nodes
                parts.append((states[k][:, None] * (1 - tau)
                              + states[k + 1][:, None] * tau).ravel(order="F"))
            if has_path:
                parts.append([max(progress[k + 1] - progress[k], 0.0)])
            self.opti.set_initial(c, np.concatenate(parts))
        if poses is not None and not self.plant.measures_pose and self.path is None \
                and not isinstance(self.pose, ca.DM):
            self.opti.set_initial(self.pose, np.asarray(poses, float).T)

    def solve(self, solver="ipopt", options=None):
        """Solve the problem with IPOPT or fatrop.

        The decoupled plant's NLP is expanded into scalar expressions; fatrop runs at
        ``fatrop.tol`` 1e-6 (it stops short of 1e-8 here).

        Parameters
        ----------
        solver : {"ipopt", "fatrop"}, optional
            The NLP solver (default ``'ipopt'``).
        options : dict, optional
            Options for ``casadi.Opti.solver`` over the defaults (default None).

        Returns
        -------
        states : numpy.ndarray
            Shape (n + 1, nx), in the units of ``x0``.
        inputs : numpy.ndarray
            Shape (n, 3): voltages [V] or currents [A], held over each interval.
        poses : numpy.ndarray
            Shape (n + 1, 3) (x [m], y [m], phi [rad]).
        duration_s : float
            The duration found [s].
        cost : float
            The objective at the optimum (its own unit).
        stats : dict
            ``solver``, ``status``, ``iterations``, ``wall_s`` [s].
        active : dict
            Per limit, the fraction [-] of its constraints at the bound.

        Raises
        ------
        ConfigError
            For a solver not in ``SOLVERS``.
        OCPInfeasibleError
            When the solver reports the problem infeasible.
        OCPSolveError
            When it does not converge otherwise, or (decoupled shooting) the duration
            found is over 4 times ``duration_guess_s``: solve again from a longer guess.
        """
        opts = {"expand": self.expand}
        if solver == "fatrop":  # it stops short of 1e-8 here ("1" after 34 iterations on
            # the decoupled circle) and converges at 1e-6
            opts["fatrop.tol"] = 1e-6
        opts.update(options or {})
        states, inputs, poses, cost, stats, active = ShootingProblem.solve(self, solver, opts)
        duration = float(self.opti.debug.value(self.T))
        if self.linear and self.method == "shooting":
            scaled = self._norm * duration / self.n / 2.0**self.squarings
            if scaled > 0.5:  # the Taylor polynomial's accuracy is not guaranteed there
                raise OCPSolveError(f"the duration {duration:.4g} s is over 4 times "
                                    "duration_guess_s: solve again from a longer guess",
                                    stats["status"], stats, active)
        return states, inputs, poses, duration, cost, stats, active

    def value(self, expr):
        """Evaluate an expression of the problem's variables at the last iterate.

        Parameters
        ----------
        expr : casadi.MX
            Any expression of the variables (``prob.T``, ``prob.S``, ...).

        Returns
        -------
        float or numpy.ndarray
            Its value at the solution (at the last iterate after a failed solve).
        """
        return self.opti.debug.value(expr)

    _active = ShootingProblem._active
