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

Limits (``limits``: any of ``v_max_V``, ``i_max_A``, ``omega_max_rad_s``): ``|V|`` <= v_max,
``|i|`` <= i_max, ``|omega_m|`` <= omega_max at every sample; the defaults are the scenario's
``control.v_max_V`` and the motor's ``i_max_A`` and ``omega_max_rad_s``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .. import _interrupt
from ..errors import ConfigError
from ..results import check_plot_kind

__all__ = ["OCPSolveError", "OCPInfeasibleError", "OCPResult", "LIMIT_KEYS", "resolve_limits",
           "ShootingProblem", "SOLVERS", "pose_tie", "tie_pose_to_joints"]

#: The limits a problem may set, keys of ``limits`` (see :func:`resolve_limits`): the
#: amplifier's voltage ``|V|`` <= v_max [V], the motor current ``|i|`` <= i_max [A] and the motor
#: speed ``|omega_m|`` <= omega_max [rad/s], at every sample.
LIMIT_KEYS = ("v_max_V", "i_max_A", "omega_max_rad_s")
#: The NLP solvers a problem may use (the ``solver`` argument): ``'ipopt'`` (the default)
#: and ``'fatrop'`` (structure-exploiting; needs the exact Hessian and stage-ordered
#: constraints, see the module).
SOLVERS = ("ipopt", "fatrop")


class OCPSolveError(RuntimeError):
    """The NLP solver did not converge on an optimal-control problem.

    Every solve of :mod:`rrr_analysis.optimal` raises it (or its subclass
    :class:`OCPInfeasibleError`) rather than return an unconverged result; it is also
    raised when the solver refuses the problem before starting (``status='not started'``:
    e.g. fatrop on a problem without the exact Hessian, or with constraints that couple
    samples).

    Parameters
    ----------
    message : str
        What failed: the solver, its status, the limits at their bound.
    status : str or None, optional
        The solver's return status (IPOPT's ``'Maximum_Iterations_Exceeded'``, ...;
        ``'not started'`` when it refused the problem).  Default None.
    stats : dict or None, optional
        The solver's statistics: ``solver``, ``status``, ``iterations``, ``wall_s`` [s]
        (:func:`~rrr_analysis.optimal.point_to_point`'s search: ``trials``).  Default None
        (an empty dict).
    active : dict or None, optional
        Per limit (``v_max_V``, ``i_max_A``, ``omega_max_rad_s``, and any margin), the
        fraction [-] of its constraints at the bound at the last iterate: which limits
        stopped the solver.  Default None (an empty dict).

    Attributes
    ----------
    status : str or None
        As given.
    stats : dict
        As given, ``{}`` for None.
    active : dict
        As given, ``{}`` for None.

    See Also
    --------
    OCPInfeasibleError : The subclass for a problem without a solution.

    Examples
    --------
    A voltage-limited motor cannot move the platform 50 mm in 3 ms:

    >>> import casadi as ca
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> from rrr_analysis.optimal import OCPSolveError, ShootingProblem, resolve_limits
    >>> plant = rrr.make_plant("decoupled")
    >>> limits = resolve_limits(None, plant.params.motor, 24.0)
    >>> x0 = plant.rest_state((0.5, 0.35, 0.0))
    >>> prob = ShootingProblem(plant, 0.001, 3, x0, np.zeros((3, 3)), limits,
    ...                        pose0=(0.5, 0.35, 0.0))
    >>> prob.opti.subject_to(prob.pose[:, 3] == ca.DM([0.55, 0.35, 0.0]))
    >>> prob.opti.minimize(ca.sumsqr(prob.U))
    >>> try:
    ...     prob.solve()
    ... except OCPSolveError as exc:
    ...     print(type(exc).__name__, exc.status, exc.active["i_max_A"])
    OCPInfeasibleError Infeasible_Problem_Detected 0.25
    """

    def __init__(self, message, status=None, stats=None, active=None):
        super().__init__(message)
        self.status, self.stats, self.active = status, stats or {}, active or {}


