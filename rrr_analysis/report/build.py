"""The report pipeline: simulate every selected controller on every selected case, run the
analyses, and write the HTML and PDF comparison with its data.

Everything ``rrr-report`` does is :func:`build_report`.  The report is built once, as a
list of :class:`~.sections.Section` objects (:func:`.content.report_sections`), which the
HTML and the PDF writer both render.
"""

from __future__ import annotations

import contextlib
import csv
import datetime as _dt
import io
import multiprocessing
import re
import tempfile
from collections.abc import Mapping
from pathlib import Path

import matplotlib
import matplotlib.image
import numpy as np
from matplotlib import cbook
from tqdm import tqdm

from .. import _interrupt
from .._provenance import build_info, package_versions
from ..analysis.lyapunov import BASELINES, lyapunov_report
from ..analysis.smc import full_analysis, smc_loop
from ..controllers import CONTROLLERS, LAWS, make_law
from ..errors import ConfigError, SingularPoseError, UnreachablePoseError
from ..jsonio import write_json
from ..kinematics import inverse_kinematics
from ..optimal.problems import OPTIMAL
from ..params import RobotParams
from ..scenarios import CASES, _trajectory_to_dict, get_case, get_scenario
from ..simulation import SimulationDivergedError, check_run_size, simulate
from . import _cache
from ._mplcache import shared_text_caches
from .analysis_figures import plot_dt_sweep, plot_loop_bode_nyquist, plot_mismatch, plot_pole_map
from .claims import judge_claims
from .content import METRIC_COLUMNS, PDF_INFO, front_lines, report_sections, report_title
from .figures import case_figures, workspace_figures
from .html import write_html
from .output import atomic_output
from .pdf import PDFFigure, figure_size, write_pdf
from .sections import FigureRef

__all__ = ["build_report", "check_cases", "check_controllers", "check_formats",
           "check_overrides", "FORMATS", "METRIC_COLUMNS", "ALL_CONTROLLERS",
           "case_controllers"]

PACKAGES = ("rrr_analysis", "casadi", "control", "numpy", "scipy", "matplotlib", "jinja2",
            "tqdm")


#: the report formats, in the order they are written
FORMATS = ("html", "pdf")


def report_entries(formats) -> list:
    """The entries of ``--out`` a report in ``formats`` writes."""
    return [f"report.{f}" for f in formats] + ["metrics.json", "metrics.csv", "figures",
                                               "results"]


def _names(values, what, example):
    """``values`` as a list of distinct strings, in order; a bare string is refused (it
    would be read letter by letter)."""
    if isinstance(values, str):
        raise ConfigError(f"{what} = {values!r}: expected a list such as {example}, not a "
                          "string")
    try:
        return list(dict.fromkeys(str(v) for v in values))
    except TypeError:
        raise ConfigError(f"{what} = {values!r}: expected a list such as {example}") from None


def check_cases(cases, what="cases") -> list:
    """The case keys ``cases`` (a list such as ``["1", "2"]``; None for every case), checked.

    Raises
    ------
    ConfigError
        For no case, an unknown case or a string instead of a list; the message starts
        with ``what``.
    """
    if cases is None:
        return list(CASES)
    keys = _names(cases, what, "['1', '2'] (or None for every case)")
    if not keys:
        raise ConfigError(f"{what}: no case given (choose from {', '.join(CASES)})")
    for k in keys:
        try:
            get_case(k)
        except ConfigError as exc:
            raise ConfigError(f"{what}: {exc}") from None
    return keys


#: the comparison of ``controllers="all"``: the paper's laws, their tuned versions and the
#: optimal-feedback laws (those registered); the laws of :data:`MULTIBODY_ONLY` run there on
#: the multibody cases only
ALL_CONTROLLERS = (*CONTROLLERS, "NONSYNC-TUNED", "SYNC1-TUNED", "SYNC2-TUNED", "LQR",
                   "SYNC-LQR", "MPC", "SYNC-MPC", "NMPC")
#: laws of the "all" comparison that are meant for the multibody plant (the nonlinear MPC)
MULTIBODY_ONLY = ("NMPC",)
#: what ``controllers`` may say instead of names
ALL = "all"


def _all_controllers() -> list:
    return [n for n in ALL_CONTROLLERS if n in LAWS]


