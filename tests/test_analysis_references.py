"""The SMC loop analysis against independent references.

Everything the package reports here (sampled margins, disk margins, the sampled step, the
design poles, the mismatch limits) is recomputed in the test from its definition with
numpy / scipy: the ZOH by the matrix exponential of the augmented matrix, the loop's
frequency response by solving (p I - A) x = B, margins as the gain factor at which the
closed loop's eigenvalues leave the stable region, the disk margin from the sensitivity,
the step metrics from the simulated difference equation.
"""

import dataclasses

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from rrr_analysis.analysis import smc as S
from rrr_analysis.controllers.smc import SMCSettings
from rrr_analysis.params import RobotParams

PAPER = RobotParams.paper()


# -- independent references ---------------------------------------------------------------

def _zoh(A, B, dt):
    """Zero-order-hold sampling by the exponential of [[A, B], [0, 0]] dt."""
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = A * dt, B * dt
    e = scipy.linalg.expm(big)
    return e[:n, :n], e[:n, n:]


def _open_loop(loop, omega, dt=None):
    """L = -F (p I - A)^-1 B at p = j omega (continuous) or p = exp(j omega dt) (ZOH)."""
    A, B = (loop.A, loop.B) if dt is None else _zoh(loop.A, loop.B, dt)
    pts = 1j * np.asarray(omega) if dt is None else np.exp(1j * np.asarray(omega) * dt)
    M = pts[:, None, None] * np.eye(len(A)) - A
    return -(loop.F @ np.linalg.solve(M, np.broadcast_to(B, (len(pts), *B.shape))))[:, 0, 0]


def _instability(loop, k, dt=None, zoh=None):
    """< 0 when the closed loop of the open loop scaled by k is stable: the spectral
    abscissa of A + k B F, or the spectral radius - 1 of Ad + k Bd F."""
    if dt is None:
        return np.max(np.linalg.eigvals(loop.A + k * loop.B @ loop.F).real)
    Ad, Bd = zoh or _zoh(loop.A, loop.B, dt)
    return np.max(np.abs(np.linalg.eigvals(Ad + k * Bd @ loop.F))) - 1.0


def _first_unstable_gain(loop, dt=None, k_max=100.0):
    """The smallest factor k > 1 that makes the closed loop of k L unstable, bisected."""
    zoh = None if dt is None else _zoh(loop.A, loop.B, dt)
    ks = np.geomspace(1.0, k_max, 400)
    bad = np.array([_instability(loop, k, dt, zoh) for k in ks]) >= 0
    assert not bad[0] and bad.any()
    j = int(np.argmax(bad))
    return brentq(lambda k: _instability(loop, k, dt, zoh), ks[j - 1], ks[j], xtol=1e-14,
                  rtol=1e-13)


def _roots(fn, grid):
    """Every sign change of the vectorized fn on the grid, refined by Brent's method."""
    v = fn(grid)
    idx = np.nonzero(np.sign(v[:-1]) != np.sign(v[1:]))[0]
    return [brentq(lambda w: fn(np.array([w]))[0], grid[i], grid[i + 1], xtol=1e-14,
                   rtol=1e-13) for i in idx]


