"""Generate the result blocks of the README from the toolkit itself.

Every result table of README.md (and the sentences around it that quote numbers) sits
between ``<!-- generated: NAME -->`` and ``<!-- end: NAME -->`` and is the output of the
function ``NAME`` below, so no number there can go stale: ``tests/test_readme.py``
regenerates each block and compares it with the README.

    python scripts/readme_tables.py            # print every block
    python scripts/readme_tables.py --write    # rewrite the blocks in README.md
    python scripts/readme_tables.py cases      # one block
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def _band(t):
    return "never" if t is None else f"{t:.2f} s"


def _case_table(grid, columns, settings=None):
    import rrr_analysis as rrr

    head = {"rms": "RMS error (mm)", "after": "max error after 1 s (mm)",
            "final": "final error (mm)", "sync": "RMS sync (mrad)",
            "band": "in 1 mm band from", "vmax": "max V"}
    rows = ["| case | controller | " + " | ".join(head[c] for c in columns) + " |",
            "| --- | --- | " + " | ".join("---" for _ in columns) + " |"]
    for case, ctrls in grid:
        for ctrl in ctrls:
            m = rrr.simulate(case, ctrl, **(settings or {})).metrics()
            cell = {"rms": f"{m['rms_platform_error_mm']:.2f}",
                    "after": f"{m['max_platform_error_after_transient_mm']:.2f}",
                    "final": f"{m['final_platform_error_mm']:.2f}",
                    "sync": f"{m['rms_sync_error_rad'] * 1e3:.1f}",
                    "band": _band(m["time_to_band_s"]),
                    "vmax": f"{m['max_voltage_V']:.2g}"}
            rows.append(f"| {case} | {ctrl} | " + " | ".join(cell[c] for c in columns) + " |")
    return "\n".join(rows)


def cases() -> str:
    """The default cases: every controller on every case."""
    import rrr_analysis as rrr

    grid = [(c, rrr.CONTROLLERS) for c in rrr.CASES]
    return _case_table(grid, ("rms", "after", "final", "sync", "band", "vmax"))


def multirate() -> str:
    """The cases with the SMC at 0.2 ms under the 10 ms synchronization law (slow)."""
    grid = [("1", ("NONSYNC", "SYNC1", "SYNC2")), ("2", ("NONSYNC", "SYNC1", "SYNC2")),
            ("3", ("NONSYNC", "SYNC2")), ("4", ("NONSYNC", "SYNC2"))]
    return _case_table(grid, ("rms", "after", "final", "sync", "band"), {"smc_substeps": 50})


def nonsync_dt() -> str:
    """Why the SMC sampled at 10 ms falls short, and NONSYNC at shorter control periods."""
    import rrr_analysis as rrr

    m = rrr.RobotParams.paper().motor
    tau_m = m.J * m.Ra / (m.Kt * m.Kb)
    text = (f"the motor's mechanical time constant J Ra / (Kt Kb) = {tau_m * 1e3:.2g} ms is "
            f"far shorter than the sample, so each sample realizes only about tau_m / dt = "
            f"{tau_m / 0.01:.0%} of the commanded change; ")
    parts = []
    for dt in (1e-3, 2e-4):
        t = rrr.simulate(1, "NONSYNC", dt_s=dt).metrics()["time_to_band_s"]
        parts.append(f"at dt = {dt:g} s NONSYNC enters the 1 mm band at {_band(t)}")
    from rrr_analysis.controllers import SMCSettings

    C = SMCSettings().C
    slow = np.log(30.0 / 1.0) / C  # e^-Ct from the 30 mm initial offset down to 1 mm
    return (text + ", ".join(parts) + f" (the design's slow pole, e^-{C:g}t from 30 mm, "
            f"reaches 1 mm at {slow:.2f} s).")


def smc_analysis() -> str:
    """The SMC loop analysis table."""
    import rrr_analysis as rrr
    from rrr_analysis.analysis.smc import full_analysis

    s = full_analysis(rrr.RobotParams.paper(), tracking=False)
    loop, sw, mm = s["loop"], s["dt_sweep"], s["mismatch"]

    def poles(ps):
        out = []
        for re_, im in (p for p in ps if p is not None):
            if im > 1e-9:
                out.append(f"{re_:.3g} +/- {im:.3g}j")
            elif abs(im) <= 1e-9:
                out.append(f"{re_:.4g}")
        return ", ".join(out)

    m = loop["margins"]
    step = loop["step_info_sampled"]
    rows = ["| quantity | value |", "| --- | --- |",
            f"| continuous closed-loop poles (design: -2, -10), 1/s | "
            f"{poles(loop['continuous_poles_per_s'])} |",
            f"| sampled at 0.01 s, s-equivalents ln(z)/dt, 1/s | "
            f"{poles(loop['sampled_poles_s_equivalent_per_s'])} "
            f"({loop['sampled_design_deviation']:.0%} off the design; "
            f"{step['overshoot_percent']:.3g} % step overshoot) |",
            f"| dt beyond which the slow poles leave the design by > 10 % (bisected) | "
            f"{sw['design_lost_beyond_dt_s']:.4g} s |",
            f"| gain margin (linear) / phase margin / disk margin at the plant input | "
            f"{m['gain_margin']:.4g} / {m['phase_margin_deg']:.3g} deg / "
            f"{m['disk_margin']:.3g} |"]

    def lim(name, which):
        lo, hi = mm[name][f"{which}_stable_limits"]
        if lo is None and hi is None:
            r = mm[name]["range"]
            return f"stable over the whole sweep {r[0]:.3g} to {r[1]:.3g}"
        parts = []
        if lo is not None:
            parts.append(f"unstable below {lo:.4g}")
        if hi is not None:
            parts.append(f"unstable above {hi:.4g}")
        return ", ".join(parts)

    for name in ("J", "Kt", "Ra", "Kb"):
        rows.append(f"| true {name} / nominal: sampled loop; continuous loop | "
                    f"{lim(name, 'sampled')}; {lim(name, 'continuous')} |")
    return "\n".join(rows)


def coupling() -> str:
    """The multibody coupling at 10 Hz."""
    import rrr_analysis as rrr
    from rrr_analysis.analysis.smc import coupling_along_trajectory

    c = coupling_along_trajectory(rrr.RobotParams.paper())
    v = float(np.interp(1.0, np.log10(c["freqs_hz"]), c["max_offdiagonal_ratio"]))
    return (f"Coupling of the multibody plant: the largest |G_ij| / |G_ii| along the circle is "
            f"{v:.3g} at 10 Hz (inertial).")


def lyapunov() -> str:
    """The realized fraction of dV2 <= 0 beside its baselines."""
    import rrr_analysis as rrr

    rows = ["| case | SYNC2 | NONSYNC | SYNC2 with eta = 0 |", "| --- | --- | --- | --- |"]
    for case in ("1", "2"):
        rep, _ = rrr.lyapunov_check(case)
        d = rep.to_dict()
        b = d["baselines"]

        def f(x):
            return (f"{x['realized_nonpositive_fraction']:.1%} / "
                    f"{x['realized_nonpositive_fraction_after_transient']:.1%}")

        rows.append(f"| {case} | {f(d)} | {f(b['NONSYNC'])} | {f(b['SYNC2_no_learning'])} |")
    rows.append("")
    rows.append(f"In case 2, eta is not eq. (34) of the network's own weights (a w_ij pinned at "
                f"the w_min guard, the q guard or the eta_max clip) at "
                f"{d['guarded_fraction']:.1%} of the steps and actuators, "
                f"{d['guarded_fraction_after_transient']:.1%} after the first second, and at "
                f"every step from t = {d['all_guarded_from_s']:.2f} s on; the w_ij guard "
                f"fires {d['guard_hits']['w_small']:,} times in the run.")
    return "\n".join(rows)


def claims() -> str:
    """The paper's claims judged from the default runs (as the report judges them)."""
    import contextlib

    import rrr_analysis as rrr
    from rrr_analysis.analysis.lyapunov import BASELINES
    from rrr_analysis.report.claims import judge_claims

    M = {}
    for case in rrr.CASES:
        runs = {}
        for ctrl in rrr.CONTROLLERS:
            with contextlib.suppress(rrr.SimulationDivergedError):
                runs[ctrl] = rrr.simulate(case, ctrl)
        M[case] = {c: r.metrics() for c, r in runs.items()}
        if "SYNC2" in runs:
            base = {n: runs[n] if n in runs and not extra else
                    rrr.simulate(case, ctrl, **extra) for n, (ctrl, extra) in BASELINES.items()}
            M[case]["SYNC2"]["lyapunov"] = rrr.lyapunov_report(runs["SYNC2"],
                                                               baselines=base).to_dict()
    verdicts = judge_claims({"cases": M})
    word = {True: "holds", False: "fails", None: "not evaluated"}
    rows = ["| claim (section 4) | verdict | evidence |", "| --- | --- | --- |"]
    for v in verdicts:
        rows.append(f"| {v['claim']} | **{word[v['verdict']]}** | {v['evidence']} |")
    held = sum(v["verdict"] is True for v in verdicts)
    verb = "holds" if held == 1 else "hold"
    return f"{held} of the {len(verdicts)} claims {verb}.\n\n" + "\n".join(rows)


