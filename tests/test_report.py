import csv
import dataclasses
import io
import json
import re
import shutil
import subprocess
import sys
import zipfile
from html import unescape
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pypdf
import pytest

import rrr_analysis as rrr
from rrr_analysis.cli import parse_settings, report_main
from rrr_analysis.controllers import CONTROLLERS
from rrr_analysis.report import build as B
from rrr_analysis.report import content as C
from rrr_analysis.report import tables as T
from rrr_analysis.report.tables import json_text
from rrr_analysis.scenarios import CASES


@pytest.fixture(scope="module")
def full_report(tmp_path_factory):
    """The README's main job: rrr-report --case all (into a temporary folder).

    Records the axis labels of every figure the report makes, as they are saved, in
    ``labels.json`` beside the report.
    """
    out = tmp_path_factory.mktemp("reports")
    (out / "workspace").mkdir()
    (out / "workspace" / "keep.txt").write_text("another tool's output")
    labels = {}
    save = B._save_figures

    def recording_save(folder, figures, *args, **kwargs):
        labels.update({stem: _axis_labels(f) for stem, f in figures.items()})
        return save(folder, figures, *args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(B, "_save_figures", recording_save)
        assert report_main(["--case", "all", "--quiet", "--out", str(out)]) == 0
    (tmp_path_factory.getbasetemp() / "labels.json").write_text(json.dumps(labels))
    return out


def _axis_labels(fig):
    """Per visible axes: (x label, y label); the x label of an axes that shares its x axis
    (stacked panels, twinx) counts."""
    axes = [a for a in fig.axes if a.get_visible() and a.axison]
    rows = []
    for ax in axes:
        partners = [ax, *ax.get_shared_x_axes().get_siblings(ax)]
        xl = next((a.get_xlabel() for a in partners if a.get_xlabel()), "")
        rows.append((xl, ax.get_ylabel()))
    return rows


def test_report_files(full_report, tmp_path_factory):
    """The report's entries and nothing else beside the other tool's folder: a PDF that
    is a whole PDF file, a PNG and an SVG for every figure the report made (the stems
    recorded as they were saved), a run for every case and controller, and the manifest
    naming exactly the report's entries."""
    assert sorted(p.name for p in full_report.iterdir()) == sorted(
        [*B.report_entries(B.FORMATS), "workspace", ".rrr_analysis-rrr-report.json"])
    pdf = (full_report / "report.pdf").read_bytes()
    assert pdf.startswith(b"%PDF-") and pdf.rstrip().endswith(b"%%EOF")
    stems = set(json.loads((tmp_path_factory.getbasetemp() / "labels.json").read_text()))
    assert sorted(p.name for p in (full_report / "figures").iterdir()) == sorted(
        f"{s}.{e}" for s in stems for e in ("png", "svg"))
    runs = sorted(p.name for p in (full_report / "results").iterdir())
    assert runs == sorted(f"case{c}_{k}.npz" for c in CASES for k in (*CONTROLLERS, "OPTIMAL"))
    # other tools' output in the same folder survives, and no temporary folder is left
    assert (full_report / "workspace" / "keep.txt").read_text() == "another tool's output"
    manifest = json.loads((full_report / ".rrr_analysis-rrr-report.json").read_text())
    assert sorted(manifest["entries"]) == sorted(B.report_entries(B.FORMATS))


def test_metrics_json_schema(full_report):
    """Every run's metrics in metrics.json are its saved run's, recomputed here from the
    .npz (platform error, voltage, tracking error), and the CSV holds the same numbers."""
    from importlib.metadata import version

    m = json.loads((full_report / "metrics.json").read_text())
    assert set(m["cases"]) == set(CASES)
    for case in CASES:
        assert set(m["cases"][case]) == {*CONTROLLERS, "OPTIMAL"}
        for ctrl in (*CONTROLLERS, "OPTIMAL"):
            row = m["cases"][case][ctrl]
            run = np.load(full_report / "results" / f"case{case}_{ctrl}.npz")
            err_mm = 1e3 * np.linalg.norm(run["pose"][:, :2] - run["pose_ref"][:, :2], axis=1)
            assert row["rms_platform_error_mm"] == pytest.approx(
                np.sqrt(np.mean(err_mm**2)), rel=1e-12), (case, ctrl)
            assert row["max_platform_error_mm"] == pytest.approx(err_mm.max(), rel=1e-12)
            assert row["final_platform_error_mm"] == pytest.approx(err_mm[-1], rel=1e-12)
            assert row["max_voltage_V"] == pytest.approx(np.abs(run["voltage"]).max(),
                                                         rel=1e-12)
            np.testing.assert_allclose(
                row["rms_tracking_error_rad"],
                np.sqrt(np.mean((run["theta"] - run["theta_ref"]) ** 2, axis=0)), rtol=1e-12)
        assert "lyapunov" in m["cases"][case]["SYNC2"]  # its values: tests/test_lyapunov.py
        # the bound is below every controller (its solve succeeded on every case)
        opt = m["cases"][case]["OPTIMAL"]["rms_platform_error_mm"]
        for c in CONTROLLERS:
            ratio = m["cases"][case][c]["rms_platform_error_mm"] / opt
            assert m["cases"][case][c]["rms_ratio_to_optimal"] == pytest.approx(ratio,
                                                                                rel=1e-12)
            assert ratio > 1
    meta = m["meta"]
    assert meta["command"].startswith("rrr-report --case all")
    for package in ("casadi", "control", "numpy", "scipy"):
        assert meta["versions"][package] == version(package)
    assert set(meta["settings"]) == set(CASES)
    assert meta["settings"]["2"]["seed"] == 0
    from rrr_analysis.report.claims import judge_claims

    assert m["claims"] == json.loads(json.dumps(judge_claims(
        {"cases": m["cases"], "meta": {}})))  # the verdicts of these numbers
    # the CSV holds the same numbers, every row
    rows = list(csv.DictReader(io.StringIO((full_report / "metrics.csv").read_text())))
    assert [(r["case"], r["controller"]) for r in rows] == [
        (c, k) for c in m["cases"] for k in m["cases"][c]]
    for r in rows:
        row = m["cases"][r["case"]][r["controller"]]
        for key in ("rms_platform_error_mm", "max_voltage_V", "energy_J"):
            assert float(r[key]) == row[key], (r["case"], r["controller"], key)
        assert [float(r[f"rms_tracking_error_rad_{k}"]) for k in (1, 2, 3)] == \
            row["rms_tracking_error_rad"]


class _Collector(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags, self.external = [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        for name, value in attrs:
            if name in ("src", "href") and value and not value.startswith(("#", "data:")):
                self.external.append((tag, name, value))
        if tag in ("script", "link", "iframe", "object", "embed"):
            self.external.append((tag, "", ""))


def test_html_is_self_contained_and_complete(full_report):
    text = (full_report / "report.html").read_text()
    parser = _Collector()
    parser.feed(text)
    assert parser.external == []
    assert parser.tags.count("svg") >= 4 * 4
    for case in CASES:
        assert f'id="case-{case}"' in text
    for ctrl in CONTROLLERS:
        assert ctrl in text
    assert "http://" not in text.replace('xmlns="http://www.w3.org/2000/svg"', "") \
        .replace('xmlns:xlink="http://www.w3.org/1999/xlink"', "")


def test_overrides_and_escaping_in_a_small_report(tmp_path):
    """A case-1, NONSYNC, HTML-only report with --set overrides and markup in the command."""
    metrics = B.build_report(tmp_path, ["1"], ["NONSYNC"], ("html",), progress=False,
                             overrides=parse_settings(["duration_s=1.0", "control.smc.K=20"]),
                             command="rrr-report --set note=<script>alert(1)</script>")
    text = (tmp_path / "report.html").read_text()
    assert "<script>alert(1)</script>" not in text
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text
    assert not (tmp_path / "report.pdf").exists()
    assert metrics["claims"][0]["verdict"] is None  # needs SYNC1 and SYNC2
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["meta"]["settings"]["1"]["duration_s"] == 1.0
    control = m["meta"]["settings"]["1"]["control"]
    assert control["smc"]["K"] == 20 and control["smc"]["C"] == 2.0  # overridden + default
    assert control["pidnn"]["output_gain_V"] == 1e-5 and control["v_max_V"] == 24.0
    data = np.load(tmp_path / "results" / "case1_NONSYNC.npz")
    assert len(data["t"]) == 101


def _pdf_text(path):
    reader = pypdf.PdfReader(str(path))
    return reader, [p.extract_text() for p in reader.pages]


def test_pdf_pages_and_text(full_report):
    reader, pages = _pdf_text(full_report / "report.pdf")
    m = json.loads((full_report / "metrics.json").read_text())
    n = len(reader.pages)
    assert n >= 3 + len(CASES)
    assert reader.metadata.title == "rrr_analysis controller comparison"
    contents = pages[1]
    assert "Contents" in contents and "Case 4" in contents and "Reproducibility" in contents
    # every verdict of metrics.json is on the claims page, and no other
    labels = {True: "[HOLDS]", False: "[FAILS]", None: "[not evaluated]"}
    for verdict, label in labels.items():
        assert pages[2].count(label) == sum(c["verdict"] is verdict for c in m["claims"])
    case1 = next(t for t in pages if "Case 1: Ideal" in t and "metrics" in t)
    assert all(c in case1 for c in CONTROLLERS)
    assert m["cases"]["1"]["SYNC1"]["time_to_band_s"] is not None


def test_pdf_every_page_is_a4_and_numbered(full_report):
    reader, pages = _pdf_text(full_report / "report.pdf")
    for k, page in enumerate(reader.pages, start=1):
        box = page.mediabox
        assert float(box.width) == pytest.approx(8.27 * 72, abs=0.5), k
        assert float(box.height) == pytest.approx(11.69 * 72, abs=0.5), k
        assert f"page {k} of {len(reader.pages)}" in pages[k - 1]


def test_pdf_outline_matches_the_sections_and_contents(full_report):
    reader, pages = _pdf_text(full_report / "report.pdf")
    top = [o for o in reader.outline if not isinstance(o, list)]
    titles = [o.title for o in top]
    expected = ["The paper's claims against this run"] + [
        f"Case {k}: {c.title}" for k, c in CASES.items()] + [
        "Workspace and singularity check", "SMC loop analysis", "Reproducibility"]
    assert titles == ["Contents"] + expected
    # each bookmark points at the page whose text starts the section, and the contents
    # page gives that page's number
    contents = pages[1]
    for o in top[1:]:
        k = reader.get_destination_page_number(o)
        assert o.title in pages[k]
        assert re.search(re.escape(o.title) + r"\s*" + str(k + 1) + r"\b", contents), o.title
    # the HTML navigation lists the same sections
    html = (full_report / "report.html").read_text()
    nav = html[html.index("<nav>"):html.index("</nav>")]
    assert [unescape(t) for t in re.findall(r'<a href="#[^"]+">([^<]+)</a>', nav)] == expected


def test_pdf_reproducibility_text_is_complete(full_report):
    """Nothing is cut at a page bottom: the settings of every case, as JSON, and the
    parameters are in the text (whitespace aside: long lines wrap)."""
    _, pages = _pdf_text(full_report / "report.pdf")
    text = "".join("".join(pages).split())
    m = json.loads((full_report / "metrics.json").read_text())
    for s in m["meta"]["settings"].values():
        js = "".join(json_text(s).split())
        cut = next((i for i in range(len(js), 0, -20) if js[:i] in text), 0)
        assert js in text, js[max(cut - 60, 0):cut + 60]
    assert "".join(json_text(m["meta"]["parameters"]).split()) in text
    assert m["meta"]["git_commit"] and m["meta"]["git_commit"] in text
    html = unescape((full_report / "report.html").read_text())
    for s in m["meta"]["settings"].values():
        assert json_text(s) in html
    # JSON text that the PDF shows parses back to the settings
    assert json.loads(json_text(m["meta"]["settings"]["2"])) == m["meta"]["settings"]["2"]


def test_pdf_captions_every_figure(full_report):
    _, pages = _pdf_text(full_report / "report.pdf")
    text = "\n".join(pages)
    n_figs = len(list((full_report / "figures").glob("*.png")))
    numbers = [int(k) for k in re.findall(r"Figure (\d+):", text)]
    assert sorted(set(numbers)) == list(range(1, n_figs + 1))


_REPR = re.compile(r"\bNone\b|\bTrue\b|\bFalse\b|\{'|\[\[|\b[a-z]{2,}_[a-z]{2,}")


def test_html_workspace_and_smc_are_formatted_tables(full_report):
    html = (full_report / "report.html").read_text()
    part = html[html.index('id="workspace"'):html.index('id="reproducibility"')]
    figures = part.count("<svg")
    text = re.sub(r"<svg.*?</svg>", "", part, flags=re.S)
    assert not _REPR.findall(unescape(text)), _REPR.findall(unescape(text))
    # no 17-digit floats: at most 4 significant digits after a decimal point
    decimals = re.findall(r"\d+\.\d+", re.sub(r"<[^>]+>", " ", text))
    assert decimals and all(len(d.replace(".", "").lstrip("0")) <= 4 for d in decimals)
    assert figures >= 5  # the workspace map and the four SMC figures
    for words in ("Phase margin", "Inside the workspace at every sample", "rad/s", "mm",
                  "Smallest distance to a singular pose", "Gain crossover frequency"):
        assert words in text
    assert re.search(r"<td>Inside the workspace at every sample</td><td>(yes|no)</td>", text)


def _snapshot(folder):
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def test_a_failed_run_leaves_the_previous_report_intact(tmp_path, monkeypatch):
    args = ["--case", "1", "--controllers", "NONSYNC", "--format", "html", "--quiet",
            "--out", str(tmp_path)]
    assert report_main(args) == 0  # the previous report
    (tmp_path / "notes.txt").write_text("mine")
    before = _snapshot(tmp_path)

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(B, "full_analysis", broken)  # fails after the simulations
    monkeypatch.setenv("RRR_ANALYSIS_SECTION_CACHE", "0")  # computed, not kept from above
    assert report_main(args) == 1
    assert _snapshot(tmp_path) == before  # every byte of every entry, and no new entry


@pytest.mark.parametrize("args", [["--case", "9"], ["--controllers", "NONSYNC,PID"],
                                  ["--set", "nokey"], ["--set", "dtt_s=1"],
                                  ["--set", "control.smc.K=-1"], ["--format", "docx"],
                                  ["--config", "/nonexistent.toml"]])
def test_bad_arguments_end_with_one_line_and_status_2(tmp_path, capsys, args):
    assert report_main([*args, "--quiet", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rrr-report: error:") and len(err.splitlines()) == 1
    assert not (tmp_path / "r").exists() or not any((tmp_path / "r").iterdir())


@pytest.mark.parametrize("kwargs, match", [
    ({"cases": "1,2"}, r"cases = '1,2': expected a list"),
    ({"cases": ["9"]}, r"cases: case '9': unknown"),
    ({"cases": []}, "no case given"),
    ({"controllers": ["NONSYNC", "PID"]}, r"unknown controller\(s\) \['PID'\]"),
    ({"controllers": "SYNC2"}, "expected a list"),
    ({"formats": "html"}, r"formats = 'html': expected a list"),
    ({"formats": ("html", "docx")}, r"unknown format\(s\) \['docx'\]"),
    ({"formats": ()}, "no format given"),
    ({"overrides": ["dt_s=0.01"]}, "expected a dict"),
    ({"overrides": {"dtt_s": 1}}, "dtt_s"),
])
def test_build_report_checks_its_python_arguments(tmp_path, kwargs, match):
    """The library takes parsed values (lists, tuples, a dict) and refuses others with a
    ConfigError that names them, before any work."""
    from rrr_analysis.errors import ConfigError

    with pytest.raises(ConfigError, match=match):
        B.build_report(tmp_path / "r", progress=False, **kwargs)
    assert not (tmp_path / "r").exists()


def test_html_renders_in_headless_chromium(full_report, tmp_path):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no chromium on this machine (.ci/run installs Debian's chromium)")
    shot = tmp_path / "shot.png"
    subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                    "--no-first-run", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync",
                    f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}",
                    "--window-size=1200,1600", (full_report / "report.html").as_uri()],
                   capture_output=True, timeout=120, check=False)
    assert shot.exists(), "chromium wrote no screenshot"
    from matplotlib.image import imread

    img = imread(shot)[..., :3]
    assert img.std() > 0.05  # not a blank page
    assert len(np.unique((img.reshape(-1, 3) * 255).astype(int), axis=0)) > 50


# -- figures ----------------------------------------------------------------------------------

def test_every_axis_of_every_report_figure_has_a_unit(full_report, tmp_path_factory):
    labels = json.loads((tmp_path_factory.getbasetemp() / "labels.json").read_text())
    assert any(n.startswith("workspace") for n in labels) and "smc_poles" in labels
    assert any(n.endswith("_lyapunov") for n in labels)
    for name, axes in labels.items():
        assert axes, name
        for xl, yl in axes:
            for label in (xl, yl):
                assert label and re.search(r"\([^()]+\)", label), (name, label)
                # the old 'theta (rad) 1': the unit comes last, after the index
                assert not re.search(r"\) \d+$", label), (name, label)


def _three_figures():
    """Figures of 1, 2 and 3 panels: the forked renderer shares them between processes."""
    from rrr_analysis.report._figure import new_figure

    out = {}
    for k in (1, 2, 3):
        fig = new_figure((6.0, 2.5))
        for j, ax in enumerate(np.atleast_1d(fig.subplots(1, k))):
            ax.plot(np.linspace(0, 1, 40), np.cos(np.linspace(0, 1, 40) * (j + k)))
            ax.set_xlabel("t (s)")
        out[f"fig{k}"] = fig
    return out


def _no_fork(monkeypatch):
    import multiprocessing

    def no_fork(method=None):
        raise ValueError("cannot find context for 'fork'")

    monkeypatch.setattr(multiprocessing, "get_context", no_fork)


@pytest.mark.parametrize("pdf", [True, False])
def test_the_renderer_without_fork_writes_the_same_files_as_the_forked_one(tmp_path,
                                                                          monkeypatch, pdf):
    """Where fork is unavailable everything is drawn in this process: the same PNG and SVG
    files, the same SVG text, the same PDF figures byte for byte (a fixed PDF date)."""
    import multiprocessing

    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    started = []
    real = multiprocessing.get_context
    monkeypatch.setattr(multiprocessing, "get_context",
                        lambda method=None: started.append(method) or real(method))
    runs = {}
    for how in ("fork", "nofork"):
        if how == "nofork":
            _no_fork(monkeypatch)
        folder = tmp_path / how
        folder.mkdir()
        pdfs = {}
        job = (lambda d, pdfs=pdfs: pdfs.update({s: f.read() for s, f in d.items()})) \
            if pdf else None
        svgs = B._save_figures(folder, _three_figures(), True, job)
        runs[how] = ({p.name: p.read_bytes() for p in folder.iterdir()}, svgs, pdfs)
    assert started == ["fork"]  # the first run forked, the second could not
    files, svgs, pdfs = runs["fork"]
    assert sorted(files) == [f"fig{k}.{e}" for k in (1, 2, 3) for e in ("png", "svg")]
    assert all(files[f"fig{k}.png"].startswith(b"\x89PNG\r\n\x1a\n") for k in (1, 2, 3))
    assert svgs == {f"fig{k}": files[f"fig{k}.svg"].decode() for k in (1, 2, 3)}
    assert runs["nofork"] == runs["fork"]
    assert set(pdfs) == ({"fig1", "fig2", "fig3"} if pdf else set())
    assert multiprocessing.active_children() == []


def test_a_failure_in_the_forked_renderer_fails_the_report(tmp_path, capfd, monkeypatch):
    """The child's failure is the parent's: a RuntimeError with the exit code, not a
    report with figures missing."""
    import multiprocessing

    def failing_child(jobs):
        raise ValueError("a broken figure")

    monkeypatch.setattr(B, "_render_child", failing_child)
    with pytest.raises(RuntimeError, match=r"rendering the figures failed \(exit code 1\)"):
        B._save_figures(tmp_path, _three_figures(), False)
    assert "ValueError: a broken figure" in capfd.readouterr().err  # the child's traceback
    assert multiprocessing.active_children() == []


def test_a_failure_while_the_pdf_is_written_stops_the_forked_renderer_at_once(tmp_path,
                                                                             monkeypatch):
    import multiprocessing
    import time

    monkeypatch.setattr(B, "_render_child", lambda jobs: time.sleep(30))  # a slow child

    def failing_pdf(drawn):
        raise OSError(28, "No space left on device")

    start = time.monotonic()
    with pytest.raises(OSError, match="No space left"):
        B._save_figures(tmp_path, _three_figures(), True, failing_pdf)
    assert time.monotonic() - start < 10  # terminated, not waited for
    assert multiprocessing.active_children() == []


def _truncated(r, m):
    """``r`` cut after sample m, as the simulator's partial result of a divergence."""
    n = len(r.t) - 1
    changes = {}
    for f in dataclasses.fields(r):
        v = getattr(r, f.name)
        if isinstance(v, np.ndarray) and v.ndim and len(v) in (n + 1, n):
            changes[f.name] = v[: m + 1] if len(v) == n + 1 else v[:m]
    changes["internals"] = {k: v[:m] for k, v in r.internals.items()}
    return dataclasses.replace(r, **changes)


def test_diverged_runs_end_in_a_marker_with_their_time():
    import matplotlib.pyplot as plt

    from rrr_analysis import simulate
    from rrr_analysis.report.figures import case_figures

    full = simulate(1, "NONSYNC", duration_s=1.0)
    part = _truncated(simulate(1, "SYNC1", duration_s=1.0), 40)
    t_div = float(part.t[-1])
    figs = case_figures("1", {"NONSYNC": full, "SYNC1": part},
                        diverged={"SYNC1": t_div, "SYNC2": 0.25})
    try:
        for name, _, fig in figs:
            texts = [t.get_text() for lg in fig.legends + [a.get_legend() for a in fig.axes
                                                           if a.get_legend()]
                     for t in lg.get_texts()]
            assert any(f"SYNC1 (diverged at t = {t_div:.3g} s)" in t for t in texts), name
            assert any("SYNC2: diverged at t = 0.25 s (no data)" in t for t in texts), name
            # an 'x' at the truncated run's last sample, in every panel
            for ax in fig.axes:
                xs = [ln for ln in ax.lines if ln.get_marker() == "x" and len(ln.get_xdata())]
                assert xs, (name, ax.get_ylabel())
            ax = fig.axes[-1]
            assert ax.get_xlim()[1] == pytest.approx(float(full.t[-1]))
        platform = figs[0][2].axes[1]
        marker = next(ln for ln in platform.lines if ln.get_marker() == "x")
        assert float(marker.get_xdata()[0]) == pytest.approx(t_div)
        assert [t.get_text() for t in platform.texts] == [f"diverged at t = {t_div:.3g} s"]
    finally:
        for _, _, f in figs:
            plt.close(f)


def test_metric_rows_of_a_diverged_run():
    rows = C.metric_rows({"SYNC2": {"diverged": "simulation diverged at t = 1.234 s: x",
                                    "time_s": 1.2345},
                          "NONSYNC": {"rms_platform_error_mm": 1.23456,
                                      "rms_tracking_error_rad": [1e-3, 2.5e-3, 0.1],
                                      "time_to_band_s": None}})
    assert rows[0]["cells"][0] == "diverged at t = 1.23 s"
    assert set(rows[0]["cells"][1:]) == {T.DASH}
    cells = dict(zip([k for k, _, _ in C.METRIC_COLUMNS], rows[1]["cells"], strict=True))
    assert cells["rms_platform_error_mm"] == "1.23"
    assert cells["rms_tracking_error_rad"] == "1.00 / 2.50 / 100"
    assert cells["time_to_band_s"] == "never" and cells["max_voltage_V"] == T.DASH


# -- tables -----------------------------------------------------------------------------------

@pytest.mark.parametrize("x, digits, text", [
    (0.0, 3, "0"), (1.0, 3, "1.00"), (0.99999, 4, "1.000"), (1234.5, 3, "1234"),
    (-3938.97, 3, "-3939"), (0.0123456, 3, "0.0123"), (1.5e-7, 3, "1.50\u00d710\u207b\u2077"),
    (2.5e6, 3, "2.50\u00d710\u2076"), (None, 3, T.DASH), (float("nan"), 3, T.DASH),
    (True, 3, "yes")])
def test_significant_digits(x, digits, text):
    assert T.sig(x, digits) == text


def test_smc_table_tolerates_renamed_and_new_keys():
    summary = {"design_poles_per_s": [-2.0, -10.0],
               "sampled_poles_s_equivalent_per_s": [[-0.89351, 1.479], [-0.89351, -1.479],
                                                    None],
               "margins": {"phase_margin_deg": 10.8009, "disk_gain_margin_dB": 1.3456,
                           "gain_margin": 1.01807},
               "step_info": {"overshoot_percent": 0.0},
               "sampled_stable_ranges": {"J": [0.2, 2.30695], "Kb": None},
               "sampled_stable_limits": {"J": [None, None], "Kb": [0.982264, None]},
               "direct_drive": {"sampled_stable": True},
               "J_stability_limit_upper": 2.3111, "tracking_vs_dt": [{"dt_s": 1e-3}]}
    rows = T.table_rows(summary, T.SMC_ROWS, skip=T.SMC_SKIP)
    by = {(r["label"], r["unit"]): r["value"] for r in rows if not r["heading"]}
    assert by[("Disk gain margin", "dB")] == "1.35"
    assert by[("Phase margin", "deg")] == "10.8"
    assert by[("Gain margin (linear)", "")] == "1.018"  # 4 digits: the margin is the 0.018
    assert by[("Sampled loop, s = ln z / dt", "1/s")] == "-0.894 \u00b1 1.48j, \u2212\u221e"
    assert by[("Inertia J: stable range", "")] == "0.2000 to 2.307"
    assert by[("Back-EMF constant Kb: stable range", "")] == "nowhere"
    assert by[("Back-EMF constant Kb: limits", "")] == "unstable below 0.9823"
    assert by[("Inertia J: limits", "")] == "none within the sweep"
    assert by[("Direct drive: sampled loop stable", "")] == "yes"
    assert by[("J stability limit upper", "")] == "2.31"  # a key no entry names yet
    headings = [r["label"] for r in rows if r["heading"]]
    assert "Reference step, sampled loop" not in headings  # no rows: no heading
    assert headings[-1] == "Other quantities"
    assert all("tracking" not in r["label"].lower() for r in rows)
    headers, trows = T.tracking_rows(summary)
    assert headers[0] == "sample time dt (s)" and trows == [["0.00100", T.DASH, T.DASH,
                                                               "never"]]
    # a value of another shape than the entry expects is still shown, in words
    odd = T.table_rows({"sampled_stable_ranges": {"J": {"lower": 0.2,
                                                         "upper_bisected": 2.31234}}},
                       T.SMC_ROWS)
    assert odd[1]["value"] == "Lower 0.200; Upper bisected 2.31"
    # a missing key is skipped, an empty summary gives no rows
    assert T.table_rows({}, T.SMC_ROWS) == []


def test_workspace_table_words_and_units():
    rows = T.table_rows({"inside_workspace": True, "first_outside_time_s": None,
                         "min_distance_m": 0.0860254669, "mode": [1, -1, 1]},
                        T.WORKSPACE_ROWS)
    assert [(r["value"], r["unit"]) for r in rows] == [("yes", ""), ("none", "s"),
                                                       ("+1, -1, +1", ""), ("86.0", "mm")]


# -- PDF layout -------------------------------------------------------------------------------

def test_pdf_tables_align_headers_and_continue_on_further_pages():
    from rrr_analysis.report import pdf as P

    doc = P._Doc()
    rows = [[f"quantity {k}", T.sig(1.2345 * 10 ** (k % 7 - 3)), "mm"] for k in range(150)]
    doc.table(["quantity", "value", "unit"], rows, [0.6, 0.25, 0.15], ["l", "r", "l"],
              caption="A long table.")
    try:
        assert len(doc.pages) >= 3
        drawn = [t.get_text() for fig in doc.pages for t in fig.texts]
        assert all(r[0] in drawn and r[1] in drawn for r in rows)  # every row drawn
        for k, fig in enumerate(doc.pages):
            texts = {t.get_text(): t for t in fig.texts}
            assert ("Table 1: A long table." + (" (continued)" if k else "")) in texts
            # header and cells share the column's x and alignment
            for header, col in (("quantity", 0), ("value", 1), ("unit", 2)):
                h = texts[header]
                cells = [t for t in fig.texts if t.get_text() in {r[col] for r in rows}]
                assert cells
                for c in cells:
                    assert c.get_position()[0] == pytest.approx(h.get_position()[0])
                    assert c.get_horizontalalignment() == h.get_horizontalalignment()
            # nothing below the bottom margin
            assert min(t.get_position()[1] for t in fig.texts) >= P.MARGIN[3] - 1e-9
    finally:
        doc.close()


def test_pdf_text_flows_onto_further_pages():
    from rrr_analysis.report import pdf as P

    doc = P._Doc()
    lines = [f"line {k:03d} " + "x" * 40 for k in range(400)]
    doc.paragraph("\n".join(lines), mono=True, size=7)
    try:
        drawn = [t.get_text() for fig in doc.pages for t in fig.texts]
        assert drawn == lines and len(doc.pages) >= 4
        for fig in doc.pages:
            assert min(t.get_position()[1] for t in fig.texts) >= P.MARGIN[3] - 1e-9
        # a line wider than the page wraps, keeping every character
        wide = "y" * 400
        doc.paragraph(wide, mono=True, size=7)
        tail = [t.get_text() for t in doc.pages[-1].texts][-4:]
        assert "".join(t.strip() for t in tail).endswith(wide)
    finally:
        doc.close()


# -- provenance -------------------------------------------------------------------------------

def _head(root):
    return subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                          text=True, check=True).stdout.strip()


ROOT = Path(__file__).resolve().parents[1]


def test_build_info_from_the_file_then_git_then_unknown(tmp_path, monkeypatch):
    from rrr_analysis import _provenance as P

    pkg = tmp_path / "fakepkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / P.BUILD_INFO_NAME).write_text(json.dumps({"commit": "abc123", "dirty": False}))
    monkeypatch.syspath_prepend(str(tmp_path))
    assert P._from_file("fakepkg") == {"commit": "abc123", "dirty": False}
    assert P._from_file("rrr_analysis") is None  # a checkout: no file, git instead
    info = P.build_info()
    assert info["source"] == "git" and info["commit"] == _head(ROOT)
    assert B._git_commit() == _head(ROOT)
    monkeypatch.setattr(P, "_from_file", lambda package="rrr_analysis": {"commit": "abc",
                                                                         "dirty": True})
    assert P.build_info() == {"commit": "abc", "dirty": True, "source": "build"}
    monkeypatch.setattr(P, "_from_file", lambda package="rrr_analysis": None)
    monkeypatch.setattr(P, "git_info", lambda folder: None)
    assert P.build_info() == {"commit": None, "dirty": None, "source": "unknown"}


def test_git_info_sees_a_modified_tracked_file(tmp_path):
    from rrr_analysis._provenance import git_info

    def git(*args):
        subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
                       cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "a.txt").write_text("1")
    git("add", "a.txt")
    git("commit", "-q", "-m", "one")
    (tmp_path / "untracked.txt").write_text("not counted")
    assert git_info(tmp_path) == {"commit": _head(tmp_path), "dirty": False}
    (tmp_path / "a.txt").write_text("2")
    assert git_info(tmp_path)["dirty"] is True
    assert git_info(tmp_path.parent / "nonexistent") is None


def test_a_built_wheel_records_the_commit(tmp_path):
    """``pip wheel`` (what ``pip install .`` builds) carries _build_info.json with the
    source's commit and its dirty flag.  Built from a clone of this checkout with one
    tracked file modified, so the test leaves no build folder here."""
    src = tmp_path / "src"
    subprocess.run(["git", "clone", "-q", "--no-hardlinks", str(ROOT), str(src)], check=True,
                   capture_output=True, timeout=120)
    readme = src / "README.md"
    readme.write_text(readme.read_text() + "\nmodified\n")
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "-q",
                    "-w", str(tmp_path / "whl")], check=True, capture_output=True, timeout=600)
    wheel = next((tmp_path / "whl").glob("rrr_analysis-*.whl"))
    with zipfile.ZipFile(wheel) as z:
        info = json.loads(z.read("rrr_analysis/_build_info.json"))
        assert "rrr_analysis/report/templates/report.html.j2" in z.namelist()
    assert info == {"commit": _head(src), "dirty": True}
    assert _head(src) == _head(ROOT)
    # installed (unpacked) outside any checkout, the package reads the commit from the file
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
    shutil.rmtree(src)  # no git checkout to fall back on
    out = subprocess.run([sys.executable, "-c", "import json, rrr_analysis._provenance as p; "
                          "print(p.__file__); print(json.dumps(p.build_info()))"],
                         cwd=tmp_path, env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"},
                         capture_output=True, text=True, check=True, timeout=120)
    where, info_line = out.stdout.strip().splitlines()
    assert Path(where).is_relative_to(site)
    assert json.loads(info_line) == {"commit": _head(ROOT), "dirty": True, "source": "build"}