def check_controllers(controllers, what="controllers") -> list:
    """The controller names ``controllers`` (such as ``["NONSYNC", "SYNC2"]``; None for the
    paper's three; ``"all"`` or ``["all"]`` for :data:`ALL_CONTROLLERS`), checked against
    the registered laws.

    Raises
    ------
    ConfigError
        For no controller, an unknown one or a string other than ``"all"`` instead of a
        list.
    """
    if controllers is None:
        return list(CONTROLLERS)
    if controllers == ALL or (not isinstance(controllers, str) and list(controllers) == [ALL]):
        return _all_controllers()
    names = _names(controllers, what, "['NONSYNC', 'SYNC2'] or 'all'")
    known = ", ".join(LAWS)
    bad = [n for n in names if n not in LAWS]
    if bad:
        raise ConfigError(f"{what}: unknown controller(s) {bad} (choose from {known}, or "
                          "all)")
    if not names:
        raise ConfigError(f"{what}: no controller given (choose from {known}, or all)")
    return names


def case_controllers(controllers, plant: str) -> list:
    """The controllers of ``controllers`` that run on a case with the plant model ``plant``:
    all of them, except that the full comparison (exactly :data:`ALL_CONTROLLERS`) runs
    the laws of :data:`MULTIBODY_ONLY` on the multibody plant alone."""
    if list(controllers) != _all_controllers() or plant == "multibody":
        return list(controllers)
    return [n for n in controllers if n not in MULTIBODY_ONLY]


def check_formats(formats, what="formats") -> tuple:
    """The report formats ``formats`` (a tuple such as ``("html", "pdf")``), at least one,
    checked.

    Raises
    ------
    ConfigError
        For no format, an unknown one or a string instead of a tuple.
    """
    formats = tuple(_names(formats, what, "('html', 'pdf')"))
    bad = [f for f in formats if f not in FORMATS]
    if bad:
        raise ConfigError(f"{what}: unknown format(s) {bad} (choose from "
                          f"{', '.join(FORMATS)})")
    if not formats:
        raise ConfigError(f"{what}: no format given (choose from {', '.join(FORMATS)})")
    return formats


def check_overrides(overrides, what="overrides") -> dict:
    """The setting overrides ``overrides`` (``{"dt_s": 0.005, "control.smc.K": 20}``; None
    for none) as a dict.  Their values are checked against
    :data:`rrr_analysis.settings.SETTINGS` when the cases are resolved.

    Raises
    ------
    ConfigError
        For anything but a mapping with non-empty string keys.
    """
    if overrides is None:
        return {}
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"{what} = {overrides!r}: expected a dict of setting -> value, "
                          "such as {'dt_s': 0.005}")
    bad = [k for k in overrides if not isinstance(k, str) or not k.strip()]
    if bad:
        raise ConfigError(f"{what}: setting names must be non-empty strings, not {bad}")
    return dict(overrides)


def _validate(cases, controllers, params, overrides):
    """Fail before any work on a bad setting: resolve every case's scenario, check that its
    reference and start are inside this robot's workspace, and build each controller."""
    resolved = {}
    for key in cases:
        sc = get_scenario(key).replace(**overrides)  # ConfigError naming the key, the value
        check_run_size(sc.dt_s, sc.duration_s, sc.smc_substeps)  # before any allocation
        try:
            inverse_kinematics(sc.reference()[1], params)
        except (UnreachablePoseError, SingularPoseError) as exc:
            raise ConfigError(f"case {key}: the reference trajectory is not inside this "
                              f"robot's workspace: {exc}") from None
        try:
            inverse_kinematics(np.asarray(sc.initial_pose, float), params)
        except (UnreachablePoseError, SingularPoseError) as exc:
            raise ConfigError(f"case {key}: initial_pose = {list(sc.initial_pose)}: {exc}") \
                from None
        for name in case_controllers(controllers, sc.plant):
            make_law(name, sc.control)  # ConfigError naming the setting
        # record every setting the runs use (the controllers' in full), and the reference
        resolved[key] = {**sc.settings(), "trajectory": _trajectory_record(sc.trajectory)}
    return resolved


def _trajectory_record(trajectory):
    try:
        return _trajectory_to_dict(trajectory)
    except ConfigError:  # a user's trajectory object without a dict form
        return repr(trajectory)


def _git_commit():
    """The commit of the source the package was built or is run from (see
    :func:`rrr_analysis._provenance.build_info`), or None."""
    return build_info()["commit"]


