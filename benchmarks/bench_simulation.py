"""Benchmark: one 6 s run of each controller on each plant, against a straightforward
reference: the same NONSYNC loop on the decoupled motors with scipy's solve_ivp (LSODA)
between samples and a Python right-hand side.

Targets: decoupled NONSYNC at least 50x faster than the reference, SYNC2 within 3x of
NONSYNC, a multibody 6 s run under 0.5 s (plants built and compiled once beforehand).

    python benchmarks/bench_simulation.py
"""

import timeit

import numpy as np
from scipy.integrate import solve_ivp

from rrr_analysis import kinematics as kin
from rrr_analysis.controllers import make_controller
from rrr_analysis.params import RobotParams
from rrr_analysis.scenarios import reference_circle
from rrr_analysis.simulation import simulate


def reference_nonsync(params, dt=0.01, duration=6.0):
    """NONSYNC, decoupled plant, case 1: LSODA over each sample, Python RHS."""
    m = params.motor
    t = np.arange(int(round(duration / dt)) + 1) * dt
    th_r, dth_r, ddth_r = kin.actuator_trajectory(*reference_circle(t), params)
    ctrl = make_controller("NONSYNC", m, dt)
    x = np.concatenate([kin.inverse_kinematics([0.5, 0.35, 0.0], params), np.zeros(6)])

    def rhs(_, z, V):
        w, i = z[3:6], z[6:9]
        return np.concatenate([w, (m.Kt * i - m.b * w) / m.J, (V - m.Ra * i - m.Kb * w) / m.La])

    out = [x]
    for k in range(len(t) - 1):
        V, _ = ctrl.step(th_r[k], dth_r[k], ddth_r[k], x[0:3], x[3:6], x[6:9])
        x = solve_ivp(rhs, (t[k], t[k + 1]), x, method="LSODA", args=(V,), rtol=1e-8,
                      atol=1e-10).y[:, -1]
        out.append(x)
    return np.array(out)


def best(fn, repeat=3):
    """Best wall time of ``repeat`` calls, s."""
    return min(timeit.repeat(fn, number=1, repeat=repeat))


def main():
    params = RobotParams.paper()
    ref = best(lambda: reference_nonsync(params), repeat=1)
    rows = {}
    for case, plant in (("2", "decoupled"), ("3", "multibody")):
        for ctrl in ("NONSYNC", "SYNC1", "SYNC2"):
            simulate(case, ctrl, duration_s=0.1)  # build, compile and cache the plant
            rows[(plant, ctrl)] = best(lambda c=case, k=ctrl: simulate(c, k))
    print(f"reference NONSYNC (solve_ivp LSODA per sample, Python RHS): {ref:.2f} s")
    for (plant, ctrl), sec in rows.items():
        print(f"{plant:10s} {ctrl:8s} 6 s run: {sec * 1e3:7.1f} ms")
    non = rows[("decoupled", "NONSYNC")]
    print(f"decoupled NONSYNC speed-up over the reference: {ref / non:.0f}x (target >= 50x)")
    print(f"SYNC2 / NONSYNC (decoupled): {rows[('decoupled', 'SYNC2')] / non:.2f} (target <= 3)")
    print(f"multibody slowest run: {max(v for (p, _), v in rows.items() if p == 'multibody'):.2f}"
          " s (target < 0.5 s)")


if __name__ == "__main__":
    main()