def _analytic_loop(k=1.0):
    """L(s) = k / (s (s + 1)) as an SMCLoop (a third, decoupled state at -1): its continuous
    gain margin is infinite, the sampled one finite."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    B = np.array([[0.0], [1.0], [0.0]])
    return S.SMCLoop(A, B, np.array([[-k, 0.0, 0.0]]), 1.0, 0.0, SMCSettings())


SAMPLED_CASES = [pytest.param(S.smc_loop(PAPER.motor), 0.01, id="smc-10ms"),
                 pytest.param(_analytic_loop(), 0.5, id="k/(s(s+1))-0.5s")]


# -- sampled margins ------------------------------------------------------------------------

@pytest.mark.parametrize("loop, dt", SAMPLED_CASES)
def test_sampled_gain_margin_is_where_the_sampled_closed_loop_leaves_the_unit_circle(loop, dt):
    m = S.loop_analysis(loop, dt)["sampled_margins"]
    k = _first_unstable_gain(loop, dt)
    # python-control's frequency-response method for discrete loops: to about 1e-6
    assert m["gain_margin"] == pytest.approx(k, rel=1e-6)
    assert m["gain_margin_dB"] == pytest.approx(20 * np.log10(k), rel=1e-5)
    # the gain margin is read where the sampled loop's phase is -180 deg, below Nyquist
    w_pc = [w for w in _roots(lambda w: _open_loop(loop, w, dt).imag,
                              np.linspace(1e-3, np.pi / dt * (1 - 1e-6), 4000))
            if _open_loop(loop, [w], dt)[0].real < 0]
    assert m["phase_crossover_rad_s"] == pytest.approx(w_pc[0], rel=1e-4)
    assert -1 / _open_loop(loop, [w_pc[0]], dt)[0].real == pytest.approx(k, rel=1e-6)


def test_sampled_margins_are_not_the_continuous_ones():
    # sampling adds phase lag: the k / (s (s + 1)) loop has no continuous gain margin but a
    # finite sampled one, and the SMC loop's phase crossover moves from 4.5 to 1.7 rad/s
    a = S.loop_analysis(_analytic_loop(), 0.5)
    assert a["margins"]["gain_margin"] is None or a["margins"]["gain_margin"] > 1e12
    assert a["sampled_margins"]["gain_margin"] < 10
    smc = S.loop_analysis(S.smc_loop(PAPER.motor), 0.01)
    w_c = _roots(lambda w: _open_loop(S.smc_loop(PAPER.motor), w).imag,
                 np.geomspace(1e-2, 1e3, 4000))
    assert smc["margins"]["phase_crossover_rad_s"] == pytest.approx(w_c[0], rel=1e-6)
    assert smc["sampled_margins"]["phase_crossover_rad_s"] < 0.5 * w_c[0]


@pytest.mark.parametrize("loop, dt", SAMPLED_CASES)
def test_sampled_phase_margin_is_read_where_the_sampled_loop_gain_is_one(loop, dt):
    m = S.loop_analysis(loop, dt)["sampled_margins"]
    crossings = _roots(lambda w: np.abs(_open_loop(loop, w, dt)) - 1.0,
                       np.geomspace(1e-4, np.pi / dt * (1 - 1e-6), 4000))
    pm = [180.0 + np.degrees(np.angle(_open_loop(loop, [w], dt)[0])) for w in crossings]
    j = int(np.argmin(pm))
    # python-control falls back on an interpolated frequency response for the SMC loop,
    # whose |L| is flat near the crossover: to 2e-3 there (the continuous loop's phase
    # margin, 10.80 deg, is 5e-3 away from the sampled 10.75 deg); exact for the other
    rtol = 2e-3 if loop.beta else 1e-8
    assert m["gain_crossover_rad_s"] == pytest.approx(crossings[j], rel=rtol)
    assert m["phase_margin_deg"] == pytest.approx(pm[j], rel=rtol)
    assert abs(_open_loop(loop, [m["gain_crossover_rad_s"]], dt)[0]) == pytest.approx(
        1.0, rel=1e-4)


# -- disk margins ---------------------------------------------------------------------------

def _balanced_disk_margin(loop, omega):
    """alpha = 1 / max_w |S + (sigma - 1) / 2| with skew sigma = 0 (Seiler, Packard and
    Gahinet 2020, eq. 8), S = 1 / (1 + L)."""
    S_ = 1.0 / (1.0 + _open_loop(loop, omega))
    return 1.0 / np.max(np.abs(S_ - 0.5))


@pytest.mark.parametrize("loop", [
    pytest.param(S.smc_loop(PAPER.motor), id="smc"),
    pytest.param(_analytic_loop(4.0), id="4/(s(s+1))"),
    pytest.param(S.smc_loop(PAPER.motor, settings=SMCSettings(K=7.0, C=3.0)), id="smc-K7-C3")])
def test_disk_margin_is_the_inverse_peak_of_the_shifted_sensitivity(loop):
    m = S.loop_analysis(loop)["margins"]
    alpha = _balanced_disk_margin(loop, np.geomspace(1e-2, 1e6, 40001))
    assert m["disk_margin"] == pytest.approx(alpha, rel=1e-3)
    # the balanced disk's real-axis intercepts: gain factors (1 -+ alpha/2) / (1 +- alpha/2)
    g_lo, g_hi = m["disk_gain_interval"]
    assert g_lo == pytest.approx((2 - alpha) / (2 + alpha), rel=1e-3)
    assert g_hi == pytest.approx((2 + alpha) / (2 - alpha), rel=1e-3)
    assert m["disk_gain_margin_dB"] == pytest.approx(20 * np.log10(g_hi), rel=1e-3)
    # and its phase margin: the largest phase of a unit-modulus factor in the disk
    assert m["disk_phase_margin_deg"] == pytest.approx(np.degrees(2 * np.arctan(alpha / 2)),
                                                       rel=1e-3)
    # a disk margin guarantees the closed loop for every gain factor in the interval
    if alpha < 2:
        for g in np.linspace(g_lo, g_hi, 7):
            assert _instability(loop, g) < 0


def test_a_disk_margin_of_two_or_more_has_no_upper_gain_limit():
    # L = 1 / (s + 1): |1 + L| >= |1 - L| at every frequency, so alpha >= 2 (-> 2 as w ->
    # inf) and the disk is a half-plane: no upper gain factor, a lower one <= 0
    A = np.diag([-1.0, -2.0, -3.0])
    B = np.array([[1.0], [0.0], [0.0]])
    loop = S.SMCLoop(A, B, np.array([[-1.0, 0.0, 0.0]]), 1.0, 0.0, SMCSettings())
    m = S.loop_analysis(loop)["margins"]
    alpha = _balanced_disk_margin(loop, np.geomspace(1e-2, 1e6, 2001))
    assert alpha >= 2 and m["disk_margin"] == pytest.approx(alpha, rel=1e-6)
    g_lo, g_hi = m["disk_gain_interval"]
    assert g_hi is None
    assert g_lo == pytest.approx((2 - alpha) / (2 + alpha), abs=1e-9) and g_lo <= 0


# -- the sampled step -----------------------------------------------------------------------

def _step_by_hand(loop, dt, t_end):
    """theta after theta_r steps to 1 rad (r = K C): x[k+1] = Phi x[k] + Gamma."""
    s = loop.settings
    Ad, Bd = _zoh(loop.A, loop.B, dt)
    Phi, Gam = Ad + Bd @ loop.F, Bd[:, 0] * loop.G * s.K * s.C
    x, y = np.zeros(3), []
    for _ in range(int(round(t_end / dt)) + 1):
        y.append(x[0])
        x = Phi @ x + Gam
    y_final = np.linalg.solve(np.eye(3) - Phi, Gam)[0]
    return dt * np.arange(len(y)), np.array(y), y_final


def _metrics(t, y, y_final):
    """10-90 % rise time, 2 % settling time (the first sample after the last one outside
    the band) and percent overshoot."""
    rise = t[np.argmax(y >= 0.9 * y_final)] - t[np.argmax(y >= 0.1 * y_final)]
    outside = np.nonzero(np.abs(y - y_final) >= 0.02 * abs(y_final))[0]
    settle = t[outside[-1] + 1]
    return rise, settle, max(0.0, 100 * (y.max() - y_final) / y_final)


@pytest.mark.parametrize("dt", [0.01, 0.002])
def test_sampled_step_info_from_the_difference_equation(dt):
    loop = S.smc_loop(PAPER.motor)
    info = S.loop_analysis(loop, dt)["step_info_sampled"]
    t, y, y_final = _step_by_hand(loop, dt, 20.0)
    rise, settle, overshoot = _metrics(t, y, y_final)
    assert info["steady_state_value_rad"] == pytest.approx(y_final, rel=1e-9)
    # the same samples: the times agree to well within one sample
    assert info["rise_time_s"] == pytest.approx(rise, abs=0.25 * dt)
    assert info["settling_time_s"] == pytest.approx(settle, abs=0.25 * dt)
    assert info["overshoot_percent"] == pytest.approx(overshoot, rel=1e-6, abs=1e-9)


def _slowest_rate(loop, dt):
    """Slowest decay rate of the sampled closed loop, -ln|z| / dt [1/s]."""
    Ad, Bd = _zoh(loop.A, loop.B, dt)
    return np.min(-np.log(np.abs(np.linalg.eigvals(Ad + Bd @ loop.F))) / dt)


@pytest.mark.parametrize("dt, samples_max", [(0.01, "n - 1"), (0.002, 500)])
def test_sampled_step_info_in_closed_form_matches_the_difference_equation(
        monkeypatch, dt, samples_max):
    # a horizon (ten slow time constants) of more than _STEP_SAMPLES_MAX samples is evaluated
    # in closed form on that many samples of it: just past the limit on the very samples
    # up to half the horizon (one in n is skipped after it), far past it on a coarse grid
    loop = S.smc_loop(PAPER.motor)
    n = int(np.ceil(10.0 / _slowest_rate(loop, dt) / dt))
    limit = n - 1 if samples_max == "n - 1" else samples_max
    monkeypatch.setattr(S, "_STEP_SAMPLES_MAX", limit)
    info = S.loop_analysis(loop, dt)["step_info_sampled"]
    t, y, y_final = _step_by_hand(loop, dt, 20.0)
    rise, settle, overshoot = _metrics(t, y, y_final)
    tol = 0.25 * dt if samples_max == "n - 1" else 2 * n * dt / limit
    assert info["rise_time_s"] == pytest.approx(rise, abs=tol)
    assert info["settling_time_s"] == pytest.approx(settle, abs=tol)
    assert info["steady_state_value_rad"] == pytest.approx(y_final, rel=1e-9)
    if samples_max == "n - 1":  # the response is settled before the skipped sample
        assert settle < 0.5 * n * dt
        assert info["overshoot_percent"] == pytest.approx(overshoot, rel=1e-6)


# -- design poles and the closed loop that is built ----------------------------------------

def _motor_state_matrices(m):
    """Eqs. (5)-(6) on (theta, w, i): J w' = -b w + Kt i, La i' = -Kb w - Ra i + V."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, -m.b / m.J, m.Kt / m.J],
                  [0.0, -m.Kb / m.La, -m.Ra / m.La]])
    return A, np.array([[0.0], [0.0], [1.0 / m.La]])