def _svg(fig) -> str:
    buf = io.StringIO()
    # text as text: small and fast; a fixed salt for the element ids: the same figure is
    # the same file, run after run
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "rrr_analysis"}):
        fig.savefig(buf, format="svg")
    text = buf.getvalue()
    text = text[text.index("<svg"):]  # drop the XML prolog and DOCTYPE
    return re.sub(r"<metadata>.*?</metadata>", "", text, flags=re.S)


def build_report(out="reports", cases=None, controllers=None, formats=FORMATS, params=None,
                 overrides=None, progress=True, command=None, bound=True) -> dict:
    """Simulate, analyse and write the report under ``out``; returns the metrics dict.

    Writes ``report.html``, ``report.pdf`` (as selected by ``formats``), ``metrics.json``,
    ``metrics.csv``, ``figures/`` (PNG and SVG) and ``results/`` (each run as .npz).  The
    files are written to a temporary folder first and replace the previous report only
    when everything succeeded; other entries of ``out`` are left alone.

    Parameters
    ----------
    out : path-like
        The output folder.
    cases : list of str, optional
        Case keys (``["1", "2"]``); None for every case.
    controllers : list of str or 'all', optional
        Registered law names (``["NONSYNC", "SYNC2"]``); None for the paper's three;
        ``"all"`` for the full comparison, :data:`ALL_CONTROLLERS`.
    formats : tuple of str
        Report formats, some of :data:`FORMATS`.
    params : RobotParams, optional
        The robot; the paper's by default.
    overrides : dict, optional
        Setting overrides for every case, ``{"dt_s": 0.005, "control.smc.K": 20}``.
    progress : bool
        Show a progress bar.
    command : str, optional
        The command recorded in the report (default: this call).
    bound : bool
        Also compute each case's tracking bound (:func:`rrr_analysis.optimal.best_tracking`,
        the key ``"OPTIMAL"`` beside the controllers, with the same metrics, and each
        controller's ``rms_ratio_to_optimal``).  A bound whose solve fails is recorded as
        ``{"failed": ..., "status": ...}``.

    Raises
    ------
    ConfigError
        For an unknown case, controller, format or setting (before any work is done).
    RunTooLargeError
        When a case's runs would not fit in memory.

    Examples
    --------
    >>> metrics = build_report("reports", cases=["1"], controllers=["NONSYNC"],
    ...                        formats=("html",), overrides={"duration_s": 1.0})  # doctest: +SKIP
    """
    params = params if params is not None else RobotParams.paper()
    cases = check_cases(cases)
    controllers = check_controllers(controllers)
    formats = check_formats(formats)
    overrides = check_overrides(overrides)
    resolved = _validate(cases, controllers, params, overrides)
    command = command or "rrr_analysis.report.build_report()"
    per_case = {key: case_controllers(controllers, resolved[key]["plant"]) for key in cases}
    total = sum(len(v) + bool(bound) for v in per_case.values()) + 3
    bar = tqdm(total=total, desc="rrr-report", unit="step", disable=None if progress else True)

    with bar, atomic_output(out, "rrr-report", report_entries(formats)) as tmp:
        (tmp / "figures").mkdir()
        (tmp / "results").mkdir()
        metrics = {"cases": {}, "meta": {}}
        case_data = []
        for key in cases:
            results, partial = {}, {}
            metrics["cases"][key] = {}
            for name in per_case[key]:
                bar.set_postfix_str(f"case {key} {name}")
                try:
                    r = simulate(key, name, params, **overrides)
                except SimulationDivergedError as exc:
                    metrics["cases"][key][name] = {"diverged": str(exc), "time_s": exc.time_s}
                    if exc.partial is not None:  # plotted up to the divergence
                        partial[name] = exc.partial
                else:
                    results[name] = r
                    m = r.metrics()
                    m["guard_hits"] = r.guard_hits
                    metrics["cases"][key][name] = m
                    r.to_npz(tmp / "results" / f"case{key}_{name}.npz")
                bar.update(1)
                _interrupt.check()
            if bound:
                bar.set_postfix_str(f"case {key} bound")
                optimum = _bound(key, params, overrides, metrics["cases"][key],
                                 resolved[key])
                if optimum is not None:
                    results[OPTIMAL] = optimum
                    optimum.to_npz(tmp / "results" / f"case{key}_{OPTIMAL}.npz")
                bar.update(1)
                _interrupt.check()
            lyap = None
            if "SYNC2" in results:
                # the realized fraction means something only beside baselines: NONSYNC and
                # SYNC2 with eta = 0 on the same case (run here if not selected)
                base = {}
                for bname, (bctrl, extra) in BASELINES.items():
                    if bname in results and not extra:
                        base[bname] = results[bname]
                        continue
                    with contextlib.suppress(SimulationDivergedError):
                        base[bname] = simulate(key, bctrl, params, **{**overrides, **extra})
                lyap = lyapunov_report(results["SYNC2"], baselines=base)
                metrics["cases"][key]["SYNC2"]["lyapunov"] = lyap.to_dict()
            runs = {n: results.get(n) or partial.get(n) for n in (*per_case[key], OPTIMAL)
                    if n in results or n in partial}
            case_data.append((key, runs, lyap))

        bar.set_postfix_str("workspace check")
        first = get_scenario(cases[0]).replace(**overrides)
        check = _cache.cached("workspace_check", _inputs(params, first, resolved[cases[0]]),
                              lambda: first.check_workspace(params=params))
        bar.update(1)
        bar.set_postfix_str("SMC loop analysis")
        dt = float(resolved[cases[0]]["dt_s"])
        smc = _cache.cached("smc_analysis", {**_inputs(params), "dt_s": dt},
                            lambda: full_analysis(params, dt=dt))
        bar.update(1)

        claims = judge_claims(metrics)
        metrics["claims"] = claims
        metrics["workspace_check"] = check.to_dict()
        metrics["smc_analysis"] = _smc_summary(smc)
        metrics["meta"] = {"command": command, "versions": package_versions(PACKAGES),
                           "git_commit": _git_commit(), "build": build_info(),
                           "parameters": params.to_dict(),
                           "settings": resolved, "overrides": overrides,
                           "tuned_laws": _tuned_records(controllers),
                           "generated": _dt.datetime.now(_dt.timezone.utc).isoformat(
                               timespec="seconds")}

        bar.set_postfix_str("figures")
        figures, refs = {}, {}  # stem -> Figure; section id -> [FigureRef]

        def add(section_id, named, prefix=""):
            for name, caption, fig in named:
                figures[prefix + name] = fig
                refs.setdefault(section_id, []).append(FigureRef(prefix + name, caption))

        for key, runs, lyap in case_data:
            if runs:
                add(f"case-{key}", case_figures(key, runs, lyap,
                                                diverged_times(metrics["cases"][key])),
                    prefix=f"case{key}_")
        add("workspace", workspace_figures(
            params, get_scenario(cases[0]).replace(**overrides).reference()[1]))
        add("smc", [("smc_poles", "Closed-loop poles: design, continuous, sampled.",
                     plot_pole_map(smc)),
                    ("smc_bode_nyquist", "The loop broken at the plant input.",
                     plot_loop_bode_nyquist(smc_loop(params.motor))),
                    ("smc_dt_sweep", "Sampling: poles and tracking against dt.",
                     plot_dt_sweep(smc)),
                    ("smc_mismatch", "Model mismatch: slow poles against J, Kt, Ra, Kb.",
                     plot_mismatch(smc))])
        sections = report_sections(metrics, refs)
        front = front_lines(metrics)
        title = report_title(metrics)
        pdf_job = None
        if "pdf" in formats:
            def pdf_job(drawn):
                with shared_text_caches():
                    write_pdf(tmp / "report.pdf", sections, drawn, title=title, front=front,
                              info=PDF_INFO)
        svgs = _save_figures(tmp / "figures", figures, "html" in formats, pdf_job)
        if "html" in formats:
            write_html(tmp / "report.html", sections, svgs, title=title, front=front)
        write_json(tmp / "metrics.json", metrics, indent=1)
        _write_csv(tmp / "metrics.csv", metrics)
        bar.update(1)
    return metrics


