"""Benchmark: tuning a law's settings (``rrr.optimal.tune``), case 2 (600 control periods).

- NONSYNC's K and C on case 2 within the issue's bounds, K in [0.1, 100] and C in
  [0.1, 50], by the gradient through the closed loop (IPOPT on the symbolic rollout),
  target: within 60 s.  Run first into an empty compile cache (simulate's compiled loop
  and forward kinematics are built then: what a first-time run costs), then again.
- The same within [1, 1000] for both, where the optimum is inside the bounds, by the
  gradient and by Powell (derivative-free, simulate per evaluation), and the robust form
  over cases 2 and 4 (the mismatched motor).
- Derivative-free searches on the laws without a differentiable loop: SYNC2's PIDNNC output
  gain and SYNC1's ANFIS gain.

    python benchmarks/bench_tuning.py
"""

import time

from bench_optimal import _empty_cache  # the same folder: benchmarks/

import rrr_analysis as rrr
from rrr_analysis.optimal import tune

ISSUE = {"control.smc.K": (0.1, 100.0), "control.smc.C": (0.1, 50.0)}
WIDE = {"control.smc.K": (1.0, 1000.0), "control.smc.C": (1.0, 1000.0)}


def _line(label, wall, res):
    best = ", ".join(f"{k.rsplit('.', 1)[-1]} = {v:.6g}" for k, v in res.best_settings.items())
    bound = f"; at a bound: {', '.join(res.at_bound)}" if res.at_bound else ""
    print(f"{label}: {wall:.2f} s; {res.method} {res.status}, {res.iterations} iterations, "
          f"{res.evaluations} evaluations; cost {res.cost_initial:.4f} -> {res.cost_best:.4f} "
          f"(paper's settings -> best); {best}{bound}")
    for m0, m in zip(res.metrics_initial, res.metrics, strict=True):
        print(f"  case {m['scenario']}: RMS platform error {m0['rms_platform_error_mm']:.3f} -> "
              f"{m['rms_platform_error_mm']:.3f} mm, RMS sync error "
              f"{m0['rms_sync_error_rad'] * 1e3:.2f} -> {m['rms_sync_error_rad'] * 1e3:.2f} "
              f"mrad, RMS voltage {m0['rms_voltage_V'] * 1e3:.2f} -> "
              f"{m['rms_voltage_V'] * 1e3:.2f} mV")


def _timed(label, *args, **kwargs):
    start = time.perf_counter()
    res = tune(*args, **kwargs)
    wall = time.perf_counter() - start
    _line(label, wall, res)
    return res, wall


def main():
    with _empty_cache():
        _, first = _timed("NONSYNC K, C on case 2, issue's bounds, first run (empty compile "
                          "cache)", "NONSYNC", "2", ISSUE)
    _, again = _timed("NONSYNC K, C on case 2, issue's bounds, again", "NONSYNC", "2", ISSUE)
    print(f"target: within 60 s: {'met' if max(first, again) <= 60 else 'MISSED'} "
          f"({max(first, again):.2f} s)")
    grad, _ = _timed("NONSYNC K, C on case 2, bounds [1, 1000], gradient", "NONSYNC", "2",
                     WIDE)
    powell, _ = _timed("NONSYNC K, C on case 2, bounds [1, 1000], Powell", "NONSYNC", "2",
                       WIDE, method="Powell")
    print(f"  gradient against Powell: cost {grad.cost_best:.6f} against "
          f"{powell.cost_best:.6f} (K and C play symmetric parts: the poles of the "
          "sliding loop are -K and -C, so either order is an optimum)")
    _timed("NONSYNC K, C, robust over cases 2 and 4, bounds [1, 1000], gradient",
           "NONSYNC", ["2", "4"], WIDE)
    _timed("SYNC2 PIDNNC output gain on case 2, Powell", "SYNC2", "2",
           {"control.pidnn.output_gain_V": (1e-7, 1e-2)})
    _timed("SYNC1 ANFIS gain on case 2, Powell", "SYNC1", "2",
           {"control.anfis.gain_V": (1e-4, 1.0)})
    sc = rrr.get_scenario("2")
    print(f"(case 2: {int(round(sc.duration_s / sc.dt_s))} control periods of "
          f"{sc.dt_s * 1e3:g} ms)")


if __name__ == "__main__":
    main()
