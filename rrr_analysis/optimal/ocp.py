"""Discrete-time optimal control problems on the toolkit's own plants.

The transcription is multiple shooting with the very step functions the simulator uses
(:meth:`Plant.symbolic_step`: the decoupled motors' exact ZOH, the multibody plant's RK4
substeps), voltages held over each interval, so that an optimal voltage sequence played
back through :func:`rrr_analysis.simulate` (with :class:`~rrr_analysis.OpenLoopLaw`)
reproduces the predicted trajectory to the solver's tolerance.  Problems are declared with
CasADi's ``Opti`` and solved with IPOPT (default).  fatrop is accepted as a solver name,
but the transcription declares its constraints by kind, not interval by interval, so
fatrop's structure detection refuses it (an :class:`OCPSolveError`): ordering them by
interval is the next step.

Limits (``limits``: any of ``v_max_V``, ``i_max_A``, ``omega_max_rad_s``): |V| <= v_max,
|i| <= i_max, |omega_m| <= omega_max at every sample; the defaults are the scenario's
``control.v_max_V`` and the motor's ``i_max_A`` and ``omega_max_rad_s``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import ConfigError

__all__ = ["OCPSolveError", "OCPInfeasibleError", "OCPResult", "LIMIT_KEYS", "resolve_limits",
           "ShootingProblem", "SOLVERS", "tie_pose_to_joints"]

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


def tie_pose_to_joints(opti, plant, pose, theta_m):
    """Constrain the poses ``pose`` (3, k) to be those whose inverse kinematics in the
    plant's working mode gives the motor angles ``theta_m`` (3, k, at the motor shafts),
    modulo whole turns, with every chain reaching its platform joint.

    The loop closure alone would let the solver jump to another assembly of the same
    angles, which the robot cannot: the working mode pins the branch.
    """
    from .. import kinematics as kin

    k = pose.shape[1]
    out = kin.model(plant.params).ik.map(k)(pose=pose, mode=ca.DM(plant.settings["mode"]))
    d = theta_m / plant.gear_ratio - out["theta"]
    opti.subject_to(ca.atan2(ca.sin(d), ca.cos(d)) == 0)
    opti.subject_to(ca.vec(out["margin"]) >= 0)  # every chain reaches its joint


class ShootingProblem:
    """Multiple shooting over ``n`` intervals of ``dt_s`` on ``plant`` from ``x0``, with the
    load torques ``tau`` (n, 3) known.

    Attributes after construction: ``opti`` (the ``casadi.Opti``), ``X`` (nx, n + 1),
    ``U`` (3, n), ``measurement`` (9, n + 1: theta_m, omega_m, current), ``pose``
    (3, n + 1: the plant's, or for the decoupled plant, whose pose is not a state,
    decision variables whose inverse kinematics in the working mode are the joint angles,
    started at ``pose0``; ``pose=False`` leaves them out, for problems in joint space).
    """

    def __init__(self, plant, dt_s, n, x0, tau, limits, substeps=None, pose=True,
                 pose0=None):
        symp = plant.symbolic_step(dt_s, substeps)
        self.plant, self.dt_s, self.n, self.limits = plant, float(dt_s), int(n), limits
        self.symbolic = symp
        opti = self.opti = ca.Opti()
        nx = symp.step.size1_in("x")
        X, U = opti.variable(nx, n + 1), opti.variable(3, n)
        self.X, self.U = X, U
        opti.subject_to(X[:, 0] == ca.DM(x0))
        step = symp.step.map(n)
        u = ca.vertcat(U, ca.DM(np.asarray(tau, dtype=float).T))
        opti.subject_to(X[:, 1:] == step(X[:, :-1], u, ca.repmat(ca.DM(symp.constants), 1, n)))
        m = symp.measure.map(n + 1)(X, ca.DM.zeros(3, n + 1))
        self.measurement = m[0]
        if plant.measures_pose:
            self.pose = m[1]
        elif not pose:  # a problem in joint space: no pose variables
            self.pose = ca.DM.zeros(3, n + 1)
        else:
            if pose0 is None:
                raise ConfigError("pose0: the decoupled plant's pose variables need a start "
                                  "(the pose of x0)")
            # the pose is not a state: variables whose IK gives the joint angles
            self.pose = opti.variable(3, n + 1)
            tie_pose_to_joints(opti, plant, self.pose, X[0:3, :])
            opti.set_initial(self.pose, np.tile(np.asarray(pose0, float)[:, None], n + 1))
        v, i, w = limits["v_max_V"], limits["i_max_A"], limits["omega_max_rad_s"]
        self._bounds = {"v_max_V": (U, v), "i_max_A": (self.measurement[6:9, :], i),
                        "omega_max_rad_s": (self.measurement[3:6, :], w)}
        opti.subject_to(opti.bounded(-v, U, v))
        opti.subject_to(opti.bounded(-i, self.measurement[6:9, :], i))
        opti.subject_to(opti.bounded(-w, self.measurement[3:6, :], w))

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
        if solver == "ipopt":
            opts.update({"ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
                         "ipopt.constr_viol_tol": 1e-10, "ipopt.max_iter": 2000})
        else:
            opts.update({"structure_detection": "auto", "fatrop.print_level": 0,
                         "fatrop.tol": 1e-10})
        opts.update(options or {})
        self.opti.solver(solver, opts)
        start = time.perf_counter()
        try:
            sol = self.opti.solve()
            ok, values = True, sol.value
        except RuntimeError as exc:
            ok, values = False, self.opti.debug.value
            try:
                self.opti.stats()
            except RuntimeError:  # the solver did not even start (e.g. fatrop refusing
                # a problem whose constraints are not ordered by interval)
                raise OCPSolveError(f"{solver} could not solve this problem: "
                                    f"{str(exc).splitlines()[-1]}", "not started") from None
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

    def _active(self, values):
        out = {}
        for key, (expr, bound) in self._bounds.items():
            a = np.abs(np.asarray(values(expr), dtype=float))
            out[key] = float(np.mean(a >= bound * (1 - 1e-6)))
        return out