def _tuned_records(controllers) -> dict:
    """The recorded optimum of each -TUNED law among ``controllers`` (its settings, bounds,
    scenarios, method and costs)."""
    from ..controllers.tuned import TUNED, TUNED_SUFFIX

    return {n: TUNED[n.removesuffix(TUNED_SUFFIX)] for n in controllers
            if n.endswith(TUNED_SUFFIX) and n.removesuffix(TUNED_SUFFIX) in TUNED}


def _inputs(params, scenario=None, settings=None) -> dict:
    """What a cached section depends on besides the package's source: the robot, and the
    scenario (its every setting, and its repr, which names any object of a user's)."""
    out = {"params": params.to_dict(), "params_repr": repr(params)}
    if scenario is not None:
        out.update(scenario=repr(scenario), settings=settings)
    return out


def _bound(key, params, overrides, case_metrics, settings=None):
    """The case's tracking bound into ``case_metrics[OPTIMAL]`` (its metrics and solver
    record, or the failure) and each controller's RMS ratio to it; returns the bound's
    played-back run, or None if it failed.  Kept in the section cache by its inputs."""
    sc = get_scenario(key).replace(**overrides)

    def solve():
        from ..optimal import OCPSolveError, best_tracking

        try:
            result = best_tracking(sc, params=params)
        except OCPSolveError as exc:
            return {"failed": str(exc), "status": exc.status}, None
        run = result.playback()
        m = run.metrics()
        m["bound"] = result.to_dict()
        return m, run

    m, run = _cache.cached("bound", _inputs(params, sc, settings), solve)
    case_metrics[OPTIMAL] = m
    if run is None:
        return None
    rms = m["rms_platform_error_mm"]
    for name, cm in case_metrics.items():
        if name != OPTIMAL and "diverged" not in cm:
            cm["rms_ratio_to_optimal"] = cm["rms_platform_error_mm"] / rms if rms > 0 else None
    return run


