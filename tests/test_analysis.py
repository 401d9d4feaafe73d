import dataclasses
import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_analysis.analysis import lyapunov_check
from rrr_analysis.analysis import smc as S
from rrr_analysis.analysis.lyapunov import sync_lyapunov
from rrr_analysis.cli import lyapunov_main, smc_analysis_main
from rrr_analysis.controllers.smc import SMC, SMCSettings
from rrr_analysis.dynamics import motor_zoh
from rrr_analysis.params import RobotParams
from rrr_analysis.simulation import SimulationDivergedError, simulate

PAPER = RobotParams.paper()


def test_continuous_loop_has_the_design_poles():
    loop = S.smc_loop(PAPER.motor)
    p = S.closed_loop_poles(loop)
    # slow poles -C, -K to within the neglected electrical lag; a fast electrical pole
    assert_allclose(np.sort(p[:2].real), [-10.0, -2.0], rtol=5e-3)
    assert p[2].real < -1000


def test_sampled_loop_matrix_is_the_controller_and_the_zoh_plant():
    loop = S.smc_loop(PAPER.motor)
    dt = 0.01
    Phi = S._discrete(loop, dt)
    smc = SMC(PAPER.motor, SMCSettings(), dt)
    Ad, Bd = motor_zoh(PAPER.motor, dt)
    rng = np.random.default_rng(0)
    z = np.zeros(1)
    for _ in range(3):
        x = rng.normal(size=3) * [0.1, 1.0, 0.5]
        V, _ = smc.voltage(z, z, z, x[:1], x[1:2], x[2:])
        assert_allclose(Phi @ x, Ad @ x + Bd[:, 0] * V[0], rtol=1e-12, atol=1e-14)


def test_gain_margin_is_where_the_loop_becomes_marginal():
    loop = S.smc_loop(PAPER.motor)
    a = S.loop_analysis(loop)
    gm = a["margins"]["gain_margin"]
    for k, sign in ((gm * 0.999, -1), (gm * 1.001, 1)):
        eig = np.linalg.eigvals(loop.A + k * loop.B @ loop.F)
        assert np.sign(np.max(eig.real)) == sign
    # the reference step of the continuous loop is the design's
    assert a["step_info"]["SettlingTime"] == pytest.approx(
        a["step_info_design"]["SettlingTime"], rel=0.02)


def test_sampling_loses_the_design_and_the_simulation_agrees():
    sw = S.dt_sweep(PAPER.motor, simulate_dts=(1e-3, 1e-2))
    dev = dict(zip(sw["dt_s"], sw["design_deviation"], strict=True))
    assert dev[1e-4] < 0.05 and dev[1e-2] > 0.5
    lost = sw["design_lost_beyond_dt_s"]
    assert 1e-4 < lost < 1e-2
    # just below the threshold the deviation is within the tolerance
    below = max(d for d in sw["dt_s"] if d < lost)
    assert dev[below] <= S.DESIGN_TOLERANCE < dev[lost]
    fine, coarse = sw["tracking"]
    assert coarse["final_platform_error_mm"] > 10 * fine["final_platform_error_mm"]


def test_mismatch_sweep_and_the_back_emf_instability():
    mm = S.mismatch_sweep(PAPER, n=9)
    assert mm["J"]["range"][1] == pytest.approx(S.reflected_inertia_factor(PAPER))
    assert mm["J"]["sampled_stable_range"] == mm["J"]["range"]
    # the law cancels the back-EMF with the nominal Kb: a smaller true Kb destabilizes it
    kb = {p["factor"]: p["sampled_stable"] for p in mm["Kb"]["points"]}
    assert not kb[min(kb)] and kb[max(kb)]
    with pytest.raises(SimulationDivergedError):
        simulate(1, "NONSYNC", mismatch={"Kb": 0.9})


def test_reflected_inertia_factor_definition():
    f = S.reflected_inertia_factor(PAPER, gear_ratio=130.0)
    f1 = S.reflected_inertia_factor(PAPER, gear_ratio=1.0)
    # (f - 1) scales as 1 / N^2
    assert (f1 - 1) == pytest.approx((f - 1) * 130.0**2, rel=1e-12)
    assert 2.0 < f < 2.5


