"""Command-line entry points.  Each parses its arguments and calls the library.

Every command runs through :func:`_run`: bad input ends with one line naming the input and
exit status 2; Ctrl-C (exit status 130) and SIGTERM (143) end with one line, after the
output folder's temporary entries are removed; any other failure is one line and exit
status 1.  Nothing heavy is imported before the signal handlers are in place.
"""

from __future__ import annotations

# ruff: noqa: E402 (the signal handlers go in before the other imports)
import os
import signal
import sys

#: the console scripts (``sys.argv[0]`` of a command started by its name)
COMMANDS = ("rrr-workspace", "rrr-smc-analysis", "rrr-lyapunov", "rrr-report", "rrr-ocp",
            "rrr-tune", "rrr-sweep")
_STARTING = True


def _while_starting(signum, frame):
    """Ctrl-C or SIGTERM while a command imports what it needs, before :func:`_run` puts its
    own handlers in place: nothing is written yet, so the command ends at once with its one
    line (Python's default would print a traceback from the import).  After the command, the
    default behaviour again."""
    if not _STARTING:
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
        return
    word, code = ("terminated", 143) if signum == signal.SIGTERM else ("interrupted", 130)
    os.write(2, f"{os.path.basename(sys.argv[0])}: {word}; nothing was written\n".encode())
    os._exit(code)


# first thing for a console script, so that no import can be cut with a traceback (the
# package's own __init__ imports nothing); a program importing this module keeps its own
if sys.argv and os.path.basename(sys.argv[0]) in COMMANDS:
    for _sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(_sig) is not signal.SIG_IGN:
            signal.signal(_sig, _while_starting)

import argparse
import functools
import json
import warnings
from pathlib import Path

from . import _interrupt
from ._interrupt import Terminated as _Terminated
from .errors import (
    ConfigError,
    EmptyWorkspaceError,
    OutputError,
    RunTooLargeError,
    TrajectoryError,
    UnreachablePoseError,
)

__all__ = ["workspace_main", "smc_analysis_main", "lyapunov_main", "report_main", "ocp_main",
           "tune_main", "parse_cases", "parse_controllers", "parse_formats", "parse_settings"]


def _on_signal(signum, frame):
    _interrupt.request(signum)  # records it (a signal CasADi swallows is seen later) and raises


def _quiet_unraisable(previous):
    """A ``sys.unraisablehook`` that drops our own signal's exception.

    A signal that lands in a callback Python cannot raise from (an import lock's weakref
    callback, a ``__del__``) is printed as "Exception ignored in ..." with a traceback.  The
    signal is recorded all the same, and :func:`_interrupt.check` ends the command soon after
    with its one line, so the noise is dropped; anything else goes to ``previous``.
    """

    def hook(unraisable):
        if isinstance(unraisable.exc_value, KeyboardInterrupt) and _interrupt.requested():
            return
        previous(unraisable)

    return hook


def _one_line_warning(prog):
    """Warnings as one line, ``prog: warning: message`` (no file, line or source)."""

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"{prog}: warning: {message}", file=file or sys.stderr)

    return show


def _interrupt_in(exc):
    """The KeyboardInterrupt (or SIGTERM) behind ``exc``, if any.

    A signal that arrives while CasADi or numpy runs C code can surface as a SystemError
    ("... returned a result with an exception set") whose cause is the KeyboardInterrupt.
    """
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, KeyboardInterrupt):
            return exc
        exc = exc.__cause__ or exc.__context__
    return None


def _interrupted(prog, exc) -> int:
    """One line for Ctrl-C (exit status 130) or SIGTERM (143)."""
    word, code = ("terminated", 143) if isinstance(exc, _Terminated) else ("interrupted", 130)
    note = getattr(exc, "output_note", None) or "the output folder is as it was"
    print(f"{prog}: {word}; {note}", file=sys.stderr)
    # CPython (3.11) marks a KeyboardInterrupt that leaves code run from a string (the
    # exec that builds a dataclass's methods, a namedtuple) as unhandled even when it is
    # caught later, and ``python -m`` then ends the process by SIGINT instead of with this
    # status; running a string again clears the mark
    exec("")
    return code


#: every entry each command may write in --out (checked before any work: an entry of the same
#: name that the command did not write is never replaced)
WORKSPACE_OUTPUTS = tuple(f"{stem}.{ext}" for stem in ("workspace", "dexterity",
                                                       "orientation_workspace")
                          for ext in ("png", "pdf")) + (
    "workspace_map.npz", "orientation_workspace.npz", "trajectory_check.json",
    "workspace_summary.json")
