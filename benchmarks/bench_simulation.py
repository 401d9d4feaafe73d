"""Benchmark: the closed-loop engine against a straightforward peer, and its targets.

The peer is the same NONSYNC loop on the decoupled motors with scipy's solve_ivp (LSODA)
between samples and a Python right-hand side.  Every ratio below is measured in this one
run (timings on a shared 2-core VM move by tens of percent between runs; ratios less).

Targets:
- decoupled NONSYNC 6 s: at least 200x faster than the peer; SYNC2 within 1.5x of NONSYNC;
- multibody NONSYNC 6 s: at most 50 ms;
- 100 parameter-mismatch draws of case 3 (multibody): at most 10 s in all;
- ``import rrr_analysis``: at most 0.4 s.

Plants are built and compiled once before timing (the compile cache and a second
process's first run are measured by ``bench_compile.py``).

    python benchmarks/bench_simulation.py
"""

import subprocess
import sys
import time
import timeit

import numpy as np
from scipy.integrate import solve_ivp

import rrr_analysis as rrr
from rrr_analysis import kinematics as kin
from rrr_analysis.controllers import make_controller
from rrr_analysis.params import RobotParams
from rrr_analysis.scenarios import reference_circle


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


def best(fn, repeat=15):
    """Best wall time of ``repeat`` calls, s."""
    return min(timeit.repeat(fn, number=1, repeat=repeat))


def mismatch_draws(n=100, spread=0.01, seed=0):
    """``n`` runs of case 3 with every motor parameter drawn within +/- ``spread``."""
    rng = np.random.default_rng(seed)
    diverged = 0
    start = time.perf_counter()
    for _ in range(n):
        factors = rng.uniform(1 - spread, 1 + spread, 6)
        try:
            rrr.simulate(3, "NONSYNC", mismatch=dict(zip(("J", "Kt", "Kb", "Ra", "b", "La"),
                                                         factors.tolist(), strict=True)))
        except rrr.SimulationDivergedError:
            diverged += 1
    return time.perf_counter() - start, diverged


def import_time():
    """Wall time of ``import rrr_analysis`` measured inside a fresh interpreter (best of 3)."""
    code = ("import time; t = time.perf_counter(); import rrr_analysis; "
            "print(time.perf_counter() - t)")
    return min(float(subprocess.run([sys.executable, "-c", code], check=True,
                                    capture_output=True, text=True).stdout)
               for _ in range(3))


def main():
    params = RobotParams.paper()
    peer = best(lambda: reference_nonsync(params), repeat=1)
    rows = {}
    for case, plant in (("2", "decoupled"), ("3", "multibody")):
        for ctrl in ("NONSYNC", "SYNC1", "SYNC2"):
            rrr.simulate(case, ctrl, duration_s=0.1)  # build, compile and cache
            rows[(plant, ctrl)] = best(lambda c=case, k=ctrl: rrr.simulate(c, k))
    python_non = best(lambda: rrr.simulate(2, "NONSYNC", engine="python"))
    mismatch_draws(n=2)  # compile the multibody step once
    draws, diverged = mismatch_draws()
    imp = import_time()

    print(f"peer NONSYNC (solve_ivp LSODA per sample, Python RHS): {peer:.2f} s")
    for (plant, ctrl), sec in rows.items():
        print(f"{plant:10s} {ctrl:8s} 6 s run: {sec * 1e3:7.1f} ms")
    print(f"decoupled NONSYNC, engine='python' (step by step): {python_non * 1e3:.1f} ms")
    non = rows[("decoupled", "NONSYNC")]
    print(f"decoupled NONSYNC speed-up over the peer: {peer / non:.0f}x (target >= 200x; "
          f"step by step: {peer / python_non:.0f}x)")
    print(f"SYNC2 / NONSYNC (decoupled): {rows[('decoupled', 'SYNC2')] / non:.2f} "
          "(target <= 1.5)")
    print(f"multibody NONSYNC: {rows[('multibody', 'NONSYNC')] * 1e3:.0f} ms (target <= 50 ms)")
    print(f"100 mismatch draws of case 3 (+/- 1 %): {draws:.1f} s, {diverged} diverged "
          "(target <= 10 s)")
    print(f"import rrr_analysis: {imp * 1e3:.1f} ms (target <= 0.4 s)")


if __name__ == "__main__":
    main()
