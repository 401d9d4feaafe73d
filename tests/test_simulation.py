import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from rrr_analysis import kinematics as kin
from rrr_analysis.controllers import make_controller
from rrr_analysis.controllers.pidnn import PIDNN, PIDNNSettings
from rrr_analysis.params import RobotParams
from rrr_analysis.scenarios import get_case, get_scenario, reference_circle
from rrr_analysis.simulation import SimulationDivergedError, SimulationResult, simulate

PAPER = RobotParams.paper()


def test_smc_at_a_short_period_has_the_designed_error_dynamics():
    """e'' + (C + K) e' + C K e = 0: poles -C and -K (paper: C = 2, K = 10)."""
    r = simulate(1, "NONSYNC", dt_s=1e-4, duration_s=1.5)
    C, K = 2.0, 10.0
    e = r.tracking_error
    e0 = e[0]
    de0 = kin.actuator_trajectory(*reference_circle([0.0]))[1][0]  # starts at rest
    A = (de0 + K * e0) / (K - C)
    expected = A * np.exp(-C * r.t[:, None]) + (e0 - A) * np.exp(-K * r.t[:, None])
    # the neglected electrical lag (0.25 ms) and the 0.1 ms sampling cost < 1 %
    assert np.max(np.abs(e - expected)) < 0.01 * np.max(np.abs(e0))


def _smc_voltage_by_hand(m, C, K, th_r, dth_r, ddth_r, th, w):
    # eq. (12) with di/dt neglected, written out again
    sigma = (dth_r - w) + C * (th_r - th)
    return m.Ra * m.J / m.Kt * (ddth_r + C * dth_r + ((m.Ra * m.b + m.Kb * m.Kt) / (m.Ra * m.J)
                                                      - C) * w + K * sigma)


def test_sampled_loop_agrees_with_an_independent_fine_integration():
    r = simulate(2, "NONSYNC", duration_s=0.4)
    m = PAPER.motor
    t = r.t
    pose, vel, acc = reference_circle(t)
    th_r, dth_r, ddth_r = kin.actuator_trajectory(pose, vel, acc)
    x = np.concatenate([r.theta[0], np.zeros(6)])
    xs = [x]

    def motor(_, z, V, tau):
        w, i = z[3:6], z[6:9]
        return np.concatenate([w, (m.Kt * i - m.b * w - tau) / m.J,
                               (V - m.Ra * i - m.Kb * w) / m.La])

    for k in range(len(t) - 1):
        V = _smc_voltage_by_hand(m, 2.0, 10.0, th_r[k], dth_r[k], ddth_r[k], x[0:3], x[3:6])
        sol = solve_ivp(motor, (t[k], t[k + 1]), x, method="Radau", rtol=1e-11, atol=1e-13,
                        args=(V, r.disturbance[k]))
        x = sol.y[:, -1]
        xs.append(x)
    xs = np.array(xs)
    assert_allclose(r.theta, xs[:, 0:3], rtol=0, atol=1e-9)
    assert_allclose(r.current, xs[:, 6:9], rtol=0, atol=1e-9)


def test_one_pidnn_step_by_hand():
    s = PIDNNSettings(eps_min=-1.0, eps_max=1.0, output_gain_V=1.0)
    net = PIDNN(s)
    e = np.array([0.3, 0.1, -0.2])
    u, row = net.step(e)
    rec = PIDNN.unpack([row])
    rec = {k: v[0] for k, v in rec.items()}
    # actuator 1 (k = 0): m = 2, n = 3
    eps = np.array([0.3 - 0.1, 0.3 + 0.2])
    x = eps  # eq. (16) with [-1, 1]: in = eps
    a1 = a2 = a3 = 0.1 * x.sum()  # w_ij = 0.1; a1(t-1) = 0; a3 with in(t-1) = 0
    assert u[0] == pytest.approx(a1 + a2 + a3)
    # learning rate, eq. (34): S_j = sum_i w_i / w_ij = 30, K_j = 1, sign0 = +1
    p = eps.sum()
    q = p * np.sum(x**2)
    S, Kj = 30.0, 1.0
    eta = -np.sum(eps * Kj * S) / (np.sum((Kj * S) ** 2 * np.ones(2)) * q)
    assert rec["eta"][0] == pytest.approx(eta)
    d_eps = Kj * S * q * eta
    assert rec["pred_dV2"][0] == pytest.approx(np.sum(eps * d_eps + 0.5 * d_eps**2))
    # weights for t + 1, eq. (22)
    assert_allclose(net.W[0], 0.1 + eta * p * 1.0 * x[None, :] * np.ones((3, 1)))
    # second step with the updated weights: the integral neuron accumulates, the
    # derivative neuron differences against the previous weights and inputs
    W_new = np.array(net.W[0])
    u2, _ = net.step(e)
    expected = (W_new[0] @ x + a1) + W_new[1] @ x + (W_new[2] @ x - 0.1 * x.sum())
    assert u2[0] == pytest.approx(expected)