def _smc_summary(smc):
    loop, sw, mm = smc["loop"], smc["dt_sweep"], smc["mismatch"]
    return {
        "design_poles_per_s": loop["design_poles_per_s"],
        "continuous_poles_per_s": loop["continuous_poles_per_s"],
        "sampled_poles_s_equivalent_per_s": loop["sampled_poles_s_equivalent_per_s"],
        "sampled_design_deviation": loop["sampled_design_deviation"],
        "design_lost_beyond_dt_s": sw["design_lost_beyond_dt_s"],
        "margins": loop["margins"],
        "step_info": loop["step_info"], "step_info_sampled": loop["step_info_sampled"],
        "tracking_vs_dt": sw["tracking"],
        "sampled_stable_ranges": {k: v["sampled_stable_range"] for k, v in mm.items()
                                  if k != "direct_drive"},
        "sampled_stable_limits": {k: v["sampled_stable_limits"] for k, v in mm.items()
                                  if k != "direct_drive"},
        "continuous_stable_limits": {k: v["continuous_stable_limits"] for k, v in mm.items()
                                     if k != "direct_drive"},
        "direct_drive": mm["direct_drive"],
        "coupling_max_offdiagonal_10Hz": float(np.interp(
            1.0, np.log10(smc["coupling"]["freqs_hz"]),
            smc["coupling"]["max_offdiagonal_ratio"])),
    }


#: the PNG files' resolution, dots per inch
PNG_DPI = 90


def _png(fig, path):
    """``fig.savefig(path, dpi=PNG_DPI)`` in one draw: savefig lays a figure with a layout
    engine out in a draw of its own before the one it saves; the Agg canvas's draw lays it
    out and renders it in the same pass, and its buffer is written as savefig writes it."""
    with cbook._setattr_cm(fig, dpi=PNG_DPI):
        fig.canvas.draw()
        matplotlib.image.imsave(path, fig.canvas.buffer_rgba(), format="png", origin="upper",
                                dpi=PNG_DPI)


def _render_one(fig, stem, pdf_path=None):
    """``stem``.png and ``stem``.svg of ``fig`` (and ``pdf_path``, the figure as the PDF
    report shows it), laid out once: the layout found for the PNG is kept for the SVG and
    the PDF, unless the PDF shows the figure at another size (:func:`.pdf.figure_size`)."""
    _png(fig, f"{stem}.png")
    engine = fig.get_layout_engine()
    laid_out = engine is not None
    own = tuple(fig.get_size_inches())
    if laid_out:
        # no engine at all: the axes stay where the PNG's layout put them, and savefig
        # skips the extra draw it makes for any engine, even a placeholder
        fig.set_layout_engine(None)
    try:
        Path(f"{stem}.svg").write_text(_svg(fig), encoding="utf-8")
        if pdf_path is not None:
            size = figure_size(own, laid_out)
            if size != own:
                fig.set_layout_engine(engine)
                fig.set_size_inches(size)
            fig.savefig(pdf_path, format="pdf")
    finally:
        fig.set_size_inches(own)
        if laid_out:
            fig.set_layout_engine(engine)


def _render(jobs):
    with shared_text_caches():
        for job in jobs:
            _render_one(*job)