@pytest.mark.parametrize("K, C", [(10.0, 2.0), (7.0, 3.0), (4.0, 0.5)])
def test_design_poles_are_the_slow_poles_of_the_continuous_loop_built(K, C):
    settings = SMCSettings(K=K, C=C)
    # a motor with a negligible electrical lag: the slow closed-loop poles are then -C, -K
    # exactly (the law neglects di/dt); with Table 1's La they are off by the lag only
    for motor, rtol in ((dataclasses.replace(PAPER.motor, La=1e-9), 1e-5),
                        (PAPER.motor, 5e-3)):
        loop = S.smc_loop(motor, settings=settings)
        A, B = _motor_state_matrices(motor)
        assert_allclose(loop.A, A, rtol=1e-12)
        assert_allclose(loop.B, B, rtol=1e-12)
        eig = np.linalg.eigvals(A + B @ loop.F)
        slow = np.sort(eig[np.argsort(np.abs(eig))[:2]].real)
        assert np.all(np.abs(eig[np.argsort(np.abs(eig))[:2]].imag) < 1e-9)
        a = S.loop_analysis(loop)
        assert_allclose(np.sort(a["design_poles_per_s"]), slow, rtol=rtol)
        assert_allclose(slow, np.sort([-K, -C]), rtol=rtol)
        assert a["continuous_design_deviation"] == pytest.approx(
            np.max(np.abs(slow - np.sort([-K, -C])) / np.sort([K, C])[::-1]), rel=1e-6,
            abs=1e-12)