def test_learning_rate_makes_the_predicted_dV2_non_positive():
    r = simulate(2, "SYNC2")
    rec = r.internals
    assert rec["pred_dV2"].shape == (600, 3)
    scale = np.max(rec["V2"])
    assert np.max(rec["pred_dV2"]) <= 1e-12 * scale
    # and it is the minimum -A^2 / (2 B) of the quadratic in eta wherever eta was used
    Kj = 0.05
    A = np.sum(rec["eps"] * Kj * rec["S"], axis=2)
    B = np.sum((Kj * rec["S"]) ** 2, axis=2)
    used = rec["eta"] != 0
    assert_allclose(rec["pred_dV2"][used], (-(A**2) / (2 * B))[used], rtol=1e-8,
                    atol=1e-14 * scale)


def test_same_seed_same_bits_other_seed_differs():
    a = simulate(2, "SYNC2", duration_s=1.0, seed=3)
    b = simulate(2, "SYNC2", duration_s=1.0, seed=3)
    c = simulate(2, "SYNC2", duration_s=1.0, seed=4)
    assert np.array_equal(a.theta, b.theta) and np.array_equal(a.voltage, b.voltage)
    assert np.array_equal(a.internals["eta"], b.internals["eta"])
    assert not np.array_equal(a.disturbance, c.disturbance)


def test_overrides_reach_the_run():
    r = simulate(2, "NONSYNC", duration_s=0.5, dt_s=0.005,
                 **{"disturbance.amplitudes_Nm": [0.0, 0.0, 0.0],
                    "disturbance.noise_std_Nm": [0.0, 0.0, 0.0]})
    assert len(r.t) == 101 and np.all(r.disturbance == 0)
    stiff = simulate(1, "NONSYNC", duration_s=2.0, **{"control.smc.K": 40.0})
    base = simulate(1, "NONSYNC", duration_s=2.0)
    assert stiff.metrics()["final_platform_error_mm"] < base.metrics()["final_platform_error_mm"]


def test_case_registry_and_settings():
    c2, c4 = get_case("2"), get_case(4)
    assert c2.settings["disturbance"] is not None and c2.settings["plant"] == "decoupled"
    assert get_case(3).settings["plant"] == "multibody"
    assert c4.settings["mismatch"] == {"J": 1.2, "Kt": 0.8, "Ra": 1.2}
    assert get_case(1).settings["disturbance"] is None


