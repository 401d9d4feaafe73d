"""Benchmark: the nonlinear MPC (``rrr_analysis.controllers.nmpc.NMPCLaw``) in real time.

- Case 3 (multibody plant, the paper's dt = 10 ms, 6 s), real-time iteration with the
  defaults (horizon 5, the simulator's 20 RK4 substeps): the per-step solve time
  (``solve_time_s``: the whole step, state, linearization and QP) as median, 99th
  percentile and maximum, against the targets (median <= 5 ms, 99th percentile < dt);
  fallbacks; RMS platform and synchronization errors against NONSYNC's and the tracking
  bound's.
- The same with horizon 10 and with 16 RK4 substeps in the prediction model, to show what
  the defaults were chosen against.
- The prediction model's accuracy per RK4 substep count against the simulator's step.
- The full solve (``rti`` false: IPOPT and CasADi's sqpmethod) on the first second of
  case 3: time per step and its distance from the real-time iteration.
- Case 2 (decoupled plant) with the real-time iteration.

    python benchmarks/bench_nmpc.py [--bound] [--skip-full]

``--bound`` also solves case 3's tracking bound (``rrr.optimal.best_tracking``, 12-24 s);
without it the README's 1.901 mm is quoted.

Measured on the 2-core development machine (2026-12-13), case 3, real-time iteration with
the defaults, 600 steps: median 3.59 ms, p99 4.53 ms, max 4.97 ms at load average 0.7
(targets met); median 4.21 ms, p99 11.9 ms at load average 3.1 (two other test runs on the
two cores: the tail is the other processes' time, the step's own CPU time is unchanged).
No fallbacks.  RMS platform error 1.933 mm (NONSYNC 13.327 mm, the bound 1.901 mm), RMS
sync error 8.99 mrad (NONSYNC 71.5 mrad).  Horizon 10: median 6.7 ms, the same tracking.
Full solves on the first second: sqpmethod median 22 ms (3 iterations), IPOPT 35 ms
(4 iterations); both within 0.3 V and 0.02 mm of the real-time iteration.  Case 2
(decoupled): median 0.54 ms, RMS platform error 1.224 mm (the bound: the first sample's
offset alone).
"""

import argparse
import os
import time

import numpy as np

import rrr_analysis as rrr
from rrr_analysis.controllers import ControlSettings, NMPCSettings
from rrr_analysis.controllers.nmpc import NMPCLaw

#: the README's tracking bound of case 3 (rrr.optimal.best_tracking("3")), mm
BOUND_CASE3_MM = 1.901


def _law(**nmpc):
    return NMPCLaw(ControlSettings(nmpc=NMPCSettings(**nmpc)))


def _run(case, law, **overrides):
    start = time.perf_counter()
    r = rrr.simulate(case, law, **overrides)
    return r, time.perf_counter() - start