def workspace() -> str:
    """The trajectory check of the paper's circle."""
    import rrr_analysis as rrr

    c = rrr.check_trajectory(*rrr.paper_trajectory())
    return (f"For the paper's circle in mode (+1, +1, +1): inside the workspace, min normalized "
            f"|det A| = {c.min_abs_det_A_normalized:.3g}, min normalized |det B| = "
            f"{c.min_abs_det_B_normalized:.2g}, max condition number "
            f"{c.max_condition_number:.3g}; the nearest type I pose (the workspace boundary) "
            f"is {c.min_distance_type_I_m * 1e3:.0f} mm away, the nearest type II pose "
            f"{c.min_distance_type_II_m * 1e3:.0f} mm.")


def bound() -> str:
    """Each case's tracking bound against the controllers (the report's OPTIMAL column)."""
    import rrr_analysis as rrr

    rows = ["| case | plant | bound: RMS platform error (mm) | IPOPT iterations | NONSYNC | "
            "SYNC1 | SYNC2 |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for case in ("1", "2", "3", "4"):
        b = rrr.optimal.best_tracking(case)
        rms = b.metrics()["rms_platform_error_mm"]
        ratios = [rrr.simulate(case, law).metrics()["rms_platform_error_mm"] / rms
                  for law in ("NONSYNC", "SYNC1", "SYNC2")]
        rows.append(f"| {case} | {rrr.get_scenario(case).plant} | {rms:.3f} | "
                    f"{b.stats['iterations']} | "
                    + " | ".join(f"{r:.2f} x" for r in ratios) + " |")
    return "\n".join(rows)


def motion() -> str:
    """The time-optimal circle and the demonstration pair's point-to-point moves."""
    import numpy as np

    import rrr_analysis as rrr
    from rrr_analysis.optimal.point_to_point import straight_line
    from rrr_analysis.optimal.time_optimal import PAPER_REVOLUTION_S

    rows = ["| problem | plant | time | energy (J) | at its bound |",
            "| --- | --- | --- | --- | --- |"]

    def active(res):
        return ", ".join(k for k, v in res.active.items() if v > 0) or "none"

    for name, method in (("decoupled", "shooting"), ("multibody", "collocation")):
        res = rrr.optimal.time_optimal(rrr.CircleTrajectory(), rrr.make_plant(name),
                                       method=method)
        rows.append(f"| one revolution of the circle, rest to rest ({method}) | {name} | "
                    f"{res.duration_s * 1e3:.2f} ms ({PAPER_REVOLUTION_S / res.duration_s:.1f}"
                    f" x faster than the paper's 6 s) | - | {active(res)} |")
    start, goal = rrr.optimal.DEMO_START, rrr.optimal.DEMO_GOAL
    line = rrr.singularity_measures(straight_line(start, goal, 400)).det_A_normalized
    floor = []
    for label, kwargs in (("minimum energy in 0.1 s", {"duration_s": 0.1}),
                          ("minimum time", {"objective": "time"})):
        res = rrr.optimal.point_to_point(start, goal, **kwargs)
        played = rrr.singularity_measures(res.playback().pose).det_A_normalized
        floor.append(np.min(np.abs(played)))
        rows.append(f"| the demonstration pair, {label} | decoupled | "
                    f"{res.duration_s * 1e3:.2f} ms | {res.stats['energy_J']:.3g} | "
                    f"{active(res)} |")
    rows.append("")
    rows.append(f"The straight line between the demonstration pair crosses the type II locus "
                f"(its normalized det A runs from {line.min():.3f} to {line.max():.3f}); "
                f"both optimal moves keep |det A_n| >= {min(floor):.3f} when played back "
                f"(the margin is 0.05).")
    return "\n".join(rows)


def feedback() -> str:
    """Every law of ``--controllers all`` on every case against the tracking bound (slow:
    the four bounds)."""
    import rrr_analysis as rrr
    from rrr_analysis.report.build import ALL_CONTROLLERS, case_controllers

    cases = ("1", "2", "3", "4")
    cells, bounds = {}, {}
    for case in cases:
        bounds[case] = rrr.optimal.best_tracking(case).playback().metrics()
        for law in case_controllers(ALL_CONTROLLERS, rrr.get_scenario(case).plant):
            m = rrr.simulate(case, law).metrics()
            ratio = m["rms_platform_error_mm"] / bounds[case]["rms_platform_error_mm"]
            cells[law, case] = (f"{m['rms_platform_error_mm']:.3f} ({ratio:.2f}x) / "
                                f"{m['rms_sync_error_rad'] * 1e3:.2f}")
    rows = ["| law | " + " | ".join(f"case {c}" for c in cases) + " |",
            "| --- | " + " | ".join("---" for _ in cases) + " |"]
    for law in ALL_CONTROLLERS:
        rows.append(f"| {law} | " + " | ".join(cells.get((law, c), "-") for c in cases) + " |")
    rows.append("| OPTIMAL (bound) | " + " | ".join(
        f"{bounds[c]['rms_platform_error_mm']:.3f} / {bounds[c]['rms_sync_error_rad'] * 1e3:.2f}"
        for c in cases) + " |")
    return "\n".join(rows)


def tuned() -> str:
    """The recorded optima of the -TUNED laws (scripts/tune_laws.py)."""
    from rrr_analysis.controllers.tuned import TUNED

    rows = ["| law | tuned settings (bounds) | search | cost: paper -> tuned | time |",
            "| --- | --- | --- | --- | --- |"]
    for law, rec in TUNED.items():
        settings = ", ".join(f"`{k.removeprefix('control.')}` = {v:.4g} "
                             f"({rec['parameters'][k][0]:g} to {rec['parameters'][k][1]:g})"
                             for k, v in rec["best_settings"].items())
        rows.append(f"| {law} | {settings} | {rec['method']}, {rec['evaluations']} "
                    f"evaluations | {rec['cost_initial']:.3g} -> {rec['cost_best']:.3g} | "
                    f"{rec['wall_time_s']:.1f} s |")
    return "\n".join(rows)


def _study(name):
    """The shipped study ``studies/<name>.toml`` run in memory (bitwise the same on any
    number of workers)."""
    from rrr_analysis.study import Study, run_study

    return run_study(Study.from_toml(ROOT / "studies" / f"{name}.toml"), progress=False)


def _pct(entry):
    return f"{100 * entry['success_rate']:.1f} % ({entry['ok']} of {entry['runs']})"


def study_grid() -> str:
    """studies/smc_mismatch_grid.toml: the stability boundary in the true Kb for each true
    J, against the sampled SMC loop's limit."""
    res = _study("smc_mismatch_grid")
    s = res.summary
    limits = [g["boundaries"][0] for g in s["analytic_boundary"]["at_grid"]
              if g["boundaries"]]
    rows = ["| law | stable runs | simulated Kb boundary, every J from 0.5 to 2 (bracket) | "
            "sampled SMC loop's Kb limit over those J |", "| --- | --- | --- | --- |"]
    for law, entry in s["laws"].items():
        found = s["stability"][law]["boundary"]
        brackets = sorted({tuple(round(v, 6) for v in b["bracket"]) for b in found})
        text = "; ".join(f"{a:.4g} to {b:.4g}" for a, b in brackets)
        per_j = f"{len(found)} of {len(res.study.vary[0].grid)} J values"
        lim = (f"{min(limits):.5f} to {max(limits):.5f}" if law == "NONSYNC" else
               "(the same SMC)")
        rows.append(f"| {law} | {_pct(entry)} | {text} ({per_j}) | {lim} |")
    return "\n".join(rows)


def study_montecarlo() -> str:
    """studies/motor_mismatch_montecarlo.toml: every law's success rate and metric
    quantiles under random mismatch of every motor parameter."""
    s = _study("motor_mismatch_montecarlo").summary
    rows = ["| law | runs that held | RMS platform error, mm: median / 95 % | max after the "
            "transient, mm: median | RMS sync error, mrad: median | max voltage, V: median |",
            "| --- | --- | --- | --- | --- | --- |"]
    for law, entry in s["laws"].items():
        m = entry["metrics"]

        def q(col, key, scale=1.0, m=m):
            v = m[col][key]
            return "-" if v is None else f"{scale * v:.3g}"

        rows.append(f"| {law} | {_pct(entry)} | {q('rms_platform_error_mm', 'median')} / "
                    f"{q('rms_platform_error_mm', 'q95')} | "
                    f"{q('max_platform_error_after_transient_mm', 'median')} | "
                    f"{q('rms_sync_error_rad', 'median', 1e3)} | "
                    f"{q('max_voltage_V', 'median')} |")
    return "\n".join(rows)


def study_sobol() -> str:
    """studies/sobol_motor.toml: first-order and total Sobol indices of the RMS platform
    error and the RMS synchronization error, with their 95 % confidence intervals."""
    res = _study("sobol_motor")
    s = res.summary
    keys = list(res.study.keys)
    rows = ["| law, metric | " + " | ".join(f"`{k.split('.')[-1]}` S1 / ST" for k in keys)
            + " |", "| --- | " + " | ".join("---" for _ in keys) + " |"]
    for law in res.study.laws:
        for metric in ("rms_platform_error_mm", "rms_sync_error_rad"):
            idx = s["sobol"][law][metric]
            if "unavailable" in idx:
                rows.append(f"| {law}, {metric} | unavailable: {idx['unavailable']} |")
                continue
            cells = [f"{idx[k]['S1']:.2f} ± {idx[k]['S1_conf']:.2f} / "
                     f"{idx[k]['ST']:.2f} ± {idx[k]['ST_conf']:.2f}" for k in keys]
            rows.append(f"| {law}, `{metric}` | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def mutation() -> str:
    """mutation/results.json, as ``python scripts/mutation.py score`` wrote it: per core
    module run in full, its mutants, the equivalent ones and the surviving share."""
    import json

    res = json.loads((ROOT / "mutation" / "results.json").read_text(encoding="utf-8"))
    rows = ["| module | mutants | killed | equivalent | surviving | surviving share | "
            "at commit |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for path, m in res["modules"].items():
        if m["complete"]:
            rows.append(f"| `{path}` | {m['total']} | {m['killed']} | {m['equivalent']} | "
                        f"{m['survived']} | {m['surviving_pct']:.1f} % | "
                        f"`{m.get('commit', res['commit'])}` |")
    rows.append(f"| **{res['complete_modules']} of {res['core_modules']} core modules** | "
                f"{res['mutants']} | {res['mutants'] - res['equivalent'] - res['survived']} | "
                f"{res['equivalent']} | {res['survived']} | {res['surviving_pct']:.1f} % | |")
    left = [p for p, m in res["modules"].items() if not m["complete"]]
    rows.append("")
    rows.append(f"Scored at commit `{res['commit']}` with mutmut {res['mutmut']}; a module "
                "not run again since keeps its score while its source is unchanged. "
                f"Not run in full yet ({len(left)} modules, "
                f"{sum(res['modules'][p]['total'] for p in left)} mutants): "
                + ", ".join(f"`{p}`" for p in left) + ".")
    kc = res.get("kills_checked")
    if kc:
        rows.append("")
        others = kc["not_killed_alone"]
        rows.append(f"Of {kc['run_alone']} killed mutants drawn at random and run again alone "
                    f"(`check-kills`), {kc['killed_alone']} were killed there too"
                    + (f"; not killed alone: {', '.join(f'`{n}`' for n in others)}."
                       if others else "."))
    return "\n".join(rows)


BLOCKS = {"claims": claims, "cases": cases, "multirate": multirate, "nonsync_dt": nonsync_dt,
          "smc_analysis": smc_analysis, "coupling": coupling, "lyapunov": lyapunov,
          "workspace": workspace, "bound": bound, "motion": motion, "feedback": feedback,
          "tuned": tuned, "study_grid": study_grid, "study_montecarlo": study_montecarlo,
          "study_sobol": study_sobol, "mutation": mutation}
#: blocks too slow for the default test run (checked with ``pytest -m slow``)
SLOW = ("multirate", "bound", "motion", "feedback", "study_grid", "study_montecarlo",
        "study_sobol")

_BLOCK = re.compile(r"<!-- generated: (\w+) -->\n(.*?)<!-- end: \1 -->", re.S)


def readme_blocks(text=None) -> dict:
    """The generated blocks as they stand in the README: name -> text."""
    text = README.read_text(encoding="utf-8") if text is None else text
    return {m.group(1): m.group(2).rstrip("\n") for m in _BLOCK.finditer(text)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help=f"blocks (default: all of {list(BLOCKS)})")
    parser.add_argument("--write", action="store_true", help="rewrite them in README.md")
    args = parser.parse_args(argv)
    bad = [n for n in args.names if n not in BLOCKS]
    if bad:
        print(f"readme_tables: error: unknown block(s) {bad} (known: {list(BLOCKS)})",
              file=sys.stderr)
        return 2
    names = args.names or list(BLOCKS)
    new = {n: BLOCKS[n]() for n in names}
    if not args.write:
        for n, text in new.items():
            print(f"<!-- generated: {n} -->\n{text}\n<!-- end: {n} -->\n")
        return 0
    text = README.read_text(encoding="utf-8")
    missing = [n for n in names if n not in readme_blocks(text)]
    if missing:
        print(f"readme_tables: error: README.md has no block(s) {missing}", file=sys.stderr)
        return 2
    text = _BLOCK.sub(lambda m: (f"<!-- generated: {m.group(1)} -->\n{new[m.group(1)]}\n"
                                 f"<!-- end: {m.group(1)} -->") if m.group(1) in new
                      else m.group(0), text)
    tmp = README.with_suffix(".md.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(README)
    return 0


if __name__ == "__main__":
    sys.exit(main())
