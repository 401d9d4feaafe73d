"""Independent reference computations for the tests (plain numpy, no CasADi), and the
pattern that pins an error message word for word."""

import re

import numpy as np
from scipy.optimize import brentq


def exactly(text):
    """A ``match=`` pattern for exactly this message."""
    return "^" + re.escape(text) + "$"


def split_record(flat, layout):
    """A flat record split into named blocks by its layout of (name, width) pairs, in order
    (as a law's ``records`` lay it out)."""
    out, at = {}, 0
    for name, width in layout:
        out[name] = flat[at:at + width]
        at += width
    return out


def rot(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def concurrent_link2_robot(stretched=()):
    """A robot of the paper's links and platform whose base is built so that at the pose
    (0.5, 0.3, 0.1) its three link-2 lines meet at Q = (0.56, 0.95) (det A = 0, type II);
    the chains in ``stretched`` have link 1 along link 2 (det B = 0 too).  Returns
    ``(pose, robot, theta)``, theta assembling the pose."""
    from rrr_analysis.params import Geometry, RobotParams
    pose = np.array([0.5, 0.3, 0.1])
    Q = np.array([0.56, 0.95])
    c = RobotParams.paper().geometry.platform_array
    base, theta = [], []
    for i in range(3):
        C = pose[:2] + rot(pose[2]) @ c[i]
        B = C + 0.6 * (Q - C) / np.linalg.norm(Q - C)
        out = (B - C) / 0.6 if i in stretched else (C - pose[:2]) / np.linalg.norm(C - pose[:2])
        A = B + 0.4 * out
        base.append(tuple(A))
        theta.append(np.arctan2(*(B - A)[::-1]))
    return pose, RobotParams(geometry=Geometry(base=tuple(base))), np.array(theta)


def residual(params, pose, theta):
    g = params.geometry
    A, c = g.base_array, g.platform_array
    out = np.empty(3)
    for i in range(3):
        C = np.asarray(pose[:2]) + rot(pose[2]) @ c[i]
        B = A[i] + g.link1[i] * np.array([np.cos(theta[i]), np.sin(theta[i])])
        out[i] = np.sum((C - B) ** 2) - g.link2[i] ** 2
    return out


def circle_intersections(p0, r0, p1, r1):
    """Both intersections of two circles (branch +1, -1), or None."""
    d = np.linalg.norm(p1 - p0)
    slack = 1e-12 * (r0 + r1)
    if d == 0 or d > r0 + r1 + slack or d < abs(r0 - r1) - slack:
        return None
    a = (r0**2 - r1**2 + d**2) / (2 * d)
    h = np.sqrt(max(r0**2 - a**2, 0.0))
    m = p0 + a * (p1 - p0) / d
    perp = np.array([-(p1 - p0)[1], (p1 - p0)[0]]) / d
    return m + h * perp, m - h * perp


def forward_kinematics_dense(params, theta, n=20000):
    """All assemblies by a dense sweep of the platform angle.

    For each phi, C_1 lies on the circle of radius l_12 about B_1 and on the circle of
    radius l_22 about B_2 - R(phi)(c_2 - c_1); each of the two intersections is a branch,
    and the third loop's residual is scanned for sign changes, refined by brentq.  Where
    the circles stop intersecting, the two branches meet at the tangency; roots between the
    last sample and the tangency are found by locating the tangency first.
    """
    g = params.geometry
    A, c = g.base_array, g.platform_array
    l1, l2 = np.array(g.link1), np.array(g.link2)
    B = A + l1[:, None] * np.stack([np.cos(theta), np.sin(theta)], 1)

    def third(phi, branch):
        R = rot(phi)
        pts = circle_intersections(B[0], l2[0], B[1] - R @ (c[1] - c[0]), l2[1])
        if pts is None:
            return np.nan
        C1 = pts[0 if branch > 0 else 1]
        C3 = C1 + R @ (c[2] - c[0])
        return np.sum((C3 - B[2]) ** 2) - l2[2] ** 2

    def pose_of(phi, branch):
        R = rot(phi)
        pts = circle_intersections(B[0], l2[0], B[1] - R @ (c[1] - c[0]), l2[1])
        C1 = pts[0 if branch > 0 else 1]
        P = C1 - R @ c[0]
        return np.array([P[0], P[1], phi])

    def gap(phi):
        # > 0 where the two circles for C_1 intersect
        d = np.linalg.norm(B[0] - (B[1] - rot(phi) @ (c[1] - c[0])))
        return min(l2[0] + l2[1] - d, d - abs(l2[0] - l2[1]))

    grid = np.linspace(-np.pi, np.pi, n + 1)
    vals = {b: np.array([third(p, b) for p in grid]) for b in (1, -1)}
    sols = []
    for branch in (1, -1):
        v = vals[branch]
        for k in range(n):
            a, b = v[k], v[k + 1]
            if np.isfinite(a) and np.isfinite(b) and a * b < 0:
                phi = brentq(third, grid[k], grid[k + 1], args=(branch,), xtol=1e-14)
                sols.append(pose_of(phi, branch))
    for k in range(n):
        inside, outside = (k, k + 1) if np.isfinite(vals[1][k]) else (k + 1, k)
        if np.isfinite(vals[1][inside]) and not np.isfinite(vals[1][outside]):
            phi_t = brentq(gap, grid[inside], grid[outside], xtol=1e-15)
            for branch in (1, -1):
                a, b = vals[branch][inside], third(phi_t, branch)
                if np.isfinite(b) and a * b < 0:
                    lo, hi = sorted((grid[inside], phi_t))
                    phi = brentq(third, lo, hi, args=(branch,), xtol=1e-15)
                    sols.append(pose_of(phi, branch))
    return np.array(sols).reshape(-1, 3)


def ik_circles(pose, mode=(1, 1, 1), params=None, chains=(0, 1, 2)):
    """Actuated angles of ``chains`` by intersecting the circles about A_i (radius l_i1) and
    C_i (l_i2), the elbow left of A_i -> C_i for mode +1; NaN for the other chains.
    ``params`` defaults to the paper's robot."""
    from rrr_analysis.params import RobotParams
    g = (params or RobotParams.paper()).geometry
    out = np.full(3, np.nan)
    for i in chains:
        C = pose[:2] + rot(pose[2]) @ g.platform_array[i]
        A = g.base_array[i]
        left, right = circle_intersections(A, g.link1[i], C, g.link2[i])
        B = left if mode[i] > 0 else right
        out[i] = np.arctan2(B[1] - A[1], B[0] - A[0])
    return out


def ik_numpy(params, pose, mode):
    """Inverse kinematics from eq. (1) (tan-half-angle form), plain numpy.

    The sign of eq. (1) that gives ``mode`` is chosen by the side of the elbow, so this
    is independent of the package's atan2/acos form.  Returns theta and the absolute
    link-2 angles.
    """
    g = params.geometry
    A, c = g.base_array, g.platform_array
    theta, alpha = np.empty(3), np.empty(3)
    for i in range(3):
        C = np.asarray(pose[:2]) + rot(pose[2]) @ c[i]
        dx, dy = C - A[i]
        l1, l2 = g.link1[i], g.link2[i]
        D = l2**2 - l1**2 - dx**2 - dy**2
        E, F = 2 * l1 * dx, 2 * l1 * dy
        for s in (1, -1):
            t = 2 * np.arctan((-F + s * np.sqrt(E**2 + F**2 - D**2)) / (D - E))
            u = np.array([np.cos(t), np.sin(t)])
            if np.sign(dx * u[1] - dy * u[0]) == mode[i]:
                break
        B = A[i] + l1 * u
        theta[i] = t
        alpha[i] = np.arctan2(C[1] - B[1], C[0] - B[0])
    return theta, alpha


def body_coordinates(params, pose, mode):
    """Centre-of-mass positions and angles of the 7 moving bodies, plain numpy."""
    g = params.geometry
    theta, alpha = ik_numpy(params, pose, mode)
    out = []
    for i in range(3):
        u1 = np.array([np.cos(theta[i]), np.sin(theta[i])])
        B = g.base_array[i] + g.link1[i] * u1
        C = np.asarray(pose[:2]) + rot(pose[2]) @ g.platform_array[i]
        out.append((g.base_array[i] + 0.5 * g.link1[i] * u1, theta[i]))
        out.append((0.5 * (B + C), alpha[i]))
    out.append((np.asarray(pose[:2]) + rot(pose[2]) @ g.platform_array.mean(axis=0), pose[2]))
    return out


def kinetic_energy_fd(params, pose, pose_dot, mode, h=1e-4):
    """Kinetic energy of links and platform, velocities by a 4th-order central difference."""
    g = params.geometry
    m = params.masses
    I1 = [m.link1 * li**2 / 12 for li in g.link1]
    I2 = [m.link2 * li**2 / 12 for li in g.link2]
    c = g.platform_array
    Ip = m.platform * sum(np.sum((c[i] - c[(i + 1) % 3]) ** 2) for i in range(3)) / 36
    masses = [m.link1, m.link2] * 3 + [m.platform]
    inertias = [v for pair in zip(I1, I2, strict=True) for v in pair] + [Ip]
    pose, pose_dot = np.asarray(pose, float), np.asarray(pose_dot, float)
    at = {k: body_coordinates(params, pose + k * h * pose_dot, mode) for k in (-2, -1, 1, 2)}
    T = 0.0
    for b in range(7):
        def deriv(j, at=at, b=b):
            f = {k: (at[k][b][0] if j == 0 else np.unwrap([at[k][b][1] for k in (-2, -1, 1, 2)])
                     [[-2, -1, 1, 2].index(k)]) for k in (-2, -1, 1, 2)}
            return (-f[2] + 8 * f[1] - 8 * f[-1] + f[-2]) / (12 * h)
        v, w = deriv(0), deriv(1)
        T += 0.5 * masses[b] * np.dot(v, v) + 0.5 * inertias[b] * w**2
    return T