@pytest.mark.parametrize("kwargs, fragment", [
    ({"case": 9}, "case 9"),
    ({"controller": "PID"}, "controller 'PID'"),
    ({"overrides": {"dtt_s": 0.1}}, "unknown setting 'dtt_s'"),
    ({"overrides": {"control.smc.KK": 1.0}}, "control.smc.KK"),
    ({"overrides": {"control.smc.K": -1.0}}, "control.smc.K = -1.0: must be > 0"),
    ({"overrides": {"control.smc.K": "abc"}}, "control.smc.K = 'abc': expected a number"),
    ({"overrides": {"seed": "x"}}, "seed = 'x': expected a whole number"),
    ({"overrides": {"seed": 1.5}}, "seed = 1.5: expected a whole number"),
    ({"overrides": {"dt_s": float("inf")}}, "dt_s = inf: must be finite"),
    ({"overrides": {"dt_s": 0.0}}, "dt_s = 0.0: must be > 0"),
    ({"overrides": {"duration_s": float("nan")}}, "duration_s = nan: must be finite"),
    ({"overrides": {"disturbance.amplitudes_Nm": [float("nan"), 0, 0]}},
     r"disturbance.amplitudes_Nm\[0\] = nan: must be finite"),
    ({"overrides": {"disturbance.frequencies_Hz": [1, -1, 0]}},
     r"disturbance.frequencies_Hz\[1\] = -1.0: must be >= 0"),
    ({"overrides": {"integrator": "euler"}}, "integrator = 'euler': unknown"),
    ({"overrides": {"substeps": -3}}, "substeps = -3: must be >= 1"),
    ({"overrides": {"smc_substeps": 0}}, "smc_substeps = 0: must be >= 1"),
    ({"overrides": {"mismatch.R": 2.0}}, "unknown setting 'mismatch.R'"),
    ({"overrides": {"mismatch.Kb": 0}}, "mismatch.Kb = 0.0: must be > 0"),
    ({"overrides": {"plant": "rigid"}}, "plant = 'rigid': unknown"),
    ({"overrides": {"initial_pose": [0.5, 0.35]}}, "initial_pose = \\[0.5, 0.35\\]: expected"),
    ({"overrides": {"disturbance.amplitudes_Nm": [1e-6]}}, "list of 3 numbers"),
    ({"overrides": {"disturbance.gain": 1.0}}, "disturbance.gain"),
    ({"overrides": {"control.pidnn.eps_min": 0.1}}, "eps_min < eps_max"),
    ({"overrides": {"control.v_max_V": True}}, "control.v_max_V = True: expected a number"),
    ({"overrides": {"duration_s": 1e-4}}, "shorter than one control period"),
])
def test_bad_arguments_are_named(kwargs, fragment):
    args = {"case": 2, "controller": "NONSYNC", "overrides": {}}
    args.update(kwargs)
    overrides = {"duration_s": 0.1, **args["overrides"]}
    with pytest.raises(ValueError, match=fragment.replace("(", r"\(")):
        simulate(args["case"], args["controller"], **overrides)


def test_divergence_is_a_named_error_with_time():
    """A volt per unit of network output diverges (the README): the error names the sample
    time and the reason, and its partial run is the run stopped one sample before."""
    over = {"control.pidnn.output_gain_V": 1.0}
    with pytest.raises(SimulationDivergedError) as err:
        simulate(2, "SYNC2", **over)
    e = err.value
    k = int(round(e.time_s / 0.01))
    assert 0 < k < 600 and e.time_s == pytest.approx(k * 0.01, abs=1e-12)
    assert str(e).startswith(f"simulation diverged at t = {e.time_s:g} s: ")
    assert "assemble no platform pose near the reference" in e.where
    short = simulate(2, "SYNC2", duration_s=(k - 1) * 0.01, **over)
    assert len(e.partial.t) == k
    for name in ("t", "theta", "pose", "current"):
        assert_allclose(getattr(e.partial, name), getattr(short, name), rtol=0, atol=0)
    assert_allclose(e.partial.voltage[:k - 1], short.voltage, rtol=0, atol=0)
    # diverging: the error at the last good sample is far beyond the initial 30 mm
    err_mm = np.linalg.norm(e.partial.pose[:, :2] - e.partial.pose_ref[:, :2], axis=1) * 1e3
    assert err_mm[-1] > 3 * err_mm[0]


def test_result_files_round_trip(tmp_path):
    r = simulate(2, "SYNC2", duration_s=0.5)
    r.to_npz(tmp_path / "r.npz")
    back = SimulationResult.from_npz(tmp_path / "r.npz")
    assert_allclose(back.pose, r.pose, atol=0)
    assert_allclose(back.internals["eta"], r.internals["eta"], atol=0)
    assert back.metrics() == r.metrics()
    assert back.settings["disturbance"]["frequencies_Hz"] == [0.5, 0.8, 1.3]
    r.to_csv(tmp_path / "r.csv")
    rows = (tmp_path / "r.csv").read_text().splitlines()
    assert rows[0].startswith("t,x_ref,x,") and len(rows) == len(r.t) + 1


def test_metrics_by_definition():
    r = simulate(1, "SYNC1", duration_s=3.0)
    m = r.metrics()
    err = np.linalg.norm(r.pose[:, :2] - r.pose_ref[:, :2], axis=1) * 1e3
    assert m["max_platform_error_mm"] == pytest.approx(err.max())
    assert m["rms_platform_error_mm"] == pytest.approx(np.sqrt(np.mean(err**2)))
    t_band = m["time_to_band_s"]
    k = int(round(t_band / 0.01))
    assert np.all(err[k:] < 1.0) and err[k - 1] >= 1.0
    # the initial pose is 30 mm from the reference start
    assert err[0] == pytest.approx(30.0, rel=1e-9)
    e = r.tracking_error
    assert_allclose(r.sync_error[:, 0], e[:, 0] - e[:, 1])
    assert m["max_voltage_V"] == pytest.approx(np.abs(r.voltage).max())


