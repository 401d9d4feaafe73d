"""Eqs. (1)-(4) against the loop closure, and which sign of eq. (1) gives which mode.

Run: python derivations/inverse_kinematics.py   (exit status 1 if a check fails)
"""

import numpy as np
import sympy as sp
from _check import check, finish

ERRATA = ("eq. (1)", "eq. (2)", "eq. (3)")

th, l1, l2, dx, dy, tt = sp.symbols("theta l_1 l_2 d_x d_y t", real=True)
# loop closure of one chain: |C - A - l1 (cos th, sin th)|^2 = l2^2
closure = (dx - l1 * sp.cos(th)) ** 2 + (dy - l1 * sp.sin(th)) ** 2 - l2**2
D = l2**2 - l1**2 - dx**2 - dy**2  # eq. (4)
E, F = 2 * l1 * dx, 2 * l1 * dy
check("the loop closure is -(D + E cos theta + F sin theta) = 0 with D, E, F of eq. (4)",
      sp.simplify(sp.expand(closure) + (D + E * sp.cos(th) + F * sp.sin(th))) == 0)
# tan(theta/2) = t turns it into (D - E) t^2 + 2 F t + (D + E) = 0
half = (D + E * (1 - tt**2) / (1 + tt**2) + F * 2 * tt / (1 + tt**2)) * (1 + tt**2)
check("tan-half-angle form: (D - E) t^2 + 2 F t + (D + E) = 0",
      sp.simplify(sp.expand(half) - ((D - E) * tt**2 + 2 * F * tt + (D + E))) == 0)
roots = sp.solve((D - E) * tt**2 + 2 * F * tt + (D + E), tt)
printed = [(-F + s * sp.sqrt(E**2 + F**2 - D**2)) / (D - E) for s in (1, -1)]
check("its roots are eq. (1): theta = 2 atan((-F +/- sqrt(E^2 + F^2 - D^2)) / (D - E))",
      all(any(sp.simplify(r - p) == 0 for r in roots) for p in printed))

# which sign is which working mode: numerically, on random reachable chains
rng = np.random.default_rng(0)
agree, total = 0, 0
for _ in range(2000):
    a, b = rng.uniform(0.2, 1.0, 2)
    ang = rng.uniform(-np.pi, np.pi)
    dist = rng.uniform(abs(a - b) + 1e-3, a + b - 1e-3)
    x, y = dist * np.cos(ang), dist * np.sin(ang)
    Dn, En, Fn = b**2 - a**2 - x**2 - y**2, 2 * a * x, 2 * a * y
    plus = 2 * np.arctan((-Fn + np.sqrt(En**2 + Fn**2 - Dn**2)) / (Dn - En))
    mode_of_plus = np.sign(x * np.sin(plus) - y * np.cos(plus))  # +1: B left of A -> C
    agree += mode_of_plus == -1
    total += 1
check("the '+' sign of eq. (1) is working mode -1 and the '-' sign mode +1",
      agree == total, f"{agree}/{total} random chains")

# eqs. (2)-(3) against the toolkit's passive angles (which close the chain, tested)
from rrr_analysis import kinematics as kin  # noqa: E402
from rrr_analysis.params import RobotParams  # noqa: E402

g = RobotParams.paper().geometry
pose = np.array([0.52, 0.33, 0.2])
sol = kin.inverse_kinematics_full(pose)
c, s = np.cos(pose[2]), np.sin(pose[2])
C = pose[:2] + g.platform_array @ np.array([[c, s], [-s, c]])
ok2 = ok3 = True
for i in range(3):
    A = g.base_array[i]
    th_i = sol.theta[i]
    varphi = np.arctan2(C[i, 1] - A[1] - g.link1[i] * np.sin(th_i),
                        C[i, 0] - A[0] - g.link1[i] * np.cos(th_i)) - th_i  # eq. (2)
    ok2 &= abs(np.angle(np.exp(1j * (varphi - sol.link2_relative[i])))) < 1e-12
    psi = np.arctan2(g.platform_array[i, 1], g.platform_array[i, 0])
    gamma = pose[2] + psi - th_i - varphi - np.pi  # eq. (3)
    ok3 &= abs(np.angle(np.exp(1j * (gamma - sol.platform_relative[i])))) < 1e-12
check("eq. (2) gives the toolkit's link-2 angle (l_1i there is l_i1 of the text)", ok2)
check("eq. (3) gives the toolkit's platform-joint angle", ok3)

finish()