def test_a_report_with_a_diverged_run_plots_it_up_to_the_divergence(tmp_path, monkeypatch):
    """A true Kb 10 % below the nominal destabilizes the SMC: the run diverges, the report
    is still written, states which run diverged and when (HTML table, metrics.json, CSV:
    the simulator's own exception, from a run of its own here) and its figures draw the
    run up to the last sample before the divergence."""
    from rrr_analysis.simulation import SimulationDivergedError, simulate

    with pytest.raises(SimulationDivergedError) as info:
        simulate(1, "NONSYNC", mismatch={"Kb": 0.9}, duration_s=1.0)
    exc = info.value
    part = exc.partial
    assert part is not None and part.t[-1] < exc.time_s <= part.t[-1] + 0.0101

    drawn = {}  # figure stem -> [x data of each NONSYNC line]
    save = B._save_figures

    def recording_save(folder, figures, *args, **kwargs):
        for stem, f in figures.items():
            drawn[stem] = [np.asarray(ln.get_xdata(), float) for ax in f.axes
                           for ln in ax.lines if ln.get_label().startswith("NONSYNC")]
        return save(folder, figures, *args, **kwargs)

    monkeypatch.setattr(B, "_save_figures", recording_save)
    m = B.build_report(tmp_path, cases=["1"], controllers=["NONSYNC", "SYNC1"],
                       formats=("html",), overrides={"mismatch.Kb": 0.9, "duration_s": 1.0},
                       progress=False)
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    for metrics in (m, on_disk):
        assert metrics["cases"]["1"]["NONSYNC"] == {"diverged": str(exc),
                                                    "time_s": exc.time_s}
        assert "diverged" not in metrics["cases"]["1"]["SYNC1"]
    csv_rows = list(csv.reader(io.StringIO((tmp_path / "metrics.csv").read_text())))
    nonsync = next(r for r in csv_rows if r[1] == "NONSYNC")
    assert nonsync[2] == str(exc) and set(nonsync[3:]) == {""}
    # the case says which run diverged, with the simulator's message, and its metric
    # table has the time in NONSYNC's column, SYNC1's number beside it
    html = unescape((tmp_path / "report.html").read_text())
    case = html[html.index('<h2 id="case-1">'):]
    assert f'<p class="bad">NONSYNC: {exc}</p>' in case
    table = case[case.index("<table>"):case.index("</table>")]
    assert "<tr><th>metric</th><th>NONSYNC</th><th>SYNC1</th><th>OPTIMAL" in table
    sync1 = m["cases"]["1"]["SYNC1"]
    assert (f"<tr><td>RMS platform error (mm)</td><td>diverged at t = {T.sig(exc.time_s)} s"
            f"</td><td>{T.sig(sync1['rms_platform_error_mm'])}</td>") in table
    # no ratio to the bound for the diverged run; SYNC1's is its RMS over the bound's
    ratio = sync1["rms_platform_error_mm"] / m["cases"]["1"]["OPTIMAL"]["rms_platform_error_mm"]
    assert (f"<tr><td>RMS platform error / the bound's</td><td>{T.DASH}</td>"
            f"<td>{T.sig(ratio)}</td>") in table
    assert not (tmp_path / "results" / "case1_NONSYNC.npz").exists()
    assert (tmp_path / "results" / "case1_SYNC1.npz").exists()
    # every time series of NONSYNC in the report's case figures ends at the divergence
    series = [x for stem, xs in drawn.items() if stem.startswith("case1_") for x in xs
              if len(x) > 1 and x[0] == 0.0]
    assert series and all(np.array_equal(x, part.t) for x in series)


