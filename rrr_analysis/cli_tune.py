"""``rrr-tune LAW``: tune a law's settings from the command line.

The entry point is :func:`rrr_analysis.cli.tune_main`, which runs :func:`main` through the
common error and signal handling of every command; ``python -m rrr_analysis.cli_tune`` is
the same command.  The search is one library call, :func:`rrr_analysis.optimal.tune`; its
result is written as ``tuning.json`` (:meth:`TuningResult.to_dict` and the command's
inputs) and ``tuned.toml`` (:meth:`TuningResult.to_toml`).

Exit status: 0 tuned (a search that stopped before converging is a result too: its status
is printed and written); 2 for bad input; 130 on Ctrl-C, 143 on SIGTERM.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from .cli import _finite, _params, _parser, parse_settings
from .errors import ConfigError

__all__ = ["main", "parse_params", "TUNE_OUTPUTS"]

#: every entry rrr-tune writes in --out
TUNE_OUTPUTS = ("tuning.json", "tuned.toml")


def parse_params(items) -> dict:
    """``--param``: ``KEY:LOW:HIGH`` strings (``control.smc.K:0.1:100``) to a dict of
    bounds (the settings themselves are checked by :func:`~rrr_analysis.optimal.tune`).

    Raises
    ------
    ConfigError
        Naming the item, for a malformed one, bounds that are not finite numbers, or a key
        given twice.
    """
    out = {}
    if not items:
        raise ConfigError("--param: none given (KEY:LOW:HIGH, e.g. --param "
                          "control.smc.K:0.1:100)")
    for item in items:
        parts = str(item).rsplit(":", 2)
        if len(parts) != 3 or not parts[0].strip():
            raise ConfigError(f"--param {item!r}: expected KEY:LOW:HIGH, e.g. "
                              "control.smc.K:0.1:100")
        key = parts[0].strip()
        try:
            low, high = float(parts[1]), float(parts[2])
        except ValueError:
            raise ConfigError(f"--param {item!r}: LOW and HIGH must be numbers") from None
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ConfigError(f"--param {item!r}: LOW and HIGH must be finite")
        if key in out:
            raise ConfigError(f"--param {item!r}: {key} given twice")
        out[key] = (low, high)
    return out


def _cases(items) -> list:
    from .report.build import check_cases

    keys = [k.strip() for item in (items or ["2"]) for k in str(item).split(",")]
    keys = [k for k in keys if k]
    text = ",".join(items or ["2"])
    if not keys:
        raise ConfigError(f"--case {text!r}: no case given (keys such as 2)")
    return check_cases(keys, what=f"--case {text!r}")


def _tune_parser():
    from .optimal.tuning import (
        METHODS,
        SYNC_WEIGHT_MM_PER_MRAD,
        VOLTAGE_WEIGHT_MM_PER_V,
    )

    parser = _parser(
        "rrr-tune",
        "Tune a control law's settings for the lowest mean cost over cases: RMS platform "
        "error (mm) + --sync-weight x RMS synchronization error (mrad) + --voltage-weight "
        "x RMS voltage (V).  NONSYNC's K and C on the decoupled plant are searched by "
        "IPOPT through the differentiable closed loop, everything else by a "
        "derivative-free search; the result is verified by simulating the best settings.  "
        "Writes tuning.json and tuned.toml under --out.  Exit status: 0 tuned; 2 for bad "
        "input; 130 on Ctrl-C, 143 on SIGTERM.  Only these entries of --out are replaced; "
        "its other files are left alone.")
    parser.add_argument("law", metavar="LAW", help="a registered control law (NONSYNC, "
                        "SYNC1, SYNC2, ...)")
    parser.add_argument("--case", action="append", default=None, metavar="KEY",
                        help="a case the cost is averaged over (repeatable, or 2,4; "
                             "default: 2)")
    parser.add_argument("--param", action="append", default=[], metavar="KEY:LOW:HIGH",
                        help="a setting to tune and its bounds, e.g. control.smc.K:0.1:100 "
                             "(repeatable, at least one)")
    parser.add_argument("--method", choices=METHODS, default="auto",
                        help="auto: the gradient search where available, else Powell")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a case setting for every case, e.g. duration_s=1 "
                             "(repeatable; values are JSON; see rrr-report --list-settings)")
    parser.add_argument("--config", metavar="TOML", help="robot parameters (default: the "
                        "paper's)")
    parser.add_argument("--sync-weight", type=_finite, default=SYNC_WEIGHT_MM_PER_MRAD,
                        help="weight of the RMS sync error, mm per mrad")
    parser.add_argument("--voltage-weight", type=_finite, default=VOLTAGE_WEIGHT_MM_PER_V,
                        help="weight of the RMS voltage, mm per V")
    parser.add_argument("--max-evaluations", type=int, default=200,
                        help="cost evaluations of a derivative-free search")
    parser.add_argument("--max-iter", type=int, default=100,
                        help="iterations of the gradient search (IPOPT)")
    parser.add_argument("--out", default="reports/tune", help="output folder")
    parser.add_argument("--quiet", action="store_true", help="no summary")
    return parser


def _summary(res, out, own) -> str:
    def metric(ms):
        parts = []
        for m in ms:
            if "rms_platform_error_mm" in m:
                parts.append(f"case {m['scenario']}: {m['rms_platform_error_mm']:.4g} mm, "
                             f"sync {m['rms_sync_error_rad'] * 1e3:.4g} mrad")
            else:
                parts.append(f"case {m['scenario']}: diverged")
        return "; ".join(parts)

    bound = f" (at a bound: {', '.join(res.at_bound)})" if res.at_bound else ""
    lines = [
        f"rrr-tune {res.law} on case {', '.join(res.scenarios)}: {res.method}, "
        f"{res.status}, {res.iterations} iterations, {res.evaluations} evaluations, "
        f"{res.wall_time_s:.2f} s",
        f"  cost at {own + ':':<27} {res.cost_initial:.6g} ({metric(res.metrics_initial)})",
        f"  cost at {'the best settings:':<27} {res.cost_best:.6g} ({metric(res.metrics)})",
        "  best settings: " + " ".join(f"--set {s}" for s in res.overrides()) + bound,
    ]
    lines += [f"  note: {n}" for n in res.notes]
    lines.append(f"wrote tuning.json, tuned.toml in {out}/")
    return "\n".join(lines)


def main(argv=None) -> int:
    """The body of ``rrr-tune``, run through :func:`rrr_analysis.cli.tune_main` (which
    handles bad input, signals and the exit status)."""
    import shlex

    parser = _tune_parser()
    args = parser.parse_args(argv)
    from . import _compile

    _compile.quiet(args.quiet)  # no "no C compiler" warning under --quiet
    from .cli_ocp import _held_solver_output
    from .jsonio import write_json
    from .optimal.tuning import _check_law, _check_parameters, tune
    from .report.build import _validate
    from .report.output import atomic_output, check_output_folder
    from .scenarios import get_scenario

    prog = parser.prog
    params = _params(args.config)
    law = _check_law(args.law)
    bounds = parse_params(args.param)
    _check_parameters(bounds)  # every key and bound, before any work
    keys = _cases(args.case)
    overrides = parse_settings(args.set)
    for name, value in (("--max-evaluations", args.max_evaluations),
                        ("--max-iter", args.max_iter)):
        if value < 1:
            raise ConfigError(f"{name} {value}: must be >= 1")
    for name, value in (("--sync-weight", args.sync_weight),
                        ("--voltage-weight", args.voltage_weight)):
        if value < 0:
            raise ConfigError(f"{name} {value!r}: must be >= 0")
    # the cases' settings checked (references and starts inside the workspace, the law
    # buildable) before any work, and recorded
    resolved = _validate(keys, [law], params, overrides)
    scenarios = [get_scenario(k).replace(**overrides) for k in keys]
    check_output_folder(args.out)
    command = "rrr-tune " + " ".join(shlex.quote(a) for a in
                                     (sys.argv[1:] if argv is None else argv))
    with atomic_output(args.out, prog, TUNE_OUTPUTS) as tmp:
        with _held_solver_output(prog, args.quiet):  # CasADi's own lines, as rrr-ocp
            res = tune(law, scenarios, bounds, method=args.method,
                       sync_weight=args.sync_weight, voltage_weight=args.voltage_weight,
                       max_iter=args.max_iter, max_evaluations=args.max_evaluations,
                       params=params)
        record = {**res.to_dict(), "inputs": {
            "command": command, "law": law, "cases": keys, "parameters": bounds,
            "method": args.method, "overrides": overrides, "config": args.config,
            "settings": resolved, "robot_parameters": params.to_dict()}}
        write_json(tmp / "tuning.json", record)
        res.to_toml(tmp / "tuned.toml")
    if not args.quiet:
        own = "the --set settings" if any(k.startswith("control") for k in overrides) \
            else "the paper's settings"
        print(_summary(res, Path(args.out).resolve(), own))
    return 0


if __name__ == "__main__":
    from .cli import tune_main

    sys.exit(tune_main())