def _render_child(jobs):
    """The forked renderer: Ctrl-C and SIGTERM end it silently (the parent reports them and
    removes the partial output), never with a traceback of its own."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _render(jobs)


def _cost(fig) -> float:
    """A figure's rendering time, roughly, for sharing the figures between processes: its
    axes and lines."""
    return sum(4 + len(ax.lines) + len(ax.texts) for ax in fig.axes)


#: the share of the figures' rendering (by :func:`_cost`) the parent takes besides the PDF's
#: pages: measured, the two processes then end at about the same time
PARENT_SHARE = 0.5


def _save_figures(folder, figures, want_svg, pdf_job=None):
    """Write every figure (``{stem: Figure}``) as PNG and SVG (and, with ``pdf_job``, as
    the PDF report shows it), then run ``pdf_job(pdf_figures)`` with
    ``{stem: PDFFigure}``; returns ``{stem: SVG text}`` when ``want_svg``.

    Each figure is drawn once per output, and laid out once.  On a POSIX system a forked
    child renders most of the figures while this process draws the PDF's pages and the
    rest (the machine has two cores, and the figures are most of the report's time);
    the PDF waits for the child only when it places the figures.  Without fork,
    everything runs here in turn.
    """
    with contextlib.ExitStack() as stack:
        parts = None
        if pdf_job is not None:
            parts = Path(stack.enter_context(tempfile.TemporaryDirectory(
                prefix="rrr_analysis_pdf_")))
        named = [(f, folder / stem, parts / f"{stem}.pdf" if parts else None)
                 for stem, f in figures.items()]
        total = sum(_cost(f) for f, _, _ in named)
        own_jobs, child_jobs, acc = [], [], 0.0
        for job in sorted(named, key=lambda j: -_cost(j[0])):
            share = own_jobs if acc + _cost(job[0]) <= PARENT_SHARE * total else child_jobs
            if share is own_jobs:
                acc += _cost(job[0])
            share.append(job)
        try:
            ctx = multiprocessing.get_context("fork")
        except ValueError:
            ctx = None
        if ctx is None:
            _render(named)
            finish = None
        else:
            proc = ctx.Process(target=_render_child, args=(child_jobs,))
            proc.start()
            stack.callback(proc.join)
            done = []

            def finish():
                if done:
                    return
                done.append(True)
                _render(own_jobs)
                proc.join()
                if proc.exitcode != 0:
                    raise RuntimeError(f"rendering the figures failed (exit code "
                                       f"{proc.exitcode})")
        try:
            if pdf_job is not None:
                pdf_job({Path(stem).name: PDFFigure(path, figure_size(
                    f.get_size_inches(), f.get_layout_engine() is not None), finish)
                    for f, stem, path in named})
            if finish is not None:
                finish()
        except BaseException:
            if ctx is not None:
                proc.terminate()  # Ctrl-C, SIGTERM or a failure here: stop the child at once
            raise
    if not want_svg:
        return {}
    return {Path(stem).name: Path(f"{stem}.svg").read_text(encoding="utf-8")
            for _, stem, _ in named}


def diverged_times(case_metrics) -> dict:
    """{controller: time of the divergence, s} of one case's metrics (for the figures)."""
    return {c: m["time_s"] for c, m in case_metrics.items()
            if "diverged" in m and m.get("time_s") is not None}


def _write_csv(path, metrics):
    scalar = ["rms_platform_error_mm", "max_platform_error_mm",
              "max_platform_error_after_transient_mm", "final_platform_error_mm",
              "rms_orientation_error_rad", "rms_sync_error_rad", "time_to_band_s",
              "rms_voltage_V", "max_voltage_V", "saturated_fraction", "energy_J",
              "rms_ratio_to_optimal"]
    vector = ["rms_tracking_error_rad", "max_tracking_error_rad"]
    header = ["case", "controller", "diverged"] + scalar + [f"{v}_{k}" for v in vector
                                                            for k in (1, 2, 3)]
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(header)
        for case, ctrls in metrics["cases"].items():
            for ctrl, m in ctrls.items():
                if "diverged" in m or "failed" in m:
                    w.writerow([case, ctrl, m.get("diverged") or f"failed: {m['failed']}"]
                               + [""] * (len(header) - 3))
                    continue
                w.writerow([case, ctrl, ""] + [m.get(k, "") for k in scalar]
                           + [m[v][k] for v in vector for k in range(3)])
