"""The symbolic 3-RRR model: CasADi SX expressions and the named Functions built from them.

Loop closure, inverse kinematics (eqs. (1)-(4)), the Jacobians ``A`` and ``B``, the
singularity measures, the actuator rates and Newton's method on the loop closure, as
``casadi.Function`` objects with named inputs and outputs, built once per parameter set
(:func:`model`).  Evaluate them by name on batches with :meth:`KinematicModel.evaluate`;
the functions of :mod:`.inverse` and :mod:`.forward` do that for numbers.  The conventions
(pose, theta, working mode) are in the package docstring, :mod:`rrr_analysis.kinematics`.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from ..errors import UnreachablePoseError
from ..params import RobotParams
from .batch import BatchEvaluator

__all__ = ["FK_UNROLLED_ITERATIONS", "KinematicModel", "model"]

#: Newton iterations of the compiled batch forward kinematics (quadratic convergence from
#: a guess within a few cm reaches machine precision in 4 to 5)
FK_UNROLLED_ITERATIONS = 8


def _rot(phi):
    c, s = ca.cos(phi), ca.sin(phi)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


def _wrap(angle):
    return ca.atan2(ca.sin(angle), ca.cos(angle))


class KinematicModel:
    """The CasADi Functions of one parameter set, built once and reused.

    Use :func:`model` to get the cached instance of a parameter set.  Every Function is
    named and has named inputs and outputs; call it by name (``km.ik(pose=p, mode=m)``,
    ``km.evaluate(km.ik, pose=P, mode=m)["theta"]``), never by output position.

    Attributes
    ----------
    params : RobotParams
        A robot of this geometry, with the default motor, gears and masses (kinematics
        depend on the geometry alone: robots that differ in the rest share this model).
    residual : casadi.Function
        ``loop_closure(pose, theta) -> residual``: |C_i - B_i|^2 - l_i2^2, m^2.
    jacobians, jacobians_flat : casadi.Function
        ``jacobians(pose, theta) -> (A, B)`` and ``jacobians_flat(pose, theta) -> (A, B)``:
        d residual / d pose and d residual / d theta, as 3x3 matrices or flattened
        column-major to 9 rows (for batches).
    ik : casadi.Function
        ``ik(pose, mode) -> (theta, link2_relative, platform_relative, link2_absolute,
        distance, margin)``: eqs. (1)-(4); ``margin`` is the reach margin of each chain, m
        (negative when a chain cannot reach).  The argument of eq. (1)'s acos is clamped to
        [-1, 1], so that a chain just out of reach (by rounding) is stretched or folded
        towards C_i, not NaN.
    measures : casadi.Function
        ``singularity_measures(pose, mode) -> (theta, margin, A_h, B_diag, det_A, det_B,
        det_A_n, det_B_n)``: IK and both Jacobians, for maps.
    ik_rates : casadi.Function
        ``ik_rates(pose, pose_dot, pose_ddot, mode) -> (theta, theta_dot, theta_ddot,
        margin)``.
    reach, det_A_margin : casadi.Function
        ``reach_margin(pose) -> margin`` and ``det_A_margin(pose, mode) -> (margin,
        det_A_n)``: cheap subsets for dense sweeps.
    fk_newton, fk_unrolled : casadi.Function
        ``fk(pose0, theta) -> pose`` and ``fk_unrolled(pose0, theta) -> pose``: Newton on
        the loop closure from the guess ``pose0``, by ``casadi.rootfinder`` or
        :data:`FK_UNROLLED_ITERATIONS` unrolled steps (an SX graph that compiles).
    """

    def __init__(self, params: RobotParams):
        self.params = params
        g = params.geometry
        self.A = g.base_array
        self.c = g.platform_array
        self.l1 = np.array(g.link1)
        self.l2 = np.array(g.link2)
        self.char_length_m = g.characteristic_length_m
        self.batch = BatchEvaluator()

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

        # Inverse kinematics, eqs. (1)-(4) in the atan2/acos form (see the package docstring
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
        jac = self.jacobians(pose=pose, theta=th)
        A_ik, B_ik = jac["A"], jac["B"]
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
        # long batches with good guesses (the simulator's pose along a run).  Its inputs are
        # named like the rootfinder's (which names x0 "pose0"), so either serves one call.
        xk = pose
        for _ in range(FK_UNROLLED_ITERATIONS):
            xk = xk - ca.solve(ca.substitute(jac_A, pose, xk), ca.substitute(residual, pose, xk))
        self.fk_unrolled = ca.Function("fk_unrolled", [pose, theta], [ca.cse(xk)],
                                       ["pose0", "theta"], ["pose"])

    # -- batched evaluation (see .batch) -------------------------------------------------
    def evaluate(self, f: ca.Function, /, *args, **inputs):
        """Evaluate ``f`` row-wise on (N, k) arrays; see :meth:`.BatchEvaluator.evaluate`.

        By name (``km.evaluate(km.reach, pose=P)["margin"]``) it returns a dict keyed by
        output name; by position, a list in output order.
        """
        return self.batch.evaluate(f, *args, **inputs)

    def raise_unreachable(self, margin, distance, index_offset=None):
        """Raise :class:`UnreachablePoseError` for the first pose with a negative margin."""
        bad = np.argwhere(margin < 0)
        if bad.size:
            row, chain = bad[0]
            reach = (abs(self.l1[chain] - self.l2[chain]), self.l1[chain] + self.l2[chain])
            raise UnreachablePoseError(int(chain) + 1, distance[row, chain], reach,
                                       None if index_offset is None else int(row))


def model(params: RobotParams | None = None) -> KinematicModel:
    """The cached :class:`KinematicModel` of ``params`` (default: the paper's robot).

    Kinematics depend on the geometry alone, so robots that differ only in their motors or
    masses (every draw of a motor-mismatch study) share one model and its compiled code.
    """
    return _model_of(params.geometry if params is not None else RobotParams.paper().geometry)


@functools.lru_cache(maxsize=16)
def _model_of(geometry) -> KinematicModel:
    return KinematicModel(RobotParams(geometry=geometry))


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

