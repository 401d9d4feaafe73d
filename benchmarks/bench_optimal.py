"""Benchmark: the tracking bound (``rrr.optimal.best_tracking``), 600 intervals each.

- Case 2, decoupled plant, with IPOPT (target: within 2 s) and with fatrop.  The first
  call in a process also builds and compiles its functions; the second is the
  problem alone.
- Case 3, multibody plant (20 RK4 substeps per interval), with IPOPT and a Gauss-Newton
  Hessian (target: within 30 s).  The step's compiled Jacobian is built first in an empty
  cache, to show what a first-time compile costs; fatrop needs the exact Hessian and
  refuses the problem.

Then the time-optimal circle (``rrr.optimal.time_optimal``, one revolution rest to rest,
200 intervals) on the decoupled plant (shooting and collocation) and on the multibody plant
with its electrics (collocation), with IPOPT and fatrop: the minimum time, the speed-up
over the paper's 6 s per revolution, the wall times and the playback's agreement.  Target
for the multibody circle: within 10 s, its compiled right-hand side (built first in an
empty cache, to show what a first-time compile costs) from then on loaded.

    python benchmarks/bench_optimal.py [--skip-multibody]
"""

import argparse
import contextlib
import os
import tempfile
import time

import numpy as np

import rrr_analysis as rrr
from rrr_analysis.optimal import OCPSolveError


def _line(case, label, wall, bound):
    s = bound.stats
    print(f"best_tracking case {case} ({label}): {wall:.2f} s; {s['solver']} {s['status']}, "
          f"{s['iterations']} iterations, {s['wall_s']:.2f} s in the solver")


def _against_controllers(case, bound):
    run = bound.playback()
    rms = bound.metrics()["rms_platform_error_mm"]
    print(f"bound RMS platform error {rms:.3f} mm; playback against the prediction: "
          f"{np.max(np.abs(run.pose - bound.pose)):.1e} m")
    for law in ("NONSYNC", "SYNC1", "SYNC2"):
        m = rrr.simulate(case, law).metrics()
        print(f"  {law}: {m['rms_platform_error_mm']:.3f} mm "
              f"({m['rms_platform_error_mm'] / rms:.1f}x the bound)")


def _timed(case, solver="ipopt", warm_start="NONSYNC"):
    start = time.perf_counter()
    bound = rrr.optimal.best_tracking(case, solver=solver, warm_start=warm_start)
    return bound, time.perf_counter() - start


@contextlib.contextmanager
def _empty_cache():
    """An empty compile cache while the block runs (a first-time compile), the user's after."""
    saved = os.environ.get("RRR_ANALYSIS_CACHE")
    with tempfile.TemporaryDirectory() as empty:
        os.environ["RRR_ANALYSIS_CACHE"] = empty
        try:
            yield
        finally:
            if saved is None:
                del os.environ["RRR_ANALYSIS_CACHE"]
            else:
                os.environ["RRR_ANALYSIS_CACHE"] = saved


def time_optimal_section(multibody=True, n=200):
    from rrr_analysis.optimal import OCPSolveError, time_optimal
    from rrr_analysis.optimal.time_optimal import PAPER_REVOLUTION_S

    runs = [("decoupled", "shooting"), ("decoupled", "collocation")]
    if multibody:
        runs.append(("multibody", "collocation"))
        with _empty_cache():
            start = time.perf_counter()
            rrr.make_plant("multibody").collocation_rhs()  # loaded in the process from now on
            print(f"multibody right-hand side with its Jacobian and Hessian, compiled into an "
                  f"empty cache: {time.perf_counter() - start:.1f} s")
    for name, method in runs:
        plant = rrr.make_plant(name)
        for solver in ("ipopt", "fatrop"):
            if name == "multibody" and solver == "fatrop":
                print(f"time_optimal circle, {name}, {method}, fatrop: not run (it had no "
                      "result after 9 and 15 minutes in two attempts)")
                continue
            start = time.perf_counter()
            try:
                res = time_optimal(rrr.CircleTrajectory(), plant, n_intervals=n,
                                   solver=solver, method=method)
            except OCPSolveError as exc:
                print(f"time_optimal circle, {name}, {method}, {solver}: "
                      f"{str(exc).splitlines()[0][:120]} "
                      f"({time.perf_counter() - start:.2f} s)")
                continue
            wall = time.perf_counter() - start
            run = res.playback()
            s = res.stats
            active = ", ".join(k for k, v in res.active.items() if v > 0) or "none"
            print(f"time_optimal circle, {name}, {method}, {solver}: "
                  f"{res.duration_s * 1e3:.3f} ms per revolution, "
                  f"{PAPER_REVOLUTION_S / res.duration_s:.0f}x the paper's 6 s; "
                  f"{wall:.2f} s ({s['status']}, {s['iterations']} iterations, "
                  f"{s['wall_s']:.2f} s in the solver); active: {active}; playback "
                  f"against the prediction {np.max(np.abs(run.pose - res.pose)):.1e} m, "
                  f"its largest current {np.max(np.abs(run.current)):.3f} A")