def _timing_line(label, r, wall, dt_s):
    st, cpu = r.internals["solve_time_s"], r.internals["solve_cpu_s"]
    med, p99 = np.median(st) * 1e3, np.percentile(st, 99) * 1e3
    fb = int(r.internals["fallback"].sum())
    status = np.unique(r.internals["solver_status"]).tolist()
    print(f"{label}: per step median {med:.2f} ms, p99 {p99:.2f} ms, max "
          f"{st.max() * 1e3:.2f} ms (first step {st[0] * 1e3:.2f} ms) over {len(st)} steps; "
          f"{fb} fallbacks, statuses {status}; run {wall:.2f} s; the step's CPU time median "
          f"{np.median(cpu) * 1e3:.2f} ms, p99 {np.percentile(cpu, 99) * 1e3:.2f} ms; load "
          f"average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    return med, p99


def case3_section(bound):
    dt = rrr.get_scenario("3").dt_s
    _run("3", _law(), duration_s=0.05)  # builds and compiles (the on-disk cache after)
    r, wall = _run("3", _law())
    med, p99 = _timing_line("NMPC RTI case 3 (horizon 5, 20 substeps)", r, wall, dt)
    print(f"  targets: median <= 5 ms: {'met' if med <= 5 else 'MISSED'}; p99 < dt = "
          f"{dt * 1e3:.0f} ms: {'met' if p99 < dt * 1e3 else 'MISSED'}")
    m = r.metrics()
    n = rrr.simulate("3", "NONSYNC").metrics()
    if bound:
        b = rrr.optimal.best_tracking("3").metrics()["rms_platform_error_mm"]
    else:
        b = BOUND_CASE3_MM
    print(f"  RMS platform error {m['rms_platform_error_mm']:.3f} mm (NONSYNC "
          f"{n['rms_platform_error_mm']:.3f} mm, the bound {b:.3f} mm: "
          f"{m['rms_platform_error_mm'] / b:.2f}x the bound); RMS sync error "
          f"{m['rms_sync_error_rad'] * 1e3:.3f} mrad (NONSYNC "
          f"{n['rms_sync_error_rad'] * 1e3:.3f} mrad); final platform error "
          f"{m['final_platform_error_mm']:.2e} mm, after the transient (t >= 1 s) at most "
          f"{m['max_platform_error_after_transient_mm']:.2e} mm; largest |V| "
          f"{m['max_voltage_V']:.1f} V, |i| {np.max(np.abs(r.current)):.2f} A")
    for label, law in (("horizon 10", _law(horizon=10)),
                       ("16 substeps", _law(model_substeps=16))):
        _run("3", law, duration_s=0.05)
        rv, wall = _run("3", law)
        _timing_line(f"NMPC RTI case 3 ({label})", rv, wall, dt)
        print(f"  RMS platform error {rv.metrics()['rms_platform_error_mm']:.4f} mm; "
              f"voltages from the default's by at most "
              f"{np.max(np.abs(rv.voltage - r.voltage)):.2e} V")
    return r


def accuracy_section():
    plant = rrr.make_plant("multibody")
    x0, u0 = rrr.trajectory_operating_point(plant, 0.7)
    U = u0[:3] + np.random.default_rng(1).uniform(-2, 2, size=(5, 3))
    stepper = plant.stepper(0.01)
    truth = [x0]
    for u in U:
        truth.append(stepper.step(truth[-1], np.concatenate([u, np.zeros(3)])))
    truth = np.asarray(truth)
    print("prediction model against the simulator's step, 5 periods of +/-2 V steps:")
    for sub in (15, 16, 18, 20):
        law = _law(model_substeps=sub)
        rrr.simulate("3", law, duration_s=0.01)
        e = np.abs(law.predict(x0, U) - truth)
        print(f"  {sub} substeps: pose {e[:, :2].max():.1e} m, {e[:, 2].max():.1e} rad; "
              f"currents {e[:, 6:].max():.1e} A (largest current "
              f"{np.abs(truth[:, 6:]).max():.2f} A)")


def full_section(rti_run):
    rti_1s = rrr.simulate("3", _law(), duration_s=1.0).metrics()["rms_platform_error_mm"]
    for solver in ("sqpmethod", "ipopt"):
        law = _law(rti=False, solver=solver)
        r, wall = _run("3", law, duration_s=1.0)
        _timing_line(f"NMPC full solve case 3, {solver}, first 1 s", r, wall, 0.01)
        k = len(r.voltage)
        print(f"  iterations median {np.median(r.internals['sqp_iterations']):.0f}, max "
              f"{r.internals['sqp_iterations'].max()}; against the real-time iteration: "
              f"voltages {np.max(np.abs(r.voltage - rti_run.voltage[:k])):.2e} V, pose "
              f"{np.max(np.abs(r.pose - rti_run.pose[:k + 1])[:, :2]) * 1e3:.3f} mm; RMS "
              f"platform error {r.metrics()['rms_platform_error_mm']:.4f} mm (RTI "
              f"{rti_1s:.4f} mm)")


def case2_section():
    _run("2", _law(), duration_s=0.05)
    r, wall = _run("2", _law())
    _timing_line("NMPC RTI case 2 (decoupled)", r, wall, 0.01)
    m, n = r.metrics(), rrr.simulate("2", "NONSYNC").metrics()
    print(f"  RMS platform error {m['rms_platform_error_mm']:.3f} mm (NONSYNC "
          f"{n['rms_platform_error_mm']:.3f} mm); RMS sync error "
          f"{m['rms_sync_error_rad'] * 1e3:.3f} mrad (NONSYNC "
          f"{n['rms_sync_error_rad'] * 1e3:.3f} mrad)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bound", action="store_true", help="solve case 3's tracking bound")
    ap.add_argument("--skip-full", action="store_true", help="leave out the full solves")
    args = ap.parse_args()
    r = case3_section(args.bound)
    accuracy_section()
    if not args.skip_full:
        full_section(r)
    case2_section()


if __name__ == "__main__":
    main()
