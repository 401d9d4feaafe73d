import json
import shutil
import subprocess
from html.parser import HTMLParser

import numpy as np
import pypdf
import pytest

from rrr_analysis.cli import report_main
from rrr_analysis.controllers import CONTROLLERS
from rrr_analysis.report import build as B
from rrr_analysis.scenarios import CASES


@pytest.fixture(scope="module")
def full_report(tmp_path_factory):
    """The README's main job: rrr-report --case all (into a temporary folder)."""
    out = tmp_path_factory.mktemp("reports")
    (out / "workspace").mkdir()
    (out / "workspace" / "keep.txt").write_text("another tool's output")
    assert report_main(["--case", "all", "--quiet", "--out", str(out)]) == 0
    return out


def test_report_files(full_report):
    for name in ("report.html", "report.pdf", "metrics.json", "metrics.csv"):
        assert (full_report / name).stat().st_size > 0
    figs = list((full_report / "figures").iterdir())
    assert {f.suffix for f in figs} == {".png", ".svg"}
    runs = sorted(p.name for p in (full_report / "results").iterdir())
    assert runs == sorted(f"case{c}_{k}.npz" for c in CASES for k in CONTROLLERS)
    # other tools' output in the same folder survives, and no temporary folder is left
    assert (full_report / "workspace" / "keep.txt").read_text() == "another tool's output"
    hidden = [p.name for p in full_report.iterdir() if p.name.startswith(".")]
    assert hidden == [".rrr_analysis-rrr-report.json"]  # the manifest, no temporary folder


def test_metrics_json_schema(full_report):
    m = json.loads((full_report / "metrics.json").read_text())
    assert set(m["cases"]) == set(CASES)
    for case in CASES:
        assert set(m["cases"][case]) == set(CONTROLLERS)
        for ctrl in CONTROLLERS:
            row = m["cases"][case][ctrl]
            for key in ("rms_platform_error_mm", "max_platform_error_mm", "rms_sync_error_rad",
                        "max_voltage_V"):
                assert isinstance(row[key], float)
            assert len(row["rms_tracking_error_rad"]) == 3
        assert "lyapunov" in m["cases"][case]["SYNC2"]
    meta = m["meta"]
    assert meta["command"].startswith("rrr-report --case all")
    assert meta["versions"]["casadi"] and meta["versions"]["control"]
    assert set(meta["settings"]) == set(CASES)
    assert meta["settings"]["2"]["seed"] == 0
    assert len(m["claims"]) >= 7
    # the CSV holds the same numbers
    rows = (full_report / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + len(CASES) * len(CONTROLLERS)
    header = rows[0].split(",")
    first = dict(zip(header, rows[1].split(","), strict=True))
    assert float(first["rms_platform_error_mm"]) == pytest.approx(
        m["cases"][first["case"]][first["controller"]]["rms_platform_error_mm"])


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
                             overrides=B.parse_settings(["duration_s=1.0", "control.smc.K=20"]),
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


def test_pdf_pages_and_text(full_report):
    reader = pypdf.PdfReader(str(full_report / "report.pdf"))
    m = json.loads((full_report / "metrics.json").read_text())
    # title, contents, claims; per case a table and its figures; workspace; SMC text and
    # 4 figures; reproducibility
    n_figs = {c: 4 + (1 if CASES[c].settings["disturbance"] else 0) for c in CASES}
    assert len(reader.pages) == 3 + sum(1 + n for n in n_figs.values()) + 1 + 5 + 1
    assert reader.metadata.title == "rrr_analysis controller comparison"
    contents = reader.pages[1].extract_text()
    assert "Contents" in contents and "Case 4" in contents and "Reproducibility" in contents
    claims = reader.pages[2].extract_text()
    # every verdict of metrics.json is on the claims page, and no other
    labels = {True: "[HOLDS]", False: "[FAILS]", None: "[not evaluated]"}
    for verdict, label in labels.items():
        assert claims.count(label) == sum(c["verdict"] is verdict for c in m["claims"])
    case1 = reader.pages[3].extract_text()
    assert "Case 1" in case1 and all(c in case1 for c in CONTROLLERS)
    assert m["cases"]["1"]["SYNC1"]["time_to_band_s"] is not None


def test_a_failed_run_leaves_the_previous_report_intact(tmp_path, monkeypatch):
    (tmp_path / "report.html").write_text("previous report")
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "old.png").write_bytes(b"old")

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(B, "check_trajectory", broken)  # fails after the simulations
    rc = report_main(["--case", "1", "--controllers", "NONSYNC", "--quiet",
                      "--out", str(tmp_path)])
    assert rc == 1
    assert (tmp_path / "report.html").read_text() == "previous report"
    assert (tmp_path / "figures" / "old.png").read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figures", "report.html"]


@pytest.mark.parametrize("args", [["--case", "9"], ["--controllers", "NONSYNC,PID"],
                                  ["--set", "nokey"], ["--set", "dtt_s=1"],
                                  ["--set", "control.smc.K=-1"], ["--format", "docx"],
                                  ["--config", "/nonexistent.toml"]])
def test_bad_arguments_end_with_one_line_and_status_2(tmp_path, capsys, args):
    assert report_main([*args, "--quiet", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rrr-report: error:") and len(err.splitlines()) == 1
    assert not (tmp_path / "r").exists() or not any((tmp_path / "r").iterdir())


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
