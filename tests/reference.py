"""Independent reference computations for the tests (plain numpy, no CasADi)."""

import numpy as np
from scipy.optimize import brentq


def rot(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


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
