import dataclasses
import json

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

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


def _loop_response(loop, omega_rad_s, dt=None):
    """L = -F (sI - A)^-1 B at s = j omega, or the ZOH loop at z = exp(j omega dt)."""
    if dt is None:
        A, B, pts = loop.A, loop.B, 1j * np.asarray(omega_rad_s)
    else:
        (A, B), pts = motor_zoh_of(loop, dt), np.exp(1j * np.asarray(omega_rad_s) * dt)
    eye = np.eye(A.shape[0])
    return np.array([(-loop.F @ np.linalg.solve(p * eye - A, B))[0, 0] for p in pts])


def motor_zoh_of(loop, dt):
    import scipy.linalg

    n = loop.A.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n], big[:n, n:] = loop.A * dt, loop.B * dt
    e = scipy.linalg.expm(big)
    return e[:n, :n], e[:n, n:]


def _first_unstable_gain(abscissa, lo=1.0, hi=2.0):
    """Bisect the loop-gain factor k at which the closed loop of k L loses stability."""
    assert abscissa(lo) < 0 < abscissa(hi)
    return brentq(abscissa, lo, hi, xtol=1e-12, rtol=1e-12)


def test_gain_margin_is_where_the_loop_becomes_marginal():
    loop = S.smc_loop(PAPER.motor)
    a = S.loop_analysis(loop)
    m = a["margins"]
    gm = m["gain_margin"]
    k = _first_unstable_gain(
        lambda k: np.max(np.linalg.eigvals(loop.A + k * loop.B @ loop.F).real))
    assert gm == pytest.approx(k, rel=1e-6)
    assert m["gain_margin_dB"] == pytest.approx(20 * np.log10(k), rel=1e-6)
    # crossovers: |L| = 1 at the gain crossover, arg L = -180 deg at the phase crossover
    # (where |L| = 1 / gm); python-control returns them as (..., wpc, wgc, ...)
    L_gc, L_pc = _loop_response(loop, [m["gain_crossover_rad_s"], m["phase_crossover_rad_s"]])
    assert abs(L_gc) == pytest.approx(1.0, rel=1e-6)
    assert np.degrees(np.angle(-L_gc)) == pytest.approx(m["phase_margin_deg"], rel=1e-6)
    assert L_pc.real == pytest.approx(-1 / gm, rel=1e-6) and abs(L_pc.imag) < 1e-6
    # the reference step of the continuous loop is the design's
    assert a["step_info"]["settling_time_s"] == pytest.approx(
        a["step_info_design"]["settling_time_s"], rel=0.02)


def test_sampled_margins_are_those_of_the_open_sampled_loop():
    loop = S.smc_loop(PAPER.motor)
    dt = 0.01
    m = S.loop_analysis(loop, dt)["sampled_margins"]
    Ad, Bd = motor_zoh(PAPER.motor, dt)
    k = _first_unstable_gain(
        lambda k: np.max(np.abs(np.linalg.eigvals(Ad + k * Bd[:, :1] @ loop.F))) - 1)
    assert m["gain_margin"] == pytest.approx(k, rel=1e-6)
    L_gc, L_pc = _loop_response(loop, [m["gain_crossover_rad_s"], m["phase_crossover_rad_s"]],
                                dt)
    # python-control may interpolate a frequency response for discrete loops ('best'
    # method): crossovers to about 1e-4
    assert abs(L_gc) == pytest.approx(1.0, rel=1e-4)
    assert np.degrees(np.angle(-L_gc)) == pytest.approx(m["phase_margin_deg"], rel=1e-3)
    assert L_pc.real == pytest.approx(-1 / m["gain_margin"], rel=1e-4)
    assert abs(L_pc.imag) < 1e-4


def _test_loop(A, input_state, F):
    """An SMCLoop holding an arbitrary 3-state loop L = -F (sI - A)^-1 B (B the unit vector
    of ``input_state``), for loops with analytic margins."""
    B = np.zeros((3, 1))
    B[input_state, 0] = 1.0
    return S.SMCLoop(np.asarray(A, float), B, np.asarray(F, float), 1.0, 0.0, SMCSettings())


