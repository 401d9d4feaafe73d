"""Forward kinematics: the assembly near a guess, every assembly, and the working mode.

:func:`forward_kinematics` runs Newton on the loop closure from a guess (through
``casadi.rootfinder``, or compiled unrolled steps for long batches);
:func:`forward_kinematics_all` finds every real assembly from the roots of one polynomial in
the platform angle (:func:`_platform_angle_polynomial`).  :func:`working_mode` and
:func:`classify_pose` say in which mode a pose is assembled and whether it is singular.
"""

from __future__ import annotations

import numpy as np

from ..errors import ForwardKinematicsError
from .inverse import _measures_raw
from .symbolic import KinematicModel, _mode, _params, _poses, model

__all__ = [
    "FK_RESIDUAL_TOL",
    "forward_kinematics",
    "forward_kinematics_all",
    "working_mode",
    "classify_pose",
]

#: residual below which a forward-kinematics solution counts as assembled, m^2
FK_RESIDUAL_TOL = 1e-10


def _wrap_np(angle):
    return np.arctan2(np.sin(angle), np.cos(angle))


def forward_kinematics(theta, guess, params=None, compiled=False) -> np.ndarray:
    """Find the assembly (platform pose) nearest ``guess`` for actuated angles ``theta``.

    Newton's method on the loop closure through ``casadi.rootfinder``, started at ``guess``;
    the solution is accepted only when every residual is below :data:`FK_RESIDUAL_TOL`
    (1e-10 m^2).  For every assembly at once, see
    :func:`rrr_analysis.forward_kinematics_all`.

    Parameters
    ----------
    theta : array_like
        Actuated angles, shape (3,) or (N, 3) [rad].
    guess : array_like
        Starting pose(s) ``(x, y, phi)``, shape (3,) or (N, 3) (one row broadcasts to
        every theta) [m, m, rad]; Newton converges to the assembly mode whose basin holds
        it.
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.
    compiled : bool, optional
        Use ``FK_UNROLLED_ITERATIONS`` (:mod:`rrr_analysis.kinematics`) Newton steps
        compiled to native code instead
        of ``casadi.rootfinder`` (for long batches with close guesses, such as a simulated
        run; 20 times faster there, after a compilation of a few seconds on first use).
        The same residual check applies (compiled too).  Default False.

    Returns
    -------
    numpy.ndarray
        Platform pose(s) ``(x, y, phi)`` with phi wrapped to (-pi, pi], shape (3,) when
        ``theta`` and ``guess`` are single, else (N, 3) [m, m, rad].

    Raises
    ------
    ForwardKinematicsError
        If Newton does not converge (near a type II singularity, or ``theta`` assembles no
        pose near the guess), naming the offending row and its residual.
    ValueError
        If ``theta`` or ``guess`` is not of shape (3,) or (N, 3), or not finite.

    Examples
    --------
    Back to the pose from its actuated angles and a guess 2 cm and 0.05 rad off:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> theta = rrr.inverse_kinematics([0.5, 0.35, 0.0])
    >>> np.round(rrr.forward_kinematics(theta, guess=[0.48, 0.37, 0.05]), 6) + 0.0
    array([0.5 , 0.35, 0.  ])
    """
    params = _params(params)
    th, single_t = _poses("theta", theta)
    g, single_g = _poses("guess", guess)
    pose, res, th2 = _fk_solve(model(params), th, g, compiled)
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


def _fk_solve(km, th, g, compiled):
    """Newton from the guesses and the loop-closure residual of each row: ``(pose
    (unwrapped phi), largest |residual| per row (inf where Newton gave no finite pose),
    theta broadcast to the rows)``."""
    newton = km.batch.compiled(km.fk_unrolled) if compiled else km.fk_newton
    pose = km.evaluate(newton, pose0=g, theta=th)["pose"]
    th2 = np.broadcast_to(np.atleast_2d(th), pose.shape)
    res = np.full(len(pose), np.inf)
    ok = np.all(np.isfinite(pose), axis=1)
    if np.any(ok):
        residual = km.batch.compiled(km.residual) if compiled else km.residual
        r = km.evaluate(residual, pose=pose[ok], theta=th2[ok])["residual"]
        res[ok] = np.max(np.abs(r), axis=1)
    return pose, res, th2


