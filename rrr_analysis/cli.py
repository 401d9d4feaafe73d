"""Command-line entry points.  Each parses its arguments and calls the library."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .errors import ConfigError, TrajectoryError
from .params import RobotParams

__all__ = ["workspace_main"]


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