def test_sampled_poles_are_the_logarithms_of_the_sampled_closed_loop_eigenvalues():
    loop, dt = S.smc_loop(PAPER.motor), 0.01
    Ad, Bd = _zoh(loop.A, loop.B, dt)
    z = np.linalg.eigvals(Ad + Bd @ loop.F)
    p = S.closed_loop_poles(loop, dt)
    assert_allclose(np.sort_complex(np.exp(p * dt)), np.sort_complex(z), rtol=1e-9)
    a = S.loop_analysis(loop, dt)
    got = np.array([complex(*q) for q in a["sampled_poles_z"]])
    assert_allclose(np.sort_complex(got), np.sort_complex(z), rtol=1e-9)
    # di/dt measured: V = F x + G beta (i_k - i_{k-1}) / dt, so a fourth state i_{k-1}
    g = loop.G * loop.beta / dt
    e_i = np.array([[0.0, 0.0, 1.0]])
    Phi4 = np.block([[Ad + Bd @ (loop.F + g * e_i), -g * Bd], [e_i, np.zeros((1, 1))]])
    radius = np.max(np.abs(np.linalg.eigvals(Phi4)))
    assert S.sampled_spectral_radius(loop, dt, "measured") == pytest.approx(radius, rel=1e-9)
    assert a["sampled_didt_measured_stable"] == bool(radius < 1)
    with pytest.raises(ValueError, match="ill-posed"):
        S.closed_loop_poles(loop, didt="measured")


