"""An optimal solution as a record and a paragraph: what ``rrr-ocp`` writes and prints.

- :func:`compare_controllers`: the controllers on the same scenario, to measure them
  against the tracking bound.
- :func:`ocp_record`: the solution, its played-back metrics, the problem's inputs and the
  controllers' comparison as plain data (``ocp.json``).
- :func:`summary_text`: the record in one paragraph.
"""

from __future__ import annotations

import textwrap

__all__ = ["compare_controllers", "ocp_record", "summary_text", "active_text", "PROBLEMS"]

#: the problems, by command name: what each finds
PROBLEMS = {
    "bound": "the best tracking any controller could achieve (best_tracking)",
    "time-optimal": "the shortest traversal of the path within the limits (time_optimal)",
    "p2p": "a move from rest to rest between two poses (point_to_point)",
}


def compare_controllers(scenario, controllers=None, params=None):
    """Run each controller on ``scenario`` (the nominal model for the law, the true plant
    with the scenario's mismatch): ``(runs, diverged)``, name -> SimulationResult and
    name -> the time of the divergence, s.

    Parameters
    ----------
    scenario : Scenario
    controllers : list of str, optional
        Default: every registered controller (NONSYNC, SYNC1, SYNC2).
    params : RobotParams, optional
        The robot (default: the paper's).
    """
    from ..controllers import CONTROLLERS
    from ..simulation import SimulationDivergedError, simulate

    runs, diverged = {}, {}
    for name in controllers or CONTROLLERS:
        try:
            runs[name] = simulate(scenario, name, params=params)
        except SimulationDivergedError as exc:
            diverged[name] = exc.time_s
    return runs, diverged


def ocp_record(problem, result, inputs, runs=None, diverged=None) -> dict:
    """The plain-data record of a solution (write it with :func:`rrr_analysis.jsonio
    .write_json`: no NaN or infinity reaches the file).

    Parameters
    ----------
    problem : str
        One of :data:`PROBLEMS`.
    result : OCPResult
    inputs : dict
        What the problem was given (case, overrides, limits, solver, ...).
    runs, diverged : dict, optional
        From :func:`compare_controllers`: each controller's metrics, and the ratio of its
        RMS platform error to the solution's (``rms_ratio_to_bound``), are recorded.

    Returns
    -------
    dict
        ``problem``, ``inputs``, ``result`` (:meth:`OCPResult.to_dict`), ``metrics`` (of the
        played-back run) and, with ``runs``, ``controllers``.
    """
    metrics = result.metrics()
    record = {"problem": problem, "description": PROBLEMS.get(problem), "inputs": inputs,
              "result": result.to_dict(), "metrics": metrics}
    if runs is not None or diverged:
        own = metrics["rms_platform_error_mm"]
        controllers = {}
        for name, run in (runs or {}).items():
            m = run.metrics()
            rms = m["rms_platform_error_mm"]
            controllers[name] = {"rms_platform_error_mm": rms,
                                 "rms_ratio_to_bound": rms / own if own > 0 else None,
                                 "metrics": m}
        for name, t in (diverged or {}).items():
            controllers[name] = {"diverged_at_s": t}
        record["controllers"] = controllers
    return record


def active_text(active) -> str:
    """Which limits were at their bound, and at what share of the samples."""
    shares = [f"{k} at {v:.0%} of the samples" for k, v in active.items() if v > 0]
    return ", ".join(shares) if shares else "none"


def summary_text(record, files=(), out=None) -> str:
    """One paragraph: the problem, the cost or duration, the solver's status, iterations
    and wall time, the limits at their bound, the controllers against the bound, and the
    files written (in ``out``)."""
    inputs, res, m = record["inputs"], record["result"], record["metrics"]
    stats, problem = res["stats"], record["problem"]
    case = f"case {inputs['case']}" if inputs.get("case") is not None else "the paper's robot"
    if problem == "bound":
        head = (f"Tracking bound on {case} ({res['duration_s']:.4g} s): RMS platform error "
                f"{m['rms_platform_error_mm']:.4g} mm (cost {res['cost']:.6g} mm^2).")
    elif problem == "time-optimal":
        head = (f"Time-optimal traversal of {case}'s path in {inputs.get('intervals')} "
                f"intervals: {res['duration_s']:.6g} s (cost {res['cost']:.6g}).")
    else:
        head = (f"Point to point from {inputs.get('start')} to {inputs.get('goal')} "
                f"({inputs.get('objective')}): {res['duration_s']:.6g} s, cost "
                f"{res['cost']:.6g}.")
    parts = [head, f"{stats.get('solver')}: {stats.get('status')} after "
                   f"{stats.get('iterations')} iterations in {stats.get('wall_s', 0.0):.3g} s; "
                   f"limits at their bound: {active_text(res['active'])}."]
    controllers = record.get("controllers")
    if controllers:
        ratios = []
        for name, c in controllers.items():
            if "diverged_at_s" in c:
                ratios.append(f"{name} diverged at t = {c['diverged_at_s']:.3g} s")
            elif c["rms_ratio_to_bound"] is not None:
                ratios.append(f"{name} {c['rms_ratio_to_bound']:.3g} x")
        parts.append("Each controller's RMS platform error against the bound's: "
                     + ", ".join(ratios) + ".")
    if files:
        parts.append(f"Wrote {', '.join(files)}" + (f" in {out}/." if out else "."))
    return textwrap.fill(" ".join(parts), width=92, break_on_hyphens=False,
                         break_long_words=False)
