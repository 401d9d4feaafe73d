"""Eqs. (24)-(34): eta of eq. (34) minimises the quadratic (25) in eta, and which steps of
eqs. (26)-(30) do not hold for the real network.

Run: python derivations/learning_rate.py   (exit status 1 if a check fails)
"""

import numpy as np
import sympy as sp
from _check import check, finish

ERRATA = ("eq. (25)", "eq. (26)", "eq. (28)", "eq. (29)", "eq. (30)", "eq. (32)", "eq. (33)",
          "eq. (34)")

eta, q = sp.symbols("eta q", real=True)
e1, e2, K1, K2, S1, S2 = sp.symbols("epsilon_1 epsilon_2 K_1 K_2 S_1 S_2", real=True)
d1, d2 = sp.symbols("Delta_1 Delta_2", real=True)
# eq. (25): V2(t+1) - V2(t) with eps(t+1) = eps + Delta
lhs = sp.Rational(1, 2) * ((e1 + d1) ** 2 + (e2 + d2) ** 2) - sp.Rational(1, 2) * (e1**2 + e2**2)
check("eq. (25): dV2 = sum_j eps_j d eps_j + (d eps_j)^2 / 2 (an identity)",
      sp.simplify(lhs - (e1 * d1 + e2 * d2 + (d1**2 + d2**2) / 2)) == 0)
# eq. (33) into eq. (25)
dV2 = (e1 * d1 + e2 * d2 + (d1**2 + d2**2) / 2).subs({d1: K1 * S1 * q * eta,
                                                     d2: K2 * S2 * q * eta})
A = e1 * K1 * S1 + e2 * K2 * S2
B = K1**2 * S1**2 + K2**2 * S2**2
eta34 = -A / (B * q)
check("eq. (34) is the stationary point of dV2(eta)",
      sp.simplify(sp.diff(dV2, eta).subs(eta, eta34)) == 0)
check("and a minimum: d^2 dV2 / d eta^2 = B q^2 >= 0",
      sp.simplify(sp.diff(dV2, eta, 2) - B * q**2) == 0)
check("the minimum is -A^2 / (2 B) <= 0, whatever q",
      sp.simplify(dV2.subs(eta, eta34) + A**2 / (2 * B)) == 0)
roots = sp.solve(sp.Eq(dV2, 0), eta)
check("dV2 <= 0 exactly for eta between 0 and 2 eta* (its roots are 0 and 2 eta*)",
      len(roots) == 2 and 0 in roots and any(sp.simplify(r - 2 * eta34) == 0 for r in roots))

# eq. (26): the inverse of eq. (16) -- an identity for unclipped inputs only
emin, emax, ein = sp.symbols("e_min e_max e", real=True)
inj = 2 / (emax - emin) * (ein - emin) - 1
check("eq. (26): d eps = K_j d in_j with K_j = (eps_max - eps_min)/2 (eq. 27), unclipped",
      sp.simplify(sp.diff(inj, ein) * (emax - emin) / 2 - 1) == 0,
      "inputs clipped to [-1, 1] break it")

# eqs. (28)-(30): d in_j / d w_il.  The inputs are measured synchronization errors: in the
# network they do not depend on the weights at all.  Their change comes through the plant.
# Test the prediction of eq. (33) against the realized change in a simulated run.
from rrr_analysis.simulation import simulate  # noqa: E402

r = simulate(2, "SYNC2")
pred = r.internals["pred_d_eps"][:-1]  # (steps, actuator, j)
realized = np.diff(r.internals["eps"], axis=0)
rel = np.abs(realized - pred) / np.maximum(np.abs(realized), 1e-12)
sign_agree = np.mean(np.sign(realized) == np.sign(pred))
check("eqs. (28)-(30), (32)-(33) do not predict the realized d eps of the closed loop",
      np.median(rel) > 0.5,
      f"median relative error {np.median(rel):.3g}, signs agree at {sign_agree:.0%} of steps")
print("note: eq. (29) writes d in_j / d w_il = in_i, pairing the input index with the "
      "hidden-neuron index of eq. (17); eq. (32) then sums w_i / w_ij over i = 1..3 where "
      "eq. (30) summed over i = 1..2 and l = 1..3 (see ERRATA.md)")

finish()