# -- mismatch limits ------------------------------------------------------------------------

def _sampled_radius(name, factor, dt, others=None):
    """Spectral radius of the ZOH loop of the SMC designed on the paper's motor acting on a
    motor with ``name`` scaled by ``factor`` (and ``others``)."""
    scaled = {k: getattr(PAPER.motor, k) * f for k, f in (others or {}).items()}
    scaled[name] = getattr(PAPER.motor, name) * factor
    true = dataclasses.replace(PAPER.motor, **scaled)
    F = S.smc_loop(PAPER.motor).F
    Ad, Bd = _zoh(*_motor_state_matrices(true), dt)
    return np.max(np.abs(np.linalg.eigvals(Ad + Bd @ F)))


@pytest.mark.parametrize("others, rtol", [({}, S.LIMIT_RTOL), ({"J": 3.0}, S.LIMIT_RTOL),
                                          ({"Ra": 1.5}, 1e-8)])
def test_mismatch_stability_limit_is_where_the_sampled_radius_crosses_one(others, rtol):
    dt = 0.01
    out = S.mismatch_stability_limits(PAPER, "Kb", others, dt=dt, n=9, rtol=rtol)
    lower, upper = out["stable_limits"]
    assert upper is None and out["boundaries"] == [lower]
    exact = brentq(lambda f: _sampled_radius("Kb", f, dt, others) - 1, 0.5, 1.0,
                   xtol=1e-15, rtol=1e-14)
    assert lower == pytest.approx(exact, rel=2 * rtol)
    assert _sampled_radius("Kb", exact * (1 - 1e-3), dt, others) > 1
    assert _sampled_radius("Kb", exact * (1 + 1e-3), dt, others) < 1
    assert out["stable_range"] == [lower, 2.0] and not out["all_stable"]


def test_mismatch_stability_limits_of_an_unstable_nominal_and_a_stable_range():
    dt = 0.01
    # with the true Kb at 0.9 the nominal factor 1 of J is unstable (no stable range), and
    # a range of Kb factors above the limit is stable throughout
    out = S.mismatch_stability_limits(PAPER, "J", {"Kb": 0.9}, dt=dt, lo=0.5, hi=2.0, n=5)
    assert _sampled_radius("J", 1.0, dt, {"Kb": 0.9}) > 1
    assert out["stable_range"] is None and not out["all_stable"]
    fine = S.mismatch_stability_limits(PAPER, "J", {"Kb": 0.9}, dt=dt, lo=0.5, hi=2.0, n=5,
                                       rtol=1e-8)
    assert fine["stable_range"] is None and not fine["all_stable"]
    out = S.mismatch_stability_limits(PAPER, "Kb", dt=dt, lo=1.0, hi=2.0, n=5)
    assert out["all_stable"] and out["boundaries"] == [] and out["stable_range"] == [1.0, 2.0]


@pytest.mark.parametrize("kwargs, fragment", [
    (dict(name="Q"), "unknown"), (dict(name="Kb", others={"Kb": 1.1}), "both swept"),
    (dict(name="Kb", others={"X": 1.0}), "unknown"), (dict(name="Kb", lo=2.0, hi=1.0), "lo < hi"),
    (dict(name="Kb", others={"J": 0.0}), "> 0"), (dict(name="Kb", n=1), "n >= 2")])
def test_mismatch_stability_limits_reject_bad_arguments(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        S.mismatch_stability_limits(PAPER, **kwargs)
