"""Benchmark: the linear MPC's step (``MPC``, ``SYNC-MPC``) and the accuracy of the
linear-optimal laws on the paper's cases.

- QP solvers: SYNC-MPC (12 states, 3 inputs) at horizon 20 through a whole run of cases 2
  (decoupled) and 3 (multibody), per CasADi conic plugin and formulation (condensed: 60
  variables, a dense Hessian, 60 current rows; sparse: 300 variables with the dynamics as
  240 equality rows).  Reported per step, never averaged away: the median and the 99th
  percentile of the solver call (``solve_time_s``, wall clock, and ``solve_cpu_s``, its
  thread's CPU time: on a shared machine the wall clock's tail is other processes' time
  slices) and of the whole step (``step_time_s``), the failed solves (fallbacks).
  Targets: median <= 1 ms, 99th percentile below the period dt = 10 ms.  One BLAS thread
  (set below): with several, idle BLAS threads spinning on a 2-CPU machine put the p99
  of every solver at 4-9 ms.
- Accuracy: RMS platform error and RMS synchronization error of LQR, SYNC-LQR, MPC and
  SYNC-MPC in cases 1-4 against NONSYNC and the tracking bound (``OPTIMAL``; the bounds'
  RMS errors from ``rrr.optimal.best_tracking``, 1.224 mm in cases 1, 2 and 4, 1.901 mm in
  case 3; ``--bound`` recomputes them).  Target for SYNC-MPC: at most 2x the bound, and a
  sync error below NONSYNC's.

    python benchmarks/bench_mpc.py [--skip-solvers] [--skip-accuracy] [--bound]
"""

import argparse
import os
import time

# one BLAS thread, as in a real-time loop (idle BLAS threads also blur the timings)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

import rrr_analysis as rrr  # noqa: E402

#: RMS platform error of the tracking bound, mm (``rrr.optimal.best_tracking``)
BOUND_MM = {"1": 1.224, "2": 1.224, "3": 1.901, "4": 1.224}

#: (plugin, condensed) pairs tried; qpOASES and qrqp are dense solvers (condensed only)
FORMULATIONS = (("daqp", True), ("qpoases", True), ("qrqp", True), ("osqp", True),
                ("hpipm", False), ("osqp", False))


def _ms(a, q):
    return 1e3 * float(np.percentile(a, q))


def solvers(horizon=20):
    print(f"SYNC-MPC at horizon {horizon}, one run of 600 steps per line, ms; load "
          f"average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    for case in ("2", "3"):
        for solver, condensed in FORMULATIONS:
            label = f"case {case} {solver:8s} {'condensed' if condensed else 'sparse   '}"
            start = time.perf_counter()
            try:
                r = rrr.simulate(case, "SYNC-MPC", **{"control.mpc.solver": solver,
                                                      "control.mpc.condensed": condensed,
                                                      "control.mpc.horizon": horizon})
            except Exception as exc:  # a plugin that refuses the problem: say so, go on
                print(f"{label}: failed: {str(exc).splitlines()[0][:100]}")
                continue
            wall = time.perf_counter() - start
            rec = r.internals
            st, cpu, step = rec["solve_time_s"], rec["solve_cpu_s"], rec["step_time_s"]
            print(f"{label}: solve median {_ms(st, 50):.3f}, p99 {_ms(st, 99):.3f}, max "
                  f"{1e3 * st.max():.2f}; CPU median {_ms(cpu, 50):.3f}, p99 "
                  f"{_ms(cpu, 99):.3f}; step median {_ms(step, 50):.3f}, p99 "
                  f"{_ms(step, 99):.3f}; fallbacks {int(rec['fallback'].sum())}; "
                  f"RMS {r.metrics()['rms_platform_error_mm']:.3f} mm; run {wall:.1f} s")


def accuracy(bounds):
    laws = ("NONSYNC", "LQR", "SYNC-LQR", "MPC", "SYNC-MPC")
    print("RMS platform error, mm (x the bound) / RMS sync error, mrad")
    for case in ("1", "2", "3", "4"):
        cells = []
        for law in laws:
            m = rrr.simulate(case, law).metrics()
            rms = m["rms_platform_error_mm"]
            cells.append(f"{law} {rms:.3f} ({rms / bounds[case]:.2f}x) / "
                         f"{1e3 * m['rms_sync_error_rad']:.2f}")
        print(f"case {case} (bound {bounds[case]:.3f} mm): " + "; ".join(cells))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-solvers", action="store_true")
    ap.add_argument("--skip-accuracy", action="store_true")
    ap.add_argument("--bound", action="store_true", help="recompute the tracking bounds")
    args = ap.parse_args()
    bounds = dict(BOUND_MM)
    if args.bound:
        for case in bounds:
            bounds[case] = rrr.optimal.best_tracking(case).metrics()["rms_platform_error_mm"]
    if not args.skip_solvers:
        solvers()
    if not args.skip_accuracy:
        accuracy(bounds)


if __name__ == "__main__":
    main()