def point_to_point_section():
    """The demonstration pair: the straight line crosses a type II singularity; the
    minimum-energy move in 0.1 s and the minimum-time move keep the margin."""
    from rrr_analysis.optimal import DEMO_GOAL, DEMO_START, point_to_point
    from rrr_analysis.optimal.point_to_point import straight_line

    line = rrr.singularity_measures(straight_line(DEMO_START, DEMO_GOAL, 400))
    print(f"point_to_point {DEMO_START} -> {DEMO_GOAL}: the straight line's normalized "
          f"det A from {np.min(line.det_A_normalized):.4f} to "
          f"{np.max(line.det_A_normalized):.4f}")
    for label, kwargs in (("energy, 0.1 s", {"duration_s": 0.1}),
                          ("time", {"objective": "time"})):
        start = time.perf_counter()
        res = point_to_point(DEMO_START, DEMO_GOAL, **kwargs)
        wall = time.perf_counter() - start
        run = res.playback()
        played = rrr.singularity_measures(run.pose)
        print(f"  {label}: {res.duration_s * 1e3:.3f} ms, {res.stats['energy_J']:.4g} J; "
              f"{wall:.2f} s ({res.stats['status']}); played back, min |det A_n| "
              f"{np.min(np.abs(played.det_A_normalized)):.4f}, min |det B_n| "
              f"{np.min(np.abs(played.det_B_normalized)):.4f}, against the prediction "
              f"{np.max(np.abs(run.pose - res.pose)):.1e} m")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-multibody", action="store_true",
                        help="leave out the multibody problems (minutes)")
    args = parser.parse_args()
    for label in ("first call in the process", "second call"):
        bound, wall = _timed("2")
        _line(2, label, wall, bound)
    _against_controllers(2, bound)
    other, wall = _timed("2", warm_start="joint-space")
    _line(2, "warm-started from the joint-space QP", wall, other)
    fat, wall = _timed("2", "fatrop")
    _line(2, "fatrop, first call", wall, fat)
    fat, wall = _timed("2", "fatrop")
    _line(2, "fatrop, second call", wall, fat)
    print(f"  fatrop's cost against IPOPT's: relative difference "
          f"{abs(fat.cost - bound.cost) / bound.cost:.1e}")

    if not args.skip_multibody:
        multibody_bound()
    time_optimal_section(multibody=not args.skip_multibody)
    point_to_point_section()


def multibody_bound():
    sc = rrr.get_scenario(3)
    plant = rrr.make_plant("multibody")
    with _empty_cache():
        start = time.perf_counter()
        plant.shooting_step(sc.dt_s, sc.substeps)  # loaded in the process from now on
        print(f"multibody step with its Jacobian, compiled into an empty cache: "
              f"{time.perf_counter() - start:.1f} s")
    for label in ("first call in the process", "second call"):
        bound, wall = _timed("3")
        _line(3, label, wall, bound)
    _against_controllers(3, bound)
    try:
        rrr.optimal.best_tracking("3", solver="fatrop")
    except OCPSolveError as exc:
        print(f"  fatrop: {exc}")


if __name__ == "__main__":
    main()
