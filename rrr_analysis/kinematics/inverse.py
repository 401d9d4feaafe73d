"""Inverse kinematics and what follows from a known pose: Jacobians, singularity measures.

Numbers in, numbers out: each function checks its arguments, evaluates the Functions of
:mod:`.symbolic` on the pose or batch of poses (:meth:`.KinematicModel.evaluate`) and
returns arrays or a small dataclass (:class:`IKSolution`, :class:`SingularityMeasures`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SingularPoseError
from .symbolic import KinematicModel, _mode, _params, _poses, model

__all__ = [
    "IKSolution",
    "SingularityMeasures",
    "inverse_kinematics",
    "inverse_kinematics_full",
    "actuator_trajectory",
    "loop_closure",
    "jacobians",
    "inverse_jacobian",
    "singularity_measures",
]


@dataclass(frozen=True)
class IKSolution:
    """Inverse kinematics of one pose or a batch (leading axis N for a batch).

    Returned by :func:`rrr_analysis.inverse_kinematics_full`; every array has shape (3,)
    for one pose (one value per chain i = 1, 2, 3) or (N, 3) for a batch.  All angles are
    wrapped to (-pi, pi] and measured counter-clockwise.

    Parameters
    ----------
    theta : numpy.ndarray
        Actuated angles theta_i of eq. (1), from the base x axis, shape (3,) or (N, 3)
        [rad].
    link2_relative : numpy.ndarray
        Passive angles varphi_i of eq. (2): direction of link 2 (B_i C_i) relative to
        link 1 (A_i B_i), shape (3,) or (N, 3) [rad].
    platform_relative : numpy.ndarray
        Passive angles gamma_i of eq. (3): between B_i C_i and C_i P, shape (3,) or (N, 3)
        [rad].
    link2_absolute : numpy.ndarray
        Absolute direction of link 2 (B_i -> C_i) from the base x axis,
        ``theta_i + varphi_i`` wrapped, shape (3,) or (N, 3) [rad].
    distance_m : numpy.ndarray
        Distance ``|C_i - A_i|`` from the actuated joint to the platform joint, shape (3,)
        or (N, 3) [m].
    mode : tuple of int
        The working mode used, +1 or -1 per chain (the +/- of eq. (1); see
        :mod:`rrr_analysis.kinematics`).

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> ik = rrr.inverse_kinematics_full([0.5, 0.35, 0.0])
    >>> np.round(ik.theta, 4), ik.mode
    (array([ 2.3173, -2.1304,  0.4072]), (1, 1, 1))
    >>> np.round(ik.distance_m, 4)
    array([0.4115, 0.4115, 0.316 ])
    """

    theta: np.ndarray
    link2_relative: np.ndarray
    platform_relative: np.ndarray
    link2_absolute: np.ndarray
    distance_m: np.ndarray
    mode: tuple


@dataclass(frozen=True)
class SingularityMeasures:
    """Singularity measures at one pose or a batch.

    Returned by :func:`rrr_analysis.singularity_measures`; each array is a scalar (0-d)
    for one pose or has shape (N,) for a batch.  ``A`` and ``B`` are the Jacobians of the
    loop-closure residual, ``A pose_dot + B theta_dot = 0`` (:func:`rrr_analysis.jacobians`).

    Parameters
    ----------
    det_A : numpy.ndarray
        Determinant of the direct Jacobian ``A`` (type II when 0) [m^4/rad].
    det_B : numpy.ndarray
        Determinant of the inverse Jacobian ``B`` (type I when 0) [m^6/rad^3].
    det_A_normalized : numpy.ndarray
        Determinant of A with each row divided by 2 l_i2 and the rotational column by the
        characteristic length: the determinant of the unit link-2 directions with their
        moments; 0 at a type II singularity [-].
    det_B_normalized : numpy.ndarray
        Determinant of B divided by prod_i 2 l_i1 l_i2, that is prod_i -sin(varphi_i)
        (``B_ii = -2 l_i1 l_i2 sin(varphi_i)``, varphi_i each elbow angle): 0 at a type I
        singularity (a stretched or folded chain); in [-1, 1] [-].
    condition_number : numpy.ndarray
        2-norm condition number of ``J diag(1, 1, 1/L)`` with ``J = -B^-1 A`` and L the
        characteristic length; 1 at an isotropic pose, inf at a singularity [-].
    characteristic_length_m : float
        The characteristic length L used in the normalizations
        (:attr:`rrr_analysis.Geometry.characteristic_length_m`) [m].

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> m = rrr.singularity_measures([0.5, 0.35, 0.0])
    >>> print(f"{m.det_A_normalized:.4f} {m.det_B_normalized:.4f} {m.condition_number:.4f}")
    1.6419 0.2255 1.5345
    >>> print(f"{m.dexterity:.4f}")
    0.6517
    """

    det_A: np.ndarray
    det_B: np.ndarray
    det_A_normalized: np.ndarray
    det_B_normalized: np.ndarray
    condition_number: np.ndarray
    characteristic_length_m: float

    @property
    def dexterity(self) -> np.ndarray:
        """Inverse condition number ``1 / condition_number``, in [0, 1] [-]; 0 at singularities."""
        return 1.0 / self.condition_number


def inverse_kinematics_full(pose, params=None, mode=None) -> IKSolution:
    """Inverse kinematics with the passive joint angles, eqs. (1)-(4).

    Evaluated in the atan2/acos form of eq. (1) (the same angles, without the tangent
    half-angle's pole); the passive angles follow from eqs. (2) and (3).

    Parameters
    ----------
    pose : array_like
        Platform pose(s) ``(x, y, phi)``: the centre P in the base frame and the
        orientation, shape (3,) or (N, 3) [m, m, rad].
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()`` (only its geometry is used).
    mode : sequence of 3 int, optional
        Working mode, +1 or -1 per chain (the +/- of eq. (1)); default
        ``params.geometry.mode``.

    Returns
    -------
    IKSolution
        Actuated and passive angles, distances and the mode; arrays of shape (3,) for one
        pose, (N, 3) for a batch.

    Raises
    ------
    UnreachablePoseError
        If a chain cannot reach its platform joint (``index`` gives the row of a batch).
    ValueError
        If ``pose`` is not of shape (3,) or (N, 3), is not finite, or ``mode`` is not three
        values +1 or -1.

    Examples
    --------
    The paper's initial pose, in the default mode and with chain 2's elbow flipped:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> ik = rrr.inverse_kinematics_full([0.5, 0.35, 0.0])
    >>> np.round(ik.theta, 4)
    array([ 2.3173, -2.1304,  0.4072])
    >>> np.round(ik.link2_relative, 4)
    array([-2.39  , -2.39  , -2.6368])
    >>> flipped = rrr.inverse_kinematics_full([0.5, 0.35, 0.0], mode=(1, -1, 1))
    >>> np.round(flipped.theta, 4)
    array([2.3173, 0.8243, 0.4072])
    """
    params = _params(params)
    arr, single = _poses("pose", pose)
    m = _mode(mode, params)
    km = model(params)
    ik = km.evaluate(km.ik, pose=arr, mode=m)
    km.raise_unreachable(ik["margin"], ik["distance"], None if single else 0)
    pick = (lambda a: a[0]) if single else (lambda a: a)
    return IKSolution(pick(ik["theta"]), pick(ik["link2_relative"]),
                      pick(ik["platform_relative"]), pick(ik["link2_absolute"]),
                      pick(ik["distance"]), tuple(int(v) for v in m))


def inverse_kinematics(pose, params=None, mode=None) -> np.ndarray:
    """Actuated angles theta of pose(s), eqs. (1)-(4).

    The ``theta`` of :func:`rrr_analysis.inverse_kinematics_full`, which also gives the
    passive angles.

    Parameters
    ----------
    pose : array_like
        Platform pose(s) ``(x, y, phi)``, shape (3,) or (N, 3) [m, m, rad].
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.
    mode : sequence of 3 int, optional
        Working mode, +1 or -1 per chain; default ``params.geometry.mode``.

    Returns
    -------
    numpy.ndarray
        Actuated angles theta_i from the base x axis, in (-pi, pi], shape (3,) or (N, 3)
        [rad].

    Raises
    ------
    UnreachablePoseError
        If a chain cannot reach its platform joint (``index`` gives the row of a batch).

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> np.round(rrr.inverse_kinematics([0.5, 0.35, 0.0]), 4)
    array([ 2.3173, -2.1304,  0.4072])
    >>> rrr.inverse_kinematics([[0.5, 0.35, 0.0], [0.53, 0.35, 0.1]]).shape
    (2, 3)
    """
    return inverse_kinematics_full(pose, params, mode).theta


def actuator_trajectory(pose, pose_dot, pose_ddot, params=None, mode=None, compiled=False):
    """Compute actuated angles and their first two time derivatives along a trajectory.

    theta' = J pose' and theta'' = J pose'' + (dJ/dt) pose', exact by CasADi AD.  The
    angles are unwrapped along the trajectory (continuous, not folded into (-pi, pi]).
    These are the actuator references of the paper's control scheme.

    Parameters
    ----------
    pose : array_like
        Platform poses ``(x, y, phi)`` along the trajectory, shape (N, 3) or (3,)
        [m, m, rad].
    pose_dot : array_like
        Their time derivatives, shape (N, 3) or (3,) [m/s, m/s, rad/s].
    pose_ddot : array_like
        Their second time derivatives, shape (N, 3) or (3,) [m/s^2, m/s^2, rad/s^2].
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.
    mode : sequence of 3 int, optional
        Working mode, +1 or -1 per chain; default ``params.geometry.mode``.
    compiled : bool, optional
        Evaluate the same expressions as native code (the simulator's use: the same
        numbers, several times faster on long trajectories, after a compilation of a few
        seconds on first use).  Default False.

    Returns
    -------
    theta : numpy.ndarray
        Actuated angles, unwrapped along the rows, shape (N, 3) [rad].
    theta_dot : numpy.ndarray
        Actuated rates, shape (N, 3) [rad/s].
    theta_ddot : numpy.ndarray
        Actuated accelerations, shape (N, 3) [rad/s^2].

    Raises
    ------
    UnreachablePoseError
        If a sample cannot be assembled.

    Examples
    --------
    The start of the paper's circle (radius 0.03 m, pi/3 rad/s), at t = 0:

    >>> import numpy as np
    >>> from rrr_analysis import kinematics as kin
    >>> w = np.pi / 3
    >>> theta, theta_dot, theta_ddot = kin.actuator_trajectory(
    ...     [0.53, 0.35, 0.0], [0.0, 0.03 * w, 0.0], [-0.03 * w**2, 0.0, 0.0])
    >>> np.round(theta_dot, 4)
    array([[ 0.0128, -0.1216,  0.1361]])
    """
    params = _params(params)
    arr, _ = _poses("pose", pose)
    m = _mode(mode, params)
    km = model(params)
    rates = km.batch.compiled(km.ik_rates) if compiled else km.ik_rates
    r = km.evaluate(rates, pose=np.atleast_2d(arr), pose_dot=np.atleast_2d(pose_dot),
                    pose_ddot=np.atleast_2d(pose_ddot), mode=m)
    if np.any(r["margin"] < 0):
        ik = km.evaluate(km.ik, pose=np.atleast_2d(arr), mode=m)
        km.raise_unreachable(r["margin"], ik["distance"], 0)
    return np.unwrap(r["theta"], axis=0), r["theta_dot"], r["theta_ddot"]


def loop_closure(pose, theta, params=None) -> np.ndarray:
    """Loop-closure residual ``|C_i - B_i|^2 - l_i2^2`` of each chain, zero when assembled.

    ``C_i = P + R(phi) c_i`` is the platform joint of the pose and
    ``B_i = A_i + l_i1 (cos theta_i, sin theta_i)`` the elbow of the actuated angle.

    Parameters
    ----------
    pose : array_like
        Platform pose(s) ``(x, y, phi)``, shape (3,) or (N, 3) [m, m, rad].
    theta : array_like
        Actuated angles, shape (3,) or (N, 3) (one row broadcasts) [rad].
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.

    Returns
    -------
    numpy.ndarray
        The residual per chain, shape (3,) for one pose and one theta, else (N, 3) [m^2].

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> pose = [0.5, 0.35, 0.0]
    >>> theta = rrr.inverse_kinematics(pose)
    >>> bool(np.all(np.abs(rrr.loop_closure(pose, theta)) < 1e-12))
    True
    >>> np.round(rrr.loop_closure(pose, theta + [0.01, 0.0, 0.0]), 5)
    array([0.00328, 0.     , 0.     ])
    """
    params = _params(params)
    arr, single = _poses("pose", pose)
    th, _ = _poses("theta", theta)
    km = model(params)
    res = km.evaluate(km.residual, pose=arr, theta=th)["residual"]
    return res[0] if single and th.ndim == 1 else res


def jacobians(pose, theta, params=None):
    """Exact Jacobians of the loop closure: ``A pose_dot + B theta_dot = 0``.

    Derivatives of :func:`rrr_analysis.loop_closure` by CasADi's automatic
    differentiation.  ``A`` is singular at a type II (direct) singularity, ``B`` at a type
    I (inverse) one.

    Parameters
    ----------
    pose : array_like
        Platform pose(s) ``(x, y, phi)``, shape (3,) or (N, 3) [m, m, rad].
    theta : array_like
        Actuated angles, shape (3,) or (N, 3) [rad]; they should assemble with ``pose``
        (for instance ``inverse_kinematics(pose)``).
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.

    Returns
    -------
    A : numpy.ndarray
        ``d residual / d pose``, shape (3, 3) or (N, 3, 3); columns x, y in [m], column
        phi in [m^2] (type II, direct).
    B : numpy.ndarray
        ``d residual / d theta``, diagonal, shape (3, 3) or (N, 3, 3) [m^2] (type I,
        inverse).

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> pose = np.array([0.5, 0.35, 0.0])
    >>> A, B = rrr.jacobians(pose, rrr.inverse_kinematics(pose))
    >>> np.round(np.diag(B), 4)
    array([0.3277, 0.3277, 0.2321])
    >>> A.shape
    (3, 3)
    """
    params = _params(params)
    arr, single_p = _poses("pose", pose)
    th, single_t = _poses("theta", theta)
    km = model(params)
    flat = km.evaluate(km.jacobians_flat, pose=arr, theta=th)
    A, B = (flat[k].reshape(-1, 3, 3, order="F") for k in ("A", "B"))
    return (A[0], B[0]) if single_p and single_t else (A, B)


def inverse_jacobian(pose, theta=None, params=None, mode=None) -> np.ndarray:
    """Inverse Jacobian ``J = -B^-1 A``, the map ``theta_dot = J pose_dot``.

    ``A`` and ``B`` are those of :func:`rrr_analysis.jacobians`; ``B`` is diagonal, so
    ``J`` is bounded wherever no chain is stretched or folded.

    Parameters
    ----------
    pose : array_like
        Platform pose(s) ``(x, y, phi)``, shape (3,) or (N, 3) [m, m, rad].
    theta : array_like, optional
        Actuated angles, shape (3,) or (N, 3) [rad]; default the inverse kinematics of
        ``pose`` in ``mode``.
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.
    mode : sequence of 3 int, optional
        Working mode used when ``theta`` is None; default ``params.geometry.mode``.

    Returns
    -------
    numpy.ndarray
        ``J``, shape (3, 3) or (N, 3, 3): rows are actuators; columns x, y in [rad/m] and
        column phi in [rad/rad].

    Raises
    ------
    SingularPoseError
        At a type I singularity (``B`` singular), where ``J`` is unbounded.
    UnreachablePoseError
        If ``theta`` is None and the pose cannot be assembled.

    Examples
    --------
    Actuator rates for the platform moving at 0.1 m/s along x:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> J = rrr.inverse_jacobian([0.5, 0.35, 0.0])
    >>> np.round(J @ [0.1, 0.0, 0.0], 4)
    array([-0.3652,  0.0698,  0.3164])
    """
    params = _params(params)
    if theta is None:
        theta = inverse_kinematics(pose, params, mode)
    A, B = jacobians(pose, theta, params)
    b = np.diagonal(B, axis1=-2, axis2=-1)
    scale = 2 * np.asarray(params.geometry.link1) * np.asarray(params.geometry.link2)
    # B_ii / (2 l1 l2) is the sine of the elbow angle; below 1e-7 it is at the rounding
    # floor of the IK at a stretched or folded chain (acos near +/-1 loses sqrt(eps))
    bad = np.argwhere(np.abs(np.atleast_2d(b)) / scale < 1e-7)
    if bad.size:
        raise SingularPoseError(
            f"pose {np.atleast_2d(pose)[bad[0, 0]].tolist()}: chain {bad[0, 1] + 1} is "
            "stretched or folded (type I singularity), J = -B^-1 A is unbounded"
        )
    return -A / b[..., :, None]


def _measures_raw(km: KinematicModel, poses: np.ndarray, mode: np.ndarray):
    """Singularity measures of a batch, with the reach margin (no error on unreachable)."""
    r = km.evaluate(km.measures, pose=poses, mode=mode)
    A_h = r["A_h"].reshape(-1, 3, 3, order="F")
    with np.errstate(divide="ignore", invalid="ignore"):
        J_h = -A_h / r["B_diag"][:, :, None]
        finite = np.all(np.isfinite(J_h), axis=(1, 2))
        cond = np.full(len(poses), np.inf)
        if np.any(finite):
            s = np.linalg.svd(J_h[finite], compute_uv=False)
            cond[finite] = np.where(s[:, -1] > 0, s[:, 0] / s[:, -1], np.inf)
    return dict(theta=r["theta"], margin=r["margin"], det_A=r["det_A"][:, 0],
                det_B=r["det_B"][:, 0], det_A_n=r["det_A_n"][:, 0], det_B_n=r["det_B_n"][:, 0],
                cond=cond)


def singularity_measures(pose, params=None, mode=None) -> SingularityMeasures:
    """Compute the determinants and the condition number at pose(s).

    The inverse kinematics in ``mode`` gives theta, then both Jacobians of
    :func:`rrr_analysis.jacobians`; see :class:`rrr_analysis.SingularityMeasures` for the
    normalizations.

    Parameters
    ----------
    pose : array_like
        Platform pose(s) ``(x, y, phi)``, shape (3,) or (N, 3) [m, m, rad].
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.
    mode : sequence of 3 int, optional
        Working mode, +1 or -1 per chain; default ``params.geometry.mode``.

    Returns
    -------
    SingularityMeasures
        Scalars for one pose, arrays of shape (N,) for a batch.

    Raises
    ------
    UnreachablePoseError
        If a pose cannot be assembled in the working mode.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> m = rrr.singularity_measures([[0.5, 0.35, 0.0], [0.5, 0.35, 0.5]])
    >>> np.round(m.det_A_normalized, 4), np.round(m.condition_number, 4)
    (array([1.6419, 2.5327]), array([1.5345, 1.7289]))
    """
    params = _params(params)
    arr, single = _poses("pose", pose)
    km = model(params)
    m = _mode(mode, params)
    raw = _measures_raw(km, np.atleast_2d(arr), m)
    if np.any(raw["margin"] < 0):
        ik = km.evaluate(km.ik, pose=np.atleast_2d(arr), mode=m)
        km.raise_unreachable(raw["margin"], ik["distance"], None if single else 0)
    pick = (lambda a: a[0]) if single else (lambda a: a)
    return SingularityMeasures(pick(raw["det_A"]), pick(raw["det_B"]), pick(raw["det_A_n"]),
                               pick(raw["det_B_n"]), pick(raw["cond"]), km.char_length_m)
