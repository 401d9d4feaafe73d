"""Linear MPC on the exact ZOH motor model: ``MPC`` (per-actuator cost) and ``SYNC-MPC``
(plus the pairwise synchronization cost), the constrained versions of ``LQR`` and
``SYNC-LQR`` (:mod:`.lqr`: the same model, error state, integral, cost and feedforward).

At each step, with x~_0 the measured error state (x - x_r and the integral z, 12 values)
and u_j = V_j - V_ff[k + j] the voltage about the feedforward, the law solves the QP::

    min  sum_{j<H} (x~_j' Q x~_j + u_j' R u_j) + x~_H' P x~_H
    s.t. x~_{j+1} = A x~_j + B u_j - d_{k+j}          (the reference's defect, exact)
         |V_ff[k + j] + u_j| <= v_max                  (j = 0..H-1)
         |i_r[k + j] + i~_j| <= i_max                  (j = 1..H, ``current_limit``)

over the horizon H (``horizon``; the law's ``preview`` is H, and the reference's preview
gives x_r, V_ff and the defect d = x_r[k+1] - Ad x_r[k] - Bd V_ff[k] at every predicted
step), P the LQR's Riccati solution (``terminal = 'riccati'``), and applies V_ff[k] + u_0.
Where no constraint is active and the defect is zero (a rest or constant-speed reference,
or ``model_defect = False``), u_0 = -K x~_0: the MPC is the LQR.

The QP is built once per run in :meth:`MPCLaw.reset` as a CasADi ``conic`` function
(``solver``), either condensed (``condensed``: the inputs only, 3H variables, a dense
Hessian, the current limits as 3H rows) or sparse (states and inputs, the dynamics as
equality rows, the structure hpipm reads); each step only updates the linear term and the
bounds, warm-started from the previous plan shifted by one step.  A failed solve applies
the previous plan's next voltage (the LQR's voltage when there is no plan yet, or the last
one is used up after H failed steps), counted in the record ``fallback`` and in
``MPCLaw.fallbacks``.

Timing (``benchmarks/bench_mpc.py``, see :class:`~.optimal_settings.MPCSettings`): at
horizon 20 a step takes about 0.4 ms, of which the daqp solve is 0.1 ms and the rest the
CasADi call and the numpy updates.  Run real-time loops with one BLAS thread
(``OPENBLAS_NUM_THREADS=1``): idle BLAS threads spinning beside the loop put the 99th
percentile at several ms on a small machine.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np
import scipy.sparse

from .lqr import NX, LQRLaw, reference_state

__all__ = ["MPCLaw", "QP_OPTIONS"]


def QP_OPTIONS(solver: str, max_iter: int) -> dict:
    """The options each conic plugin gets: quiet, ``max_iter`` iterations (OSQP, a
    first-order method, to 1e-6; the active-set solvers are exact)."""
    common = {"error_on_fail": False, "print_time": False}
    if solver == "osqp":
        return {**common, "warm_start_primal": True, "warm_start_dual": True,
                "osqp": {"verbose": False, "max_iter": max_iter, "eps_abs": 1e-6,
                         "eps_rel": 1e-6, "polish": False}}
    if solver == "qpoases":
        return {**common, "printLevel": "none", "nWSR": max_iter, "sparse": False}
    if solver == "daqp":
        return {**common, "daqp": {"iter_limit": max_iter}}
    if solver == "qrqp":
        return {**common, "max_iter": max_iter, "print_iter": False, "print_header": False,
                "print_info": False}
    if solver == "hpipm":
        return {**common, "hpipm": {"iter_max": max_iter, "warm_start": 1}}
    raise ValueError(f"MPC solver = {solver!r}: unknown")


class _Condensed:
    """The QP in the inputs alone: X = Phi x0 + Gam U - Gd D (X = x~_1..x~_H)."""

    def __init__(self, A, B, Q, R, P, H, current_rows):
        nx, nu = B.shape
        powers = [np.eye(nx)]
        for _ in range(H):
            powers.append(A @ powers[-1])
        Phi = np.vstack(powers[1:])
        Gam = np.zeros((nx * H, nu * H))
        Gd = np.zeros((nx * H, nx * H))
        for j in range(1, H + 1):
            for m in range(j):
                Gam[(j - 1) * nx:j * nx, m * nu:(m + 1) * nu] = powers[j - 1 - m] @ B
                Gd[(j - 1) * nx:j * nx, m * nx:(m + 1) * nx] = powers[j - 1 - m]
        Qbar = np.kron(np.eye(H), Q)
        Qbar[-nx:, -nx:] = P
        GtQ = Gam.T @ Qbar
        self.hess = 2 * (GtQ @ Gam + np.kron(np.eye(H), R))
        self.hess = 0.5 * (self.hess + self.hess.T)
        self.g_x0, self.g_d = 2 * GtQ @ Phi, -2 * GtQ @ Gd
        sel = np.zeros((len(current_rows) * H, nx * H))  # the currents of x~_1..x~_H
        for j in range(H):
            for r, row in enumerate(current_rows):
                sel[j * len(current_rows) + r, j * nx + row] = 1.0
        self.a = sel @ Gam
        self.a_x0, self.a_d = sel @ Phi, -sel @ Gd
        self.nu, self.H, self.nw = nu, H, nu * H
        self.block_u, self.block_a = nu, len(current_rows)

    def problem(self, x0, D, u_lo, u_hi, i_lo, i_hi):
        """(g, lbx, ubx, lba, uba) for the measured x0, the defects D (H, nx) and the bounds
        on u (H, nu) and on the currents of x~_1..x~_H (H, n_current)."""
        d = D.ravel()
        g = self.g_x0 @ x0 + self.g_d @ d
        if not self.block_a:  # no current limit
            return g, u_lo.ravel(), u_hi.ravel(), np.zeros(0), np.zeros(0)
        off = self.a_x0 @ x0 + self.a_d @ d
        return g, u_lo.ravel(), u_hi.ravel(), i_lo.ravel() - off, i_hi.ravel() - off

    def inputs(self, w):
        return w.reshape(self.H, self.nu)


class _Sparse:
    """The QP in states and inputs, w = (x~_0, u_0, x~_1, u_1, ..., u_{H-1}, x~_H), the
    dynamics as equality rows A x~_j + B u_j - x~_{j+1} = d_j (hpipm's ordering)."""

    def __init__(self, A, B, Q, R, P, H, current_rows):
        nx, nu = B.shape
        blk = nx + nu
        self.nw = blk * H + nx
        hess = np.zeros((self.nw, self.nw))
        a = np.zeros((nx * H, self.nw))
        for j in range(H):
            o = j * blk
            hess[o:o + nx, o:o + nx] = 2 * Q
            hess[o + nx:o + blk, o + nx:o + blk] = 2 * R
            a[j * nx:(j + 1) * nx, o:o + nx] = A
            a[j * nx:(j + 1) * nx, o + nx:o + blk] = B
            a[j * nx:(j + 1) * nx, o + blk:o + blk + nx] = -np.eye(nx)
        hess[-nx:, -nx:] = 2 * P
        self.hess, self.a = hess, a
        self.nx, self.nu, self.H, self.blk = nx, nu, H, blk
        self.current_rows = list(current_rows)
        self.block_u, self.block_a = blk, nx
        self.structure = {"N": H, "nx": [nx] * (H + 1), "nu": [nu] * H + [0],
                          "ng": [0] * (H + 1)}

    def problem(self, x0, D, u_lo, u_hi, i_lo, i_hi):
        nx, blk, H = self.nx, self.blk, self.H
        lbx, ubx = np.full(self.nw, -np.inf), np.full(self.nw, np.inf)
        lbx[:nx] = ubx[:nx] = x0
        for j in range(H):
            o = j * blk
            lbx[o + nx:o + blk], ubx[o + nx:o + blk] = u_lo[j], u_hi[j]
            if self.current_rows:
                rows = o + blk + np.array(self.current_rows)
                lbx[rows], ubx[rows] = i_lo[j], i_hi[j]
        d = D.ravel()
        return np.zeros(self.nw), lbx, ubx, d, d

    def inputs(self, w):
        idx = np.arange(self.H)[:, None] * self.blk + self.nx + np.arange(self.nu)
        return w[idx]


class MPCLaw(LQRLaw):
    """``MPC`` (``sync=False``) or ``SYNC-MPC`` (``sync=True``), see the module docstring.

    A QP over the horizon of :class:`~rrr_analysis.MPCSettings` with the cost of
    :class:`~rrr_analysis.LQRSettings`; ``preview`` is the horizon.

    :attr:`prediction` holds the last successful solve's data: the error state ``x0``
    (12,), the ``defects`` (H, 12), the reference ``x_r`` (H + 1, 3, 3) and ``v_ff``
    (H + 1, 3), and the planned ``voltages`` (H, 3) as the solver returned them.

    Records per step: ``v_track_V`` (the applied voltage: the plan does not split into a
    tracking and a synchronization part, so ``v_sync_V`` is zero), ``saturated`` (the
    voltage at its limit), ``v_ff_V``, ``integral``, ``solve_time_s`` (the QP solver's call,
    wall clock), ``solve_cpu_s`` (its thread's CPU time: on a loaded machine the wall
    clock's tail is the scheduler's), ``step_time_s`` (the whole step), ``solver_status``
    (the plugin's status text), ``iterations`` (-1 where the plugin reports none), and
    ``fallback`` (the solve failed and the previous plan's next voltage was applied).

    Parameters
    ----------
    settings : ControlSettings or None, optional
        Reads ``mpc`` and the weights of ``lqr``.  Default None: the defaults.
    sync : bool, optional
        Add the pairwise synchronization cost (SYNC-MPC).  Default False.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> law = rrr.make_law("SYNC-MPC")
    >>> result = rrr.simulate(1, law, duration_s=0.3)
    >>> law.preview, law.prediction["voltages"].shape  # horizon 20 periods, (H, 3) V
    (20, (20, 3))
    >>> int(result.internals["fallback"].sum())  # failed solves
    0
    """

    def __init__(self, settings=None, sync: bool = False):
        super().__init__(settings, sync)
        self.name = "SYNC-MPC" if self.sync else "MPC"
        self.preview = self.settings.mpc.horizon
        self.fallbacks = 0

    def __repr__(self):
        return f"MPCLaw(sync={self.sync})"

    def reset(self, context):
        """Build the gains and the QP solver for the run.

        Parameters
        ----------
        context : LawContext
            The run: nominal motor and plant, law period ``dt_s`` [s], gear ratio, amplifier
            limit ``v_max_V`` [V].
        """
        super().reset(context)
        ms = self.settings.mpc
        H = ms.horizon
        self.i_max = context.motor.i_max_A
        self.Ad, self.Bd = self.A[:3, :3], self.B[:3, :1]
        P = self.P if ms.terminal == "riccati" else np.zeros_like(self.P)
        current_rows = [NX * m + 2 for m in range(3)] if ms.current_limit else []
        form = _Condensed if ms.condensed else _Sparse
        self.qp = form(self.A, self.B, self.Q, self.R, P, H, current_rows)
        opts = QP_OPTIONS(ms.solver, ms.max_iter)
        if ms.solver == "hpipm" and not ms.condensed:
            opts.update(self.qp.structure)
        # structural zeros dropped: hpipm reads the OCP's structure from the sparsity
        hess = ca.DM(scipy.sparse.csc_matrix(self.qp.hess))
        a = ca.DM(scipy.sparse.csc_matrix(self.qp.a)) if self.qp.a.size \
            else ca.DM(0, self.qp.nw)
        self.solver = ca.conic("mpc", ms.solver, {"h": hess.sparsity(), "a": a.sparsity()},
                               opts)
        self._hess, self._a = hess, a
        self._w = np.zeros(self.qp.nw)
        self._lam_x, self._lam_a = np.zeros(self.qp.nw), np.zeros(a.shape[0])
        self._plan = None  # the last plan's voltages (H, 3), absolute
        self._age = 0  # steps since that plan was solved
        self.prediction = None
        self.fallbacks = 0

    def _solve(self, g, lbx, ubx, lba, uba):
        """One QP solve: (w, success, status, iterations)."""
        sol = self.solver(h=self._hess, g=g, a=self._a, lbx=lbx, ubx=ubx, lba=lba, uba=uba,
                          x0=self._w, lam_x0=self._lam_x, lam_a0=self._lam_a)
        stats = self.solver.stats()
        self._sol = sol
        return (np.asarray(sol["x"]).ravel(), bool(stats.get("success", False)),
                str(stats.get("return_status", "")), int(stats.get("iter_count", -1)))

    def plan_inputs(self, reference):
        """(x_r (H+1, 3, 3), V_ff (H+1, 3), defects (H, 12)) over the horizon."""
        x_r, v_ff = reference_state(self.motor, reference.preview_theta_m,
                                    reference.preview_dtheta_m, reference.preview_ddtheta_m)
        H = self.settings.mpc.horizon
        D = np.zeros((H, 3, NX))
        if self.settings.mpc.model_defect:
            D[:, :, :3] = (x_r[1:] - x_r[:-1] @ self.Ad.T
                           - v_ff[:-1, :, None] * self.Bd[:, 0])
        return x_r, v_ff, D.reshape(H, 3 * NX)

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
            The measured motor angles [rad], rates [rad/s] and currents [A].

        Returns
        -------
        voltage : numpy.ndarray
            Motor voltages, shape (3,) [V], within +/- ``v_max_V``.
        record : dict
            This step's record (see the class docstring).
        """
        start = time.perf_counter()
        H, vmax = self.settings.mpc.horizon, self.v_max
        xe, _ = self.error_state(reference, measurement)
        x_r, v_ff, D = self.plan_inputs(reference)
        i_r = x_r[1:, :, 2]
        args = self.qp.problem(xe, D, -vmax - v_ff[:-1], vmax - v_ff[:-1],
                               -self.i_max - i_r, self.i_max - i_r)
        t0, c0 = time.perf_counter(), time.thread_time()
        w, ok, status, iters = self._solve(*args)
        solve_time, solve_cpu = time.perf_counter() - t0, time.thread_time() - c0
        ok = ok and bool(np.all(np.isfinite(w)))
        if ok:
            plan = v_ff[:-1] + self.qp.inputs(w)
            self.prediction = {"x0": xe, "defects": D, "x_r": x_r, "v_ff": v_ff,
                               "voltages": plan}
            self._warm(w)
            self._age = 0
        elif self._plan is not None and self._age + 1 < H:  # the previous plan's next voltage
            plan = np.vstack([self._plan[1:], self._plan[-1:]])
            self._age += 1
            self.fallbacks += 1
        else:  # no plan yet, or the last one used up: the LQR's voltage
            plan = np.tile(v_ff[0] - self.K @ xe, (H, 1))
            self._plan, self._age = None, 0
            self.fallbacks += 1
        plan = np.clip(plan, -vmax, vmax)
        if ok or self._plan is not None:
            self._plan = plan
        v = plan[0]
        saturated = np.abs(v) >= vmax * (1 - 1e-9)
        self.integrate(xe[::NX], v, saturated)
        record = {"v_track_V": v, "v_sync_V": np.zeros(3), "saturated": saturated,
                  "v_ff_V": v_ff[0], "integral": self.z.copy(),
                  "solve_time_s": solve_time, "solve_cpu_s": solve_cpu,
                  "solver_status": status,
                  "iterations": iters, "fallback": not ok,
                  "step_time_s": time.perf_counter() - start}
        return v, record

    def _warm(self, w):
        """The solution shifted by one step, the last step repeated: the next guess."""
        bu, ba = self.qp.block_u, self.qp.block_a
        self._w = np.concatenate([w[bu:], w[-bu:]]) if len(w) > bu else w
        lam_x = np.asarray(self._sol["lam_x"]).ravel()
        lam_a = np.asarray(self._sol["lam_a"]).ravel()
        self._lam_x = np.concatenate([lam_x[bu:], np.zeros(bu)])
        self._lam_a = np.concatenate([lam_a[ba:], np.zeros(ba)]) if len(lam_a) else lam_a
