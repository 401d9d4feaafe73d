"""``rrr-ocp {bound,time-optimal,p2p}``: optimal control from the command line.

The entry point is :func:`rrr_analysis.cli.ocp_main`, which runs :func:`main` through the
common error and signal handling of every command; ``python -m rrr_analysis.cli_ocp`` is the
same command.  Each problem is one library call (:func:`rrr_analysis.optimal.best_tracking`,
``time_optimal``, ``point_to_point``); its result is written as ``ocp.json`` (through
:func:`rrr_analysis.optimal.summary.ocp_record`) and figures
(:mod:`rrr_analysis.optimal.figures`).

Exit status: 0 solved; 1 when the solver finds no solution (one line with its status and
the limits at their bound: a failed solve is a result, not bad input); 2 for bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
from pathlib import Path

from . import _interrupt
from .cli import (
    _DefaultsFormatter,
    _finite,
    _params,
    _Parser,
    _parser,
    parse_settings,
)
from .errors import ConfigError, SingularPoseError, UnreachablePoseError

__all__ = ["main", "parse_limits", "parse_pose", "OCP_OUTPUTS", "FUNCTIONS"]


#: the figures rrr-ocp writes (``error`` for ``bound`` only), and every entry it may write
OCP_FIGURES = ("voltages_currents", "path", "error")
OCP_OUTPUTS = ("ocp.json",) + tuple(f"{stem}.{ext}" for stem in OCP_FIGURES
                                    for ext in ("png", "pdf"))


def parse_limits(items) -> dict:
    """``--limit``: ``KEY=VALUE`` strings (``v_max_V=12``) to a dict of limits.

    Raises
    ------
    ConfigError
        Naming the item, for an unknown key, a repeated one, or a value that is not a
        positive finite number.
    """
    from .optimal.ocp import LIMIT_KEYS

    out = {}
    for item in items or ():
        key, sep, raw = (s.strip() for s in str(item).partition("="))
        if not sep:
            raise ConfigError(f"--limit {item!r}: expected KEY=VALUE, KEY one of "
                              f"{', '.join(LIMIT_KEYS)}")
        if key not in LIMIT_KEYS:
            raise ConfigError(f"--limit {item!r}: unknown limit {key!r} (known: "
                              f"{', '.join(LIMIT_KEYS)})")
        if key in out:
            raise ConfigError(f"--limit {item!r}: {key} given twice")
        try:
            value = float(raw)
        except ValueError:
            value = None
        if value is None or not value > 0 or value == float("inf"):
            raise ConfigError(f"--limit {item!r}: {key} must be a positive finite number")
        out[key] = value
    return out


def parse_pose(text, option) -> tuple:
    """``--start`` / ``--goal``: ``x,y,phi`` (m, m, rad) to a tuple of three floats.

    Raises
    ------
    ConfigError
        Naming ``option`` and ``text`` when it is not three finite numbers.
    """
    try:
        pose = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        pose = ()
    if len(pose) != 3 or not all(abs(v) < float("inf") for v in pose):
        raise ConfigError(f"{option} {text!r}: expected x,y,phi (m, m, rad: three finite "
                          "numbers), e.g. 0.5,0.35,0")
    return pose


def _takes(fn, name) -> bool:
    """Whether ``fn`` takes the keyword argument ``name``."""
    import inspect

    ps = inspect.signature(fn).parameters
    return name in ps or any(p.kind is p.VAR_KEYWORD for p in ps.values())


def _demo_pose(fn, name):
    """``name`` (``DEMO_START``, ``DEMO_GOAL``) of the point-to-point function or its
    module, or None."""
    from . import optimal

    for where in (fn, sys.modules.get(getattr(fn, "__module__", "")), optimal):
        value = getattr(where, name, None)
        if value is not None:
            return tuple(float(v) for v in value)
    return None


def _ocp_parser():
    from .controllers import CONTROLLERS
    from .dynamics import PLANTS
    from .optimal.ocp import LIMIT_KEYS, SOLVERS

    parser = _parser(
        "rrr-ocp",
        "Optimal control on the robot's own plant models: 'bound' (the best tracking any "
        "controller could achieve on a case, against " + ", ".join(CONTROLLERS) + "), "
        "'time-optimal' (the case's path in the shortest time) and 'p2p' (a move from rest "
        "to rest).  Each writes ocp.json and figures (PNG and PDF) under --out.  Exit "
        "status: 0 solved; 1 when the solver finds no solution (one line with its status "
        "and the limits at their bound; a failed solve is a result, not bad input); 2 for "
        "bad input; 130 on Ctrl-C, 143 on SIGTERM.  Only these entries of --out are "
        "replaced; its other files are left alone.")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--case", default=None, help="case key (default: 2); its settings "
                        "and plant pose the problem")
    common.add_argument("--config", metavar="TOML", help="robot parameters (default: the "
                        "paper's)")
    common.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a case setting, e.g. duration_s=1 (repeatable; "
                             "values are JSON; see rrr-report --list-settings)")
    common.add_argument("--limit", action="append", default=[], metavar="KEY=VALUE",
                        help="a limit of the problem, one of " + ", ".join(LIMIT_KEYS) +
                             " (repeatable; default: the case's control.v_max_V and the "
                             "motor's i_max_A and omega_max_rad_s)")
    common.add_argument("--solver", choices=SOLVERS, default=None,
                        help="NLP solver (default: ipopt)")
    common.add_argument("--out", default=None, help="output folder (default: "
                        "reports/ocp/<problem>)")
    common.add_argument("--quiet", action="store_true", help="no summary")
    sub = parser.add_subparsers(dest="problem", required=True, metavar="PROBLEM",
                                parser_class=_Parser)

    def add(name, text):
        return sub.add_parser(name, parents=[common], help=text, description=text,
                              formatter_class=_DefaultsFormatter)

    add("bound", "The best platform tracking any controller could achieve on the case "
        "(disturbance known, model exact), and each controller's error against it; "
        "writes error.png besides.")
    t = add("time-optimal", "The case's reference path traversed in the shortest time "
            "within the limits.")
    t.add_argument("--intervals", type=int, default=200, help="shooting intervals")
    t.add_argument("--plant", choices=PLANTS, default=None,
                   help="plant model (default: the case's)")
    p = add("p2p", "A move from rest at --start to rest at --goal.")
    p.add_argument("--start", metavar="X,Y,PHI", help="start pose, m, m, rad (default: the "
                   "library's demonstration pair)")
    p.add_argument("--goal", metavar="X,Y,PHI", help="goal pose, m, m, rad (default: the "
                   "library's demonstration pair)")
    p.add_argument("--duration", type=_finite, default=None,
                   help="duration of the move, s (default: free)")
    p.add_argument("--objective", choices=("energy", "time"), default="energy",
                   help="what the move minimizes")
    p.add_argument("--margin", type=_finite, default=None,
                   help="least distance to a singularity along the move (default: the "
                        "library's)")
    return parser


def _no_solution(prog, exc) -> int:
    """One line for a solve that failed (exit status 1)."""
    from .optimal.summary import active_text

    stats = getattr(exc, "stats", None) or {}
    active = getattr(exc, "active", None) or {}
    if stats:
        what = (f"{stats.get('solver')} ended with {exc.status} after "
                f"{stats.get('iterations')} iterations; limits at their bound: "
                f"{active_text(active)}")
    else:
        what = str(exc)
    print(f"{prog}: no solution: {what}; the output folder is as it was", file=sys.stderr)
    return 1


def _time_optimal(args, solve, sc, params, limits, solver):
    """The call of ``time_optimal`` and its inputs."""
    from .dynamics import make_plant

    if args.intervals < 2:
        raise ConfigError(f"--intervals {args.intervals}: must be >= 2")

    def run():
        plant = make_plant(sc.plant, params, gear_ratio=sc.gear_ratio)
        return solve(sc.trajectory, plant=plant, limits=limits, n_intervals=args.intervals,
                     solver=solver)

    return run, {"intervals": args.intervals, "plant": sc.plant}


def _p2p(args, solve, sc, params, limits, solver):
    """The call of ``point_to_point`` and its inputs; the poses are checked here."""
    from .dynamics import make_plant
    from .kinematics import inverse_kinematics

    poses = {}
    for option, text, demo in (("--start", args.start, "DEMO_START"),
                               ("--goal", args.goal, "DEMO_GOAL")):
        pose = parse_pose(text, option) if text is not None else _demo_pose(solve, demo)
        if pose is None:
            raise ConfigError(f"{option}: not given, and this version of rrr_analysis has "
                              f"no demonstration pose ({demo}): give {option} x,y,phi")
        try:
            inverse_kinematics(pose, params)
        except (UnreachablePoseError, SingularPoseError) as exc:
            raise ConfigError(f"{option} {','.join(f'{v:g}' for v in pose)}: {exc}") from None
        poses[option] = pose
    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f"--duration {args.duration!r}: must be positive, s")
    if args.margin is not None and not args.margin >= 0:
        raise ConfigError(f"--margin {args.margin!r}: must be >= 0")
    kwargs = {"duration_s": args.duration, "objective": args.objective,
              "singularity_margin": args.margin, "limits": limits}
    # beyond its fixed arguments, the function may take the case's plant and the solver;
    # an option the user gave that it cannot take is refused, not ignored
    takes_plant = _takes(solve, "plant")
    if not takes_plant and (args.case or args.set or args.config):
        raise ConfigError("--case/--set/--config: point_to_point takes no plant in this "
                          "version of rrr_analysis (leave these options out)")
    if _takes(solve, "solver"):
        kwargs["solver"] = solver
    elif args.solver is not None:
        raise ConfigError(f"--solver {args.solver}: point_to_point takes no solver in this "
                          "version of rrr_analysis")

    def run():
        plant = {"plant": make_plant(sc.plant, params, gear_ratio=sc.gear_ratio)} \
            if takes_plant else {}
        return solve(poses["--start"], poses["--goal"], **kwargs, **plant)

    return run, {"start": list(poses["--start"]), "goal": list(poses["--goal"]),
                 "duration_s": args.duration, "objective": args.objective,
                 "singularity_margin": args.margin}


@contextlib.contextmanager
def _held_solver_output(prog, quiet):
    """Hold what reaches ``sys.stderr`` during a solve: CasADi's C++ code prints its
    warnings there (fatrop's structure detection, one line per constraint row).  After a
    solve they are one warning line (none under ``quiet``); after a failure they are
    dropped, as the command's one line says what failed.  The command's own warnings
    (``prog: warning: ...``) pass."""
    held = io.StringIO()
    failed = True
    try:
        with contextlib.redirect_stderr(held):
            yield
        failed = False
    finally:
        lines = [ln for ln in held.getvalue().splitlines() if ln.strip()]
        for ln in lines:
            if ln.startswith(f"{prog}: "):
                print(ln, file=sys.stderr)
        other = [ln for ln in lines if not ln.startswith(f"{prog}: ")]
        if other and not failed and not quiet:
            print(f"{prog}: warning: the solver printed {len(other)} line(s); the first: "
                  f"{other[0][:160]}", file=sys.stderr)


#: problem -> the function of :mod:`rrr_analysis.optimal` that solves it
FUNCTIONS = {"bound": "best_tracking", "time-optimal": "time_optimal", "p2p": "point_to_point"}


def main(argv=None) -> int:
    """The body of ``rrr-ocp``, run through :func:`rrr_analysis.cli.ocp_main` (which handles
    bad input, signals and the exit status)."""
    parser = _ocp_parser()
    args = parser.parse_args(argv)
    from . import _compile

    _compile.quiet(args.quiet)  # no "no C compiler" warning under --quiet
    from . import optimal
    from .controllers import CONTROLLERS
    from .jsonio import write_json
    from .optimal.figures import error_figure, limits_figure, path_figure
    from .optimal.ocp import OCPSolveError, resolve_limits
    from .optimal.summary import compare_controllers, ocp_record, summary_text
    from .report.build import _validate, check_cases
    from .report.output import atomic_output, check_output_folder
    from .report.workspace_figures import save_figure
    from .scenarios import get_scenario

    prog, problem = parser.prog, args.problem
    solve = getattr(optimal, FUNCTIONS[problem], None)
    if solve is None:
        print(f"{prog}: {problem}: not available in this version of rrr_analysis "
              f"(rrr_analysis.optimal has no {FUNCTIONS[problem]})", file=sys.stderr)
        return 1
    params = _params(args.config)
    limits = parse_limits(args.limit)
    overrides = parse_settings(args.set)
    key = "2" if args.case is None else str(args.case).strip()
    if problem == "time-optimal" and args.plant is not None:
        overrides["plant"] = args.plant
    check_cases([key], what=f"--case {key!r}")  # exactly one case
    # the case's settings checked (its reference and start inside the workspace, the
    # controllers buildable) before any work, and recorded
    resolved = _validate([key], CONTROLLERS if problem == "bound" else [], params, overrides)
    sc = get_scenario(key).replace(**overrides)
    limits = resolve_limits(limits, params.motor, sc.control.v_max_V)
    solver = args.solver or "ipopt"
    inputs = {"case": key, "overrides": overrides, "config": args.config, "limits": limits,
              "solver": solver}
    if problem == "bound":
        def run():
            return solve(sc, solver=solver, limits=limits, params=params)
    else:
        build = _time_optimal if problem == "time-optimal" else _p2p
        run, more = build(args, solve, sc, params, limits, solver)
        inputs.update(more)
    inputs.update(settings=resolved[key], parameters=params.to_dict())

    out = f"reports/ocp/{problem}" if args.out is None else args.out
    check_output_folder(out)
    figures = [f for f in OCP_FIGURES if f != "error" or problem == "bound"]
    names = [n for n in OCP_OUTPUTS if n == "ocp.json" or n.split(".")[0] in figures]
    try:
        with atomic_output(out, prog, names) as tmp:
            with _held_solver_output(prog, args.quiet):
                result = run()
            runs = diverged = None
            if problem == "bound":
                runs, diverged = compare_controllers(sc, params=params)
            record = ocp_record(problem, result, inputs, runs, diverged)
            save_figure(limits_figure(result), tmp / "voltages_currents")
            reference = sc.reference()[1] if problem != "p2p" else None
            save_figure(path_figure(result, params, reference), tmp / "path")
            if problem == "bound":
                save_figure(error_figure(result, runs, diverged), tmp / "error")
            write_json(tmp / "ocp.json", record)
    except OCPSolveError as exc:
        if _interrupt.requested() is not None:  # a Ctrl-C that stopped the solver
            raise
        return _no_solution(prog, exc)
    if not args.quiet:
        files = ["ocp.json"] + [f"{f}.{{png,pdf}}" for f in figures]
        print(summary_text(record, files, Path(out).resolve()))
    return 0

if __name__ == "__main__":
    from .cli import ocp_main

    sys.exit(ocp_main())
