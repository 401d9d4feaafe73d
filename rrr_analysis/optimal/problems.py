"""The optimal-control problems users ask for, on the toolkit's own plants."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .ocp import OCPResult, OCPSolveError, ShootingProblem, resolve_limits

__all__ = ["best_tracking", "ORIENTATION_TOL_RAD", "WARM_STARTS", "OPTIMAL"]

#: the name of the tracking bound beside the controllers (in the report's metrics.json)
OPTIMAL = "OPTIMAL"


def _plants(scenario, plant, params):
    """The scenario and the true plant (the nominal one with the mismatch applied)."""
    from ..params import RobotParams
    from ..scenarios import Scenario, get_scenario
    from ..simulation import _cached_plant, _true_plant

    sc = scenario if isinstance(scenario, Scenario) else get_scenario(scenario)
    if plant is None:
        params = params if params is not None else RobotParams.paper()
        plant = _cached_plant(sc.plant, params, sc.gear_ratio, tuple(params.geometry.mode))
    true = plant if sc.mismatch is None else _true_plant(plant, sc.mismatch)
    # the problem is posed on the true plant: the scenario without a mismatch on top
    return sc.replace(mismatch=None), true


def _rollout(symp, x0, voltages, tau):
    """States (n + 1, nx) of the plant's own step from ``x0`` under the voltages."""
    from .._compile import compiled

    step = compiled(symp.step)
    xs = [np.asarray(x0, dtype=float)]
    for v, d in zip(voltages, tau, strict=True):
        xs.append(np.asarray(step(xs[-1], np.concatenate([v, d]), symp.constants)).ravel())
    return np.array(xs)


#: How far the platform's orientation may leave the reference's in the tracking bound [rad].
ORIENTATION_TOL_RAD = 0.05


def _joint_space_voltages(plant, sc, dt, n, x0, tau, limits, ref):
    """The voltages of the joint-space problem: the decoupled motors' joint angles as close
    as the limits allow to the reference's inverse kinematics (least squares), a convex QP
    (linear exact-ZOH dynamics, box limits), solved by IPOPT.  None if it fails (the caller
    then starts from a controller's run)."""
    from .. import kinematics as kin

    theta_ref = np.unwrap(kin.inverse_kinematics(ref, plant.params, plant.settings["mode"]),
                          axis=0)
    prob = ShootingProblem(plant, dt, n, x0, tau, limits, sc.substeps, pose=False)
    prob.opti.minimize(ca.sumsqr(prob.X[0:3, :] / plant.gear_ratio - ca.DM(theta_ref.T)))
    try:
        return prob.solve("ipopt", {"ipopt.tol": 1e-8})[1]
    except OCPSolveError:
        return None


#: how :func:`best_tracking` starts its solver
WARM_STARTS = ("joint-space", "NONSYNC")