SMC_OUTPUTS = tuple(f"{stem}.{ext}" for stem in ("poles", "loop_bode_nyquist", "dt_sweep",
                                                 "mismatch", "coupling")
                    for ext in ("png", "pdf")) + ("smc_summary.json",)


#: errors that mean "bad input": exit status 2
_INPUT_ERRORS = (ConfigError, TrajectoryError, OutputError, RunTooLargeError,
                 EmptyWorkspaceError, UnreachablePoseError)


def _run(prog):
    """Decorator: the common error, signal and exit-status handling of every command."""

    def wrap(main):
        @functools.wraps(main)
        def entry(argv=None) -> int:
            global _STARTING
            _STARTING = False
            _interrupt.reset()
            old = {}
            try:
                for sig in (signal.SIGTERM, signal.SIGINT):
                    if signal.getsignal(sig) is not signal.SIG_IGN:  # nohup, background jobs
                        old[sig] = signal.signal(sig, _on_signal)
            except ValueError:  # not the main thread
                pass
            previous_hook = sys.unraisablehook
            sys.unraisablehook = _quiet_unraisable(previous_hook)
            previous_show = warnings.showwarning
            warnings.showwarning = _one_line_warning(prog)
            try:
                rc = main(argv)
                _interrupt.check()  # a signal swallowed in C code still ends the command
                return rc
            except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (Terminated)
                return _interrupted(prog, exc)
            except _INPUT_ERRORS as exc:
                return _fail(prog, exc)
            except Exception as exc:  # noqa: BLE001 - one line, never a traceback
                signal_exc = _interrupt_in(exc)
                if signal_exc is not None:  # Ctrl-C inside a C extension (CasADi, numpy)
                    return _interrupted(prog, signal_exc)
                if _interrupt.requested() is not None:
                    # a failure that a recorded signal caused without chaining it (an
                    # import cut short by Ctrl-C surfaces as an ImportError)
                    return _interrupted(prog, _Terminated() if _interrupt.requested() ==
                                        signal.SIGTERM else KeyboardInterrupt())
                note = getattr(exc, "output_note", None) or "the output folder is as it was"
                print(f"{prog}: failed ({type(exc).__name__}: {exc}); {note}",
                      file=sys.stderr)
                return 1
            finally:
                sys.unraisablehook = previous_hook
                warnings.showwarning = previous_show
                for sig, handler in old.items():
                    signal.signal(sig, handler)

        return entry

    return wrap


