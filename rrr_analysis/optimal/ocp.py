"""Discrete-time optimal control problems on the toolkit's own plants.

The transcription is multiple shooting with the very step functions the simulator uses
(the decoupled motors' exact ZOH, expanded into scalar expressions; the multibody plant's
RK4 substeps, for the tracking bound the simulator's compiled code with a compiled
Jacobian of its own, :meth:`Plant.shooting_step`), voltages held over each interval, so
that an optimal voltage sequence played back through :func:`rrr_analysis.simulate` (with
:class:`~rrr_analysis.OpenLoopLaw`) reproduces the predicted trajectory to the solver's
tolerance.  Problems are declared with CasADi's ``Opti`` stage by stage (the variables
x_k, u_k; the constraint rows interval k's gap, then sample k's constraints) and solved
with IPOPT (default) or fatrop, whose structure detection reads the stages from that
order.  A constraint of one's own that couples samples has no place in it: fatrop then
refuses the problem (an :class:`OCPSolveError`), IPOPT does not mind.  The multibody
step's compiled Jacobian has no second derivatives beside it (those of 20 RK4 substeps
would cost several times the Jacobian): with it (``gauss_newton=True``, as the tracking
bound has it) IPOPT takes the objective's Hessian for the Lagrangian's, and fatrop, which
needs the exact one, refuses the problem; without it the multibody step is differentiated
by CasADi on its virtual machine, exactly and slowly.

Limits (``limits``: any of ``v_max_V``, ``i_max_A``, ``omega_max_rad_s``): |V| <= v_max,
|i| <= i_max, |omega_m| <= omega_max at every sample; the defaults are the scenario's
``control.v_max_V`` and the motor's ``i_max_A`` and ``omega_max_rad_s``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .. import _interrupt
from ..errors import ConfigError

__all__ = ["OCPSolveError", "OCPInfeasibleError", "OCPResult", "LIMIT_KEYS", "resolve_limits",
           "ShootingProblem", "SOLVERS", "pose_tie", "tie_pose_to_joints"]

#: the limits a problem may set
LIMIT_KEYS = ("v_max_V", "i_max_A", "omega_max_rad_s")
#: the NLP solvers a problem may use
SOLVERS = ("ipopt", "fatrop")


class OCPSolveError(RuntimeError):
    """The solver did not converge: ``status`` (its return status), ``stats`` (its
    statistics) and ``active`` (which limits were at their bound at the last iterate)."""

    def __init__(self, message, status=None, stats=None, active=None):
        super().__init__(message)
        self.status, self.stats, self.active = status, stats or {}, active or {}


class OCPInfeasibleError(OCPSolveError):
    """The problem has no solution within its limits (as the solver reports it)."""


def resolve_limits(limits, motor, v_max_V) -> dict:
    """The limits of a problem: ``limits`` over the defaults (the scenario's ``v_max_V``,
    the motor's ``i_max_A`` and ``omega_max_rad_s``).

    Raises
    ------
    ConfigError
        For an unknown key or a limit that is not a positive number.
    """
    out = {"v_max_V": float(v_max_V), "i_max_A": motor.i_max_A,
           "omega_max_rad_s": motor.omega_max_rad_s}
    for key, value in (limits or {}).items():
        if key not in LIMIT_KEYS:
            raise ConfigError(f"limits: unknown limit {key!r} (known: {', '.join(LIMIT_KEYS)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0 \
                or not np.isfinite(value):
            raise ConfigError(f"limits.{key} = {value!r}: must be a positive number")
        out[key] = float(value)
    return out


@dataclass
class OCPResult:
    """An optimal open-loop solution.

    Attributes
    ----------
    t : ndarray (n + 1,)
        Sample times, s.
    voltage : ndarray (n, 3)
        Voltages held over each interval, V.
    state : ndarray (n + 1, nx)
        Predicted plant states.
    pose : ndarray (n + 1, 3)
        Predicted platform poses (m, m, rad).
    duration_s : float
    cost : float
        The objective at the optimum (its unit is the problem's).
    stats : dict
        ``solver``, ``status``, ``iterations``, ``wall_s``.
    limits : dict
        The limits the solution respects.
    active : dict
        Per limit, the fraction of its constraints at the bound (within 1e-6 relative).
    scenario, plant
        What :meth:`playback` runs.
    name : str
        The problem (``'OPTIMAL'`` for the tracking bound).
    """

    t: np.ndarray
    voltage: np.ndarray
    state: np.ndarray
    pose: np.ndarray
    duration_s: float
    cost: float
    stats: dict
    limits: dict
    active: dict
    scenario: object
    plant: object
    name: str = "OPTIMAL"
    _playback: object = field(default=None, repr=False)

    def playback(self):
        """The voltages run through :func:`rrr_analysis.simulate` open loop (cached): the
        :class:`~rrr_analysis.SimulationResult` of the solution on the plant."""
        if self._playback is None:
            from ..controllers import OpenLoopLaw
            from ..simulation import simulate

            law = OpenLoopLaw(self.voltage)
            law.name = self.name
            self._playback = simulate(self.scenario.replace(duration_s=self.duration_s),
                                      law, self.plant)
        return self._playback

    def metrics(self, transient_s=None) -> dict:
        """The figures of merit of :meth:`SimulationResult.metrics`, of the played-back
        run (which agrees with the prediction to the solver's tolerance)."""
        r = self.playback()
        return r.metrics() if transient_s is None else r.metrics(transient_s)

    def to_pandas(self):
        """The predicted solution as a tidy table: one row per sample, units in the column
        names, in the style of :meth:`SimulationResult.to_pandas`.

        Columns: ``t_s``; the predicted pose ``x_m``, ``y_m``, ``phi_rad``; the voltages
        ``V1_V``, ``V2_V``, ``V3_V`` held from that sample on (NaN on the last sample, from
        which no interval starts); then each plant state by its name and unit
        (``theta_m1_rad``, ``omega_m1_rad_s``, ``i1_A``, ... on the decoupled plant;
        ``xdot_m_s``, ``phidot_rad_s``, ... on the multibody one, whose ``x``, ``y``, ``phi``
        states are ``x_state_m``, ``y_state_m``, ``phi_state_rad`` beside the pose).

        Returns
        -------
        pandas.DataFrame
            ``len(self.t)`` rows.

        Raises
        ------
        ImportError
            If pandas is not installed (it is an optional extra, imported only here).
        """
        import pandas as pd

        units = {"x": "m", "y": "m", "phi": "rad", "xdot": "m_s", "ydot": "m_s",
                 "phidot": "rad_s"}
        n = len(self.t)
        volt = np.full((n, 3), np.nan)
        volt[:min(len(self.voltage), n)] = self.voltage[:n]
        cols = {"t_s": self.t, "x_m": self.pose[:, 0], "y_m": self.pose[:, 1],
                "phi_rad": self.pose[:, 2]}
        cols.update({f"V{k + 1}_V": volt[:, k] for k in range(3)})
        names = getattr(self.plant, "state_names", None) or [
            f"x{j}" for j in range(self.state.shape[1])]
        for j, name in enumerate(names):
            unit = units.get(name) or ("rad" if name.startswith("theta") else "rad_s"
                                       if name.startswith("omega") else "A"
                                       if name.startswith("i") else "")
            col = f"{name}_{unit}" if unit else name
            if col in cols:
                col = f"{name}_state_{unit}"
            cols[col] = self.state[:, j]
        return pd.DataFrame(cols)

    def to_dict(self) -> dict:
        """Summary (no arrays): cost, duration, limits, activity, solver statistics."""
        return {"name": self.name, "duration_s": self.duration_s, "cost": self.cost,
                "limits": dict(self.limits), "active": dict(self.active),
                "stats": dict(self.stats)}

    def plot(self):
        """Voltages and currents against their limits, and the pose against the
        reference: a matplotlib Figure."""
        from matplotlib.figure import Figure

        r = self.playback()
        fig = Figure(figsize=(8, 6), layout="constrained")
        ax = fig.subplots(3, 1, sharex=True)
        ax[0].step(self.t[:-1], self.voltage, where="post")
        for s in (1, -1):
            ax[0].axhline(s * self.limits["v_max_V"], color="k", lw=0.5, ls="--")
        ax[0].set_ylabel("voltage (V)")
        ax[1].plot(r.t, r.current)
        for s in (1, -1):
            ax[1].axhline(s * self.limits["i_max_A"], color="k", lw=0.5, ls="--")
        ax[1].set_ylabel("current (A)")
        ax[2].plot(r.t, r.platform_error_m * 1e3)
        ax[2].set_ylabel("platform error (mm)")
        ax[2].set_xlabel("t (s)")
        fig.suptitle(f"{self.name}: {self.stats.get('solver')} {self.stats.get('status')}")
        return fig


def _by_sample(rows):
    """One Opti constraint of ``rows`` (lower, expression, upper, first sample) with its
    rows ordered sample by sample (within a sample, in the order of ``rows``): interval
    k's gap, then sample k's constraints, the order fatrop's structure detection reads the
    stages from.  One declaration: Opti's cost is per declaration."""
    exprs, keys, lo, hi = [], [], [], []
    for j, (lower, e, upper, first) in enumerate(rows):
        r, c = e.shape
        exprs.append(ca.vec(e))
        sample, row = np.meshgrid(first + np.arange(c), np.arange(r))  # column-major order
        keys.append(np.stack([sample.ravel(order="F"), np.full(r * c, j),
                              row.ravel(order="F")]))
        for out, b in ((lo, lower), (hi, upper)):
            out.append(np.broadcast_to(np.asarray(b, float).reshape(-1, 1), (r, c))
                       .ravel(order="F"))
    order = np.lexsort(np.hstack(keys)[::-1])
    g = ca.vertcat(*exprs)[order.tolist()]
    lo, hi = np.concatenate(lo)[order], np.concatenate(hi)[order]
    return ca.Opti.bounded(lo, g, hi), np.hstack(keys)[1, order] == 0


def _reason(exc) -> str:
    """The line of a solver's error that says why (fatrop's structure check says it in a
    line of its own, before advice on debugging files)."""
    lines = str(exc).splitlines()
    for line in lines:
        if "Fatrop:" in line:
            return line[line.index("Fatrop:"):].split(" Structure is:")[0]
    return lines[-1]


def pose_tie(plant, pose, theta_m):
    """The expressions that tie the poses ``pose`` (3, k) to the motor angles ``theta_m``
    (3, k, at the motor shafts): the difference between the angles and the inverse
    kinematics of the poses in the plant's working mode, modulo whole turns (zero when
    tied), and the chains' reach margins (non-negative when every chain reaches its joint).

    The loop closure alone would let a solver jump to another assembly of the same angles,
    which the robot cannot: the working mode pins the branch.
    """
    from .. import kinematics as kin

    out = kin.model(plant.params).ik.map(pose.shape[1])(pose=pose,
                                                       mode=ca.DM(plant.settings["mode"]))
    d = theta_m / plant.gear_ratio - out["theta"]
    return ca.atan2(ca.sin(d), ca.cos(d)), out["margin"]


def tie_pose_to_joints(opti, plant, pose, theta_m):
    """Constrain the poses ``pose`` (3, k) to those whose inverse kinematics in the plant's
    working mode gives the motor angles ``theta_m`` (see :func:`pose_tie`)."""
    d, margin = pose_tie(plant, pose, theta_m)
    opti.subject_to(d == 0)
    opti.subject_to(ca.vec(margin) >= 0)  # every chain reaches its joint


class ShootingProblem:
    """Multiple shooting over ``n`` intervals of ``dt_s`` on ``plant`` from ``x0``, with the
    load torques ``tau`` (n, 3) known.

    Attributes after construction: ``opti`` (the ``casadi.Opti``), ``X`` (nx, n + 1),
    ``U`` (3, n), ``measurement`` (9, n + 1: theta_m, omega_m, current), ``pose``
    (3, n + 1: the plant's, or for the decoupled plant, whose pose is not a state,
    decision variables whose inverse kinematics in the working mode are the joint angles,
    started at ``pose0``; ``pose=False`` leaves them out, for problems in joint space).
    ``path(X, U, pose)`` (optional) gives constraints of one's own, a list of
    ``(lower, expression, upper, first)`` whose expression's columns are samples from
    ``first`` on, declared with those samples' own (so that fatrop finds the stages;
    constraints added to ``opti`` afterwards count as the last sample's).
    ``gauss_newton=True``: the plant's :meth:`~Plant.shooting_step` (for the multibody
    plant, with its compiled Jacobian) and, for IPOPT, the objective's Hessian for the
    Lagrangian's (for a tracking objective; fatrop needs the exact one); by default the
    exact Hessian (for the multibody plant, by CasADi's derivatives of its step, on its
    virtual machine).
    """

    def __init__(self, plant, dt_s, n, x0, tau, limits, substeps=None, pose=True,
                 pose0=None, path=None, gauss_newton=False):
        symp = plant.symbolic_step(dt_s, substeps)
        self.plant, self.dt_s, self.n, self.limits = plant, float(dt_s), int(n), limits
        self.symbolic = symp
        opti = self.opti = ca.Opti()
        nx = symp.step.size1_in("x")
        free_pose = not plant.measures_pose and pose
        # Stage by stage: the variables (x_k, u_k, the pose of sample k), and the rows of the
        # constraints (each interval's gap, then its sample's constraints), in the order
        # fatrop's structure detection reads the stages from (IPOPT does not mind).  One
        # variable and one constraint for Opti, whose cost is per declaration.
        sizes = [nx + 3 * (k < n) + 3 * free_pose for k in range(n + 1)]
        first = np.concatenate([[0], np.cumsum(sizes)])
        Z = opti.variable(int(first[-1]))

        def pick(rows, offset, count):  # (rows, count) of the stages' slices of Z
            at = first[:count, None] + np.reshape(offset, (-1, 1)) + np.arange(rows)
            return ca.reshape(Z[at.ravel().tolist()], rows, count)

        X, U = pick(nx, 0, n + 1), pick(3, nx, n)
        self.X, self.U = X, U
        m = symp.measure.map(n + 1)(X, ca.DM.zeros(3, n + 1))
        self.measurement = m[0]
        self.gauss_newton = bool(gauss_newton)
        exact = getattr(plant, "shooting_second_derivatives", True)
        step = (plant.shooting_step(dt_s, substeps) if gauss_newton or exact
                else symp.step).map(n)
        u = ca.vertcat(U, ca.DM(np.asarray(tau, dtype=float).T))
        gap = X[:, 1:] - step(X[:, :-1], u, ca.repmat(ca.DM(symp.constants), 1, n))
        # (lower, expression, upper, first sample): the expression's columns are samples
        rows = [(0, gap, 0, 0), (x0, X[:, 0], x0, 0)]
        if plant.measures_pose:
            self.pose = m[1]
        elif not pose:  # a problem in joint space: no pose variables
            self.pose = ca.DM.zeros(3, n + 1)
        else:
            # the pose is not a state: variables whose inverse kinematics in the plant's
            # working mode gives the joint angles (see pose_tie)
            self.pose = pick(3, np.array(sizes) - 3, n + 1)
            d, margin = pose_tie(plant, self.pose, X[0:3, :])
            rows.append((0, d, 0, 0))
            rows.append((0, margin, np.inf, 0))  # every chain reaches its joint
            if pose0 is None:
                raise ConfigError("pose0: the decoupled plant's pose variables need a start "
                                  "(the pose of x0)")
            opti.set_initial(self.pose, np.tile(np.asarray(pose0, float)[:, None], n + 1))
        v, i, w = limits["v_max_V"], limits["i_max_A"], limits["omega_max_rad_s"]
        self._bounds = {"v_max_V": (U, v), "i_max_A": (self.measurement[6:9, :], i),
                        "omega_max_rad_s": (self.measurement[3:6, :], w)}
        rows += [(-v, U, v, 0), (-i, self.measurement[6:9, :], i, 0),
                 (-w, self.measurement[3:6, :], w, 0)]
        rows += list(path(X, U, self.pose)) if path is not None else []
        constraint, self._equality = _by_sample(rows)
        opti.subject_to(constraint)

    def initial_guess(self, states, voltages, poses=None):
        """Start the solver from a trajectory (states (n + 1, nx), voltages (n, 3))."""
        self.opti.set_initial(self.X, np.asarray(states).T)
        self.opti.set_initial(self.U, np.asarray(voltages).T)
        if not self.plant.measures_pose and poses is not None:
            self.opti.set_initial(self.pose, np.asarray(poses).T)

    def solve(self, solver="ipopt", options=None):
        """Solve; returns (states, voltages, poses, cost, stats, active).

        Raises
        ------
        OCPInfeasibleError, OCPSolveError
        """
        if solver not in SOLVERS:
            raise ConfigError(f"solver = {solver!r}: choose from {', '.join(SOLVERS)}")
        opts = {"print_time": False, "expand": bool(getattr(self.plant, "expandable", False))}
        gauss_newton = self.gauss_newton
        if solver == "ipopt":
            opts.update({"ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
                         "ipopt.constr_viol_tol": 1e-10, "ipopt.max_iter": 2000})
            if gauss_newton and "ipopt.hessian_approximation" not in (options or {}):
                opts["hess_lag"] = self._objective_hessian()
        elif gauss_newton:
            raise OCPSolveError(f"{solver} could not solve this problem: it needs the exact "
                                "Hessian of the Lagrangian, and this problem has the "
                                f"Gauss-Newton one (the {self.plant.name} plant's step "
                                "with its compiled Jacobian)", "not started")
        else:
            opts.update({"structure_detection": "auto", "fatrop.print_level": 0,
                         "fatrop.tol": 1e-10})
            gaps = self._equality
            if gaps is not None:  # which rows are gaps (constraints added since are not)
                opts["equality"] = gaps.tolist() + [False] * (self.opti.ng - gaps.size)
        opts.update(options or {})
        self.opti.solver(solver, opts)
        stopped = []

        def on_iteration(_):  # Ctrl-C or SIGTERM ends a long solve now, not at its end
            try:
                _interrupt.check()
            except KeyboardInterrupt as exc:
                stopped.append(exc)
                raise

        if solver == "ipopt":
            self.opti.callback(on_iteration)
        start = time.perf_counter()
        try:
            sol = self.opti.solve()
            ok, values = True, sol.value
        except RuntimeError as exc:
            if stopped:  # the solver stopped because of the signal
                raise stopped[0] from None
            ok, values = False, self.opti.debug.value
            try:
                self.opti.stats()
            except RuntimeError:  # the solver did not even start (e.g. fatrop refusing
                # a problem whose constraints are not ordered by interval)
                raise OCPSolveError(f"{solver} could not solve this problem: "
                                    f"{_reason(exc)}", "not started") from None
        wall = time.perf_counter() - start
        raw = self.opti.stats()
        status = str(raw.get("return_status", raw.get("unified_return_status", "unknown")))
        stats = {"solver": solver, "status": status,
                 "iterations": int(raw.get("iter_count", -1)), "wall_s": wall}
        active = self._active(values)
        if not ok or not raw.get("success", ok):
            kind = OCPInfeasibleError if "nfeasib" in status else OCPSolveError
            raise kind(f"{solver}: {status} after {stats['iterations']} iterations "
                       f"(limits at their bound: {active})", status, stats, active)
        states = np.asarray(values(self.X)).T
        voltages = np.asarray(values(self.U)).T.reshape(self.n, 3)
        poses = np.asarray(values(self.pose)).T
        return states, voltages, poses, float(values(self.opti.f)), stats, active

    def _objective_hessian(self):
        """Gauss-Newton: the Hessian of the Lagrangian approximated by the objective's own
        (exact for the constraints' linear part; for a tracking objective, a sum of squares
        of states, the standard approximation), for a step without second derivatives."""
        opti = self.opti
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", opti.ng)
        hess = ca.triu(ca.hessian(opti.f, opti.x)[0])
        return ca.Function("nlp_hess_l", [opti.x, opti.p, lam_f, lam_g], [lam_f * hess],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])

    def _active(self, values):
        from .constraints import floor_activity

        out = {}
        for key, (expr, bound) in self._bounds.items():
            a = np.abs(np.asarray(values(expr), dtype=float))
            out[key] = float(np.mean(a >= bound * (1 - 1e-6)))
        out.update(floor_activity(values, getattr(self, "_floors", {})))
        return out

    # -- constraints on the pose (see .constraints) ------------------------------------
    def _pose_for(self, what):
        if isinstance(self.pose, ca.DM):
            raise ConfigError(f"{what}: this problem has no pose (built with pose=False)")
        return self.pose

    def add_singularity_margin(self, delta_I=None, delta_II=None, at=None) -> dict:
        """Keep every node's pose ``delta_II`` from a type II and ``delta_I`` from a type
        I singularity, on the side of ``at`` (default: the first node's initial guess);
        see :func:`.constraints.add_singularity_margin`.  ``active`` reports them."""
        from .constraints import add_singularity_margin

        floors = add_singularity_margin(self.opti, self._pose_for("singularity margin"),
                                        self.plant.params, self.plant.settings["mode"],
                                        delta_I, delta_II, at)
        self._floors = {**getattr(self, "_floors", {}), **floors}
        return floors

    def keep_in_workspace(self) -> dict:
        """Every chain reaches at every node (reach margin >= 0); ``active`` reports it as
        ``'workspace'``.  The decoupled plant's pose variables already have it (their
        inverse kinematics needs it): only the activity is added for them.  Add
        :func:`.constraints.workspace_guard` to the objective to keep the solver's
        iterates inside too."""
        from .constraints import _reach, keep_in_workspace

        pose = self._pose_for("workspace")
        if self.plant.measures_pose:
            floors = keep_in_workspace(self.opti, pose, self.plant.params,
                                       self.plant.settings["mode"])
        else:  # a second copy of the same constraints would make them degenerate
            floors = {"workspace": (_reach(pose, self.plant.params), 0.0)}
        self._floors = {**getattr(self, "_floors", {}), **floors}
        return floors