def test_classical_margins_and_crossovers_of_an_analytic_loop():
    # L = k / (s + 1)^3: phase crossover at sqrt(3) rad/s with |L| = k / 8; gain crossover
    # where (1 + w^2)^(3/2) = k
    k = 4.0
    loop = _test_loop([[-1, 1, 0], [0, -1, 1], [0, 0, -1]], 2, [[-k, 0, 0]])
    m = S.loop_analysis(loop)["margins"]
    w_gc = np.sqrt(k ** (2 / 3) - 1)
    assert m["phase_crossover_rad_s"] == pytest.approx(np.sqrt(3), rel=1e-9)
    assert m["gain_crossover_rad_s"] == pytest.approx(w_gc, rel=1e-9)
    assert m["gain_margin"] == pytest.approx(8 / k, rel=1e-9)
    assert m["gain_margin_dB"] == pytest.approx(20 * np.log10(8 / k), rel=1e-9)
    assert m["phase_margin_deg"] == pytest.approx(180 - 3 * np.degrees(np.arctan(w_gc)),
                                                  rel=1e-9)


@pytest.mark.parametrize("k", [0.5, 1.0, 4.0])
def test_disk_margin_of_an_analytic_loop(k):
    # L = k / (s (s + 1)).  The balanced disk of radius alpha perturbs L by factors
    # f = (1 + d alpha/2) / (1 - d alpha/2), |d| <= 1; f L = -1 needs
    # alpha = 2 |1 + L| / |1 - L|, smallest at w = sqrt(k): alpha = 2 / sqrt(4 k + 1)
    loop = _test_loop([[0, 1, 0], [0, -1, 0], [0, 0, -1]], 1, [[-k, 0, 0]])
    m = S.loop_analysis(loop)["margins"]
    alpha = 2 / np.sqrt(4 * k + 1)
    assert m["disk_margin"] == pytest.approx(alpha, rel=1e-4)
    g_lo, g_hi = (1 - alpha / 2) / (1 + alpha / 2), (1 + alpha / 2) / (1 - alpha / 2)
    assert_allclose(m["disk_gain_interval"], [g_lo, g_hi], rtol=2e-4)
    # python-control's disk gain margin is in dB (the larger of 1/g_lo and g_hi: equal here)
    assert m["disk_gain_margin_dB"] == pytest.approx(20 * np.log10(g_hi), rel=2e-4)
    # and its phase margin is the angle at which the disk boundary crosses |f| = 1
    assert m["disk_phase_margin_deg"] == pytest.approx(
        np.degrees(np.arccos((1 + g_lo * g_hi) / (g_lo + g_hi))), rel=2e-4)
    # the phase of k/(s(s+1)) never reaches -180 deg: no finite gain margin (python-control
    # reports inf, or a numerically infinite value)
    assert m["gain_margin"] is None or m["gain_margin"] > 1e12


def test_disk_margin_of_the_smc_loop_against_its_definition():
    loop = S.smc_loop(PAPER.motor)
    m = S.loop_analysis(loop)["margins"]
    omega = np.logspace(-2, 6, 20001)
    L = _loop_response(loop, omega)
    alpha = np.min(2 * np.abs(1 + L) / np.abs(1 - L))
    assert m["disk_margin"] == pytest.approx(alpha, rel=1e-3)
    # the disk's gain interval is tolerated by the true closed loop (the disk is inside
    # the region of destabilizing gains' complement), and it reaches the gain margin
    g_lo, g_hi = m["disk_gain_interval"]
    for g in (g_lo, 1.0, g_hi):
        assert np.max(np.linalg.eigvals(loop.A + g * loop.B @ loop.F).real) < 0
    assert g_hi <= m["gain_margin"]
    assert 20 * np.log10(g_hi) == pytest.approx(m["disk_gain_margin_dB"], rel=1e-6)


def _step_metrics(t, y, y_final):
    """Rise (10-90 %), 2 % settling time and overshoot (percent) of a sampled step."""
    rise = t[np.argmax(y >= 0.9 * y_final)] - t[np.argmax(y >= 0.1 * y_final)]
    outside = np.nonzero(np.abs(y / y_final - 1) >= 0.02)[0]
    settle = t[outside[-1] + 1] if outside.size else t[0]
    return rise, settle, max(0.0, 100 * (y.max() - y_final) / y_final)


def test_sampled_step_info_against_the_controller_in_the_loop():
    # the real SMC law and the ZOH motor, stepped by hand: theta_r = 1 rad from t = 0
    dt = 0.01
    info = S.loop_analysis(S.smc_loop(PAPER.motor), dt)["step_info_sampled"]
    smc = SMC(PAPER.motor, SMCSettings(), dt)
    Ad, Bd = motor_zoh(PAPER.motor, dt)
    x, one, zero = np.zeros(3), np.ones(1), np.zeros(1)
    theta = []
    for _ in range(3000):
        theta.append(x[0])
        V, _ = smc.voltage(one, zero, zero, x[:1], x[1:2], x[2:])
        x = Ad @ x + Bd[:, 0] * V[0]
    t, y = dt * np.arange(len(theta)), np.array(theta)
    assert y[-1] == pytest.approx(1.0, abs=1e-6)
    assert info["steady_state_value_rad"] == pytest.approx(1.0, rel=1e-9)
    rise, settle, overshoot = _step_metrics(t, y, 1.0)
    assert info["rise_time_s"] == pytest.approx(rise, abs=1.01 * dt)
    assert info["settling_time_s"] == pytest.approx(settle, abs=1.01 * dt)
    assert info["overshoot_percent"] == pytest.approx(overshoot, rel=1e-3)
    assert info["overshoot_percent"] > 10  # sampling at 0.01 s: no longer the design's 0 %