class OCPInfeasibleError(OCPSolveError):
    """The problem has no solution within its limits, as the solver reports it.

    A subclass of :class:`OCPSolveError`, raised when the solver's status says
    infeasible (IPOPT's ``'Infeasible_Problem_Detected'``; for
    :func:`~rrr_analysis.optimal.point_to_point`'s minimum time, no feasible duration
    found).  The usual cause is a duration too short for the limits; ``active`` says which
    limits were at their bound.

    Parameters
    ----------
    message : str
        What failed: the solver, its status, the limits at their bound.
    status : str or None, optional
        The solver's return status.  Default None.
    stats : dict or None, optional
        The solver's statistics (``solver``, ``status``, ``iterations``, ``wall_s``
        [s]).  Default None (an empty dict).
    active : dict or None, optional
        Per limit, the fraction [-] of its constraints at the bound at the last iterate.
        Default None (an empty dict).

    Examples
    --------
    Catch it before the general :class:`OCPSolveError`: a move of 10 mm in 3 ms at the
    paper's 24 V is infeasible.

    >>> import rrr_analysis as rrr
    >>> from rrr_analysis.optimal import OCPInfeasibleError, OCPSolveError, point_to_point
    >>> try:
    ...     point_to_point((0.5, 0.35, 0.0), (0.51, 0.35, 0.0), duration_s=0.003,
    ...                    intervals=3)
    ... except OCPInfeasibleError as exc:
    ...     print("too short:", exc.status)
    ... except OCPSolveError as exc:
    ...     print("solver failed:", exc.status)
    too short: Infeasible_Problem_Detected
    """