def test_decoupled_pose_is_the_forward_kinematics_of_the_angles():
    r = simulate(2, "NONSYNC", duration_s=0.5)
    assert_allclose(kin.inverse_kinematics(r.pose), np.angle(np.exp(1j * r.theta)), atol=1e-9)


def test_multibody_rk4_agrees_with_cvodes():
    a = simulate(3, "NONSYNC", duration_s=0.5)
    b = simulate(3, "NONSYNC", duration_s=0.5, integrator="cvodes")
    assert np.max(np.abs(a.pose - b.pose)) < 1e-6
    assert np.max(np.abs(a.theta - b.theta)) < 1e-6


def test_anti_windup_holds_the_integral_neuron():
    ctrl = make_controller("SYNC2", PAPER.motor, 0.01, {"v_max_V": 1e-6,
                                                         "pidnn": {"output_gain_V": 1.0}})
    z = np.zeros(3)
    for _ in range(5):
        v, parts = ctrl.step(np.array([0.1, -0.1, 0.0]), z, z, z, z, z)
    assert np.all(np.abs(v) <= 1e-6) and parts["saturated"][:2].all()
    # integration stops while the saturation holds in its direction
    a1 = np.array(ctrl.sync.a1)
    ctrl.step(np.array([0.1, -0.1, 0.0]), z, z, z, z, z)
    assert_allclose(np.array(ctrl.sync.a1)[:2], a1[:2])
    # without saturation it integrates
    free = make_controller("SYNC2", PAPER.motor, 0.01, {"pidnn": {"output_gain_V": 1.0}})
    for _ in range(2):
        free.step(np.array([0.1, -0.1, 0.0]), z, z, z, z, z)
    before = np.array(free.sync.a1)
    free.step(np.array([0.1, -0.1, 0.0]), z, z, z, z, z)
    assert np.all(np.abs(np.array(free.sync.a1)[:2] - before[:2]) > 0)


def test_fuzzy_pd_is_linear_near_zero_and_saturates():
    from rrr_analysis.controllers.anfis import FuzzyPD, FuzzySettings

    f = FuzzyPD(PAPER.motor, FuzzySettings())
    e, de = np.array([0.01, -0.02, 0.03]), np.array([0.1, 0.05, -0.2])
    assert_allclose(f.output(e, de), (e / 0.05 + de / 0.5) / 2, atol=1e-12)
    assert_allclose(f.output(np.array([1.0, -1.0, 0.0]), np.array([2.0, -2.0, 0.0])),
                    [1.0, -1.0, 0.0])


def test_anfis_gradient_step_matches_finite_differences():
    from rrr_analysis.controllers.anfis import ANFIS, ANFISSettings

    net = ANFIS(ANFISSettings(lr_premise=0.0))
    rng = np.random.default_rng(1)
    net.conseq = rng.normal(size=net.conseq.shape)
    e = np.array([0.02, -0.01, 0.03])
    x = np.clip((e[:, None] - e[[[1, 2], [2, 0], [0, 1]]]) / 0.05, -4, 4)

    def u_of(conseq):
        saved = net.conseq
        net.conseq = conseq
        out = np.sum(net._forward(x)[2] * net._forward(x)[3], axis=1)
        net.conseq = saved
        return out

    before = net.conseq.copy()
    net.step(e)
    g = -np.sum(x, axis=1)  # dE/du
    h = 1e-6
    for (k, r, c) in [(0, 1, 0), (1, 3, 2), (2, 0, 1)]:
        d = np.zeros_like(before)
        d[k, r, c] = h
        du = (u_of(before + d)[k] - u_of(before - d)[k]) / (2 * h)
        assert net.conseq[k, r, c] - before[k, r, c] == pytest.approx(-0.05 * g[k] * du,
                                                                      rel=1e-6)


def test_multirate_smc_equals_the_single_rate_loop_at_the_inner_period():
    """NONSYNC with the SMC 10 times per 1 ms period is the 0.1 ms single-rate loop."""
    a = simulate(1, "NONSYNC", dt_s=1e-3, duration_s=0.5, smc_substeps=10)
    b = simulate(1, "NONSYNC", dt_s=1e-4, duration_s=0.5)
    assert_allclose(a.theta, b.theta[::10], rtol=0, atol=1e-12)
    assert_allclose(a.pose, b.pose[::10], rtol=0, atol=1e-10)