def _bisected_limits_flip(name, limit, dt, kind):
    """Stability just inside and just outside a limit, from the eigenvalues directly."""
    def stable(f):
        true = dataclasses.replace(PAPER.motor, **{name: getattr(PAPER.motor, name) * f})
        loop = S.smc_loop(PAPER.motor, true)
        if kind == "continuous":
            return np.max(np.linalg.eigvals(loop.A + loop.B @ loop.F).real) < 0
        Ad, Bd = motor_zoh(true, dt)
        return np.max(np.abs(np.linalg.eigvals(Ad + Bd[:, :1] @ loop.F))) < 1
    return stable(limit * (1 - 1e-3)), stable(limit * (1 + 1e-3))


def test_dt_threshold_is_where_the_deviation_reaches_the_tolerance():
    sw = S.dt_sweep(PAPER.motor, simulate_dts=(1e-3, 1e-2))
    dev = dict(zip(sw["dt_s"], sw["design_deviation"], strict=True))
    assert dev[1e-4] < 0.05 and dev[1e-2] > 0.5
    lost = sw["design_lost_beyond_dt_s"]
    assert not sw["design_within_tolerance_over_whole_range"]
    # golden value: 2.65e-4 s, between the grid points 2.5e-4 and 2.8e-4 s
    assert lost == pytest.approx(2.65e-4, rel=5e-3)
    loop = S.smc_loop(PAPER.motor)
    assert S.design_deviation(loop, lost) == pytest.approx(S.DESIGN_TOLERANCE, abs=1e-4)
    assert (S.design_deviation(loop, lost * (1 - 1e-3)) < S.DESIGN_TOLERANCE
            < S.design_deviation(loop, lost * (1 + 1e-3)))
    fine, coarse = sw["tracking"]
    assert coarse["final_platform_error_mm"] > 10 * fine["final_platform_error_mm"]


def test_dt_threshold_is_none_when_the_sweep_never_crosses():
    sw = S.dt_sweep(PAPER.motor, dts=np.logspace(-5, -4, 5), simulate_dts=())
    assert sw["design_lost_beyond_dt_s"] is None
    assert sw["design_within_tolerance_over_whole_range"]


@pytest.mark.parametrize("n", [9, 41])
def test_mismatch_limits_are_bisected_and_flip_stability(n):
    dt = 0.01
    mm = S.mismatch_sweep(PAPER, dt=dt, n=n)
    assert mm["J"]["range"][1] == pytest.approx(S.reflected_inertia_factor(PAPER))
    for name in ("J", "Kt", "Ra"):
        for kind in ("continuous", "sampled"):
            assert mm[name][f"{kind}_stable_limits"] == [None, None]
            assert mm[name][f"{kind}_all_stable"]
            assert mm[name][f"{kind}_stable_range"] == mm[name]["range"]
    kb = mm["Kb"]
    for kind in ("continuous", "sampled"):
        lower, upper = kb[f"{kind}_stable_limits"]
        # golden: a true Kb 1.8 % below the nominal destabilizes the loop, not any deficit
        assert lower == pytest.approx(0.982, abs=1e-3) and upper is None
        assert _bisected_limits_flip("Kb", lower, dt, kind) == (False, True)
        assert kb[f"{kind}_stable_range"] == [lower, 2.0]
        assert not kb[f"{kind}_all_stable"]
        assert kb[f"{kind}_boundaries"] == [lower]
    # the coarse and the fine sweep agree on the limit: it does not sit on a grid point
    assert kb["sampled_stable_limits"][0] == pytest.approx(0.98226, rel=2e-4)
    assert kb["continuous_stable_limits"][0] == pytest.approx(0.98222, rel=2e-4)
    points = {p["factor"]: p for p in kb["points"]}
    assert not points[min(points)]["sampled_stable"] and points[max(points)]["sampled_stable"]