class _DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Show a default where there is one to show: not for flags, not for None, not twice."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default in (None, False, [], argparse.SUPPRESS) or "default" in text \
                or action.required or not action.option_strings:
            return text
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (the usage is one ``--help`` away)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _parser(prog, description):
    from . import __version__

    parser = _Parser(prog=prog, description=description,
                     formatter_class=_DefaultsFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return parser


def _mode_arg(text):
    try:
        mode = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--mode {text!r}: expected e.g. 1,1,-1") from None
    if len(mode) != 3 or any(m not in (1, -1) for m in mode):
        raise argparse.ArgumentTypeError(f"--mode {text!r}: expected three values +1 or -1")
    return mode


def _finite(text):
    """A finite float (argparse type): 'nan' and 'inf' are refused here, by name."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number")
    return value


def _fail(prog, message):
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2


def _params(config):
    from .params import RobotParams

    return RobotParams.from_toml(config) if config else RobotParams.paper()


def _headless():
    """Agg, whatever ``MPLBACKEND`` or a matplotlibrc say: a command writes files and opens
    no window, also on a machine without a display.  The report's own figures need no
    backend; this covers pyplot in the libraries below them.  It is set in the environment
    before matplotlib loads (importing it here would lengthen the start-up, when Ctrl-C is
    most likely); a process that has loaded matplotlib (a caller's session) keeps its own."""
    if "matplotlib" not in sys.modules:
        os.environ["MPLBACKEND"] = "agg"


def parse_cases(text) -> list:
    """``--case``: ``all`` or comma-separated case keys (``1,2``) -> a list of case keys.

    Raises
    ------
    ConfigError
        Naming no or an unknown case.
    """
    from .report.build import check_cases

    if text in (None, "all"):
        return check_cases(None)
    keys = [k.strip() for k in str(text).split(",") if k.strip()]
    if not keys:
        raise ConfigError(f"--case {text!r}: no case given (all, or keys such as 1,2)")
    return check_cases(keys, what=f"--case {text!r}")


def parse_controllers(text) -> list:
    """``--controllers``: comma-separated controller names (or ``all``) -> a list of names.

    Raises
    ------
    ConfigError
        Naming no or an unknown controller.
    """
    from .report.build import check_controllers

    names = [n.strip() for n in str(text).split(",") if n.strip()]
    if not names:
        raise ConfigError(f"--controllers {text!r}: no controller given")
    return check_controllers(names, what=f"--controllers {text!r}")


def parse_formats(text) -> tuple:
    """``--format``: comma-separated report formats (``html``, ``pdf``), at least one."""
    from .report.build import check_formats

    formats = [f.strip() for f in str(text).split(",") if f.strip()]
    return check_formats(formats, what=f"--format {text!r}")


def parse_settings(items) -> dict:
    """``--set``: ``key=value`` strings to overrides; values are JSON (numbers, lists, true,
    null), or else plain strings (``plant=multibody``).  The values are checked against
    :data:`rrr_analysis.settings.SETTINGS` when the cases are resolved.

    Raises
    ------
    ConfigError
        For an item without ``=``, an empty key or an empty value.
    """
    out = {}
    for item in items or ():
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected key=value (see --list-settings)")
        key, raw = (s.strip() for s in item.split("=", 1))
        if not key:
            raise ConfigError(f"--set {item!r}: empty key")
        if not raw:
            raise ConfigError(f"--set {item!r}: no value given for {key}")
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw
    return out


@_run("rrr-workspace")
def workspace_main(argv=None) -> int:
    """``rrr-workspace``: workspace and singularity maps, and the trajectory check."""
    _headless()
    import numpy as np

    from .jsonio import write_json
    from .report.output import atomic_output, check_output_folder
    from .report.workspace_figures import (
        plot_dexterity,
        plot_orientation_workspace,
        plot_workspace,
        save_figure,
    )
    from .scenarios import paper_trajectory
    from .workspace import (
        check_map_size,
        check_trajectory,
        fixed_orientation_map,
        load_trajectory_csv,
        orientation_workspace,
    )

    parser = _parser(
        "rrr-workspace",
        "Workspace, singularity and dexterity maps of the 3-RRR; with "
                    "--check-trajectory, whether a trajectory stays inside the workspace and "
                    "clear of singularities (exit status 1 when it does not).")
    parser.add_argument("--check-trajectory", nargs="?", const="paper", metavar="CSV",
                        help="check a trajectory: a CSV of t,x,y,phi (s, m, m, rad), or the "
                             "paper's reference circle when no file is given")
    parser.add_argument("--config", metavar="TOML", help="robot parameters (default: the "
                        "paper's; see README)")
    parser.add_argument("--mode", type=_mode_arg, help="working mode, e.g. 1,1,1 (default: "
                        "the config's)")
    parser.add_argument("--phi-deg", type=_finite, default=None,
                        help="orientation of the fixed-orientation maps (default: the "
                             "trajectory's mean, else 0)")
    parser.add_argument("--resolution", type=int, default=400, help="grid points per axis")
    parser.add_argument("--bounds", type=_finite, nargs=4, metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
                        help="map bounds in m (default: a box holding the workspace)")
    parser.add_argument("--orientation-resolution", type=int, default=100,
                        help="grid points per axis of the orientation workspace (0 skips it)")
    parser.add_argument("--n-phi", type=int, default=180,
                        help="orientations sampled for the orientation workspace")
    parser.add_argument("--tol", type=_finite, default=1e-3,
                        help="normalized determinant below which a pose counts as singular")
    parser.add_argument("--out", default="reports/workspace", help="output folder")
    parser.add_argument("--quiet", action="store_true", help="no progress bars or summary")
    args = parser.parse_args(argv)
    from . import _compile

    _compile.quiet(args.quiet)  # no "no C compiler" warning under --quiet
    prog = parser.prog

    params = _params(args.config)
    check_output_folder(args.out)
    trajectory = None
    if args.check_trajectory == "paper":
        trajectory = paper_trajectory()
    elif args.check_trajectory is not None:
        trajectory = load_trajectory_csv(args.check_trajectory)
    for name, value, low in (("--resolution", args.resolution, 2),
                             ("--orientation-resolution", args.orientation_resolution, 0),
                             ("--n-phi", args.n_phi, 1)):
        if value < low:
            return _fail(prog, f"{name} {value}: must be >= {low}")
    check_map_size(args.resolution, args.orientation_resolution, args.n_phi)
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

    names = [n for n in WORKSPACE_OUTPUTS
             if (trajectory is not None or not n.startswith("trajectory_check"))
             and (args.orientation_resolution or not n.startswith("orientation"))]
    with atomic_output(args.out, prog, names) as tmp:
        try:
            ws = fixed_orientation_map(params, phi, mode, args.resolution, args.bounds,
                                       progress)
            ow = None
            if args.orientation_resolution:
                ow = orientation_workspace(params, mode, args.orientation_resolution,
                                           args.n_phi, progress=progress)
            check = None
            if trajectory is not None:
                check = check_trajectory(*trajectory, params=params, mode=mode, tol=args.tol,
                                         progress=progress)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None

        poses = None if trajectory is None else trajectory[1]
        summary = {"workspace": ws.summary(),
                   "orientation_workspace": None if ow is None else ow.summary(),
                   "trajectory_check": None if check is None else check.to_dict(),
                   "parameters": params.to_dict(),
                   "characteristic_length_m": params.geometry.characteristic_length_m}
        save_figure(plot_workspace(ws, poses, params)[0], tmp / "workspace")
        save_figure(plot_dexterity(ws, poses, params)[0], tmp / "dexterity")
        ws.to_npz(tmp / "workspace_map.npz")
        if ow is not None:
            save_figure(plot_orientation_workspace(ow, poses)[0], tmp / "orientation_workspace")
            ow.to_npz(tmp / "orientation_workspace.npz")
        if check is not None:
            check.to_json(tmp / "trajectory_check.json")
        write_json(tmp / "workspace_summary.json", summary)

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

            def g(v):
                return "undefined (no sample inside the workspace)" if v is None else f"{v:.4g}"

            print(f"  min |det A| (normalized): {g(check.min_abs_det_A_normalized)}")
            print(f"  min |det B| (normalized): {g(check.min_abs_det_B_normalized)}")
            print(f"  max condition number:     {g(check.max_condition_number)}")
            print(f"  distance to nearest singular pose: {check.distances_text()}")
        print(f"wrote {args.out}/")
    return 0 if check is None or check.ok else 1


@_run("rrr-smc-analysis")
def smc_analysis_main(argv=None) -> int:
    """``rrr-smc-analysis``: the SMC loop with python-control (poles, margins, sampling,
    mismatch, coupling)."""
    _headless()
    from .analysis.smc import full_analysis, smc_loop
    from .jsonio import write_json
    from .report.analysis_figures import (
        plot_coupling,
        plot_dt_sweep,
        plot_loop_bode_nyquist,
        plot_mismatch,
        plot_pole_map,
    )
    from .report.output import atomic_output, check_output_folder
    from .report.workspace_figures import save_figure

    parser = _parser(
        "rrr-smc-analysis",
        "Analyse the sliding-mode loop of one motor: poles against the design, "
                    "margins at the plant input, sampling, model mismatch, and the coupling "
                    "of the multibody plant.")
    parser.add_argument("--config", metavar="TOML", help="robot parameters (default: the "
                        "paper's)")
    parser.add_argument("--dt", type=_finite, default=0.01, help="control period, s")
    parser.add_argument("--out", default="reports/smc_analysis", help="output folder")
    parser.add_argument("--no-tracking", action="store_true",
                        help="skip the tracking simulations of the dt sweep (fast)")
    parser.add_argument("--quiet", action="store_true", help="no summary")
    args = parser.parse_args(argv)
    from . import _compile

    _compile.quiet(args.quiet)  # no "no C compiler" warning under --quiet
    prog = parser.prog
    params = _params(args.config)
    if not 0 < args.dt <= 1:
        return _fail(prog, f"--dt {args.dt!r}: must be in (0, 1] s")
    check_output_folder(args.out)
    with atomic_output(args.out, prog, SMC_OUTPUTS) as tmp:
        try:
            summary = full_analysis(params, dt=args.dt, tracking=not args.no_tracking)
        except UnreachablePoseError as exc:
            raise ConfigError(f"the paper's reference circle is not inside this robot's "
                              f"workspace: {exc}") from None
        save_figure(plot_pole_map(summary), tmp / "poles")
        save_figure(plot_loop_bode_nyquist(smc_loop(params.motor)), tmp / "loop_bode_nyquist")
        save_figure(plot_dt_sweep(summary), tmp / "dt_sweep")
        save_figure(plot_mismatch(summary), tmp / "mismatch")
        save_figure(plot_coupling(summary), tmp / "coupling")
        write_json(tmp / "smc_summary.json", summary, indent=1)
    if not args.quiet:
        loop, sw, mm = summary["loop"], summary["dt_sweep"], summary["mismatch"]
        cp = ", ".join(f"{p[0]:.3g}{p[1]:+.3g}j" for p in loop["continuous_poles_per_s"])
        sp = ", ".join(f"{p[0]:.3g}{p[1]:+.3g}j"
                       for p in loop["sampled_poles_s_equivalent_per_s"])
        print(f"design poles: {loop['design_poles_per_s']} 1/s")
        print(f"continuous closed loop: {cp} 1/s")
        print(f"sampled at {args.dt:g} s (ln z/dt): {sp} 1/s  "
              f"({loop['sampled_design_deviation']:.0%} off the design)")
        lost = sw["design_lost_beyond_dt_s"]
        print("design intent lost beyond dt = " + (f"{lost:.4g} s" if lost is not None else
                                                   "(not within the swept dt)"))
        m = loop["margins"]
        print(f"margins at the plant input: gain {m['gain_margin']:.4g} (linear), phase "
              f"{m['phase_margin_deg']:.3g} deg, disk {m['disk_margin']:.3g}")
        for name in ("J", "Kt", "Ra", "Kb"):
            r = mm[name]
            lo, hi = r["sampled_stable_limits"]
            where = [f"{side} {v:.4g}" for side, v in (("below", lo), ("above", hi))
                     if v is not None]
            print(f"true {name}/nominal in {r['range'][0]:.3g}..{r['range'][1]:.3g}: sampled "
                  "loop " + (f"loses stability {' and '.join(where)}" if where
                             else "stable over the whole sweep"))
        print(f"wrote {args.out}/")
    return 0


@_run("rrr-lyapunov")
def lyapunov_main(argv=None) -> int:
    """``rrr-lyapunov``: numerical check of the learning-rate condition of eq. (34)."""
    _headless()
    from .analysis.lyapunov import lyapunov_check
    from .jsonio import dumps, write_json
    from .report.figures import fig_lyapunov
    from .report.output import atomic_output, check_output_folder
    from .report.workspace_figures import save_figure

    parser = _parser(
        "rrr-lyapunov",
        "Run a case and check, per step and actuator, that the learning rate of eq. (34) "
        "makes the predicted dV2 of eq. (25) non-positive (an identity of eq. (34): it "
        "catches coding errors only), and how often the realized dV2 is, beside the same "
        "fraction for NONSYNC and for SYNC2 with eta = 0.  Exit status 1 when the predicted "
        "condition fails beyond rounding.")
    parser.add_argument("--case", required=True, help="case key (1, 2, ...)")
    parser.add_argument("--controller", default="SYNC2", choices=["SYNC2"],
                        help="the controller whose learning rate is checked (only SYNC2 has "
                             "a PIDNNC)")
    parser.add_argument("--config", metavar="TOML", help="robot parameters (default: the "
                        "paper's)")
    parser.add_argument("--transient-s", type=_finite, default=1.0,
                        help="initial transient excluded from the 'after' fraction, s")
    parser.add_argument("--no-baselines", action="store_true",
                        help="skip the NONSYNC and eta = 0 baseline runs")
    parser.add_argument("--json", action="store_true", help="print the JSON summary")
    parser.add_argument("--out", default=None,
                        help="output folder (default reports/lyapunov/case<N>)")
    parser.add_argument("--quiet", action="store_true",
                        help="no verdict on stdout and no warnings (the exit status stays)")
    args = parser.parse_args(argv)
    from . import _compile

    _compile.quiet(args.quiet)  # no "no C compiler" warning under --quiet
    out = f"reports/lyapunov/case{args.case}" if args.out is None else args.out
    params = _params(args.config)
    check_output_folder(out)
    stem = f"lyapunov_case{args.case}"
    with atomic_output(out, parser.prog, (f"{stem}.png", f"{stem}.pdf", f"{stem}.json")) as tmp:
        try:
            report, result = lyapunov_check(args.case, args.controller, params,
                                            args.transient_s, baselines=not args.no_baselines)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        data = report.to_dict()
        save_figure(fig_lyapunov(result, report, f"Case {report.case}"),
                    tmp / f"lyapunov_case{report.case}")
        write_json(tmp / f"lyapunov_case{report.case}.json", data)
    if args.json:
        print(dumps(data))
    elif not args.quiet:
        print(report.verdict())
    return 0 if report.ok else 1


@_run("rrr-report")
def report_main(argv=None) -> int:
    """``rrr-report``: simulate, analyse and write the PDF and HTML comparison."""
    _headless()
    import shlex

    from .controllers import CONTROLLERS
    from .report.build import FORMATS, build_report
    from .report.output import check_output_folder

    parser = _parser(
        "rrr-report",
        "Run control laws (by default the paper's NONSYNC, SYNC1 and SYNC2; --controllers "
        "all for every law) through the paper's cases and write the comparison "
        "report (report.html, report.pdf, metrics.json, metrics.csv, figures/, results/) "
        "under --out.  Only these entries of --out are replaced; its other files are left "
        "alone.")
    parser.add_argument("--case", default="all", help="all, or case keys such as 1,2")
    parser.add_argument("--controllers", default=",".join(CONTROLLERS),
                        help="comma-separated registered laws, or all: the paper's laws, "
                             "their tuned versions, LQR, SYNC-LQR, MPC, SYNC-MPC and (on the "
                             "multibody case) NMPC")
    parser.add_argument("--out", default="reports", help="output folder")
    parser.add_argument("--format", default=",".join(FORMATS),
                        help="comma-separated formats: " + ", ".join(FORMATS))
    parser.add_argument("--config", metavar="TOML", help="robot parameters (default: the "
                        "paper's)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a case setting for every case, e.g. dt_s=0.005 or "
                             "control.smc.K=20 (repeatable; values are JSON; see "
                             "--list-settings)")
    parser.add_argument("--list-settings", action="store_true",
                        help="print every setting usable with --set (default, type, unit, "
                             "allowed values) and exit")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--no-bound", action="store_true",
                        help="leave out each case's tracking bound (the OPTIMAL column: the "
                             "best tracking any controller could achieve, an optimal "
                             "control problem per case)")
    args = parser.parse_args(argv)
    from . import _compile

    _compile.quiet(args.quiet)  # no "no C compiler" warning under --quiet
    if args.list_settings:
        from .settings import describe_settings

        print(describe_settings())
        return 0
    params = _params(args.config)
    cases = parse_cases(args.case)
    controllers = parse_controllers(args.controllers)
    overrides = parse_settings(args.set)
    formats = parse_formats(args.format)
    check_output_folder(args.out)
    command = "rrr-report " + " ".join(shlex.quote(a) for a in
                                       (sys.argv[1:] if argv is None else argv))
    metrics = build_report(args.out, cases, controllers, formats, params, overrides,
                           progress=not args.quiet, command=command,
                           bound=not args.no_bound)
    if not args.quiet:
        verdicts = [c["verdict"] for c in metrics["claims"]]
        files = ", ".join([f"report.{f}" for f in formats] + ["metrics.json", "metrics.csv"])
        held = verdicts.count(True)
        print(f"wrote {files} in {Path(args.out).resolve()}/: {held} of the paper's "
              f"{len(verdicts)} claims {'holds' if held == 1 else 'hold'}, "
              f"{verdicts.count(False)} fail, {verdicts.count(None)} not evaluated")
        from .report.build import diverged_times

        diverged = [f"case {key} {law} at t = {time_s:.3g} s"
                    for key, case in metrics["cases"].items()
                    for law, time_s in diverged_times(case).items()]
        if diverged:  # a result, in the report; said here so that it is not missed
            print(f"{len(diverged)} run(s) diverged (see the report): {'; '.join(diverged)}")
    return 0


@_run("rrr-ocp")
def ocp_main(argv=None) -> int:
    """``rrr-ocp {bound,time-optimal,p2p}``: solve an optimal-control problem, write
    ``ocp.json`` and its figures (see :mod:`rrr_analysis.cli_ocp`)."""
    _headless()
    from .cli_ocp import main

    return main(argv)


@_run("rrr-tune")
def tune_main(argv=None) -> int:
    """``rrr-tune LAW``: tune a law's settings for a cost of its closed-loop metrics, write
    ``tuning.json`` and ``tuned.toml`` (see :mod:`rrr_analysis.cli_tune`)."""
    _headless()
    from .cli_tune import main

    return main(argv)


@_run("rrr-sweep")
def sweep_main(argv=None) -> int:
    """``rrr-sweep STUDY.toml --out DIR``: run a robustness study on Dask, write its tables,
    summary, figures and page (see :mod:`rrr_analysis.cli_sweep`)."""
    _headless()
    from .cli_sweep import main

    return main(argv)