def test_multirate_recovers_the_design_at_the_papers_period():
    single = simulate(1, "NONSYNC").metrics()
    multi = simulate(1, "NONSYNC", smc_substeps=50).metrics()
    assert single["time_to_band_s"] is None
    assert multi["time_to_band_s"] == pytest.approx(1.76, abs=0.1)  # e^-2t from 30 mm
    sync2 = simulate(2, "SYNC2", smc_substeps=10, duration_s=1.0)
    # the PIDNNC still runs once per 10 ms, on the joint errors of the control samples: a
    # network stepped by hand on those errors learns the same etas
    net = PIDNN(PIDNNSettings())
    e = sync2.theta_ref - sync2.theta
    eta = np.array([PIDNN.unpack([net.step(e[k])[1]])["eta"][0] for k in range(100)])
    assert np.count_nonzero(eta) > 100
    assert_allclose(sync2.internals["eta"], eta, rtol=1e-9, atol=0)
    with pytest.raises(ValueError, match="smc_substeps"):
        simulate(1, "NONSYNC", smc_substeps=0)


def test_a_run_too_large_for_memory_is_refused_before_allocating():
    from rrr_analysis.errors import RunTooLargeError
    from rrr_analysis.simulation import check_run_size

    with pytest.raises(RunTooLargeError, match=r"duration_s = 10000000.0 .* would need about "
                                               r"2.9 TB of memory"):
        simulate(1, "NONSYNC", duration_s=1e7)
    # the estimate is linear in the periods and compared with what is available
    assert check_run_size(0.01, 6.0, 1, available_bytes=10**9) == 600
    with pytest.raises(RunTooLargeError, match="smc_substeps = 50"):
        check_run_size(0.01, 600.0, 50, available_bytes=10**9)


def test_default_settings_rejects_unknown_keys_and_bad_values():
    from rrr_analysis.controllers import default_settings

    with pytest.raises(ValueError, match="KK"):
        default_settings({"smc": {"KK": 1}})
    with pytest.raises(ValueError, match="unknown controller setting group 'smcc'"):
        default_settings({"smcc": {"K": 1}})
    with pytest.raises(ValueError, match="didt"):
        default_settings({"smc": {"didt": "exact"}})
    assert default_settings({"smc": {"K": 20.0}})["smc"] == {**default_settings()["smc"],
                                                             "K": 20.0}


def test_every_setting_is_described_and_its_default_passes_its_own_check():
    from rrr_analysis.settings import SETTINGS, describe_settings

    text = describe_settings()
    for key, s in SETTINGS.items():
        if s.kind != "group":
            assert key in text
            assert s.check(s.default) == s.default or s.default is None
    # the case defaults are the table's defaults
    common = get_case(1).settings
    for key in ("dt_s", "duration_s", "plant", "seed", "smc_substeps", "integrator"):
        assert common[key] == SETTINGS[key].default


def _rotated_robot(alpha, centre=(0.5, 0.35)):
    """The paper's robot rotated by ``alpha`` about ``centre``: at the pose (centre, 0)
    every actuated angle is the unrotated one plus alpha."""
    import dataclasses

    from rrr_analysis.params import RobotParams

    p = RobotParams.paper()
    c, s = np.cos(alpha), np.sin(alpha)
    R = np.array([[c, -s], [s, c]])
    base = (p.geometry.base_array - centre) @ R.T + centre
    platform = p.geometry.platform_array @ R.T
    geometry = dataclasses.replace(p.geometry, base=base.tolist(), platform=platform.tolist())
    return dataclasses.replace(p, geometry=geometry)


