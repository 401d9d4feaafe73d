"""SYNC1's fuzzy PD and ANFIS compensator, and the SMC law, against hand computations.

Written against the mutants mutmut left alive in controllers/anfis.py and controllers/smc.py:
each expectation below is the documented law written out again in plain numpy/Python (the
triangular rule base, the Gaussian memberships of the Sugeno rules, eq. (12) of the SMC),
not the package's helpers.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_analysis.controllers.anfis import ANFIS, ANFISSettings, FuzzyPD, FuzzySettings
from rrr_analysis.controllers.smc import SMC, SMCSettings
from rrr_analysis.params import Motor

MOTOR = Motor()


def _clip1(x):
    return min(max(x, -1.0), 1.0)


def _flc_by_hand(e, de, e_scale, de_scale):
    """The rule base of the module docstring: triangles N, Z, P on the clipped normalized
    inputs, singleton consequents clip((i + j) / 2, -1, 1), product inference and weighted
    average (the memberships of each input sum to 1)."""

    def tri(x):
        return {-1: max(-x, 0.0), 0: 1.0 - abs(x), 1: max(x, 0.0)}

    out = []
    for ek, dk in zip(e, de, strict=True):
        me, md = tri(_clip1(ek / e_scale)), tri(_clip1(dk / de_scale))
        out.append(sum(me[i] * md[j] * _clip1((i + j) / 2.0)
                       for i in (-1, 0, 1) for j in (-1, 0, 1)))
    return np.array(out)


# errors beyond e_scale = 0.05 rad and de_scale = 0.5 rad/s in some actuators, inside in
# others: the rule base saturates there, so a gear ratio that rescales the errors shows
THETA_R = np.array([0.30, -0.20, 0.10])
THETA = np.array([0.22, -0.17, 0.40])
DTHETA_R = np.array([1.0, -0.5, 0.2])
OMEGA = np.array([0.3, -0.45, 1.4])


@pytest.mark.parametrize("gear_ratio", [None, 1.0, 5.0], ids=["default", "1", "5"])
def test_fuzzy_pd_voltage_is_the_geared_rule_base_with_unit_default_gear_ratio(gear_ratio):
    """V = gain N FLC(e / N, e' / N) + Kb theta_r', and N = 1 when it is not given."""
    s = FuzzySettings()
    f = FuzzyPD(MOTOR, s) if gear_ratio is None else FuzzyPD(MOTOR, s, gear_ratio)
    N = 1.0 if gear_ratio is None else gear_ratio
    v, e = f.voltage(THETA_R, DTHETA_R, np.zeros(3), THETA, OMEGA, np.zeros(3))
    gain = 2 * 1.5 * 0.05 * MOTOR.Kb  # 2 lambda e_scale Kb with the documented defaults
    flc = _flc_by_hand((THETA_R - THETA) / N, (DTHETA_R - OMEGA) / N, 0.05, 0.5)
    assert_allclose(v, gain * N * flc + MOTOR.Kb * DTHETA_R, rtol=1e-12, atol=1e-15)
    assert_allclose(e, THETA_R - THETA, rtol=0, atol=0)


@pytest.mark.parametrize("gain_V, gain", [
    (None, 2 * 3.0 * 0.04 * MOTOR.Kb),  # the default: 2 lambda e_scale Kb
    (0.3, 0.3),  # a given gain is used as it is
], ids=["default", "given"])
def test_fuzzy_pd_gain_is_the_given_gain_V_or_the_bandwidth_default(gain_V, gain):
    s = FuzzySettings(e_scale=0.04, bandwidth=3.0, gain_V=gain_V, feedforward=False)
    v, _ = FuzzyPD(MOTOR, s).voltage(THETA_R, DTHETA_R, np.zeros(3), THETA, OMEGA,
                                     np.zeros(3))
    flc = _flc_by_hand(THETA_R - THETA, DTHETA_R - OMEGA, 0.04, 0.5)
    assert_allclose(v, gain * flc, rtol=1e-12, atol=1e-15)


def test_anfis_unpack_stacks_the_sync_errors_and_voltages_of_the_steps():
    """``unpack`` turns the records of successive ``step`` calls into arrays over the
    steps: ``eps`` (steps, 3, 2) = e_k minus the errors of the two other actuators (eqs.
    14-15, in the order k+1, k+2 mod 3), ``u_sync_V`` (steps, 3) = the step's output."""
    net = ANFIS(ANFISSettings())
    errors = [np.array([0.02, -0.01, 0.03]), np.array([0.04, 0.0, -0.02]),
              np.array([-0.01, 0.05, 0.01])]
    rows, outputs = [], []
    for e in errors:
        u, record = net.step(e)
        rows.append(record)
        outputs.append(np.array(u))  # a copy, independent of the record
    out = ANFIS.unpack(rows)
    assert set(out) == {"eps", "u_sync_V"}
    eps_by_hand = np.array([[[e[0] - e[1], e[0] - e[2]],
                             [e[1] - e[2], e[1] - e[0]],
                             [e[2] - e[0], e[2] - e[1]]] for e in errors])
    assert out["eps"].shape == (3, 3, 2)
    assert_allclose(out["eps"], eps_by_hand, rtol=0, atol=1e-17)
    assert out["u_sync_V"].shape == (3, 3)
    assert_allclose(out["u_sync_V"], np.array(outputs), rtol=0, atol=0)
    assert np.all(out["u_sync_V"][1:] != 0)  # the trained steps: not trivially zero


# Inputs of actuator 0 (eps_scale = 1, sigma = 0.01) where only rule (N, P) fires, with the
# firing strength mu_1N(x1) mu_2P(x2) just above, exactly at, or below the 1e-300 under
# which ``_forward`` weighs all four rules equally.  Found by bisection on x1 and a scan
# of x2; each case checks its firing by hand below.
_X1, _X2_AT = -0.62830778112, 1.0000019248115808


@pytest.mark.parametrize("x1, x2, side", [
    (_X1, 1.0, "above"),
    (_X1, _X2_AT, "at"),
    (-0.6283, 1.0, "below"),
], ids=["above", "at", "below"])
def test_anfis_weighs_rules_equally_when_the_total_firing_is_at_most_1e_300(x1, x2, side):
    sigma, lr, gain = 0.01, 0.05, 0.01
    net = ANFIS(ANFISSettings(eps_scale=1.0, sigma=sigma, gain_V=gain, lr_consequent=lr,
                              lr_premise=0.0))

    def mu(x, c):  # Gaussian membership of the module docstring
        return np.exp(-0.5 * ((x - c) / sigma) ** 2)

    # rules (a, b) = (0, 0), (0, 1), (1, 0), (1, 1); MF 0 has centre -1, MF 1 centre +1
    w = [mu(x1, -1.0) * mu(x2, -1.0), mu(x1, -1.0) * mu(x2, 1.0),
         mu(x1, 1.0) * mu(x2, -1.0), mu(x1, 1.0) * mu(x2, 1.0)]
    total = sum(w)
    assert w[0] == w[2] == w[3] == 0.0  # underflowed: only rule (N, P) fires
    assert {"above": total > 1e-300, "at": total == 1e-300, "below": total < 1e-300}[side]
    wbar = np.full(4, 0.25) if total <= 1e-300 else np.array(w) / total

    e = np.array([0.0, -x1, -x2])  # actuator 0: eps = (e0 - e1, e0 - e2) = (x1, x2)
    net.step(e)  # from zero consequents: a_r, b_r, c_r = -lr g wbar_r (x1, x2, 1)
    u, _ = net.step(e)
    g = -(x1 + x2)  # dE/du with d eps_j / du = -1
    phi2 = x1 * x1 + x2 * x2 + 1.0
    # u = gain sum_r wbar_r f_r with f_r = -lr g wbar_r |phi|^2
    assert_allclose(u[0], gain * (-lr * g * phi2 * np.sum(wbar ** 2)), rtol=1e-12)


def test_smc_measured_di_dt_is_the_double_precision_backward_difference():
    """With ``didt='measured'`` the di/dt term of eq. (12) is (i_k - i_{k-1}) / dt taken in
    double precision even for currents measured in single precision; with every other
    input zero, V = (Ra J / Kt) (La Kt / (Ra J)) di/dt = La di/dt."""
    dt = 0.01
    smc = SMC(MOTOR, SMCSettings(didt="measured"), dt)
    z = np.zeros(3)
    i0 = np.array([1e-3, 2e-3, -3e-3], dtype=np.float32)
    i1 = np.array([1.0, -1.0, 1.0], dtype=np.float32)
    v0, _ = smc.voltage(z, z, z, z, z, i0)
    assert_allclose(v0, 0.0, rtol=0, atol=0)  # no previous current: no di/dt term yet
    v1, _ = smc.voltage(z, z, z, z, z, i1)
    didt = (i1.astype(np.float64) - i0.astype(np.float64)) / dt
    assert_allclose(v1, MOTOR.La * didt, rtol=1e-13)


@pytest.mark.parametrize("field", ["e_scale", "de_scale", "bandwidth"])
@pytest.mark.parametrize("value", [0.0, -0.1])
def test_fuzzy_settings_refuse_a_non_positive_scale_or_bandwidth_naming_all_three(field, value):
    given = {"e_scale": 0.05, "de_scale": 0.5, "bandwidth": 1.5, field: value}
    with pytest.raises(ValueError) as exc:
        FuzzySettings(**given)
    assert str(exc.value) == ("fuzzy e_scale, de_scale and bandwidth must be positive, got "
                              f"{given['e_scale']!r}, {given['de_scale']!r}, "
                              f"{given['bandwidth']!r}")


@pytest.mark.parametrize("field", ["eps_scale", "sigma"])
@pytest.mark.parametrize("value", [0.0, -0.1])
def test_anfis_settings_refuse_a_non_positive_scale_or_width_naming_both(field, value):
    given = {"eps_scale": 0.05, "sigma": 1.0, field: value}
    with pytest.raises(ValueError) as exc:
        ANFISSettings(**given)
    assert str(exc.value) == ("ANFIS eps_scale and sigma must be positive, got "
                              f"{given['eps_scale']!r}, {given['sigma']!r}")


@pytest.mark.parametrize("field", ["lr_consequent", "lr_premise"])
def test_anfis_settings_refuse_a_negative_learning_rate_and_take_zero(field):
    with pytest.raises(ValueError) as exc:
        ANFISSettings(**{field: -1e-9})
    assert str(exc.value) == "ANFIS learning rates must be non-negative"
    assert getattr(ANFISSettings(**{field: 0.0}), field) == 0.0


def test_the_smallest_positive_scales_are_accepted():
    tiny = 5e-324
    f = FuzzySettings(e_scale=tiny, de_scale=tiny, bandwidth=tiny)
    a = ANFISSettings(eps_scale=tiny, sigma=tiny)
    assert (f.e_scale, f.de_scale, f.bandwidth, a.eps_scale, a.sigma) == (tiny,) * 5


@pytest.mark.parametrize("given", [{"K": 0.0}, {"K": -1.0}, {"C": 0.0}, {"C": -2.0}])
def test_smc_settings_refuse_a_non_positive_gain_naming_both(given):
    s = {"K": 100.0, "C": 50.0, **given}
    with pytest.raises(ValueError) as exc:
        SMCSettings(**s)
    assert str(exc.value) == f"SMC gains K = {s['K']!r}, C = {s['C']!r}: must be positive"


def test_smc_settings_refuse_an_unknown_di_dt_naming_the_choices():
    with pytest.raises(ValueError) as exc:
        SMCSettings(didt="estimated")
    assert str(exc.value) == "SMC didt = 'estimated': choose 'neglect' or 'measured'"
    assert SMCSettings(didt="measured").didt == "measured"


@pytest.mark.parametrize("sw, bl", [(-1e-9, 0.1), (1.0, 0.0), (1.0, -0.1), (1.0, float("nan"))])
def test_smc_settings_refuse_a_negative_switching_gain_or_a_non_positive_layer(sw, bl):
    with pytest.raises(ValueError) as exc:
        SMCSettings(switching_gain=sw, boundary_layer=bl)
    assert str(exc.value) == ("SMC switching_gain must be >= 0 and boundary_layer > 0, got "
                              f"{sw!r}, {bl!r}")


def test_smc_settings_take_a_zero_switching_gain_and_the_smallest_positive_values():
    tiny = 5e-324
    s = SMCSettings(K=tiny, C=tiny, switching_gain=0.0, boundary_layer=tiny)
    assert (s.K, s.C, s.switching_gain, s.boundary_layer) == (tiny, tiny, 0.0, tiny)
