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

    Attributes
    ----------
    theta : ndarray
        Actuated angles theta_i, rad, in (-pi, pi].
    link2_relative : ndarray
        Passive angles varphi_i of eq. (2): link 2 relative to link 1, rad.
    platform_relative : ndarray
        Passive angles gamma_i of eq. (3): between B_iC_i and C_iP, rad.
    link2_absolute : ndarray
        Absolute direction of link 2 (B_i -> C_i), rad.
    distance_m : ndarray
        |C_i - A_i|, m.
    mode : tuple of int
        The working mode used.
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

    Attributes
    ----------
    det_A, det_B : ndarray
        Determinants of the direct (type II) and inverse (type I) Jacobians of the
        loop-closure residual (units m^5 and m^6; see the normalized ones to compare poses).
    det_A_normalized : ndarray
        det A with each row divided by 2 l_i2 and the rotational column by the
        characteristic length: the determinant of the unit link-2 directions with their
        moments; 0 at a type II singularity.
    det_B_normalized : ndarray
        prod_i sin(varphi_i) (the sine of each elbow angle): 0 at a type I singularity
        (a stretched or folded chain); in [-1, 1].
    condition_number : ndarray
        2-norm condition number of J diag(1, 1, 1/L) with L the characteristic length; inf
        at a singularity.
    """

    det_A: np.ndarray
    det_B: np.ndarray
    det_A_normalized: np.ndarray
    det_B_normalized: np.ndarray
    condition_number: np.ndarray
    characteristic_length_m: float

    @property
    def dexterity(self) -> np.ndarray:
        """Inverse condition number, in [0, 1]; 0 at singularities."""
        return 1.0 / self.condition_number


def inverse_kinematics_full(pose, params=None, mode=None) -> IKSolution:
    """Inverse kinematics with the passive joint angles, eqs. (1)-(4).

    Parameters
    ----------
    pose : array_like, shape (3,) or (N, 3)
        Platform pose(s) (x m, y m, phi rad).
    params : RobotParams, optional
        Defaults to ``RobotParams.paper()``.
    mode : sequence of 3 int, optional
        Working mode (+1/-1 per chain); defaults to ``params.geometry.mode``.

    Returns
    -------
    IKSolution

    Raises
    ------
    UnreachablePoseError
        If a chain cannot reach its platform joint (``index`` gives the row of a batch).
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
    """Actuated angles theta (rad) of pose(s), eqs. (1)-(4).

    See :func:`inverse_kinematics_full` for the parameters and the passive angles.

    Examples
    --------
    >>> from rrr_analysis import inverse_kinematics
    >>> inverse_kinematics([0.5, 0.35, 0.0]).shape
    (3,)
    """
    return inverse_kinematics_full(pose, params, mode).theta


def actuator_trajectory(pose, pose_dot, pose_ddot, params=None, mode=None, compiled=False):
    """Actuated angles and their first two time derivatives along a platform trajectory.

    theta' = J pose' and theta'' = J pose'' + (dJ/dt) pose', exact by CasADi AD.  The
    angles are unwrapped along the trajectory (continuous, not folded into (-pi, pi]).
    ``compiled``: evaluate the same expressions as native code (the simulator's use: the
    same numbers, several times faster on long trajectories).

    Returns
    -------
    theta, theta_dot, theta_ddot : ndarray, shape (N, 3)

    Raises
    ------
    UnreachablePoseError
        If a sample cannot be assembled.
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
    """Loop-closure residual |C_i - B_i|^2 - l_i2^2 (m^2), zero for an assembled robot."""
    params = _params(params)
    arr, single = _poses("pose", pose)
    th, _ = _poses("theta", theta)
    km = model(params)
    res = km.evaluate(km.residual, pose=arr, theta=th)["residual"]
    return res[0] if single and th.ndim == 1 else res


def jacobians(pose, theta, params=None):
    """Exact Jacobians of the loop closure: ``A pose_dot + B theta_dot = 0``.

    Parameters
    ----------
    pose, theta : array_like, shape (3,) or (N, 3)
        Platform pose(s) and actuated angles (rad); ``theta`` should assemble with ``pose``.

    Returns
    -------
    A, B : ndarray, shape (3, 3) or (N, 3, 3)
        ``A = d residual / d pose`` (type II, direct) and ``B = d residual / d theta``
        (type I, inverse; diagonal).
    """
    params = _params(params)
    arr, single_p = _poses("pose", pose)
    th, single_t = _poses("theta", theta)
    km = model(params)
    flat = km.evaluate(km.jacobians_flat, pose=arr, theta=th)
    A, B = (flat[k].reshape(-1, 3, 3, order="F") for k in ("A", "B"))
    return (A[0], B[0]) if single_p and single_t else (A, B)


def inverse_jacobian(pose, theta=None, params=None, mode=None) -> np.ndarray:
    """``J = -B^-1 A``: actuator rates from the platform twist, ``theta_dot = J pose_dot``.

    ``theta`` defaults to the inverse kinematics of ``pose`` in ``mode``.

    Raises
    ------
    SingularPoseError
        At a type I singularity (``B`` singular), where ``J`` is unbounded.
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
    """Determinants and condition number at pose(s); see :class:`SingularityMeasures`.

    Raises
    ------
    UnreachablePoseError
        If a pose cannot be assembled in the working mode.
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
