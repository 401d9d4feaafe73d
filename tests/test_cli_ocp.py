"""``rrr-ocp`` as a user meets it: what it writes against the library's own answer, the
output folder's safety, bad input, and a problem without a solution.  (The conventions
common to every command, --out naming a file, a non-UTF-8 config, --version, Ctrl-C, are
tested for it in test_cli.py.)"""

import json
from pathlib import Path

import numpy as np
import pytest
from test_cli import _strict, one_line, run

import rrr_analysis as rrr
import rrr_analysis.optimal as optimal

SHORT = ["--set", "duration_s=0.3"]
FIGURES = ("voltages_currents", "path", "error")
PNG = b"\x89PNG\r\n\x1a\n"


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in Path(folder).iterdir() if p.is_file()}


@pytest.fixture(scope="module")
def bound_run(tmp_path_factory):
    """``rrr-ocp bound`` on 0.3 s of case 2, in a folder that holds a file of the user's."""
    out = tmp_path_factory.mktemp("ocp") / "o"
    out.mkdir()
    (out / "thesis.tex").write_text("mine")
    r = run("rrr-ocp", "bound", *SHORT, "--out", out)
    return r, out


@pytest.fixture(scope="module")
def bound_direct():
    return optimal.best_tracking(rrr.get_scenario(2).replace(duration_s=0.3))


def test_bound_writes_the_librarys_solution_and_the_controllers_against_it(bound_run,
                                                                          bound_direct):
    r, out = bound_run
    assert r.returncode == 0, r.stderr
    data = _strict(out / "ocp.json")
    res = bound_direct
    assert data["problem"] == "bound"
    assert data["result"]["cost"] == pytest.approx(res.cost, rel=1e-8)
    assert data["result"]["duration_s"] == pytest.approx(0.3)
    assert data["result"]["stats"]["status"] == "Solve_Succeeded"
    assert data["result"]["stats"]["iterations"] == res.stats["iterations"]
    bound_rms = res.metrics()["rms_platform_error_mm"]
    assert data["metrics"]["rms_platform_error_mm"] == pytest.approx(bound_rms, rel=1e-8)
    assert data["inputs"]["case"] == "2"
    assert data["inputs"]["overrides"] == {"duration_s": 0.3}
    assert data["inputs"]["solver"] == "ipopt"
    assert data["inputs"]["limits"] == pytest.approx(res.limits)
    assert data["inputs"]["settings"]["duration_s"] == 0.3
    sc = rrr.get_scenario(2).replace(duration_s=0.3)
    assert set(data["controllers"]) == {"NONSYNC", "SYNC1", "SYNC2"}
    for law, c in data["controllers"].items():
        rms = rrr.simulate(sc, law).metrics()["rms_platform_error_mm"]
        assert c["rms_platform_error_mm"] == pytest.approx(rms, rel=1e-9), law
        assert c["rms_ratio_to_bound"] == pytest.approx(rms / bound_rms, rel=1e-8), law
        assert c["rms_ratio_to_bound"] > 1, law  # no controller beats the bound
        assert f"{law} {rms / bound_rms:.3g} x" in " ".join(r.stdout.split())
    for stem in FIGURES:
        assert (out / f"{stem}.png").read_bytes()[:8] == PNG
        assert (out / f"{stem}.pdf").read_bytes()[:5] == b"%PDF-"
    text = " ".join(r.stdout.split())
    assert f"RMS platform error {bound_rms:.4g} mm" in text
    assert f"Solve_Succeeded after {res.stats['iterations']} iterations" in text
    assert "ocp.json" in text and r.stderr == ""


def test_a_users_files_survive_and_nothing_else_is_left(bound_run):
    r, out = bound_run
    assert r.returncode == 0, r.stderr
    assert (out / "thesis.tex").read_text() == "mine"
    names = {p.name for p in out.iterdir() if not p.name.startswith(".")}
    assert names == {"thesis.tex", "ocp.json"} | {f"{s}.{e}" for s in FIGURES
                                                  for e in ("png", "pdf")}
    assert not [p for p in out.iterdir() if "partial" in p.name or "old-" in p.name]


