"""Eqs. (21)-(23) against automatic differentiation of eq. (19) through eqs. (16)-(18).

The network output u_k acts on the errors through the plant; write the local sensitivities
as d e_k/d u_k = -g_k (own actuator), d e_m/d u_k = -g_m, d e_n/d u_k = -g_n.

Run: python derivations/pidnn_gradient.py   (exit status 1 if a check fails)
"""

import casadi as ca
import numpy as np
from _check import check, finish

ERRATA = ("eq. (21)", "eq. (22)")

W = ca.SX.sym("w", 3, 2)  # hidden weights w_ij
wo = ca.SX.sym("wo", 3)  # output weights w_i
x = ca.SX.sym("in", 2)  # network inputs in_j (measured, eq. 16)
a1_prev = ca.SX.sym("a1_prev")
W3_prev = ca.SX.sym("w3_prev", 2)
x_prev = ca.SX.sym("in_prev", 2)
a1 = ca.dot(W[0, :].T, x) + a1_prev  # eq. (17)
a2 = ca.dot(W[1, :].T, x)
a3 = ca.dot(W[2, :].T, x) - ca.dot(W3_prev, x_prev)
u = wo[0] * a1 + wo[1] * a2 + wo[2] * a3  # eq. (18)
du_dW = ca.Function("du_dW", [W, wo, x, a1_prev, W3_prev, x_prev],
                    [ca.reshape(ca.jacobian(u, ca.vec(W)), 3, 2)])

rng = np.random.default_rng(0)
args = [rng.normal(size=(3, 2)), rng.normal(size=3), rng.normal(size=2), rng.normal(),
        rng.normal(size=2), rng.normal(size=2)]
ad = np.asarray(du_dW(*args))
paper = np.outer(args[1], args[2])  # d u_k / d w_ij = w_i in_j
check("d u_k / d w_ij = w_i in_j for all three neurons (eq. 21, last factor)",
      np.allclose(ad, paper, atol=1e-14),
      "exact at one step: a_1(t-1) and w_3j(t-1) are past values, not functions of w_ij(t)")

# E of eq. (19) through the plant sensitivities
e0 = ca.SX.sym("e0", 3)  # e_k, e_m, e_n before the step
g = ca.SX.sym("g", 3)  # g_k, g_m, g_n
du = ca.SX.sym("du")
e = e0 - g * du
E = 0.5 * (e[0] - e[1]) ** 2 + 0.5 * (e[0] - e[2]) ** 2
dE_du = ca.Function("dE_du", [e0, g], [ca.substitute(ca.gradient(E, du), du, 0)])
ev = np.array([0.03, -0.01, 0.02])
eps = ev[0] - ev[1:]

def printed_factor(gv):
    # eq. (21): dE/dw_ij ~ -(sum_j eps_j sgn(dy_j/du_k)) w_i in_j, y_1 = e_m, y_2 = e_n
    return -(eps[0] * np.sign(-gv[1]) + eps[1] * np.sign(-gv[2]))

neighbours = np.array([0.0, 0.7, 0.4])
check("through the neighbours alone (g_k = 0) eq. (21) has the true gradient's sign",
      np.sign(float(dE_du(ev, neighbours))) == np.sign(printed_factor(neighbours)),
      "it replaces |d y_j / d u_k| by 1")
own = np.array([1.0, 0.0, 0.0])
check("eq. (21) drops the path through the actuator's own error e_k",
      printed_factor(own) == 0.0 and abs(float(dE_du(ev, own))) > 0,
      f"with only the own sensitivity (the decoupled plant) the true dE/du_k = "
      f"{float(dE_du(ev, own)):.3g} while eq. (21) gives 0 (it only sees sgn noise there)")
# eq. (22): one gradient step of eq. (20) with eq. (21) lowers E to first order when the
# sign of eq. (21) is right (neighbour sensitivities) -- checked on the AD model
step = 1e-3
dW = -step * printed_factor(neighbours) * paper  # eq. (22): eta p w_i in_j, p = -factor
du_step = float(np.sum(ad * dW))
E_fun = ca.Function("E", [e0, g, du], [E])
check("eq. (22) lowers E when eq. (21)'s sign is right",
      float(E_fun(ev, neighbours, du_step)) < float(E_fun(ev, neighbours, 0.0)))

finish()