def test_measured_joint_angles_are_exact_for_a_non_integer_gear_ratio_across_pi():
    """With N = 130.5 and a joint angle crossing +/-pi, the angle the controller reads must
    be the joint's own (unwrapping N theta by shaft turns jumps by 2 pi (N - round N) / N)."""
    from rrr_analysis import kinematics as kin

    p0 = _rotated_robot(0.0)
    theta0 = kin.inverse_kinematics(np.array([0.5, 0.35, 0.0]), p0)
    params = _rotated_robot(np.pi - theta0[0] - 0.02)  # theta_1 starts just below pi
    r = simulate(3, "NONSYNC", params, gear_ratio=130.5, duration_s=3.0,
                 disturbance=None)
    ik = kin.inverse_kinematics(r.pose, params)
    assert np.ptp(np.angle(np.exp(1j * r.theta[:, 0]))) > np.pi  # it does cross +/-pi
    turns = (r.theta - ik) / (2 * np.pi)
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)
    assert np.all(np.abs(np.diff(r.theta[:, 0])) < 0.05)  # continuous: no jump of 2 pi k


def _platform_run(err_mm, dt=0.1):
    """A SimulationResult whose platform error is ``err_mm`` (along x), all else zero."""
    err = np.asarray(err_mm, dtype=float) * 1e-3
    n = len(err) - 1
    pose = np.zeros((n + 1, 3))
    pose[:, 0] = err
    z3, zn = np.zeros((n + 1, 3)), np.zeros((n, 3))
    return SimulationResult("x", "NONSYNC", {}, np.arange(n + 1) * dt, z3, pose, z3, z3, z3, z3,
                            zn, zn, zn, zn, zn.astype(bool))


def test_max_platform_error_after_the_transient():
    # 30 mm at t = 0 (the initial offset), 5 mm at t = 0.9 s, then at most 2 mm from 1 s
    err = np.full(21, 0.5)
    err[0], err[9], err[10], err[15] = 30.0, 5.0, 2.0, 1.5
    m = _platform_run(err).metrics()
    assert m["max_platform_error_mm"] == pytest.approx(30.0)
    assert m["max_platform_error_after_transient_mm"] == pytest.approx(2.0)  # t = 1 s counts
    assert m["transient_s"] == 1.0
    m = _platform_run(err).metrics(transient_s=0.9)
    assert m["max_platform_error_after_transient_mm"] == pytest.approx(5.0)
    assert m["transient_s"] == 0.9
    assert _platform_run(err).metrics(transient_s=1.05)[
        "max_platform_error_after_transient_mm"] == pytest.approx(1.5)
    assert _platform_run(err).metrics(transient_s=0.0)[
        "max_platform_error_after_transient_mm"] == pytest.approx(30.0)
    # a run shorter than the transient has no such maximum
    assert _platform_run(err).metrics(transient_s=5.0)[
        "max_platform_error_after_transient_mm"] is None
    with pytest.raises(ValueError, match="transient_s"):
        _platform_run(err).metrics(transient_s=-1.0)


def test_mass_mismatch_scales_the_bodies_of_the_true_plant_only():
    import dataclasses

    from rrr_analysis.params import Masses, RobotParams
    from rrr_analysis.scenarios import Mismatch

    paper = RobotParams.paper()
    true = Mismatch(mass_link1=1.5, mass_platform=2.0).apply(paper)
    assert true.masses.link1 == 1.5 * paper.masses.link1
    assert true.masses.link2 == paper.masses.link2
    assert true.masses.platform == 2.0 * paper.masses.platform
    assert true.motor == paper.motor and true.geometry == paper.geometry
    # a default inertia follows its mass by its formula; a given one is scaled with it
    assert true.inertias()[2] == pytest.approx(2.0 * paper.inertias()[2], rel=1e-15)
    given = dataclasses.replace(paper, masses=Masses(platform_inertia=0.01))
    assert Mismatch(mass_platform=3.0).apply(given).masses.platform_inertia == \
        pytest.approx(0.03, rel=1e-15)
    assert Mismatch().apply(paper) == paper
    # the multibody plant feels them, the decoupled one (motors only) does not
    sc = get_scenario("1").replace(duration_s=0.5)
    heavy = {"mismatch.mass_platform": 3.0}
    for plant, differs in (("multibody", True), ("decoupled", False)):
        a = simulate(sc.replace(plant=plant), "NONSYNC")
        b = simulate(sc.replace(plant=plant, **heavy), "NONSYNC")
        assert (not np.array_equal(a.pose, b.pose)) == differs, plant


def test_metrics_names_every_metric_in_order():
    from rrr_analysis.simulation import LIST_METRICS, METRICS

    m = simulate(1, "NONSYNC", duration_s=0.5).metrics()
    assert tuple(m) == METRICS
    assert {k for k, v in m.items() if isinstance(v, list)} == set(LIST_METRICS)
