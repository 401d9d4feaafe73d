"""Kinematics of the planar 3-RRR as CasADi SX Functions.

Conventions
-----------
pose = (x, y, phi): position of the platform centre P (m) and orientation (rad).
theta = (theta_1, theta_2, theta_3): actuated joint angles at A_i (rad), from the base x axis.
C_i = P + R(phi) c_i, B_i = A_i + l_i1 (cos theta_i, sin theta_i).

The loop-closure residual of chain i is ``|C_i - B_i|^2 - l_i2^2``; its derivatives give the
Jacobians ``A d(pose)/dt + B d(theta)/dt = 0`` (``A`` direct/type II, ``B`` inverse/type I).
``B`` is diagonal because chain i involves theta_i alone.  ``J = -B^-1 A`` maps the platform
twist to the actuator rates.

Working mode (the +/- of eq. (1)): mode_i = +1 when
theta_i = atan2(C_iy - A_iy, C_ix - A_ix) + acos((l1^2 - l2^2 + d^2) / (2 l1 d)), that is,
when B_i lies to the left of the directed line A_i -> C_i; -1 otherwise.

Every public function takes one pose (shape (3,)) or a batch (shape (N, 3)); batches are
evaluated through ``casadi.Function.map`` in chunks of :data:`CHUNK`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ForwardKinematicsError, SingularPoseError, UnreachablePoseError
from ..params import RobotParams

__all__ = [
    "CHUNK",
    "IKSolution",
    "SingularityMeasures",
    "KinematicModel",
    "model",
    "inverse_kinematics",
    "inverse_kinematics_full",
    "forward_kinematics",
    "forward_kinematics_all",
    "loop_closure",
    "actuator_trajectory",
    "jacobians",
    "inverse_jacobian",
    "working_mode",
    "singularity_measures",
    "classify_pose",
]

#: batch size of one mapped CasADi call; larger batches are cut into chunks of this size
CHUNK = 8192
#: threads used by mapped calls
THREADS = 2
#: residual below which a forward-kinematics solution counts as assembled, m^2
FK_RESIDUAL_TOL = 1e-10
#: Newton iterations of the compiled batch forward kinematics (quadratic convergence from
#: a guess within a few cm reaches machine precision in 4 to 5)
FK_UNROLLED_ITERATIONS = 8


def _rot(phi):
    c, s = ca.cos(phi), ca.sin(phi)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


def _wrap(angle):
    return ca.atan2(ca.sin(angle), ca.cos(angle))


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


class KinematicModel:
    """The CasADi Functions of one parameter set, built once and reused.

    Use :func:`model` to get the cached instance of a parameter set.
    """

    def __init__(self, params: RobotParams):
        self.params = params
        g = params.geometry
        self.A = g.base_array
        self.c = g.platform_array
        self.l1 = np.array(g.link1)
        self.l2 = np.array(g.link2)
        self.char_length_m = g.characteristic_length_m
        self._maps = {}

        pose = ca.SX.sym("pose", 3)
        theta = ca.SX.sym("theta", 3)
        mode = ca.SX.sym("mode", 3)
        P, phi = pose[:2], pose[2]
        R = _rot(phi)

        C = [P + R @ self.c[i] for i in range(3)]
        Bt = [self.A[i] + self.l1[i] * ca.vertcat(ca.cos(theta[i]), ca.sin(theta[i]))
              for i in range(3)]
        residual = ca.vertcat(*[ca.sumsqr(C[i] - Bt[i]) - self.l2[i] ** 2 for i in range(3)])
        self.residual = ca.Function("loop_closure", [pose, theta], [residual],
                                    ["pose", "theta"], ["residual"])
        jac_A = ca.jacobian(residual, pose)
        jac_B = ca.jacobian(residual, theta)
        self.jacobians = ca.Function("jacobians", [pose, theta], [jac_A, jac_B],
                                     ["pose", "theta"], ["A", "B"])
        self.jacobians_flat = ca.Function(
            "jacobians_flat", [pose, theta], [ca.reshape(jac_A, 9, 1), ca.reshape(jac_B, 9, 1)],
            ["pose", "theta"], ["A", "B"])

        # Inverse kinematics, eqs. (1)-(4) in the atan2/acos form (see the module docstring
        # for how the +/- of eq. (1) maps to the mode).
        th, rel, plat, absl, dist, margin = [], [], [], [], [], []
        for i in range(3):
            d = C[i] - self.A[i]
            dn = ca.norm_2(d)
            cos_arg = (self.l1[i] ** 2 - self.l2[i] ** 2 + dn**2) / (2 * self.l1[i] * dn)
            t = _wrap(ca.atan2(d[1], d[0]) + mode[i] * ca.acos(ca.fmin(1, ca.fmax(-1, cos_arg))))
            B = self.A[i] + self.l1[i] * ca.vertcat(ca.cos(t), ca.sin(t))
            alpha = ca.atan2(C[i][1] - B[1], C[i][0] - B[0])
            psi = float(np.arctan2(self.c[i, 1], self.c[i, 0]))
            th.append(t)
            rel.append(_wrap(alpha - t))  # eq. (2)
            plat.append(_wrap(phi + psi - alpha - ca.pi))  # eq. (3), alpha = theta + varphi
            absl.append(alpha)
            dist.append(dn)
            margin.append(ca.fmin(dn - abs(self.l1[i] - self.l2[i]), self.l1[i] + self.l2[i] - dn))
        th, margin = ca.vertcat(*th), ca.vertcat(*margin)
        self.ik = ca.Function(
            "ik", [pose, mode],
            [th, ca.vertcat(*rel), ca.vertcat(*plat), ca.vertcat(*absl), ca.vertcat(*dist), margin],
            ["pose", "mode"],
            ["theta", "link2_relative", "platform_relative", "link2_absolute", "distance",
             "margin"],
        )

        # Everything a map needs at a pose, in one Function: IK, then both Jacobians.
        A_ik, B_ik = self.jacobians(pose, th)
        L = self.char_length_m
        A_h = A_ik @ ca.diag(ca.vertcat(1, 1, 1 / L))
        row_scale = ca.diag(1 / (2 * ca.DM(self.l2)))
        det_A = ca.det(A_ik)
        det_A_n = ca.det(row_scale @ A_h)
        b_diag = ca.diag(B_ik)
        det_B = b_diag[0] * b_diag[1] * b_diag[2]
        det_B_n = det_B / float(np.prod(2 * self.l1 * self.l2))
        self.measures = ca.Function(
            "singularity_measures", [pose, mode],
            ca.cse([th, margin, ca.reshape(A_h, 9, 1), b_diag, det_A, det_B, det_A_n, det_B_n]),
            ["pose", "mode"],
            ["theta", "margin", "A_h", "B_diag", "det_A", "det_B", "det_A_n", "det_B_n"],
        )

        # Actuator references from a platform trajectory: theta, J X', J X'' + (dJ/dt) X'
        pose_d, pose_dd = ca.SX.sym("pose_dot", 3), ca.SX.sym("pose_ddot", 3)
        th_dot = ca.jtimes(th, pose, pose_d)
        th_ddot = ca.jtimes(th, pose, pose_dd) + ca.jtimes(th_dot, pose, pose_d)
        self.ik_rates = ca.Function(
            "ik_rates", [pose, pose_d, pose_dd, mode], ca.cse([th, th_dot, th_ddot, margin]),
            ["pose", "pose_dot", "pose_ddot", "mode"],
            ["theta", "theta_dot", "theta_ddot", "margin"])

        # Cheap subsets for dense sweeps: the reach margin alone, and with det A.
        self.reach = ca.Function("reach_margin", [pose], [margin], ["pose"], ["margin"])
        self.det_A_margin = ca.Function("det_A_margin", [pose, mode], [margin, det_A_n],
                                        ["pose", "mode"], ["margin", "det_A_n"])

        self.fk_newton = ca.rootfinder(
            "fk", "newton",
            ca.Function("fk_residual", [pose, theta], [residual], ["pose", "theta"], ["r"]),
            {"abstol": 1e-14, "max_iter": 60, "error_on_fail": False},
        )

        # Newton unrolled for a fixed number of iterations: an SX graph that compiles, for
        # long batches with good guesses (the simulator's pose along a run)
        xk = pose
        for _ in range(FK_UNROLLED_ITERATIONS):
            xk = xk - ca.solve(ca.substitute(jac_A, pose, xk), ca.substitute(residual, pose, xk))
        self.fk_unrolled = ca.Function("fk_unrolled", [pose, theta], [ca.cse(xk)],
                                       ["guess", "theta"], ["pose"])

    # -- batched evaluation ------------------------------------------------------------
    def _mapped(self, f: ca.Function, n: int) -> ca.Function:
        key = (f.name(), n)
        if key not in self._maps:
            self._maps[key] = f.map(n, "thread", THREADS) if n > 1 else f
        return self._maps[key]

    def evaluate(self, f: ca.Function, *inputs) -> list[np.ndarray]:
        """Evaluate ``f`` row-wise on (N, k) input arrays; returns (N, m) arrays.

        Inputs of shape (k,) are broadcast to every row.
        """
        rows = [np.atleast_2d(np.asarray(a, dtype=float)) for a in inputs]
        n = max(r.shape[0] for r in rows)
        cols = [np.broadcast_to(r, (n, r.shape[1])) for r in rows]
        outs = None
        start = 0
        while start < n:
            size = min(CHUNK, n - start)
            # pad to a power of two (at most CHUNK) so that only a few maps are ever built
            m = size if size == 1 else min(CHUNK, 1 << (size - 1).bit_length())
            block = [c[start:start + size] for c in cols]
            if size < m:
                block = [np.vstack([b, np.repeat(b[-1:], m - size, axis=0)]) for b in block]
            res = self._mapped(f, m).call([ca.DM(b.T) for b in block])
            res = [np.asarray(r).T[:size] for r in res]
            if outs is None:
                outs = [np.empty((n, r.shape[1])) for r in res]
            for o, r in zip(outs, res, strict=True):
                o[start:start + size] = r
            start += size
        return outs

    def raise_unreachable(self, margin, distance, index_offset=None):
        """Raise :class:`UnreachablePoseError` for the first pose with a negative margin."""
        bad = np.argwhere(margin < 0)
        if bad.size:
            row, chain = bad[0]
            reach = (abs(self.l1[chain] - self.l2[chain]), self.l1[chain] + self.l2[chain])
            raise UnreachablePoseError(int(chain) + 1, distance[row, chain], reach,
                                       None if index_offset is None else int(row))


@functools.lru_cache(maxsize=16)
def model(params: RobotParams | None = None) -> KinematicModel:
    """The cached :class:`KinematicModel` of ``params`` (default: the paper's robot)."""
    return KinematicModel(params if params is not None else RobotParams.paper())


def _poses(name, value):
    arr = np.asarray(value, dtype=float)
    if arr.ndim not in (1, 2) or arr.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (3,) or (N, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite values: {value!r}")
    return arr, arr.ndim == 1


def _mode(mode, params):
    m = params.geometry.mode if mode is None else tuple(mode)
    if len(m) != 3 or any(v not in (1, -1) for v in m):
        raise ValueError(f"mode must be three values +1 or -1, got {mode!r}")
    return np.array(m, dtype=float)


def _params(params):
    return params if params is not None else RobotParams.paper()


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
    theta, rel, plat, absl, dist, margin = km.evaluate(km.ik, arr, m)
    km.raise_unreachable(margin, dist, None if single else 0)
    pick = (lambda a: a[0]) if single else (lambda a: a)
    return IKSolution(pick(theta), pick(rel), pick(plat), pick(absl), pick(dist),
                      tuple(int(v) for v in m))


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


def actuator_trajectory(pose, pose_dot, pose_ddot, params=None, mode=None):
    """Actuated angles and their first two time derivatives along a platform trajectory.

    theta' = J pose' and theta'' = J pose'' + (dJ/dt) pose', exact by CasADi AD.  The
    angles are unwrapped along the trajectory (continuous, not folded into (-pi, pi]).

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
    th, dth, ddth, margin = km.evaluate(km.ik_rates, np.atleast_2d(arr),
                                        np.atleast_2d(pose_dot), np.atleast_2d(pose_ddot), m)
    if np.any(margin < 0):
        ik = km.evaluate(km.ik, np.atleast_2d(arr), m)
        km.raise_unreachable(margin, ik[4], 0)
    return np.unwrap(th, axis=0), dth, ddth


def loop_closure(pose, theta, params=None) -> np.ndarray:
    """Loop-closure residual |C_i - B_i|^2 - l_i2^2 (m^2), zero for an assembled robot."""
    params = _params(params)
    arr, single = _poses("pose", pose)
    th, _ = _poses("theta", theta)
    km = model(params)
    (res,) = km.evaluate(km.residual, arr, th)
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
    A_flat, B_flat = km.evaluate(km.jacobians_flat, arr, th)
    A, B = (M.reshape(-1, 3, 3, order="F") for M in (A_flat, B_flat))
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


def working_mode(pose, theta, params=None) -> np.ndarray:
    """The working mode (+1/-1 per chain) in which ``theta`` assembles ``pose``.

    +1 when B_i lies to the left of the directed line A_i -> C_i (see the module docstring).
    """
    params = _params(params)
    arr, _ = _poses("pose", pose)
    th, _ = _poses("theta", theta)
    km = model(params)
    P, phi = np.atleast_2d(arr)[:, :2], np.atleast_2d(arr)[:, 2]
    th2 = np.atleast_2d(th)
    out = np.empty(np.broadcast_shapes(P.shape[:1] + (3,), th2.shape), dtype=int)
    for i in range(3):
        c, s = np.cos(phi), np.sin(phi)
        Ci = P + np.stack([c * km.c[i, 0] - s * km.c[i, 1], s * km.c[i, 0] + c * km.c[i, 1]], -1)
        d = Ci - km.A[i]
        u = np.stack([np.cos(th2[:, i]), np.sin(th2[:, i])], -1)
        out[:, i] = np.where(d[:, 0] * u[:, 1] - d[:, 1] * u[:, 0] >= 0, 1, -1)
    return out[0] if np.ndim(pose) == 1 and np.ndim(theta) == 1 else out


def _measures_raw(km: KinematicModel, poses: np.ndarray, mode: np.ndarray):
    """Singularity measures of a batch, with the reach margin (no error on unreachable)."""
    theta, margin, A_h, b, det_A, det_B, det_A_n, det_B_n = km.evaluate(km.measures, poses, mode)
    A_h = A_h.reshape(-1, 3, 3, order="F")
    with np.errstate(divide="ignore", invalid="ignore"):
        J_h = -A_h / b[:, :, None]
        finite = np.all(np.isfinite(J_h), axis=(1, 2))
        cond = np.full(len(poses), np.inf)
        if np.any(finite):
            s = np.linalg.svd(J_h[finite], compute_uv=False)
            cond[finite] = np.where(s[:, -1] > 0, s[:, 0] / s[:, -1], np.inf)
    return dict(theta=theta, margin=margin, det_A=det_A[:, 0], det_B=det_B[:, 0],
                det_A_n=det_A_n[:, 0], det_B_n=det_B_n[:, 0], cond=cond)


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
        ik = km.evaluate(km.ik, np.atleast_2d(arr), m)
        km.raise_unreachable(raw["margin"], ik[4], None if single else 0)
    pick = (lambda a: a[0]) if single else (lambda a: a)
    return SingularityMeasures(pick(raw["det_A"]), pick(raw["det_B"]), pick(raw["det_A_n"]),
                               pick(raw["det_B_n"]), pick(raw["cond"]), km.char_length_m)


def classify_pose(pose, params=None, mode=None, tol=1e-3):
    """Classify pose(s): ``'unreachable'``, ``'type I'``, ``'type II'``, ``'type III'``
    (both at once) or ``'regular'``.

    A pose is type I when ``|det_B_normalized| < tol`` and type II when
    ``|det_A_normalized| < tol`` (both normalized determinants are dimensionless).

    Returns
    -------
    str, or ndarray of str for a batch
    """
    params = _params(params)
    arr, single = _poses("pose", pose)
    km = model(params)
    raw = _measures_raw(km, np.atleast_2d(arr), _mode(mode, params))
    t1 = np.abs(raw["det_B_n"]) < tol
    t2 = np.abs(raw["det_A_n"]) < tol
    label = np.select([np.any(raw["margin"] < 0, axis=1), t1 & t2, t1, t2],
                      ["unreachable", "type III", "type I", "type II"], "regular")
    return str(label[0]) if single else label


def _wrap_np(angle):
    return np.arctan2(np.sin(angle), np.cos(angle))


def forward_kinematics(theta, guess, params=None, compiled=False) -> np.ndarray:
    """The assembly (platform pose) nearest ``guess`` for actuated angles ``theta``.

    Newton's method on the loop closure through ``casadi.rootfinder``, started at ``guess``;
    the solution is accepted only when every residual is below :data:`FK_RESIDUAL_TOL`.

    Parameters
    ----------
    theta : array_like, shape (3,) or (N, 3)
        Actuated angles, rad.
    guess : array_like, shape (3,) or (N, 3)
        Starting pose(s); Newton converges to the assembly mode whose basin holds it.

    compiled : bool
        Use :data:`FK_UNROLLED_ITERATIONS` Newton steps compiled to native code instead
        of ``casadi.rootfinder`` (for long batches with close guesses, such as a simulated
        run; 20 times faster there).  The same residual check applies.

    Raises
    ------
    ForwardKinematicsError
        If Newton does not converge (near a type II singularity, or ``theta`` assembles no
        pose near the guess), naming the offending row and its residual.
    """
    params = _params(params)
    th, single_t = _poses("theta", theta)
    g, single_g = _poses("guess", guess)
    km = model(params)
    if compiled:
        if not hasattr(km, "_fk_native"):
            from .._compile import compiled as _native

            km._fk_native = _native(km.fk_unrolled)
        (pose,) = km.evaluate(km._fk_native, g, th)
    else:
        (pose,) = km.evaluate(km.fk_newton, g, th)
    th2 = np.broadcast_to(np.atleast_2d(th), pose.shape)
    res = np.full(len(pose), np.inf)
    ok = np.all(np.isfinite(pose), axis=1)
    if np.any(ok):
        (r,) = km.evaluate(km.residual, pose[ok], th2[ok])
        res[ok] = np.max(np.abs(r), axis=1)
    bad = np.flatnonzero(~(res < FK_RESIDUAL_TOL))
    if bad.size:
        k = int(bad[0])
        raise ForwardKinematicsError(
            f"forward kinematics did not converge for theta = {th2[k].tolist()} from guess "
            f"{np.atleast_2d(g)[min(k, len(np.atleast_2d(g)) - 1)].tolist()}: loop-closure "
            f"residual {res[k]:.3g} m^2 > {FK_RESIDUAL_TOL:g}"
            + ("" if single_t and single_g else f" (row {k})"),
            index=None if single_t and single_g else k,
        )
    pose[:, 2] = _wrap_np(pose[:, 2])
    return pose[0] if single_t and single_g else pose


def _platform_angle_polynomial(km: KinematicModel, theta: np.ndarray):
    """Reduce the forward kinematics to one equation in the platform angle.

    Put C_1 = B_1 + l_12 u with |u| = 1.  For j = 2, 3 the loop closure reads
    2 l_12 u . g_j(phi) = h_j(phi), with g_j = B_1 - B_j + R(phi)(c_j - c_1) and
    h_j = l_j2^2 - l_12^2 - |g_j|^2: linear in u.  By Cramer's rule u = (n_x, n_y) / D,
    and |u| = 1 becomes F(phi) = n_x^2 + n_y^2 - D^2 = 0, a trigonometric polynomial of
    degree 4 (the classical sextic, with two spurious roots at infinity).  Its coefficients
    come exactly from a 16-point FFT; F(phi) = z^-4 P(z) with z = exp(i phi) and P a
    polynomial of degree 8 whose unit-circle roots are the real platform angles.

    Returns the function that maps phi to (C_1, residual data) and the roots of P.
    """
    B = km.A + km.l1[:, None] * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    e = km.c - km.c[0]
    l12 = km.l2[0]

    def terms(phi):
        phi = np.atleast_1d(phi)
        c, s = np.cos(phi), np.sin(phi)
        g, h = [], []
        for j in (1, 2):
            gj = (B[0] - B[j])[None, :] + np.stack([c * e[j, 0] - s * e[j, 1],
                                                    s * e[j, 0] + c * e[j, 1]], -1)
            g.append(gj)
            h.append(km.l2[j] ** 2 - l12**2 - np.sum(gj**2, axis=1))
        D = g[0][:, 0] * g[1][:, 1] - g[0][:, 1] * g[1][:, 0]
        nx = (h[0] * g[1][:, 1] - h[1] * g[0][:, 1]) / (2 * l12)
        ny = (g[0][:, 0] * h[1] - g[1][:, 0] * h[0]) / (2 * l12)
        return B, g, h, D, nx, ny

    samples = 2 * np.pi * np.arange(16) / 16
    _, _, _, D, nx, ny = terms(samples)
    coeffs = np.fft.fft(nx**2 + ny**2 - D**2) / 16  # coeffs[k] multiplies exp(i k phi)
    poly = np.array([coeffs[k % 16] for k in range(4, -5, -1)])  # z^8 ... z^0
    scale = np.max(np.abs(poly))
    if scale == 0:
        return terms, np.array([])
    poly = poly / scale
    while len(poly) > 1 and abs(poly[0]) < 1e-13:
        poly = poly[1:]
    return terms, np.roots(poly)


def _fk_candidates(km: KinematicModel, theta: np.ndarray, circle_tol=1e-3):
    """Starting poses for Newton from the unit-circle roots of the platform-angle polynomial."""
    terms, roots = _platform_angle_polynomial(km, theta)
    roots = roots[np.abs(np.abs(roots) - 1) < circle_tol]
    if roots.size == 0:
        return np.empty((0, 3))
    phi = np.angle(roots)
    B, g, h, D, nx, ny = terms(phi)
    cands = []
    for k, ph in enumerate(phi):
        G = np.array([g[0][k], g[1][k]])
        rhs = np.array([h[0][k], h[1][k]]) / (2 * km.l2[0])
        u = np.linalg.lstsq(G, rhs, rcond=None)[0]
        norm = np.linalg.norm(u)
        u = u / norm if norm > 0 else np.array([1.0, 0.0])
        C1 = B[0] + km.l2[0] * u
        c, s = np.cos(ph), np.sin(ph)
        P = C1 - np.array([c * km.c[0, 0] - s * km.c[0, 1], s * km.c[0, 0] + c * km.c[0, 1]])
        cands.append([P[0], P[1], ph])
    return np.array(cands)


def _dedupe(poses: np.ndarray, L: float, tol=1e-7) -> np.ndarray:
    kept = []
    for p in poses:
        if all(np.hypot(*(p[:2] - q[:2])) + L * abs(_wrap_np(p[2] - q[2])) > tol for q in kept):
            kept.append(p)
    kept = np.array(kept).reshape(-1, 3)
    return kept[np.argsort(kept[:, 2])]


def forward_kinematics_all(theta, params=None):
    """Every real assembly (platform pose) of the actuated angles ``theta`` (up to 6).

    The forward kinematics is reduced to one trigonometric equation in the platform angle
    (see :func:`_platform_angle_polynomial`), whose roots are found as the unit-circle
    roots of a degree-8 polynomial and refined by Newton on the full loop closure.  Each
    returned pose closes all three loops to :data:`FK_RESIDUAL_TOL` and no two coincide.

    Parameters
    ----------
    theta : array_like, shape (3,) or (N, 3)

    Returns
    -------
    ndarray, shape (n, 3), sorted by phi, or a list of them for a batch
    """
    params = _params(params)
    th, single = _poses("theta", theta)
    km = model(params)
    out = []
    for row in np.atleast_2d(th):
        cands = _fk_candidates(km, row)
        if len(cands) == 0:
            out.append(np.empty((0, 3)))
            continue
        (sol,) = km.evaluate(km.fk_newton, cands, row)
        ok = np.all(np.isfinite(sol), axis=1)
        sol = sol[ok]
        if len(sol):
            (r,) = km.evaluate(km.residual, sol, row)
            sol = sol[np.max(np.abs(r), axis=1) < FK_RESIDUAL_TOL]
        sol[:, 2] = _wrap_np(sol[:, 2])
        out.append(_dedupe(sol, km.char_length_m))
    return out[0] if single else out