def test_a_users_file_of_the_commands_name_is_never_replaced(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "ocp.json").write_text("my notes")
    r = run("rrr-ocp", "bound", *SHORT, "--out", out)
    assert r.returncode == 2
    assert "ocp.json exists and is not the one rrr-ocp wrote" in one_line(r.stderr)
    assert _snapshot(out) == {"ocp.json": b"my notes"}


def test_limits_are_the_problems_and_a_problem_without_a_solution_changes_nothing(tmp_path):
    out = tmp_path / "o"
    r = run("rrr-ocp", "bound", *SHORT, "--limit", "v_max_V=0.5", "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    assert r.stdout == ""
    data = _strict(out / "ocp.json")
    assert data["inputs"]["limits"]["v_max_V"] == 0.5 == data["result"]["limits"]["v_max_V"]
    assert data["result"]["active"]["v_max_V"] > 0  # the limit shapes the solution
    assert data["metrics"]["max_voltage_V"] <= 0.5 + 1e-9
    (out / "mine.txt").write_text("m")
    before = _snapshot(out)
    # no voltage and no speed against case 2's load torques: infeasible
    r = run("rrr-ocp", "bound", *SHORT, "--limit", "v_max_V=1e-6",
            "--limit", "omega_max_rad_s=1e-6", "--out", out)
    assert r.returncode == 1
    line = one_line(r.stderr)
    assert line.startswith("rrr-ocp: no solution: ipopt ended with Infeasible_Problem_Detected")
    assert "v_max_V at" in line and "omega_max_rad_s at" in line
    assert "the output folder is as it was" in line
    assert r.stdout == ""
    assert _snapshot(out) == before
    assert not [p for p in out.iterdir() if "partial" in p.name or "old-" in p.name]


@pytest.mark.parametrize("args, fragment", [
    (["--limit", "v_max=3"], "--limit 'v_max=3': unknown limit 'v_max' (known: v_max_V"),
    (["--limit", "i_max_A=-1"], "--limit 'i_max_A=-1': i_max_A must be a positive"),
    (["--limit", "i_max_A=nan"], "--limit 'i_max_A=nan': i_max_A must be a positive"),
    (["--limit", "omega_max_rad_s=inf"], "--limit 'omega_max_rad_s=inf': omega_max_rad_s"),
    (["--limit", "v_max_V=abc"], "--limit 'v_max_V=abc': v_max_V must be a positive"),
    (["--limit", "v_max_V"], "--limit 'v_max_V': expected KEY=VALUE"),
    (["--limit", "v_max_V=1", "--limit", "v_max_V=2"], "v_max_V given twice"),
    (["--set", "duration_s=-1"], "duration_s = -1"),
    (["--set", "control.smc.KK=1"], "KK"),
    (["--set", "K"], "--set 'K': expected key=value"),
    (["--case", "9"], "--case '9'"),
    (["--case", "1,2"], "--case '1,2'"),
    (["--solver", "snopt"], "invalid choice: 'snopt'"),
])
def test_bad_input_is_one_line_naming_it_and_exit_2(tmp_path, args, fragment):
    r = run("rrr-ocp", "bound", *SHORT, *args, "--out", tmp_path / "o")
    assert r.returncode == 2, r.stderr
    assert fragment in one_line(r.stderr)
    assert not (tmp_path / "o").exists()


def test_the_command_needs_a_problem_and_says_which_are_missing(monkeypatch, tmp_path):
    r = run("rrr-ocp", "--out", tmp_path / "o")
    assert r.returncode == 2 and "PROBLEM" in one_line(r.stderr)
    h = run("rrr-ocp", "--help")
    assert h.returncode == 0
    text = " ".join(h.stdout.split())
    assert all(p in text for p in ("bound", "time-optimal", "p2p", "Exit status: 0 solved; 1"))
    monkeypatch.delattr(optimal, "time_optimal", raising=False)
    r = run("rrr-ocp", "time-optimal", "--out", tmp_path / "o")
    assert r.returncode == 1
    assert "rrr_analysis.optimal has no time_optimal" in one_line(r.stderr)
    assert not (tmp_path / "o").exists()


def test_importing_the_package_and_the_cli_loads_no_solver():
    import subprocess
    import sys

    code = ("import sys, rrr_analysis, rrr_analysis.cli, rrr_analysis.cli_ocp; "
            "print(sorted(m for m in ('casadi', 'rrr_analysis.optimal', 'matplotlib') "
            "if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       check=True)
    assert p.stdout.strip() == "[]"


# -- p2p's plumbing, on a stand-in for the library's point_to_point ------------------------

@pytest.fixture
def fake_p2p(monkeypatch, bound_direct):
    """A point_to_point that records its arguments and returns a real solution."""
    calls = []

    def point_to_point(start, goal, duration_s=None, objective="energy",
                       singularity_margin=None, limits=None):
        calls.append(dict(start=start, goal=goal, duration_s=duration_s,
                          objective=objective, singularity_margin=singularity_margin,
                          limits=limits))
        return bound_direct

    point_to_point.DEMO_START = (0.5, 0.35, 0.0)
    point_to_point.DEMO_GOAL = (0.52, 0.36, 0.1)
    monkeypatch.setattr(optimal, "point_to_point", point_to_point, raising=False)
    return point_to_point, calls


def test_p2p_passes_its_options_and_writes_no_error_figure(fake_p2p, tmp_path):
    fn, calls = fake_p2p
    out = tmp_path / "o"
    r = run("rrr-ocp", "p2p", "--start", "0.5,0.35,0", "--goal", "0.51,0.36,0.05",
            "--duration", "0.4", "--objective", "time", "--margin", "0.02",
            "--limit", "i_max_A=3", "--out", out)
    assert r.returncode == 0, r.stderr
    (call,) = calls
    assert call["start"] == (0.5, 0.35, 0.0) and call["goal"] == (0.51, 0.36, 0.05)
    assert (call["duration_s"], call["objective"], call["singularity_margin"]) == \
        (0.4, "time", 0.02)
    assert call["limits"] == pytest.approx({"v_max_V": 24.0, "i_max_A": 3.0,
                                            "omega_max_rad_s": 1047.1975511965977})
    data = _strict(out / "ocp.json")
    assert data["problem"] == "p2p" and data["inputs"]["goal"] == [0.51, 0.36, 0.05]
    assert "controllers" not in data
    assert {p.name for p in out.iterdir() if not p.name.startswith(".")} == \
        {"ocp.json", "voltages_currents.png", "voltages_currents.pdf", "path.png", "path.pdf"}
    assert "Point to point from [0.5, 0.35, 0.0] to [0.51, 0.36, 0.05]" in \
        " ".join(r.stdout.split())
    r = run("rrr-ocp", "p2p", "--out", tmp_path / "demo", "--quiet")  # the demonstration pair
    assert r.returncode == 0, r.stderr
    assert calls[-1]["start"] == fn.DEMO_START and calls[-1]["goal"] == fn.DEMO_GOAL


@pytest.mark.parametrize("args, fragment", [
    (["--start", "0.5,0.35"], "--start '0.5,0.35': expected x,y,phi"),
    (["--goal", "0.5,nan,0"], "--goal '0.5,nan,0': expected x,y,phi"),
    (["--goal", "5,5,0"], "--goal 5,5,0: chain 1 cannot reach"),
    (["--duration", "0"], "--duration 0.0: must be positive"),
    (["--margin", "-1"], "--margin -1.0: must be >= 0"),
    (["--solver", "fatrop"], "--solver fatrop: point_to_point takes no solver"),
    (["--set", "duration_s=1"], "point_to_point takes no plant"),
])
def test_p2p_bad_input_is_one_line(fake_p2p, tmp_path, args, fragment):
    r = run("rrr-ocp", "p2p", *args, "--out", tmp_path / "o")
    assert r.returncode == 2, r.stderr
    assert fragment in one_line(r.stderr)
    assert fake_p2p[1] == [] and not (tmp_path / "o").exists()


def test_p2p_without_a_demonstration_pair_asks_for_the_poses(fake_p2p, tmp_path,
                                                             monkeypatch):
    del fake_p2p[0].DEMO_START
    monkeypatch.delattr(optimal, "DEMO_START")  # nor in the package
    r = run("rrr-ocp", "p2p", "--out", tmp_path / "o")
    assert r.returncode == 2
    assert "--start: not given" in one_line(r.stderr)


def test_time_optimal_passes_the_cases_path_plant_and_options(monkeypatch, bound_direct,
                                                               tmp_path):
    calls = []

    def time_optimal(path, plant=None, limits=None, n_intervals=200, solver="ipopt"):
        calls.append(dict(path=path, plant=plant, limits=limits, n_intervals=n_intervals,
                          solver=solver))
        return bound_direct

    monkeypatch.setattr(optimal, "time_optimal", time_optimal, raising=False)
    r = run("rrr-ocp", "time-optimal", "--case", "1", "--intervals", "40", "--plant",
            "multibody", "--limit", "v_max_V=12", "--out", tmp_path / "o", "--quiet")
    assert r.returncode == 0, r.stderr
    (call,) = calls
    assert call["path"] == rrr.get_scenario(1).trajectory
    assert isinstance(call["plant"], rrr.MultibodyPlant)
    assert (call["n_intervals"], call["solver"], call["limits"]["v_max_V"]) == (40, "ipopt", 12)
    data = _strict(tmp_path / "o" / "ocp.json")
    assert data["inputs"]["plant"] == "multibody" and data["inputs"]["intervals"] == 40
    assert not (tmp_path / "o" / "error.png").exists()
    r = run("rrr-ocp", "time-optimal", "--intervals", "1", "--out", tmp_path / "p")
    assert r.returncode == 2 and "--intervals 1: must be >= 2" in one_line(r.stderr)
    assert len(calls) == 1 and not (tmp_path / "p").exists()


# -- the library's own time_optimal and point_to_point, once they are there ------------------

needs_time_optimal = pytest.mark.skipif(
    not hasattr(optimal, "time_optimal"),
    reason="rrr_analysis.optimal.time_optimal is not in this version yet")
needs_point_to_point = pytest.mark.skipif(
    not hasattr(optimal, "point_to_point"),
    reason="rrr_analysis.optimal.point_to_point is not in this version yet")


@needs_time_optimal
def test_time_optimal_writes_the_librarys_solution(tmp_path):
    out = tmp_path / "o"
    r = run("rrr-ocp", "time-optimal", "--intervals", "40", "--out", out)
    assert r.returncode == 0, r.stderr
    data = _strict(out / "ocp.json")
    sc = rrr.get_scenario(2)
    res = optimal.time_optimal(sc.trajectory, plant=rrr.make_plant("decoupled"),
                               limits=data["inputs"]["limits"], n_intervals=40)
    assert data["problem"] == "time-optimal" and data["inputs"]["intervals"] == 40
    assert data["result"]["duration_s"] == pytest.approx(res.duration_s, rel=1e-6)
    assert data["result"]["cost"] == pytest.approx(res.cost, rel=1e-6)
    assert (out / "path.png").read_bytes()[:8] == PNG
    assert not (out / "error.png").exists()
    assert f"{res.duration_s:.6g} s" in " ".join(r.stdout.split())


@needs_point_to_point
def test_point_to_point_writes_the_librarys_solution(tmp_path):
    import inspect

    out = tmp_path / "o"
    start, goal = (0.5, 0.35, 0.0), (0.52, 0.36, 0.0)
    r = run("rrr-ocp", "p2p", "--start", "0.5,0.35,0", "--goal", "0.52,0.36,0",
            "--duration", "0.5", "--out", out)
    assert r.returncode == 0, r.stderr
    data = _strict(out / "ocp.json")
    kwargs = {"duration_s": 0.5, "objective": "energy", "singularity_margin": None,
              "limits": data["inputs"]["limits"]}
    if "plant" in inspect.signature(optimal.point_to_point).parameters:
        kwargs["plant"] = rrr.make_plant("decoupled")
    res = optimal.point_to_point(start, goal, **kwargs)
    assert data["result"]["cost"] == pytest.approx(res.cost, rel=1e-6)
    assert np.allclose(res.pose[-1], goal, atol=1e-6)
    assert json.loads((out / "ocp.json").read_text())["inputs"]["start"] == list(start)