@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_stability_limits_on_both_sides_and_an_unstable_nominal(sign):
    # margin < 0 between 0.5 and 3 (sign +1: stable around the nominal 1) or outside
    roots = np.array([0.5, 3.0])
    margin = lambda f: sign * (f - roots[0]) * (f - roots[1])  # noqa: E731
    factors = np.logspace(np.log10(0.2), np.log10(5.0), 9)
    out = S._stability_limits(margin, factors, [margin(f) for f in factors])
    assert_allclose(out["boundaries"], roots, rtol=S.LIMIT_RTOL)
    assert_allclose(out["stable_limits"], roots, rtol=S.LIMIT_RTOL)
    assert not out["all_stable"]
    if sign > 0:
        assert_allclose(out["stable_range"], roots, rtol=S.LIMIT_RTOL)
    else:
        assert out["stable_range"] is None
    # no boundary in the sweep: None limits, the whole range stable
    out = S._stability_limits(lambda f: -f, factors, -factors)
    assert out["stable_limits"] == [None, None] and out["all_stable"]
    assert out["stable_range"] == [0.2, pytest.approx(5.0)]


def test_a_back_emf_deficit_beyond_the_limit_diverges_in_simulation():
    with pytest.raises(SimulationDivergedError):
        simulate(1, "NONSYNC", mismatch={"Kb": 0.9})


def test_reflected_inertia_factor_definition():
    f = S.reflected_inertia_factor(PAPER, gear_ratio=130.0)
    f1 = S.reflected_inertia_factor(PAPER, gear_ratio=1.0)
    # (f - 1) scales as 1 / N^2
    assert (f1 - 1) == pytest.approx((f - 1) * 130.0**2, rel=1e-12)
    assert 2.0 < f < 2.5


def test_coupling_ratio_is_the_off_diagonal_over_the_diagonal_response_at_f_hertz():
    from rrr_analysis.dynamics import linearize, make_plant, trajectory_operating_point

    freqs = [0.1, 1.0, 10.0]
    c = S.coupling_along_trajectory(PAPER, n_points=3, freqs_hz=freqs)
    r = np.array(c["ratio"])  # (point, output i, input j, frequency)
    assert r.shape == (3, 3, 3, 3)
    assert_allclose(c["t_s"], [0.0, 2.0, 4.0])
    # recomputed at the second point: |G_ij(j 2 pi f)| / |G_ii(j 2 pi f)|, V_j -> theta_m,i
    plant = make_plant("multibody", PAPER)
    lin = linearize(plant, *trajectory_operating_point(plant, 2.0))
    outs = [plant.output_index(f"theta_m{k + 1}") for k in range(3)]
    A, B, C = lin.A, lin.B[:, :3], lin.C[outs, :]
    for f, w in zip(range(3), 2 * np.pi * np.array(freqs), strict=True):
        G = np.abs(C @ np.linalg.solve(1j * w * np.eye(len(A)) - A, B))
        assert_allclose(r[1, :, :, f], G / np.diag(G)[:, None], rtol=1e-6)
    off = r.copy()
    for i in range(3):
        off[:, i, i, :] = 0.0
    assert_allclose(c["max_offdiagonal_ratio"], off.max(axis=(0, 1, 2)), rtol=1e-12)
    assert np.all(off.max(axis=(0, 1, 2)) < 1.0)  # each motor drives its own angle most
    # above the drift terms, the coupling is inertial: a lighter mechanism couples less
    light = dataclasses.replace(PAPER, masses=dataclasses.replace(PAPER.masses, link1=0.08,
                                                                  link2=0.12, platform=0.15))
    c2 = S.coupling_along_trajectory(light, n_points=3, freqs_hz=freqs)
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
    # the JSON form holds these values, not just the keys
    d = report.to_dict()
    assert (d["case"], d["controller"], d["steps"]) == ("2", "SYNC2", 600)
    assert d["eta_min"] == pytest.approx(np.min(I["eta"]))
    assert d["eta_max"] == pytest.approx(np.max(I["eta"]))
    assert d["predicted_dV2_max"] == pytest.approx(np.max(I["pred_dV2"]))
    assert d["realized_nonpositive_fraction"] == report.realized_nonpositive_fraction
    assert d["guard_hits"] == dict(r.guard_hits) and d["ok"] is True


def test_lyapunov_only_for_sync2():
    with pytest.raises(ValueError, match="PIDNNC"):
        lyapunov_check(1, "NONSYNC")