def test_coupling_ratios():
    c = S.coupling_along_trajectory(PAPER, n_points=3, freqs_hz=[0.1, 1.0, 10.0])
    r = np.array(c["ratio"])
    assert r.shape == (3, 3, 3, 3)
    for i in range(3):
        assert_allclose(r[:, i, i, :], 1.0)
    assert np.all(np.array(c["max_offdiagonal_ratio"]) > 0)
    # above the drift terms, the coupling is inertial: a lighter mechanism couples less
    light = dataclasses.replace(PAPER, masses=dataclasses.replace(PAPER.masses, link1=0.08,
                                                                  link2=0.12, platform=0.15))
    c2 = S.coupling_along_trajectory(light, n_points=3, freqs_hz=[0.1, 1.0, 10.0])
    assert c2["max_offdiagonal_ratio"][2] < 0.5 * c["max_offdiagonal_ratio"][2]


def test_lyapunov_report_against_its_definition():
    report, r = lyapunov_check(2)
    I = r.internals  # noqa: E741
    assert report.steps == 600 and report.ok
    assert report.predicted_dV2_max == pytest.approx(np.max(I["pred_dV2"]))
    V2 = I["V2"]
    realized = V2[1:] - V2[:-1]
    assert_allclose(I["realized_dV2"], realized)
    # judged on V2(k+2) - V2(k+1), the first difference eta(k) can change (V2 at the last
    # sample from the tracking errors)
    full = np.vstack([V2, sync_lyapunov(r.tracking_error)[-1:]])
    tol = 1e-10 * np.maximum(full[1:-1], np.finfo(float).tiny)
    assert report.realized_nonpositive_fraction == pytest.approx(
        np.mean(full[2:] - full[1:-1] <= tol))
    lo, hi = I["eta_interval"][..., 0], I["eta_interval"][..., 1]
    assert np.all((I["eta"] >= lo) & (I["eta"] <= hi))
    # eq. (34) sits in the middle of its admissible interval
    assert report.eta_interval_position_mean == pytest.approx(0.5)
    assert report.guard_hits["w_small"] > 0
    d = report.to_dict()
    for key in ("case", "controller", "steps", "predicted_dV2_max",
                "predicted_nonpositive_fraction", "realized_nonpositive_fraction", "eta_min",
                "eta_max", "guard_hits"):
        assert key in d


def test_lyapunov_only_for_sync2():
    with pytest.raises(ValueError, match="PIDNNC"):
        lyapunov_check(1, "NONSYNC")


def test_lyapunov_cli(tmp_path, capsys):
    rc = lyapunov_main(["--case", "1", "--json", "--out", str(tmp_path / "l")])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["case"] == "1" and data["predicted_nonpositive_fraction"] == 1.0
    assert (tmp_path / "l" / "lyapunov_case1.png").stat().st_size > 0
    assert lyapunov_main(["--case", "7", "--out", str(tmp_path / "m")]) == 2
    assert lyapunov_main(["--case", "1", "--controller", "NONSYNC",
                          "--out", str(tmp_path / "m")]) == 2
    assert not (tmp_path / "m").exists()


def test_lyapunov_cli_reports_a_failed_prediction(tmp_path, monkeypatch, capsys):
    import rrr_analysis.analysis.lyapunov as L

    monkeypatch.setattr(L, "ROUNDING", -1.0)  # nothing counts as non-positive any more
    assert lyapunov_main(["--case", "1", "--out", str(tmp_path / "l")]) == 1


def test_smc_analysis_cli(tmp_path, capsys):
    out = tmp_path / "a"
    assert smc_analysis_main(["--no-tracking", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["loop"]["design_poles"] == [-2.0, -10.0]
    for name in ("poles", "loop_bode_nyquist", "dt_sweep", "mismatch", "coupling"):
        assert (out / f"{name}.png").stat().st_size > 0
    assert "design intent lost beyond" in capsys.readouterr().out
    assert smc_analysis_main(["--dt", "0", "--out", str(tmp_path / "b")]) == 2


@pytest.mark.slow
def test_smc_analysis_cli_with_the_tracking_runs(tmp_path):
    out = tmp_path / "a"
    assert smc_analysis_main(["--out", str(out), "--quiet"]) == 0
    tracking = json.loads((out / "summary.json").read_text())["dt_sweep"]["tracking"]
    errors = [r["final_platform_error_mm"] for r in tracking]
    assert errors == sorted(errors)  # coarser sampling, larger final error