def test_the_report_runs_and_checks_the_scenarios_trajectory(tmp_path):
    """--set trajectory.radius_m: the runs, the workspace check and the recorded settings
    all take the changed reference."""
    over = parse_settings(["duration_s=1.0", "trajectory.radius_m=0.01"])
    m = B.build_report(tmp_path, ["1"], ["NONSYNC"], ("html",), progress=False,
                       overrides=over)
    assert m["meta"]["settings"]["1"]["trajectory"]["radius_m"] == 0.01
    run = np.load(tmp_path / "results" / "case1_NONSYNC.npz")
    radius = np.hypot(run["pose_ref"][:, 0] - 0.5, run["pose_ref"][:, 1] - 0.35)
    np.testing.assert_allclose(radius, 0.01, atol=1e-12)
    t, poses = rrr.paper_trajectory(duration_s=1.0)
    small = rrr.check_trajectory(t, rrr.get_scenario(1).replace(**over).reference()[1])
    assert m["workspace_check"]["min_distance_m"] == pytest.approx(small.min_distance_m)
    paper = rrr.check_trajectory(t, poses)
    assert m["workspace_check"]["min_distance_m"] != pytest.approx(paper.min_distance_m)
    with pytest.raises(rrr.ConfigError, match="reference trajectory is not inside"):
        B.build_report(tmp_path / "far", ["1"], ["NONSYNC"], ("html",), progress=False,
                       overrides=parse_settings(["trajectory.radius_m=0.6"]))


