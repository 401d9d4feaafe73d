"""Derive the SMC voltage of eq. (12) from eqs. (5)-(8) and compare with eqs. (9)-(12).

Run: python derivations/smc_law.py   (exit status 1 if a check fails)
"""

import sympy as sp
from _check import check, finish

#: equations this script settles (kept in step with ERRATA.md by the test suite)
ERRATA = ("eq. (8)", "eq. (9)", "eq. (10)", "eq. (11)", "eq. (12)")

t = sp.symbols("t", real=True)
Kt, Kb, b, J, Ra, La, C, K = sp.symbols("K_t K_b b J R_a L_a C K", positive=True)
V = sp.symbols("V", real=True)
th, i, thr = (sp.Function(n, real=True)(t) for n in ("theta", "i", "theta_r"))
d = sp.diff

# eqs. (5)-(6)
eq5 = sp.Eq(d(th, t, 2), Kt / J * i - b / J * d(th, t))
eq6 = sp.Eq(d(i, t), -Ra / La * i - Kb / La * d(th, t) + V / La)
# eq. (7) and the reaching law (8)
sigma = (d(thr, t) - d(th, t)) + C * (thr - th)
s = sp.symbols("sigma", real=True)
check("eq. (8): K |sigma| sign(sigma) = K sigma (the law is linear)",
      sp.simplify(K * sp.Abs(s) * sp.sign(s) - K * s) == 0)

# theta'' with i from eq. (6): i = (V - Kb w - La di/dt) / Ra
didt = sp.symbols("didt", real=True)
i_of_V = (V - Kb * d(th, t) - La * didt) / Ra
thdd = eq5.rhs.subs(i, i_of_V)
eq10_derived = sp.expand(thdd)
eq10_printed_rhs_with_didt = (Kt / (Ra * J) * V - La * Kt / (Ra * J) * didt
                              - (Ra * b + Kb * Kt) / (Ra * J) * d(th, t))
check("eq. (10): theta'' = Kt/(Ra J) V - La Kt/(Ra J) di/dt - (Ra b + Kb Kt)/(Ra J) w",
      sp.simplify(eq10_derived - eq10_printed_rhs_with_didt) == 0,
      "the paper prints theta-dot for theta'' on the left and for di/dt in the second term")

# eq. (9): sigma' = theta_r'' + C theta_r' - theta'' - C theta'
sigma_dot = d(sigma, t)
eq9_correct = d(thr, t, 2) + C * d(thr, t) - d(th, t, 2) - C * d(th, t)
check("eq. (9): sigma' = theta_r'' + C theta_r' - theta'' - C w",
      sp.simplify(sigma_dot - eq9_correct) == 0,
      "the paper prints theta-dot = theta_r-dot + C theta_r-dot - theta-dot - C theta")

# eq. (11): sigma' with eq. (10) substituted
sigma_dot_V = eq9_correct.subs(d(th, t, 2), thdd)
eq11_correct = (d(thr, t, 2) + C * d(thr, t) + ((Ra * b + Kb * Kt) / (Ra * J) - C) * d(th, t)
                - Kt / (Ra * J) * V + La * Kt / (Ra * J) * didt)
check("eq. (11): sigma' = theta_r'' + C theta_r' + ((Ra b + Kb Kt)/(Ra J) - C) w "
      "- Kt/(Ra J) V + La Kt/(Ra J) di/dt", sp.simplify(sigma_dot_V - eq11_correct) == 0,
      "printed with theta-dot for sigma', theta_r'' and di/dt")

# eq. (12): solve sigma' = -K sigma for V
V12 = sp.solve(sp.Eq(sigma_dot_V, -K * sigma), V)[0]
eq12_correct = Ra * J / Kt * (d(thr, t, 2) + C * d(thr, t)
                              + ((Ra * b + Kb * Kt) / (Ra * J) - C) * d(th, t)
                              + La * Kt / (Ra * J) * didt + K * sigma)
check("eq. (12): V = (Ra J/Kt)[theta_r'' + C theta_r' + ((Ra b + Kb Kt)/(Ra J) - C) w "
      "+ (La Kt/(Ra J)) di/dt + K sigma]", sp.simplify(V12 - eq12_correct) == 0,
      "printed with theta_r-dot for theta_r'' and theta-dot for di/dt")

# the toolkit's controller implements exactly this law (di/dt neglected by default)
import numpy as np  # noqa: E402

from rrr_analysis.controllers.smc import SMC, SMCSettings  # noqa: E402
from rrr_analysis.params import Motor  # noqa: E402

m = Motor()
vals = {Kt: m.Kt, Kb: m.Kb, b: m.b, J: m.J, Ra: m.Ra, La: m.La, C: 2.0, K: 10.0, didt: 0.0}
x = dict(th_r=0.3, dth_r=0.2, ddth_r=-0.1, th=0.25, w=0.15)
expr = eq12_correct.subs(vals).subs({d(thr, t, 2): x["ddth_r"], d(thr, t): x["dth_r"],
                                     d(th, t): x["w"]}).subs({thr: x["th_r"], th: x["th"]})
ours, _ = SMC(m, SMCSettings(), 0.01).voltage(*(np.array([x[k]]) for k in
                                                ("th_r", "dth_r", "ddth_r", "th", "w")),
                                             np.zeros(1))
check("the toolkit's SMC voltage equals the derived eq. (12)",
      abs(float(expr) - float(ours[0])) < 1e-15 * max(1.0, abs(float(expr))))

# with di/dt exact (eq. (6) substituted) the voltage drops out: the law is not causal
V_exact = eq12_correct.subs(didt, eq6.rhs.subs(i, sp.Symbol("i")))
coeff = sp.simplify(sp.diff(V_exact, V))
check("with di/dt from eq. (6), V appears on both sides with coefficient 1",
      sp.simplify(coeff - 1) == 0, "V - V = ...: eq. (12) then fixes no voltage")

finish()