def forward_kinematics_rows(theta, guess, params=None):
    """:func:`forward_kinematics` (compiled) of (N, 3) rows without raising: ``(pose
    (N, 3), converged (N,) bool)``; a row that did not converge has an undefined pose.  The
    same arithmetic row by row, so that a stack of many runs' rows gives each run's poses
    bitwise."""
    th, _ = _poses("theta", theta)
    g, _ = _poses("guess", guess)
    pose, res, _ = _fk_solve(model(_params(params)), th, g, True)
    pose[:, 2] = _wrap_np(pose[:, 2])
    return pose, res < FK_RESIDUAL_TOL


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
    """Find every real assembly (platform pose) of the actuated angles ``theta`` (up to 6).

    The forward kinematics is reduced to one trigonometric equation in the platform angle
    (``_platform_angle_polynomial``: the classical sextic), whose roots are found as the
    unit-circle roots of a degree-8 polynomial and refined by Newton on the full loop
    closure.  Each returned pose closes all three loops to :data:`FK_RESIDUAL_TOL`
    (1e-10 m^2) and no two coincide.  Assemblies in every working mode are returned; use
    :func:`rrr_analysis.working_mode` to tell them apart.

    Parameters
    ----------
    theta : array_like
        Actuated angles, shape (3,) or (N, 3) [rad].
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.

    Returns
    -------
    numpy.ndarray or list of numpy.ndarray
        For one theta, the poses ``(x, y, phi)`` sorted by phi, shape (n, 3) with n from 0
        (no assembly) to 6 [m, m, rad]; for a batch, a list of N such arrays.

    Raises
    ------
    ValueError
        If ``theta`` is not of shape (3,) or (N, 3), or not finite.

    Examples
    --------
    The actuated angles of the paper's initial pose assemble the robot in two ways:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> theta = rrr.inverse_kinematics([0.5, 0.35, 0.0])
    >>> np.round(rrr.forward_kinematics_all(theta), 4) + 0.0
    array([[ 0.4725,  0.3693, -1.0653],
           [ 0.5   ,  0.35  ,  0.    ]])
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
        sol = km.evaluate(km.fk_newton, pose0=cands, theta=row)["pose"]
        ok = np.all(np.isfinite(sol), axis=1)
        sol = sol[ok]
        if len(sol):
            r = km.evaluate(km.residual, pose=sol, theta=row)["residual"]
            sol = sol[np.max(np.abs(r), axis=1) < FK_RESIDUAL_TOL]
        sol[:, 2] = _wrap_np(sol[:, 2])
        out.append(_dedupe(sol, km.char_length_m))
    return out[0] if single else out


def working_mode(pose, theta, params=None) -> np.ndarray:
    """Give the working mode (+1/-1 per chain) in which ``theta`` assembles ``pose``.

    mode_i is +1 when the elbow B_i lies to the left of the directed line A_i -> C_i (the
    + of eq. (1); see :mod:`rrr_analysis.kinematics`) or on it (a stretched or folded
    chain, where both modes assemble the same theta), -1 when it lies to the right.
    ``theta`` is assumed to assemble ``pose`` (:func:`rrr_analysis.loop_closure` near
    zero).

    Parameters
    ----------
    pose : array_like
        Platform pose(s) ``(x, y, phi)``, shape (3,) or (N, 3) [m, m, rad].
    theta : array_like
        Actuated angles, shape (3,) or (N, 3) [rad].
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.

    Returns
    -------
    numpy.ndarray
        Integers +1 or -1, shape (3,) when both are single, else (N, 3).

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> pose = [0.5, 0.35, 0.0]
    >>> theta = rrr.inverse_kinematics(pose, mode=(1, -1, 1))
    >>> rrr.working_mode(pose, theta)
    array([ 1, -1,  1])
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



def classify_pose(pose, params=None, mode=None, tol=1e-3):
    """Classify pose(s) as unreachable, type I, type II, type III or regular.

    A pose is ``'type I'`` when ``|det_B_normalized| < tol`` (a stretched or folded chain),
    ``'type II'`` when ``|det_A_normalized| < tol``, ``'type III'`` when both hold, and
    ``'unreachable'`` when a chain cannot reach it (see
    :class:`rrr_analysis.SingularityMeasures` for the normalized determinants).

    Parameters
    ----------
    pose : array_like
        Platform pose(s) ``(x, y, phi)``, shape (3,) or (N, 3) [m, m, rad].
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.
    mode : sequence of 3 int, optional
        Working mode, +1 or -1 per chain; default ``params.geometry.mode``.
    tol : float, optional
        Threshold on both normalized determinants [-] (default 1e-3).

    Returns
    -------
    str or numpy.ndarray of str
        One of ``'unreachable'``, ``'type I'``, ``'type II'``, ``'type III'``,
        ``'regular'``; an array of shape (N,) for a batch.  Never raises for an
        unreachable pose.

    Examples
    --------
    A regular pose, one out of reach, and one with chain 1 stretched:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> rrr.classify_pose([0.5, 0.35, 0.0])
    'regular'
    >>> stretched = [np.sqrt(3) / 2 + 0.2 * np.cos(np.pi / 6), 0.6, 0.0]
    >>> rrr.classify_pose([[0.5, 0.35, 0.0], [1.5, 0.35, 0.0], stretched])
    array(['regular', 'unreachable', 'type I'], dtype='<U11')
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
