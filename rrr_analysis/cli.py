"""Command-line entry points.  Each parses its arguments and calls the library."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .errors import ConfigError, TrajectoryError
from .params import RobotParams

__all__ = ["workspace_main", "smc_analysis_main", "lyapunov_main", "report_main"]


def _mode_arg(text):
    try:
        mode = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--mode {text!r}: expected e.g. 1,1,-1") from None
    if len(mode) != 3 or any(m not in (1, -1) for m in mode):
        raise argparse.ArgumentTypeError(f"--mode {text!r}: expected three values +1 or -1")
    return mode


def _fail(prog, message):
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2


def workspace_main(argv=None) -> int:
    """``rrr-workspace``: workspace and singularity maps, and the trajectory check."""
    from .report.output import atomic_output_dir
    from .report.workspace_figures import (
        plot_dexterity,
        plot_orientation_workspace,
        plot_workspace,
        save_figure,
    )
    from .scenarios import paper_trajectory
    from .workspace import (
        check_trajectory,
        fixed_orientation_map,
        load_trajectory_csv,
        orientation_workspace,
    )

    parser = argparse.ArgumentParser(
        prog="rrr-workspace",
        description="Workspace, singularity and dexterity maps of the 3-RRR; with "
                    "--check-trajectory, whether a trajectory stays inside the workspace and "
                    "clear of singularities (exit status 1 when it does not).")
    parser.add_argument("--check-trajectory", nargs="?", const="paper", metavar="CSV",
                        help="check a trajectory: a CSV of t,x,y,phi (s, m, m, rad), or the "
                             "paper's reference circle when no file is given")
    parser.add_argument("--config", metavar="TOML", help="robot parameters (see README)")
    parser.add_argument("--mode", type=_mode_arg, help="working mode, e.g. 1,1,1 (default: "
                        "the config's)")
    parser.add_argument("--phi-deg", type=float, default=None,
                        help="orientation of the fixed-orientation maps (default: the "
                             "trajectory's mean, else 0)")
    parser.add_argument("--resolution", type=int, default=400, help="grid points per axis")
    parser.add_argument("--bounds", type=float, nargs=4, metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
                        help="map bounds in m (default: a box holding the workspace)")
    parser.add_argument("--orientation-resolution", type=int, default=100,
                        help="grid points per axis of the orientation workspace (0 skips it)")
    parser.add_argument("--n-phi", type=int, default=180,
                        help="orientations sampled for the orientation workspace")
    parser.add_argument("--tol", type=float, default=1e-3,
                        help="normalized determinant below which a pose counts as singular")
    parser.add_argument("--out", default="reports/workspace", help="output folder")
    parser.add_argument("--quiet", action="store_true", help="no progress bars or summary")
    args = parser.parse_args(argv)
    prog = parser.prog

    try:
        params = RobotParams.from_toml(args.config) if args.config else RobotParams.paper()
        trajectory = None
        if args.check_trajectory == "paper":
            trajectory = paper_trajectory()
        elif args.check_trajectory is not None:
            trajectory = load_trajectory_csv(args.check_trajectory)
    except (ConfigError, TrajectoryError) as exc:
        return _fail(prog, exc)
    if args.resolution < 2 or args.orientation_resolution < 0 or args.n_phi < 1:
        return _fail(prog, "--resolution must be >= 2, --orientation-resolution >= 0, "
                           "--n-phi >= 1")
    if not args.tol > 0:
        return _fail(prog, f"--tol {args.tol!r}: must be positive")
    mode = args.mode or params.geometry.mode
    if args.phi_deg is not None:
        phi = np.radians(args.phi_deg)
    elif trajectory is not None:
        phi = float(np.mean(trajectory[1][:, 2]))
    else:
        phi = 0.0
    progress = not args.quiet

    try:
        ws = fixed_orientation_map(params, phi, mode, args.resolution, args.bounds, progress)
        ow = None
        if args.orientation_resolution:
            ow = orientation_workspace(params, mode, args.orientation_resolution, args.n_phi,
                                       progress=progress)
        check = None
        if trajectory is not None:
            check = check_trajectory(*trajectory, params=params, mode=mode, tol=args.tol,
                                     progress=progress)
    except ValueError as exc:
        return _fail(prog, exc)

    poses = None if trajectory is None else trajectory[1]
    summary = {"workspace": ws.summary(),
               "orientation_workspace": None if ow is None else ow.summary(),
               "trajectory_check": None if check is None else check.to_dict(),
               "parameters": params.to_dict(),
               "characteristic_length_m": params.geometry.characteristic_length_m}
    with atomic_output_dir(args.out) as tmp:
        save_figure(plot_workspace(ws, poses, params)[0], tmp / "workspace")
        save_figure(plot_dexterity(ws, poses, params)[0], tmp / "dexterity")
        ws.to_npz(tmp / "workspace_map.npz")
        if ow is not None:
            save_figure(plot_orientation_workspace(ow, poses)[0], tmp / "orientation_workspace")
            ow.to_npz(tmp / "orientation_workspace.npz")
        if check is not None:
            check.to_json(tmp / "trajectory_check.json")
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")

    if not args.quiet:
        s = summary["workspace"]
        print(f"workspace at phi = {np.degrees(phi):.2f} deg, mode {list(mode)}: "
              f"reachable area {s['reachable_area_m2']:.4f} m^2")
        if check is not None:
            verdict = "OK" if check.ok else "FAILS"
            print(f"trajectory ({check.samples} samples): {verdict}")
            print(f"  inside workspace:       {check.inside_workspace}"
                  + ("" if check.inside_workspace
                     else f" (leaves at t = {check.first_outside_time_s:g} s)"))
            print(f"  crosses a singularity:  {check.crosses_singularity}"
                  + ("" if not check.crosses_singularity
                     else f" (first at t = {check.first_singular_time_s:g} s)"))
            print(f"  min |det A| (normalized): {check.min_abs_det_A_normalized:.4g}")
            print(f"  min |det B| (normalized): {check.min_abs_det_B_normalized:.4g}")
            print(f"  max condition number:     {check.max_condition_number:.4g}")
            print(f"  distance to nearest singular pose: {check.min_distance_m * 1e3:.2f} mm "
                  f"(type I {check.min_distance_type_I_m * 1e3:.2f} mm, type II "
                  f"{check.min_distance_type_II_m * 1e3:.2f} mm)")
        print(f"wrote {args.out}/")
    return 0 if check is None or check.ok else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(workspace_main())


def _params_or_fail(prog, config):
    try:
        return RobotParams.from_toml(config) if config else RobotParams.paper(), None
    except ConfigError as exc:
        return None, _fail(prog, exc)


def smc_analysis_main(argv=None) -> int:
    """``rrr-smc-analysis``: the SMC loop with python-control (poles, margins, sampling,
    mismatch, coupling)."""
    from .analysis.smc import full_analysis, smc_loop
    from .report.analysis_figures import (
        plot_coupling,
        plot_dt_sweep,
        plot_loop_bode_nyquist,
        plot_mismatch,
        plot_pole_map,
    )
    from .report.output import atomic_output_dir
    from .report.workspace_figures import save_figure

    parser = argparse.ArgumentParser(
        prog="rrr-smc-analysis",
        description="Analyse the sliding-mode loop of one motor: poles against the design, "
                    "margins at the plant input, sampling, model mismatch, and the coupling "
                    "of the multibody plant.")
    parser.add_argument("--config", metavar="TOML", help="robot parameters")
    parser.add_argument("--dt", type=float, default=0.01, help="control period, s")
    parser.add_argument("--out", default="reports/smc_analysis", help="output folder")
    parser.add_argument("--no-tracking", action="store_true",
                        help="skip the tracking simulations of the dt sweep (fast)")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    params, rc = _params_or_fail(parser.prog, args.config)
    if rc:
        return rc
    if not args.dt > 0:
        return _fail(parser.prog, f"--dt {args.dt!r}: must be positive")
    summary = full_analysis(params, dt=args.dt, tracking=not args.no_tracking)
    with atomic_output_dir(args.out) as tmp:
        save_figure(plot_pole_map(summary), tmp / "poles")
        save_figure(plot_loop_bode_nyquist(smc_loop(params.motor)), tmp / "loop_bode_nyquist")
        save_figure(plot_dt_sweep(summary), tmp / "dt_sweep")
        save_figure(plot_mismatch(summary), tmp / "mismatch")
        save_figure(plot_coupling(summary), tmp / "coupling")
        (tmp / "summary.json").write_text(json.dumps(summary, indent=1) + "\n",
                                          encoding="utf-8")
    if not args.quiet:
        loop, sw, mm = summary["loop"], summary["dt_sweep"], summary["mismatch"]
        cp = ", ".join(f"{p[0]:.3g}{p[1]:+.3g}j" for p in loop["continuous_poles"])
        sp = ", ".join(f"{p[0]:.3g}{p[1]:+.3g}j" for p in loop["sampled_poles_s_equivalent"])
        print(f"design poles: {loop['design_poles']}")
        print(f"continuous closed loop: {cp}")
        print(f"sampled at {args.dt:g} s (ln z/dt): {sp}  "
              f"({loop['sampled_design_deviation']:.0%} off the design)")
        print(f"design intent lost beyond dt = {sw['design_lost_beyond_dt_s']:.3g} s")
        m = loop["margins"]
        print(f"margins at the plant input: gain {m['gain_margin']:.4g}, phase "
              f"{m['phase_margin_deg']:.3g} deg, disk {m['disk_margin']:.3g}")
        for name in ("J", "Kt", "Ra", "Kb"):
            print(f"sampled loop stable for true {name}/nominal in "
                  f"{mm[name]['sampled_stable_range']} of {mm[name]['range']}")
        print(f"wrote {args.out}/")
    return 0


def lyapunov_main(argv=None) -> int:
    """``rrr-lyapunov``: numerical check of the learning-rate condition of eq. (34)."""
    from .analysis.lyapunov import lyapunov_check
    from .report.figures import fig_lyapunov
    from .report.output import atomic_output_dir
    from .report.workspace_figures import save_figure
    from .simulation import SimulationDivergedError

    parser = argparse.ArgumentParser(
        prog="rrr-lyapunov",
        description="Run a case and check, per step and actuator, that the learning rate "
                    "of eq. (34) makes the predicted dV2 of eq. (25) non-positive (an "
                    "identity of eq. (34): it catches coding errors only), and how often "
                    "the realized dV2 is, beside the same fraction for NONSYNC and for SYNC2 "
                    "with eta = 0.  Exit status 1 when the predicted condition fails beyond "
                    "rounding.")
    parser.add_argument("--case", required=True, help="case key (1, 2, ...)")
    parser.add_argument("--controller", default="SYNC2")
    parser.add_argument("--config", metavar="TOML", help="robot parameters")
    parser.add_argument("--transient-s", type=float, default=1.0,
                        help="initial transient excluded from the 'after' fraction, s")
    parser.add_argument("--no-baselines", action="store_true",
                        help="skip the NONSYNC and eta = 0 baseline runs")
    parser.add_argument("--json", action="store_true", help="print the JSON summary")
    parser.add_argument("--out", default=None,
                        help="output folder (default reports/lyapunov/case<N>)")
    args = parser.parse_args(argv)
    out = args.out or f"reports/lyapunov/case{args.case}"
    params, rc = _params_or_fail(parser.prog, args.config)
    if rc:
        return rc
    try:
        report, result = lyapunov_check(args.case, args.controller, params, args.transient_s,
                                        baselines=not args.no_baselines)
    except SimulationDivergedError as exc:
        print(f"{parser.prog}: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:
        return _fail(parser.prog, exc)
    # strict JSON: to_dict() turns NaN into null, and allow_nan=False proves it
    text = json.dumps(report.to_dict(), indent=2, allow_nan=False)
    with atomic_output_dir(out) as tmp:
        save_figure(fig_lyapunov(result, report, f"Case {report.case}"),
                    tmp / f"lyapunov_case{report.case}")
        (tmp / f"lyapunov_case{report.case}.json").write_text(text + "\n", encoding="utf-8")
    if args.json:
        print(text)
    else:
        print(report.verdict())
    return 0 if report.ok else 1


def report_main(argv=None) -> int:
    """``rrr-report``: simulate, analyse and write the PDF and HTML comparison."""
    import shlex

    from .controllers import CONTROLLERS
    from .report.build import build_report, parse_cases, parse_controllers, parse_settings

    parser = argparse.ArgumentParser(
        prog="rrr-report",
        description="Run NONSYNC, SYNC1 and SYNC2 through the paper's cases and write the "
                    "comparison report (report.html, report.pdf, metrics.json, metrics.csv, "
                    "figures/, results/) under --out.")
    parser.add_argument("--case", default="all", help="all, or case keys such as 1,2")
    parser.add_argument("--controllers", default=",".join(CONTROLLERS),
                        help="comma-separated controllers")
    parser.add_argument("--out", default="reports", help="output folder")
    parser.add_argument("--format", default="html,pdf", help="html, pdf or html,pdf")
    parser.add_argument("--config", metavar="TOML", help="robot parameters")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a case setting for every case, e.g. dt_s=0.005 or "
                             "control.smc.K=20 (repeatable; values are JSON)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    prog = parser.prog
    params, rc = _params_or_fail(prog, args.config)
    if rc:
        return rc
    try:
        cases = parse_cases(args.case)
        controllers = parse_controllers(args.controllers)
        overrides = parse_settings(args.set)
        formats = tuple(f.strip() for f in args.format.split(",") if f.strip())
    except ValueError as exc:
        return _fail(prog, exc)
    command = "rrr-report " + " ".join(shlex.quote(a) for a in
                                       (sys.argv[1:] if argv is None else argv))
    try:
        metrics = build_report(args.out, cases, controllers, formats, params, overrides,
                               progress=not args.quiet, command=command)
    except ValueError as exc:  # bad settings, found before any work
        return _fail(prog, exc)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; the previous report in {args.out} is untouched",
              file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - say what failed, keep the old report
        print(f"{prog}: failed ({type(exc).__name__}: {exc}); the previous report in "
              f"{args.out} is untouched", file=sys.stderr)
        return 1
    if not args.quiet:
        verdicts = [c["verdict"] for c in metrics["claims"]]
        print(f"wrote {args.out}/report.html, report.pdf, metrics.json: "
              f"{verdicts.count(True)} of the paper's claims hold, {verdicts.count(False)} "
              f"fail, {verdicts.count(None)} not evaluated")
    return 0