def test_lyapunov_cli(tmp_path, capsys):
    rc = lyapunov_main(["--case", "1", "--json", "--out", str(tmp_path / "l")])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["case"] == "1" and data["predicted_nonpositive_fraction"] == 1.0
    assert _is_a_drawn_png(tmp_path / "l" / "lyapunov_case1.png")
    assert lyapunov_main(["--case", "7", "--out", str(tmp_path / "m")]) == 2
    with pytest.raises(SystemExit) as bad:  # argparse: one line, exit status 2
        lyapunov_main(["--case", "1", "--controller", "NONSYNC", "--out", str(tmp_path / "m")])
    assert bad.value.code == 2
    assert not (tmp_path / "m").exists()


def test_lyapunov_cli_reports_a_failed_prediction(tmp_path, monkeypatch, capsys):
    import rrr_analysis.analysis.lyapunov as L

    monkeypatch.setattr(L, "ROUNDING", -1.0)  # nothing counts as non-positive any more
    assert lyapunov_main(["--case", "1", "--out", str(tmp_path / "l")]) == 1


def _is_a_drawn_png(path):
    import matplotlib.image

    img = matplotlib.image.imread(path)
    return img.ndim == 3 and min(img.shape[:2]) > 100 and np.ptp(img[..., :3]) > 0.5


def test_smc_analysis_cli(tmp_path, capsys):
    out = tmp_path / "a"
    dt = 0.005
    assert smc_analysis_main(["--no-tracking", "--dt", str(dt), "--out", str(out)]) == 0
    loop = json.loads((out / "smc_summary.json").read_text())["loop"]
    # the summary's loop is the paper's motor under the SMC, sampled at --dt
    ref = S.smc_loop(PAPER.motor)
    eig = np.linalg.eigvals(ref.A + ref.B @ ref.F)
    got = np.array([complex(*p) for p in loop["continuous_poles_per_s"]])
    assert_allclose(np.sort_complex(got), np.sort_complex(eig), rtol=1e-9)
    assert_allclose(np.sort(loop["design_poles_per_s"]),
                    np.sort(eig[np.argsort(np.abs(eig))[:2]].real), rtol=5e-3)
    Ad, Bd = motor_zoh(PAPER.motor, dt)
    z = np.array([complex(*p) for p in loop["sampled_poles_z"]])
    assert loop["sampled_dt_s"] == dt
    assert_allclose(np.sort_complex(z), np.sort_complex(np.linalg.eigvals(Ad + Bd[:, :1] @ ref.F)),
                    rtol=1e-9)
    for name in ("poles", "loop_bode_nyquist", "dt_sweep", "mismatch", "coupling"):
        assert _is_a_drawn_png(out / f"{name}.png"), name
    assert "design intent lost beyond" in capsys.readouterr().out
    assert smc_analysis_main(["--dt", "0", "--out", str(tmp_path / "b")]) == 2


@pytest.mark.slow
def test_smc_analysis_cli_with_the_tracking_runs(tmp_path):
    out = tmp_path / "a"
    assert smc_analysis_main(["--out", str(out), "--quiet"]) == 0
    tracking = json.loads((out / "smc_summary.json").read_text())["dt_sweep"]["tracking"]
    errors = [r["final_platform_error_mm"] for r in tracking]
    assert errors == sorted(errors)  # coarser sampling, larger final error


def test_sampled_step_info_at_short_sample_times(monkeypatch):
    """python-control's own horizon is too short below about 0.2 ms (it fails inside
    step_info); the closed form y_k = C (I - Phi)^-1 (I - Phi^k) Gamma must agree with the
    simulated response, and the sampled step must approach the continuous one as dt -> 0."""
    loop = S.smc_loop(PAPER.motor)
    s = loop.settings
    Ad, Bd = S._zoh(loop.A, loop.B, 1e-4)
    refd = control.ss(Ad + Bd @ loop.F, Bd * loop.G * s.K * s.C, [[1.0, 0.0, 0.0]], 0, 1e-4)
    simulated = S._sampled_step_info(refd)
    monkeypatch.setattr(S, "_STEP_SAMPLES_MAX", 2000)
    closed_form = S._sampled_step_info(refd)
    horizon = 10.0 / 2.0  # ten slow time constants, s
    for key in ("RiseTime", "SettlingTime"):
        assert closed_form[key] == pytest.approx(simulated[key], abs=2 * horizon / 2000)
    assert closed_form["SteadyStateValue"] == pytest.approx(1.0, rel=1e-9)
    monkeypatch.undo()
    fine = S.loop_analysis(loop, 1e-6)
    for key in ("rise_time_s", "settling_time_s"):
        assert fine["step_info_sampled"][key] == pytest.approx(fine["step_info"][key],
                                                               rel=0.01)
    assert S.loop_analysis(loop, 2e-4)["step_info_sampled"]["overshoot_percent"] < 1.0
