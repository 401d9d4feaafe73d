"""NMPC: nonlinear model predictive control on the law's nominal plant, with real-time
iteration.

The prediction model is the nominal plant's own step (``context.plant``): on the multibody
plant the compiled RK4 of :meth:`~rrr_analysis.dynamics.MultibodyPlant.shooting_step`
(the simulator's arithmetic with a compiled Jacobian; ``nmpc.model_substeps`` RK4 substeps
per period, by default the simulator's own), on the decoupled plant its exact ZOH.  Over
``horizon`` periods of multiple shooting (states X_0..X_N, voltages U_0..U_{N-1}, the
voltages held over each period) it minimizes the LQR weights of ``control.lqr`` on the
errors at the joints::

    sum_{k=1..N} q_angle |theta_r,k - theta(X_k)|^2 + q_rate |theta_r,k' - theta'(X_k)|^2
                 + q_current |i_r,k - i_k|^2
  + sum_{k=0..N-1} r_voltage |U_k - V_ff,k|^2

subject to ``|U_k| <= context.v_max_V`` and ``|i_k| <=`` the motor's ``i_max_A`` (k = 1..N).
On the multibody plant theta(X) is the exact inverse kinematics of the predicted pose in
the plant's working mode (its error wrapped to (-pi, pi]) and theta'(X) = J(pose) pose_dot
with J = d theta / d pose; on the decoupled plant theta = theta_m / N.  The references
theta_r, theta_r' come from the step's ``reference.preview_*`` (``preview`` = horizon); the
feedforward voltage V_ff and current i_r are the inverse dynamics of the reference, as in
:meth:`~rrr_analysis.dynamics.Plant.operating_point` (computed in CasADi on the preview).
There is no integral action (``q_integral`` is not read) and no disturbance estimate: the
prediction takes the load torques as zero.

With ``nmpc.rti`` (real-time iteration, the default) the law takes one Gauss-Newton SQP
iteration per sample, from the previous plan shifted by one period with its first state
replaced by the measured one: at the plan every interval's step and its Jacobian (one
mapped call of the compiled step), the residuals and their Jacobians, then a QP in the
voltage increments (the state increments condensed out, so the current limits become
linear rows) solved by CasADi's conic interface (``nmpc.qp_solver``).  Without it, the NLP
is solved to convergence (below).  A solve that fails (or gives non-finite numbers) leaves
the previous plan, shifted: the voltage applied is that plan's next input, and the step is
counted in the record ``fallback``.

The state from the measurement: on the multibody plant the measured pose, the pose rate
from omega_m = N J(pose) pose_dot (solved for pose_dot), the measured currents; on the
decoupled plant (theta_m, omega_m, current) as measured.

Records per step: ``solve_time_s`` (wall time of the whole step: state, linearization,
QP), ``solve_cpu_s`` (the CPU time of the step's thread: on a busy machine the wall time's
tail is other processes' time), ``solver_status`` (0 solved; 1 the full solve stopped at
``max_iter``; 2 the QP or NLP solver failed; 3 not finite; see :data:`STATUS`: every status
but 0 falls back),
``qp_iterations`` (the real-time iteration's QP; -1 where the solver does not count them),
``sqp_iterations`` (iterations of the full solve's NLP solver), ``fallback`` (1 when the
previous plan was used) and ``predicted_cost`` (the objective at the new plan, as the QP
models it for the real-time iteration).

Without ``rti`` the NLP (the same objective, dynamics and limits, stage by stage) is solved
to convergence by CasADi's ``nmpc.solver`` from the shifted plan: IPOPT or CasADi's own
``sqpmethod`` (with ``qrqp``, or ``osqp`` when that is the ``qp_solver``) with the
objective's Gauss-Newton Hessian for the Lagrangian's (the multibody step has no second
derivatives), or fatrop with the exact Hessian (the decoupled plant only).
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from .. import kinematics as kin
from ..errors import ConfigError

__all__ = ["NMPCLaw", "STATUS"]

#: ``solver_status`` codes of the record
STATUS = {0: "solved", 1: "max_iter", 2: "qp_failed", 3: "not_finite"}

_QP_OPTIONS = {
    "daqp": {},
    "qpoases": {"printLevel": "none", "sparse": False},
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False},
    "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-9, "eps_rel": 1e-9,
                      "max_iter": 20000}, "warm_start_primal": True},
}


def _reference_rows(reference, n):
    """The preview (n + 1 rows) as one (n + 1, 18) array: theta_m, dtheta_m, pose, pose_dot,
    pose_ddot, ddtheta_m."""
    return np.hstack([reference.preview_theta_m, reference.preview_dtheta_m,
                      reference.preview_pose, reference.preview_pose_dot,
                      reference.preview_pose_ddot, reference.preview_ddtheta_m])[:n + 1]


def _node_functions(plant, weights):
    """``node(x, ref) -> (r, dr/dx, v_ff)``: the weighted residual of one sample's state
    (joint angle, joint rate, current; 9), its Jacobian, and the feedforward voltage of the
    reference there (its inverse dynamics); ``measured(theta_m, omega_m, current,
    pose) -> x``: the state from a measurement.  SX, for compiling."""
    mot, N = plant.params.motor, plant.gear_ratio
    x, ref = ca.SX.sym("x", 9), ca.SX.sym("ref", 18)
    th_m_r, dth_m_r = ref[0:3], ref[3:6]
    pose_r, vel_r, acc_r, ddth_m_r = ref[6:9], ref[9:12], ref[12:15], ref[15:18]
    qa, qr, qi = (np.sqrt(w) for w in weights[:3])
    meas = [ca.SX.sym(n, 3) for n in ("theta_m", "omega_m", "current", "pose")]
    if plant.measures_pose:
        ik = kin.model(plant.params).ik
        mode = ca.DM(plant.settings["mode"])
        pose, pose_dot, i = x[0:3], x[3:6], x[6:9]
        theta = ik(pose=pose, mode=mode)["theta"]
        d = th_m_r / N - theta
        e_angle = ca.atan2(ca.sin(d), ca.cos(d))
        e_rate = dth_m_r / N - ca.jtimes(theta, pose, pose_dot)
        # inverse dynamics on the model itself: rhs(pose, vel, i)[3:6] is affine in i
        xi = ca.vertcat(pose_r, vel_r, ca.SX.zeros(3))
        f0 = plant.rhs(xi, ca.SX.zeros(6))[3:6]
        isym = ca.SX.sym("i", 3)
        G = ca.jacobian(plant.rhs(ca.vertcat(pose_r, vel_r, isym), ca.SX.zeros(6))[3:6],
                        isym)
        G = ca.substitute(G, isym, ca.SX.zeros(3))
        i_ff = ca.solve(G, acc_r - f0)
        th_mp, w_mp, cur, pose_mp = meas
        Jth = ca.jacobian(ik(pose=pose_mp, mode=mode)["theta"], pose_mp)
        x_meas = ca.vertcat(pose_mp, ca.solve(Jth, w_mp / N), cur)
    else:
        th_m, w, i = x[0:3], x[3:6], x[6:9]
        e_angle = (th_m_r - th_m) / N
        e_rate = (dth_m_r - w) / N
        i_ff = (mot.J * ddth_m_r + mot.b * dth_m_r) / mot.Kt
        th_mp, w_mp, cur, _ = meas
        x_meas = ca.vertcat(th_mp, w_mp, cur)
    v_ff = mot.Ra * i_ff + mot.Kb * dth_m_r
    r = ca.vertcat(qa * e_angle, qr * e_rate, qi * (i_ff - i))
    node = ca.Function("nmpc_node", [x, ref], ca.cse([r, ca.jacobian(r, x), v_ff]),
                       ["x", "ref"], ["r", "dr_dx", "v_ff"])
    measured = ca.Function("nmpc_measured_state", meas, [ca.cse(x_meas)],
                           ["theta_m", "omega_m", "current", "pose"], ["x"])
    return node, measured


def _nlp(plant, step, constants, n, s, node, r_voltage, v_max, i_max):
    """The multiple-shooting NLP of the full solve, stage by stage (x_0, u_0, x_1, ...,
    x_n; each interval's gap in order, for fatrop's structure detection), with the
    objective's Gauss-Newton Hessian (the step has no second derivatives beside its
    Jacobian): ``(solver, lbx, ubx, lbg, ubg, pack, unpack)``."""
    nw = 12 * n + 9
    w, p = ca.MX.sym("w", nw), ca.MX.sym("p", 18 * (n + 1) + 3)
    xi = [list(range(12 * k, 12 * k + 9)) for k in range(n + 1)]
    ui = [list(range(12 * k + 9, 12 * k + 12)) for k in range(n)]
    X = ca.horzcat(*(w[i] for i in xi))
    U = ca.horzcat(*(w[i] for i in ui))
    refs, tau = ca.reshape(p[:18 * (n + 1)], 18, n + 1), p[18 * (n + 1):]
    out = node.map(n + 1)(X, refs)
    r, C, v_ff = out[0][:, 1:], out[1][:, 9:], out[2][:, :n]
    f = ca.sumsqr(r) + r_voltage * ca.sumsqr(U - v_ff)
    u = ca.vertcat(U, ca.repmat(tau, 1, n))
    gaps = X[:, 1:] - step.map(n)(X[:, :n], u, ca.repmat(ca.DM(constants), 1, n))
    g = ca.vec(gaps)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    # Gauss-Newton: 2 C_k^T C_k on each state (k >= 1), 2 r on each voltage
    H = ca.MX(nw, nw)
    for k in range(1, n + 1):
        Ck = C[:, 9 * (k - 1):9 * k]
        H[xi[k], xi[k]] = 2 * Ck.T @ Ck
    for k in range(n):
        H[ui[k], ui[k]] = 2 * r_voltage * ca.DM.eye(3)
    # IPOPT reads the upper triangle, sqpmethod the whole symmetric matrix
    tri = s.solver == "ipopt"
    hess = ca.Function("nlp_hess_l", [w, p, lam_f, lam_g], [lam_f * (ca.triu(H) if tri else H)],
                       ["x", "p", "lam_f", "lam_g"],
                       ["triu_hess_gamma_x_x" if tri else "hess_gamma_x_x"])
    opts = {"print_time": False}
    if s.solver == "ipopt":
        # warm-started from the shifted plan: a small barrier parameter from the start, or
        # the first iterations move away from it (the default 0.1 takes some 20 iterations)
        opts.update({"ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-8,
                     "ipopt.max_iter": s.max_iter, "ipopt.warm_start_init_point": "yes",
                     "ipopt.mu_init": 1e-4, "ipopt.warm_start_bound_push": 1e-9,
                     "ipopt.warm_start_mult_bound_push": 1e-9, "hess_lag": hess})
    elif s.solver == "sqpmethod":
        qpsol = s.qp_solver if s.qp_solver in ("qrqp", "osqp") else "qrqp"
        opts.update({"qpsol": qpsol, "qpsol_options": {"error_on_fail": False,
                                                       **_QP_OPTIONS[qpsol]},
                     "max_iter": s.max_iter, "print_header": False, "print_iteration": False,
                     "print_status": False, "tol_pr": 1e-9, "tol_du": 1e-6,
                     "hess_lag": hess})
    else:  # fatrop: exact Hessian (the decoupled plant's ZOH is linear)
        opts.update({"structure_detection": "auto", "fatrop.print_level": 0,
                     "fatrop.tol": 1e-8, "fatrop.max_iter": s.max_iter,
                     "equality": [True] * g.shape[0], "expand": True})
    solver = ca.nlpsol("nmpc_nlp", s.solver, {"x": w, "p": p, "f": f, "g": g}, opts)
    lbx, ubx = np.full(nw, -np.inf), np.full(nw, np.inf)
    for k in range(n):
        lbx[ui[k]], ubx[ui[k]] = -v_max, v_max
        lbx[xi[k + 1][6:9]], ubx[xi[k + 1][6:9]] = -i_max, i_max
    return (solver, lbx, ubx, np.zeros(g.shape[0]), np.zeros(g.shape[0]),
            lambda X, U: np.concatenate([np.concatenate([X[:, k], U[:, k]]) if k < n
                                         else X[:, k] for k in range(n + 1)]),
            lambda v: (np.stack([v[i] for i in xi], axis=1),
                       np.stack([v[i] for i in ui], axis=1)))


#: the real-axis end of RK4's stability region, |h lambda| < 2.785
RK4_REAL_LIMIT = 2.785


def _check_rk4_stable(motor, dt, substeps):
    """Refuse a prediction model whose RK4 substeps reach RK4's stability limit on the
    motors' electrical pole, about -Ra/La (the fastest mode of the multibody plant): below
    it the predictions are poor (14 substeps at 10 ms: currents 0.27 A off), past it they
    blow up."""
    pole = motor.Ra / motor.La
    need = int(np.ceil(dt * pole / RK4_REAL_LIMIT))
    if dt / substeps * pole >= RK4_REAL_LIMIT:
        raise ConfigError(f"control.nmpc.model_substeps = {substeps}: RK4 substeps of "
                          f"{dt / substeps * 1e3:.3g} ms are too coarse for the motors' "
                          f"electrical pole (h Ra/La = {dt / substeps * pole:.3g}, RK4 is "
                          f"stable below {RK4_REAL_LIMIT}); use at least {need}, or null for "
                          "the simulator's")


class NMPCLaw:
    """Nonlinear MPC with real-time iteration (see the module docstring).

    Parameters
    ----------
    settings : ControlSettings, optional
        Reads ``nmpc`` (horizon, rti, solver, max_iter, qp_solver, model_substeps) and the
        weights of ``lqr``.

    Attributes
    ----------
    preview : int
        The horizon: the reference samples ``step`` reads after the current one.
    model_substeps : int
        After :meth:`reset`: the RK4 substeps per period of the prediction model (1 for
        the decoupled plant's ZOH).

    Raises
    ------
    ConfigError
        For a real-time iteration with a solver other than ``sqpmethod`` (here), or fatrop
        on a plant without second derivatives (at :meth:`reset`).

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> law = rrr.make_law("NMPC")
    >>> result = rrr.simulate(1, law, duration_s=0.3)
    >>> law.preview, law.model_substeps  # horizon 5; the decoupled plant's exact ZOH
    (5, 1)
    """

    def __init__(self, settings=None):
        from . import ControlSettings

        self.settings = settings if settings is not None else ControlSettings()
        self.name = "NMPC"
        s = self.settings.nmpc
        if s.rti and s.solver != "sqpmethod":
            raise ConfigError(f"control.nmpc.solver = {s.solver!r} with control.nmpc.rti = "
                              "true: a real-time "
                              "iteration is one SQP iteration (solver 'sqpmethod'); set "
                              "control.nmpc.rti = false to solve with "
                              f"{s.solver} to convergence")
        self.preview = s.horizon
        self._built = None

    def __repr__(self):
        s = self.settings.nmpc
        return f"NMPCLaw(horizon={s.horizon}, rti={s.rti}, qp_solver={s.qp_solver!r})"

    # -- building ------------------------------------------------------------------------
    def reset(self, context):
        """Build the prediction model and the solver for the run's nominal plant.

        Parameters
        ----------
        context : LawContext
            The run: nominal motor and plant, law period ``dt_s`` [s], gear ratio, amplifier
            limit ``v_max_V`` [V].
        """
        from .._compile import compiled

        s, w = self.settings.nmpc, self.settings.lqr
        plant = context.plant
        n, dt = s.horizon, context.dt_s
        if not s.rti and s.solver == "fatrop" and not plant.shooting_second_derivatives:
            raise ConfigError(f"control.nmpc.solver = 'fatrop': it needs the exact Hessian of the "
                              f"Lagrangian, and the {plant.name} plant's step has only its "
                              "compiled Jacobian (use ipopt or sqpmethod)")
        key = (id(plant), n, dt, s.model_substeps, s.qp_solver, s.rti, s.solver, s.max_iter,
               w.q_angle, w.q_rate, w.q_current, w.r_voltage, context.v_max_V,
               context.params.motor.i_max_A)
        if s.model_substeps is not None and plant.measures_pose:
            _check_rk4_stable(context.params.motor, dt, s.model_substeps)
        if self._built is None or self._built[0] != key:
            if plant.measures_pose:
                step = plant.shooting_step(dt, s.model_substeps)
                substeps = s.model_substeps or plant.default_substeps(dt)
            else:
                step = plant.shooting_step(dt)
                substeps = 1
            constants = np.array(plant.symbolic_step(dt, s.model_substeps).constants,
                                 dtype=float)
            node, measured = _node_functions(plant, (w.q_angle, w.q_rate, w.q_current))
            node, measured = compiled(node), compiled(measured)
            X, U = ca.MX.sym("X", 9, n + 1), ca.MX.sym("U", 3, n)
            tau, refs = ca.MX.sym("tau", 3), ca.MX.sym("refs", 18, n + 1)
            c = ca.repmat(ca.DM(constants), 1, n)
            u = ca.vertcat(U, ca.repmat(tau, 1, n))
            xn = step.map(n)(X[:, :n], u, c)
            jac = step.jacobian().map(n)(X[:, :n], u, c, ca.MX(9, n))
            nd = node.map(n + 1)(X, refs)
            lin = ca.Function(
                "nmpc_linearize", [X, U, tau, refs],
                [xn - X[:, 1:], jac[0], jac[1][:, [j for k in range(n)
                                                    for j in range(6 * k, 6 * k + 3)]],
                 nd[0], nd[1], nd[2]],
                ["X", "U", "tau", "refs"], ["defect", "A", "B", "r", "C", "v_ff"])
            x0 = ca.MX.sym("x0", 9)
            rollout = ca.Function("nmpc_rollout", [x0, U, tau],
                                  [step.mapaccum(n)(x0, u, c)], ["x0", "U", "tau"], ["X"])
            qp = ca.conic("nmpc_qp", s.qp_solver,
                          {"h": ca.Sparsity.dense(3 * n, 3 * n),
                           "a": ca.Sparsity.dense(3 * n, 3 * n)},
                          {"error_on_fail": False, "print_time": False,
                           **_QP_OPTIONS[s.qp_solver]})
            nlp = None if s.rti else _nlp(plant, step, constants, n, s,
                                          _node_functions(plant, (w.q_angle, w.q_rate,
                                                                  w.q_current))[0],
                                          w.r_voltage, context.v_max_V,
                                          context.params.motor.i_max_A)
            # the plant is kept: its id in the key is then never another plant's
            feedforward = ca.Function("nmpc_feedforward", [refs],
                                      [node.map(n + 1)(ca.DM.zeros(9, n + 1), refs)[2]],
                                      ["refs"], ["v_ff"])
            self._built = (key, lin, rollout, qp, measured, feedforward, substeps, nlp, plant)
        (_, self._lin, self._rollout, self._qp, self._measured, self._feedforward,
         self.model_substeps, self._nlp, _) = self._built
        self._n, self._rti = n, s.rti
        self._r = w.r_voltage
        self._v_max = context.v_max_V
        self._i_max = context.params.motor.i_max_A
        self._plan = None  # (X (9, n + 1), U (3, n))
        self._tau = np.zeros(3)

    # -- the model, for checking ---------------------------------------------------------
    def state(self, measurement) -> np.ndarray:
        """The prediction's state (9,) from a :class:`Measurement`."""
        pose = measurement.pose if measurement.pose is not None else np.zeros(3)
        return np.asarray(self._measured(measurement.theta_m, measurement.omega_m,
                                         measurement.current, pose)).ravel()

    def predict(self, x0, voltages) -> np.ndarray:
        """The prediction model's states (n + 1, 9) from ``x0`` under ``voltages`` (n, 3)
        (n = the horizon), load torques zero."""
        X = np.asarray(self._rollout(x0, np.asarray(voltages, float).T, self._tau))
        return np.vstack([np.asarray(x0, float), X.T])

    # -- one step --------------------------------------------------------------------------
    def _solve_qp(self, H, g, A, lba, uba, lbx, ubx):
        """The QP's solution, whether it succeeded, and its iterations."""
        sol = self._qp(h=H, g=g, a=A, lba=lba, uba=uba, lbx=lbx, ubx=ubx)
        st = self._qp.stats()
        return (np.asarray(sol["x"]).ravel(), float(sol["cost"]), bool(st.get("success")),
                int(st.get("iter_count", -1)))

    def _iteration(self, X, U, refs):
        """One Gauss-Newton SQP iteration at the plan (X, U), X[:, 0] the measured state:
        the new plan (None when the QP failed), the predicted cost, the QP's success and
        iterations."""
        n = self._n
        out = self._lin(X, U, self._tau, refs)
        d, A, B, r, C, v_ff = (np.asarray(out[i]) for i in range(6))
        A = A.reshape(9, n, 9).transpose(1, 0, 2)   # (n, 9, 9)
        B = B.reshape(9, n, 3).transpose(1, 0, 2)   # (n, 9, 3)
        C = C.reshape(9, n + 1, 9).transpose(1, 0, 2)
        # condensing: dx_k = s_k + G_k dU for k = 1..n (dx_0 = 0: X_0 is the measurement)
        G = np.zeros((n, 9, 3 * n))
        s = np.zeros((n, 9))
        for k in range(n):
            if k:
                G[k] = A[k] @ G[k - 1]
                s[k] = A[k] @ s[k - 1]
            G[k][:, 3 * k:3 * k + 3] = B[k]
            s[k] += d[:, k]
        M = C[1:] @ G                                 # (n, 9, 3n)
        b = r[:, 1:].T + np.einsum("kij,kj->ki", C[1:], s)
        Mf = M.reshape(9 * n, 3 * n)
        Uf = U.T.ravel()
        dv = Uf - v_ff[:, :n].T.ravel()
        H = 2 * (Mf.T @ Mf + self._r * np.eye(3 * n))
        g = 2 * (Mf.T @ b.ravel() + self._r * dv)
        Ai = G[:, 6:9, :].reshape(3 * n, 3 * n)
        i_now = (X[6:9, 1:].T + s[:, 6:9]).ravel()
        lim = self._i_max
        dU, qp_cost, ok, iters = self._solve_qp(H, g, Ai, -lim - i_now, lim - i_now,
                                                -self._v_max - Uf, self._v_max - Uf)
        cost = qp_cost + float(b.ravel() @ b.ravel() + self._r * dv @ dv)
        if not (ok and np.all(np.isfinite(dU))):
            return None, cost, ok, iters
        Xn = X.copy()
        Xn[:, 1:] += (s + G @ dU).T  # the linearized prediction, as RTI has it
        return (Xn, U + dU.reshape(n, 3).T), cost, ok, iters

    def _full_solve(self, X, U, refs):
        """The NLP solved from the plan (X, U) (X[:, 0] the measured state): the new plan or
        None, the cost, the status code and the iterations."""
        solver, lbx, ubx, lbg, ubg, pack, unpack = self._nlp
        x0 = X[:, 0]
        lo, hi = lbx.copy(), ubx.copy()
        lo[:9], hi[:9] = x0, x0
        sol = solver(x0=pack(X, U), p=np.concatenate([refs.T.ravel(), self._tau]), lbx=lo,
                     ubx=hi, lbg=lbg, ubg=ubg)
        st = solver.stats()
        iters = int(st.get("iter_count", -1))
        w = np.asarray(sol["x"]).ravel()
        if not np.all(np.isfinite(w)):
            return None, np.nan, 3, iters
        cost = float(sol["f"])
        if not st.get("success"):
            return None, cost, 1 if "axim" in str(st.get("return_status")) else 2, iters
        return unpack(w), cost, 0, iters

    def step(self, k, t, reference, measurement):
        """The voltages for this step, and the step's record.

        Parameters
        ----------
        k : int
            Index of the law period.
        t : float
            Time of the step [s].
        reference : Reference
            The reference at this step (its ``preview_*`` rows over the horizon are read).
        measurement : Measurement
            The measured motor angles [rad], rates [rad/s] and currents [A] (and the
            pose on the multibody plant).

        Returns
        -------
        voltage : numpy.ndarray
            Motor voltages, shape (3,) [V], within +/- ``v_max_V``.
        record : dict
            This step's record (see the class docstring).
        """
        start, cpu = time.perf_counter(), time.thread_time()
        n = self._n
        x = self.state(measurement)
        refs = _reference_rows(reference, n).T
        if self._plan is None:  # the first plan: the feedforward voltages, rolled out
            v_ff = np.asarray(self._feedforward(refs))
            U = np.clip(v_ff[:, :n], -self._v_max, self._v_max)
            X = self.predict(x, U.T).T
        else:  # the previous plan shifted by one period
            X0, U0 = self._plan
            X = np.hstack([X0[:, 1:], X0[:, -1:]])
            U = np.hstack([U0[:, 1:], U0[:, -1:]])
        shifted = (X.copy(), U.copy())
        X[:, 0] = x
        if self._rti:
            plan, cost, ok, qp_iters = self._iteration(X, U, refs)
            status, sqp_iters = 0 if plan is not None else (3 if ok else 2), 1
        else:
            plan, cost, status, sqp_iters = self._full_solve(X, U, refs)
            qp_iters = 0
        fallback = plan is None
        if fallback:  # the previous plan's next input (the shifted plan's first)
            plan = shifted
        self._plan = plan
        v = plan[1][:, 0].copy()
        record = {"solve_time_s": time.perf_counter() - start,
                  "solve_cpu_s": time.thread_time() - cpu, "solver_status": status,
                  "qp_iterations": qp_iters, "sqp_iterations": sqp_iters,
                  "fallback": int(fallback), "predicted_cost": cost,
                  "saturated": np.abs(v) >= self._v_max * (1 - 1e-9)}
        return v, record