def best_tracking(scenario, plant=None, solver="ipopt", limits=None, params=None,
                  orientation_tol_rad=ORIENTATION_TOL_RAD,
                  warm_start="NONSYNC") -> OCPResult:
    """Compute the best platform tracking any controller could achieve on a scenario.

    The open-loop optimal voltages over the scenario's whole horizon, at its ``dt_s``,
    with the disturbance realization known and the model exact (the true plant, mismatch
    included): the bound every controller is measured against.

    The objective is the mean square platform error over the samples, mm^2 (its square
    root is ``metrics()["rms_platform_error_mm"]``, the figure the controllers report).
    No causal controller on the same plant, sample time and limits can do better.  The
    solver starts from the NONSYNC run on the same plant (``warm_start='NONSYNC'``), or on
    the decoupled plant from the joint-space problem (``warm_start='joint-space'``: the
    joint angles as close as the limits allow to the reference's inverse kinematics, a
    convex QP on the linear motors), which is also the start when NONSYNC diverges.  Both
    reach the same optimum in the same 7 iterations on the paper's cases; the QP costs
    about 0.45 s more (``benchmarks/bench_optimal.py``), hence the default.  The orientation
    is held within ``orientation_tol_rad`` of the reference's (the controllers track it
    too; left free, the optimum turns the platform by radians to ease the position).

    Parameters
    ----------
    scenario : Scenario or str or int
        The scenario (:class:`rrr_analysis.Scenario`) or a case key (``"2"``, ``2``: see
        :func:`rrr_analysis.get_scenario`); its reference, initial pose, load torques
        (drawn with its ``seed``), mismatch, ``dt_s`` and ``duration_s`` pose the problem.
    plant : Plant, optional
        The nominal plant (default None: the scenario's ``plant``, on ``params``); the
        scenario's mismatch is applied to it.
    solver : {"ipopt", "fatrop"}, optional
        The NLP solver (default ``'ipopt'``).  fatrop needs the exact Hessian: it refuses
        the multibody plant's problem (an :class:`OCPSolveError`).
    limits : dict, optional
        Any of ``v_max_V`` [V], ``i_max_A`` [A], ``omega_max_rad_s`` [rad/s] (default
        None: the scenario's ``control.v_max_V`` and the motor's; see
        :func:`resolve_limits`).
    params : RobotParams, optional
        The robot of the default plant (default None: :meth:`rrr_analysis.RobotParams.paper`).
    orientation_tol_rad : float, optional
        How far the platform's orientation may leave the reference's, at every sample
        after the first [rad] (default ``ORIENTATION_TOL_RAD``, 0.05 rad).
    warm_start : {"NONSYNC", "joint-space"}, optional
        Where the solver starts (default ``'NONSYNC'``; the optimum is the same, see
        above).  ``'joint-space'`` needs the decoupled plant (on the multibody plant it
        falls back to NONSYNC).

    Returns
    -------
    OCPResult
        Named ``'OPTIMAL'``; ``cost``: the mean square platform error [mm^2];
        ``metrics()["rms_platform_error_mm"]`` its square root, from the played-back run.

    Raises
    ------
    ConfigError
        For an unknown scenario, a bad limit, a non-positive ``orientation_tol_rad`` or an
        unknown ``warm_start`` (the message names it).
    RunTooLargeError
        When the scenario's horizon (duration_s / dt_s samples) would not fit in memory.
    OCPInfeasibleError, OCPSolveError
        When the solver finds no solution, with its status and the limits at their bound.

    Examples
    --------
    The bound on the first half second of the paper's case 2 (50 intervals of 10 ms: the
    whole 6 s case takes a few seconds), against the paper's NONSYNC on the same case:

    >>> import rrr_analysis as rrr
    >>> sc = rrr.get_scenario("2").replace(duration_s=0.5)
    >>> bound = rrr.optimal.best_tracking(sc)
    >>> round(bound.metrics()["rms_platform_error_mm"], 3)
    4.201
    >>> round(rrr.simulate(sc, "NONSYNC").metrics()["rms_platform_error_mm"], 3)
    26.937
    >>> round(bound.cost, 3)  # mm^2: only the start's 30 mm offset is left
    17.647
    """
    from ..errors import SimulationDivergedError
    from ..simulation import check_run_size, simulate

    sc, true = _plants(scenario, plant, params)
    lim = resolve_limits(limits, true.params.motor, sc.control.v_max_V)
    dt = sc.dt_s
    n = check_run_size(dt, sc.duration_s)
    t = np.arange(n + 1) * dt
    tau = sc.disturbance.torques(t[:-1], np.random.default_rng(sc.seed))
    x0 = true.rest_state(sc.initial_pose)
    ref = sc.trajectory.sample(t)[0]
    if not (orientation_tol_rad > 0):
        raise ConfigError(f"orientation_tol_rad = {orientation_tol_rad!r}: must be positive")

    def orientation(X, U, pose):  # the start is where the scenario puts it
        tol = orientation_tol_rad
        return [(-tol, pose[2, 1:] - ca.DM(ref[1:, 2]).T, tol, 1)]

    # a tracking objective: Gauss-Newton where the step has only its compiled Jacobian
    prob = ShootingProblem(true, dt, n, x0, tau, lim, sc.substeps, pose0=sc.initial_pose,
                           path=orientation,
                           gauss_newton=not getattr(true, "shooting_second_derivatives", True))
    err_mm = (prob.pose[0:2, :] - ca.DM(ref[:, :2].T)) * 1e3
    prob.opti.minimize(ca.sumsqr(err_mm) / (n + 1))
    if warm_start not in WARM_STARTS:
        raise ConfigError(f"warm_start = {warm_start!r}: choose from {', '.join(WARM_STARTS)}")
    voltages = poses = None
    if warm_start == "joint-space" and not true.measures_pose:
        voltages = _joint_space_voltages(true, sc, dt, n, x0, tau, lim, ref)
    if voltages is None:  # the paper's NONSYNC on the same plant, within the limits
        try:
            run = simulate(sc, "NONSYNC", true)
            voltages, poses = np.clip(run.voltage, -lim["v_max_V"], lim["v_max_V"]), run.pose
        except SimulationDivergedError:
            if not true.measures_pose:
                voltages = _joint_space_voltages(true, sc, dt, n, x0, tau, lim, ref)
            if voltages is None:
                voltages = np.zeros((n, 3))
    if poses is None:
        poses = np.tile(sc.initial_pose, (n + 1, 1))
        poses[1:] = ref[1:]
    prob.initial_guess(_rollout(prob.symbolic, x0, voltages, tau), voltages, poses)
    states, V, P, cost, stats, active = prob.solve(solver)
    return OCPResult(t=t, voltage=V, state=states, pose=P, duration_s=n * dt, cost=cost,
                     stats=stats, limits=lim, active=active, scenario=sc, plant=true)