def resolve_limits(limits, motor, v_max_V) -> dict:
    """Merge a problem's limits over the defaults of the motor and the amplifier.

    The limits bound every sample of a problem: ``|V|`` <= ``v_max_V``, ``|i|`` <= ``i_max_A``,
    ``|omega_m|`` <= ``omega_max_rad_s`` (motor-side current and speed).

    Parameters
    ----------
    limits : dict or None
        Any of :data:`~rrr_analysis.optimal.ocp.LIMIT_KEYS` (``v_max_V`` [V], ``i_max_A``
        [A], ``omega_max_rad_s`` [rad/s]) -> a positive number; None or ``{}`` keeps every
        default.
    motor : Motor
        The motor (:class:`rrr_analysis.Motor`, e.g. ``plant.params.motor``) whose
        ``i_max_A`` and ``omega_max_rad_s`` are the defaults.
    v_max_V : float
        The default voltage limit [V] (a scenario's ``control.v_max_V``, the amplifier's
        saturation: 24 V in the paper's scenarios).

    Returns
    -------
    dict
        All three keys of :data:`~rrr_analysis.optimal.ocp.LIMIT_KEYS` -> float, in their
        units ([V], [A], [rad/s]).

    Raises
    ------
    ConfigError
        For an unknown key or a limit that is not a positive finite number.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> from rrr_analysis.optimal import resolve_limits
    >>> motor = rrr.RobotParams.paper().motor
    >>> lim = resolve_limits({"i_max_A": 3}, motor, 24.0)
    >>> lim["v_max_V"], lim["i_max_A"], round(lim["omega_max_rad_s"], 2)
    (24.0, 3.0, 1047.2)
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
    """An optimal open-loop solution: voltages, predicted trajectory, solver statistics.

    Returned by :func:`~rrr_analysis.optimal.best_tracking`,
    :func:`~rrr_analysis.optimal.point_to_point` and (as its subclass
    :class:`~rrr_analysis.optimal.TimeOptimalResult`)
    :func:`~rrr_analysis.optimal.time_optimal`.  The voltages are held over each of the
    ``n`` intervals (zero-order hold); :meth:`playback` runs them through
    :func:`rrr_analysis.simulate` open loop, which reproduces the prediction to the
    solver's tolerance.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times, shape (n + 1,) [s], from 0.
    voltage : numpy.ndarray
        Motor voltages held over each interval, shape (n, 3) [V].
    state : numpy.ndarray
        Predicted plant states, shape (n + 1, nx), in the plant's ``state_names`` order
        (decoupled: theta_m [rad], omega_m [rad/s], i [A] of the three motors; multibody:
        x, y [m], phi [rad], their rates [m/s], [rad/s], and the currents [A]).
    pose : numpy.ndarray
        Predicted platform poses (x [m], y [m], phi [rad]), shape (n + 1, 3).
    duration_s : float
        The horizon, n times the sample time [s].
    cost : float
        The objective at the optimum, in the problem's unit: the mean square platform
        error [mm^2] for the tracking bound, the copper loss [J] for a minimum-energy move,
        the duration [s] for a minimum time.
    stats : dict
        The solver's statistics: ``solver``, ``status``, ``iterations``, ``wall_s`` [s]
        (and what the problem adds: ``energy_J``, the minimum-time search's ``trials``).
    limits : dict
        The limits the solution respects (:func:`resolve_limits`' keys; a move's
        singularity margins ``delta_I``, ``delta_II`` too).
    active : dict
        Per limit or margin, the fraction [-] of its constraints at the bound (within 1e-6
        relative): 0 where the limit never binds.
    scenario : Scenario
        The scenario :meth:`playback` runs (its ``dt_s`` the sample time, its
        ``control.v_max_V`` the voltage limit).
    plant : Plant
        The plant the problem was posed on, which :meth:`playback` runs.
    name : str, optional
        The problem's name, the law's name in the playback (default ``'OPTIMAL'``, the
        tracking bound; ``'P2P-ENERGY'``, ``'P2P-TIME'``, ``'TIME-OPTIMAL'``).

    Examples
    --------
    The tracking bound on the first half second of the paper's case 2 (the platform starts
    30 mm off the reference):

    >>> import rrr_analysis as rrr
    >>> sc = rrr.get_scenario("2").replace(duration_s=0.5)
    >>> res = rrr.optimal.best_tracking(sc)
    >>> res.voltage.shape, res.pose.shape, res.stats["status"]
    ((50, 3), (51, 3), 'Solve_Succeeded')
    >>> round(res.metrics()["rms_platform_error_mm"], 3)
    4.201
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
    _playback: object = field(default=None, init=False, repr=False)

    def playback(self):
        """Run the optimal voltages through :func:`rrr_analysis.simulate` open loop.

        The voltages drive ``plant`` on ``scenario`` with an
        :class:`~rrr_analysis.OpenLoopLaw` named ``name``; the run is computed once
        and cached.

        Returns
        -------
        SimulationResult
            The simulated run (:class:`rrr_analysis.SimulationResult`), which agrees with
            ``pose`` and ``state`` to the solver's tolerance.
        """
        if self._playback is None:
            from ..controllers import OpenLoopLaw
            from ..simulation import simulate

            law = OpenLoopLaw(self.voltage)
            law.name = self.name
            self._playback = simulate(self.scenario.replace(duration_s=self.duration_s),
                                      law, self.plant)
        return self._playback

    def metrics(self, transient_s=None) -> dict:
        """Compute the figures of merit of the played-back run.

        Parameters
        ----------
        transient_s : float or None, optional
            The transient excluded from ``max_platform_error_after_transient_mm`` [s];
            None (default) takes :meth:`rrr_analysis.SimulationResult.metrics`' own
            default.

        Returns
        -------
        dict
            :meth:`rrr_analysis.SimulationResult.metrics` of :meth:`playback`
            (``rms_platform_error_mm``, ``energy_J``, ``max_voltage_V``, ...: the units
            are in the keys).
        """
        r = self.playback()
        return r.metrics() if transient_s is None else r.metrics(transient_s)

    def to_pandas(self):
        """Tabulate the predicted solution: one row per sample, units in the column names.

        In the style of :meth:`rrr_analysis.SimulationResult.to_pandas`.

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
        """Summarize the solution without its arrays, for JSON.

        Returns
        -------
        dict
            ``name``, ``duration_s`` [s], ``cost`` (the problem's unit), ``limits``,
            ``active`` and ``stats`` (copies of the result's dicts).
        """
        return {"name": self.name, "duration_s": self.duration_s, "cost": self.cost,
                "limits": dict(self.limits), "active": dict(self.active),
                "stats": dict(self.stats)}

    #: what :meth:`plot` draws: the solution against its limits, or a view of the playback
    PLOT_KINDS = ("solution", "tracking", "errors", "voltages", "currents")

    def to_timeresponse(self):
        """Return the played-back run as a python-control ``TimeResponseData``.

        The prediction and its playback through :func:`rrr_analysis.simulate` agree (the
        problem is posed on the simulator's own step); this is
        :meth:`rrr_analysis.SimulationResult.to_timeresponse` of :meth:`playback`, with the
        same trace and signal labels as a controller's run.

        Returns
        -------
        control.TimeResponseData
            Outputs, inputs and states of the playback, labelled.
        """
        return self.playback().to_timeresponse()

    def plot(self, kind="solution", ax=None):
        """Plot the solution against its limits, or one view of its playback.

        Parameters
        ----------
        kind : {"solution", "tracking", "errors", "voltages", "currents"}, optional
            ``"solution"`` (default): three panels over time, the held voltages [V] with
            the ``v_max_V`` limit dashed, the played-back currents [A] with ``i_max_A``,
            and the played-back platform error from the scenario's reference [mm]. The
            other kinds are :meth:`rrr_analysis.SimulationResult.plot` of
            :meth:`playback`.
        ax : matplotlib.axes.Axes, optional
            For the playback's kinds: draw on these axes (``"solution"`` draws a figure of
            its own and refuses ``ax``).

        Returns
        -------
        matplotlib.figure.Figure
            A figure outside pyplot (save it with ``fig.savefig``).

        Raises
        ------
        ValueError
            For a kind not in :attr:`PLOT_KINDS`, or ``ax`` with ``"solution"``.
        """
        check_plot_kind(kind, self.PLOT_KINDS)
        if kind != "solution":
            return self.playback().plot(kind, ax=ax)
        if ax is not None:
            raise ValueError("plot kind 'solution' draws three panels of its own: ax must "
                             "be None")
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
    """Multiple-shooting transcription on a plant's own step, for problems of your own.

    ``n`` intervals of ``dt_s`` on ``plant`` from ``x0``, the voltages held over each
    interval and the load torques ``tau`` known, declared on a ``casadi.Opti`` stage by
    stage (see the module).  The dynamics are the plant's own discrete step (the decoupled
    motors' exact ZOH of the paper's eqs. (5)-(6), the multibody plant's RK4 substeps),
    so a solution played back through :func:`rrr_analysis.simulate` reproduces the
    prediction to the solver's tolerance.  The constructor adds the dynamics, the start
    and the limits (``|V|`` <= ``v_max_V``, ``|i|`` <= ``i_max_A``, ``|omega_m|`` <=
    ``omega_max_rad_s`` at every sample); add the objective (``prob.opti.minimize``), the
    end conditions and any constraint of your own, then :meth:`solve`.

    Parameters
    ----------
    plant : Plant
        The plant (:func:`rrr_analysis.make_plant`): its step is the dynamics.
    dt_s : float
        The interval, the sample time of the playback [s].
    n : int
        Number of intervals (the horizon is ``n * dt_s``).
    x0 : array_like
        The start state, shape (nx,), in the plant's ``state_names`` order and units
        (``plant.rest_state(pose)`` for a start at rest) [rad, rad/s, A on the decoupled
        plant].
    tau : array_like
        The load torques tau_L at the motor shafts over each interval, shape (n, 3) [N m]
        (the disturbance, known; zeros for none).
    limits : dict
        The limits, from :func:`resolve_limits` (all three keys, [V], [A], [rad/s]).
    substeps : int or None, optional
        RK4 substeps per interval of the multibody plant (default None: the plant's
        default for ``dt_s``); ignored by the decoupled plant's exact step.
    pose : bool, optional
        For the decoupled plant, whose pose is not a state: True (default) adds pose
        decision variables tied to the motor angles by the inverse kinematics in the
        working mode (the paper's eq. (1), which pins the assembly branch); False leaves
        them out, for problems in joint space (``pose`` is then zeros).
    pose0 : array_like or None, optional
        The pose of ``x0`` (x [m], y [m], phi [rad]), shape (3,): the initial guess of
        the decoupled plant's pose variables, required with ``pose=True`` there (default
        None).
    path : callable or None, optional
        ``path(X, U, pose)`` -> a list of ``(lower, expression, upper, first)``:
        constraints of your own, the expression's columns being samples from ``first``
        on; declared with those samples' rows, so that fatrop finds the stages
        (constraints added to ``opti`` later count as the last sample's).  Default
        None.
    gauss_newton : bool, optional
        True: the plant's :meth:`~rrr_analysis.Plant.shooting_step` (the multibody
        plant's with its compiled Jacobian) and, for IPOPT, the objective's Hessian in
        place of the Lagrangian's (right for a tracking objective; fatrop then refuses
        the problem).  False (default): the exact Hessian.

    Attributes
    ----------
    opti : casadi.Opti
        The problem: add the objective and constraints to it.
    X : casadi.MX
        The states, shape (nx, n + 1), in the plant's units.
    U : casadi.MX
        The voltages, shape (3, n) [V].
    measurement : casadi.MX
        Motor angles [rad], speeds [rad/s] and currents [A] at the samples, shape
        (9, n + 1) (rows 0-2, 3-5, 6-8).
    pose : casadi.MX or casadi.DM
        Platform poses (x [m], y [m], phi [rad]), shape (3, n + 1): the multibody plant's
        states, the decoupled plant's pose variables (zeros with ``pose=False``).
    symbolic : SymbolicPlant
        The plant's symbolic step (``plant.symbolic_step(dt_s, substeps)``).
    plant, dt_s, n, limits
        As given (``dt_s`` [s] a float, ``n`` an int).

    Raises
    ------
    ConfigError
        With ``pose=True`` on the decoupled plant and no ``pose0``.

    Examples
    --------
    The minimum-voltage rest-to-rest move of 10 mm in 0.1 s on the decoupled plant, clear
    of the singularities:

    >>> import casadi as ca
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> from rrr_analysis.optimal import ShootingProblem, resolve_limits
    >>> plant = rrr.make_plant("decoupled")
    >>> limits = resolve_limits(None, plant.params.motor, 24.0)
    >>> start, n = (0.5, 0.35, 0.0), 10
    >>> prob = ShootingProblem(plant, 0.01, n, plant.rest_state(start), np.zeros((n, 3)),
    ...                        limits, pose0=start)
    >>> prob.opti.subject_to(prob.pose[:, n] == ca.DM([0.51, 0.35, 0.0]))
    >>> prob.opti.subject_to(prob.measurement[3:9, n] == 0)  # at rest: no speed, no current
    >>> sorted(prob.add_singularity_margin(0.05, 0.05, at=start))
    ['delta_I', 'delta_II']
    >>> prob.opti.minimize(ca.sumsqr(prob.U))
    >>> states, voltages, poses, cost, stats, active = prob.solve()
    >>> states.shape, voltages.shape, stats["status"]
    ((11, 9), (10, 3), 'Solve_Succeeded')
    >>> np.round(poses[-1], 4).tolist(), round(cost, 4)
    ([0.51, 0.35, 0.0], 0.0259)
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
        """Start the solver from a trajectory (the initial guess of the variables).

        Parameters
        ----------
        states : array_like
            States at the samples, shape (n + 1, nx), in the plant's units (decoupled:
            [rad], [rad/s], [A]).
        voltages : array_like
            Voltages over the intervals, shape (n, 3) [V].
        poses : array_like or None, optional
            Poses (x [m], y [m], phi [rad]) at the samples, shape (n + 1, 3): the guess of
            the decoupled plant's pose variables (default None keeps ``pose0``; ignored
            where the pose is a state).
        """
        self.opti.set_initial(self.X, np.asarray(states).T)
        self.opti.set_initial(self.U, np.asarray(voltages).T)
        if not self.plant.measures_pose and poses is not None:
            self.opti.set_initial(self.pose, np.asarray(poses).T)

    def solve(self, solver="ipopt", options=None):
        """Solve the problem with IPOPT or fatrop.

        Parameters
        ----------
        solver : {"ipopt", "fatrop"}, optional
            The NLP solver (:data:`~rrr_analysis.optimal.ocp.SOLVERS`; default ``'ipopt'``,
            at tolerance 1e-10).
        options : dict or None, optional
            Options for ``casadi.Opti.solver`` over the defaults (e.g.
            ``{"ipopt.max_iter": 100}``).  Default None.

        Returns
        -------
        states : numpy.ndarray
            Shape (n + 1, nx), in the plant's units.
        voltages : numpy.ndarray
            Shape (n, 3) [V], held over each interval.
        poses : numpy.ndarray
            Shape (n + 1, 3) (x [m], y [m], phi [rad]).
        cost : float
            The objective at the optimum (its own unit).
        stats : dict
            ``solver``, ``status``, ``iterations``, ``wall_s`` [s].
        active : dict
            Per limit (and per floor added by :meth:`add_singularity_margin`,
            :meth:`keep_in_workspace`), the fraction [-] of its constraints at the bound.

        Raises
        ------
        ConfigError
            For a solver not in :data:`~rrr_analysis.optimal.ocp.SOLVERS`.
        OCPInfeasibleError
            When the solver reports the problem infeasible.
        OCPSolveError
            When it does not converge otherwise, or refuses the problem (fatrop with
            ``gauss_newton=True`` or constraints that couple samples).
        KeyboardInterrupt
            On Ctrl-C (or SIGTERM under the command-line tools) during an IPOPT solve.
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
        """Keep every sample's pose away from the type I and type II singularities.

        ``s_II det_A_n >= delta_II`` and ``s_I det_B_n >= delta_I`` at every sample, ``s``
        the signs of the normalized determinants at ``at``; see
        ``rrr_analysis.optimal.constraints.add_singularity_margin``.  The result's
        ``active`` reports them as ``'delta_II'`` and ``'delta_I'``.

        Parameters
        ----------
        delta_I : float or None, optional
            Margin on the normalized ``|det B_n|`` (type I, the chains' elbow angles) [-];
            None (default) leaves it out.
        delta_II : float or None, optional
            Margin on the normalized ``|det A_n|`` (type II) [-]; None (default) leaves it out.
        at : array_like or None, optional
            A pose (x [m], y [m], phi [rad]) on the side of both loci that the motion
            keeps, shape (3,) (default None: the first sample's initial guess).

        Returns
        -------
        dict
            The floors added, ``{'delta_II': (expression, bound), 'delta_I': (...)}``.

        Raises
        ------
        ConfigError
            For a negative margin, an ``at`` on a locus, or a problem built with
            ``pose=False``.
        """
        from .constraints import add_singularity_margin

        floors = add_singularity_margin(self.opti, self._pose_for("singularity margin"),
                                        self.plant.params, self.plant.settings["mode"],
                                        delta_I, delta_II, at)
        self._floors = {**getattr(self, "_floors", {}), **floors}
        return floors

    def keep_in_workspace(self) -> dict:
        """Keep every sample's pose inside the workspace: each chain's reach margin >= 0.

        The result's ``active`` reports it as ``'workspace'``.  The decoupled plant's pose
        variables already have it (their inverse kinematics needs it): only the activity
        is added for them.  Add ``rrr_analysis.optimal.constraints.workspace_guard``
        to the objective to keep the solver's iterates inside too.

        Returns
        -------
        dict
            The floor added, ``{'workspace': (margin (3, n + 1) [m], 0.0)}``.

        Raises
        ------
        ConfigError
            For a problem built with ``pose=False``.
        """
        from .constraints import _reach, keep_in_workspace

        pose = self._pose_for("workspace")
        if self.plant.measures_pose:
            floors = keep_in_workspace(self.opti, pose, self.plant.params,
                                       self.plant.settings["mode"])
        else:  # a second copy of the same constraints would make them degenerate
            floors = {"workspace": (_reach(pose, self.plant.params), 0.0)}
        self._floors = {**getattr(self, "_floors", {}), **floors}
        return floors