@pytest.mark.slow  # three reports and a bound, about 20 s: CI runs it with -m slow
def test_each_case_has_its_tracking_bound_beside_the_controllers(tmp_path, monkeypatch):
    """metrics.json: "OPTIMAL" beside the controllers with the same metric names, equal to
    best_tracking on the same scenario, every controller's ratio to it, a row in the CSV and
    a column in the report; the paper's claims do not see it; a failed bound is recorded."""
    from rrr_analysis.optimal import OCPSolveError, best_tracking
    from rrr_analysis.report.claims import judge_claims

    over = {"duration_s": 1.0}
    m = B.build_report(tmp_path, ["2"], ["NONSYNC", "SYNC1"], ("html",), progress=False,
                       overrides=over)
    case = m["cases"]["2"]
    assert list(case) == ["NONSYNC", "SYNC1", "OPTIMAL"]
    opt = case["OPTIMAL"]
    metric_names = set(case["NONSYNC"]) - {"guard_hits", "rms_ratio_to_optimal"}
    assert metric_names <= set(opt)
    direct = best_tracking(rrr.get_scenario(2).replace(**over))
    assert opt["rms_platform_error_mm"] == pytest.approx(
        direct.metrics()["rms_platform_error_mm"], rel=1e-9)
    assert opt["bound"]["stats"]["status"] == "Solve_Succeeded"
    for law in ("NONSYNC", "SYNC1"):
        ratio = case[law]["rms_platform_error_mm"] / opt["rms_platform_error_mm"]
        assert case[law]["rms_ratio_to_optimal"] == pytest.approx(ratio, rel=1e-12)
        assert ratio > 1.0
    rows = (tmp_path / "metrics.csv").read_text().splitlines()
    assert [r.split(",")[1] for r in rows[1:]] == ["NONSYNC", "SYNC1", "OPTIMAL"]
    html = unescape((tmp_path / "report.html").read_text())
    assert "OPTIMAL (bound)" in html and "RMS platform error / the bound" in html
    # the bound's played-back run is saved, and its metrics are that run's
    bound_run = np.load(tmp_path / "results" / "case2_OPTIMAL.npz")
    err_mm = 1e3 * np.linalg.norm(bound_run["pose"][:, :2] - bound_run["pose_ref"][:, :2],
                                  axis=1)
    assert opt["rms_platform_error_mm"] == pytest.approx(np.sqrt(np.mean(err_mm**2)),
                                                         rel=1e-12)
    without = {"cases": {"2": {k: v for k, v in case.items() if k != "OPTIMAL"}}}
    assert judge_claims(m) == judge_claims(without)
    # a bound whose solve fails is a recorded row, not a failed report
    def failing(*args, **kwargs):
        raise OCPSolveError("ipopt: Maximum_Iterations_Exceeded", "Maximum_Iterations_Exceeded")

    monkeypatch.setattr("rrr_analysis.optimal.best_tracking", failing)
    monkeypatch.setenv("RRR_ANALYSIS_SECTION_CACHE", "0")  # solved, not kept from above
    m = B.build_report(tmp_path / "f", ["2"], ["NONSYNC"], ("html",), progress=False,
                       overrides=over)
    assert m["cases"]["2"]["OPTIMAL"]["status"] == "Maximum_Iterations_Exceeded"
    assert "rms_ratio_to_optimal" not in m["cases"]["2"]["NONSYNC"]
    assert "not solved (Maximum_Iterations_Exceeded)" in unescape(
        (tmp_path / "f" / "report.html").read_text())
    assert not B.build_report(tmp_path / "n", ["2"], ["NONSYNC"], ("html",), progress=False,
                              overrides=over, bound=False)["cases"]["2"].get("OPTIMAL")
