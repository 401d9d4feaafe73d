"""The documented options of the SMC (measured di/dt, the switching term) and of the PIDNNC
(the eta_max clip, the q = 0 guard), one step at a time, against eq. (12) and eq. (34)
written out again here, for the Python laws and their compiled (CasADi) copies alike."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from reference import split_record

import rrr_analysis as rrr
from rrr_analysis.controllers import LawContext, Measurement, Reference, make_controller
from rrr_analysis.controllers.pidnn import PIDNN, PIDNNSettings
from rrr_analysis.controllers.symbolic import SYNC2_RECORDS
from rrr_analysis.params import RobotParams

PAPER = RobotParams.paper()
DT = 0.01
#: high enough that none of the voltages below saturates
V_MAX = 100.0


def _context(law, dt=DT):
    return LawContext(params=PAPER, plant_name="decoupled", gear_ratio=1.0, dt_s=dt,
                      control_period_s=dt, substeps=1, v_max_V=V_MAX, trajectory=None,
                      settings=law.settings)


# -- the SMC, eq. (12) -------------------------------------------------------------------------

# two control periods of chosen references and measurements (arrays of 3 per actuator);
# sigma / boundary_layer is inside the layer for actuator 1 and outside it (either side)
# for actuators 2 and 3, and the current changes between the two samples
TH_R = np.array([[0.30, -1.20, 2.00], [0.31, -1.19, 2.02]])
DTH_R = np.array([[1.0, -0.5, 2.0], [1.1, -0.4, 2.2]])
DDTH_R = np.array([[3.0, 1.0, -2.0], [2.5, 1.5, -1.0]])
TH = np.array([[0.299, -1.10, 2.10], [0.308, -1.10, 2.13]])
W = np.array([[1.0, -0.2, 1.5], [1.09, -0.35, 1.6]])
CUR = np.array([[0.5, -1.0, 2.0], [1.5, -0.2, 1.0]])


def _smc_by_hand(k, C, K, didt, ks, phi):
    """Eq. (12) re-derived (docs/theory.md): V = Ra J / Kt [th_r'' + C th_r' + (alpha - C) w
    + beta di/dt + K sigma + ks sat(sigma / phi)] at period k of the arrays above."""
    m = PAPER.motor
    alpha = (m.Ra * m.b + m.Kb * m.Kt) / (m.Ra * m.J)
    beta = m.La * m.Kt / (m.Ra * m.J)
    sigma = (DTH_R[k] - W[k]) + C * (TH_R[k] - TH[k])  # eq. (7)
    di = np.zeros(3) if (didt == "neglect" or k == 0) else (CUR[k] - CUR[k - 1]) / DT
    sat = np.clip(sigma / phi, -1.0, 1.0)
    return m.Ra * m.J / m.Kt * (DDTH_R[k] + C * DTH_R[k] + (alpha - C) * W[k] + beta * di
                                + K * sigma + ks * sat), sigma


SMC_CASES = [("neglect", 0.0), ("measured", 0.0), ("neglect", 40.0), ("measured", 40.0)]


def test_the_chosen_states_exercise_both_sides_of_the_boundary_layer():
    """The switching term's clip acts on actuators 2 and 3 (either sign) and not on 1."""
    for k in range(2):
        _, sigma = _smc_by_hand(k, 3.0, 12.0, "neglect", 0.0, 0.05)
        r = sigma / 0.05
        assert abs(r[0]) < 1 and r[1] < -1 and r[2] > 1


@pytest.mark.parametrize("didt, ks", SMC_CASES)
def test_the_python_smc_step_is_eq_12_with_the_chosen_options(didt, ks):
    """make_controller's SMC, two periods: di/dt is the backward difference of the measured
    current (0 at the first sample) or neglected; the switching term is ks sat(sigma/phi)."""
    C, K, phi = 3.0, 12.0, 0.05
    smc = {"C": C, "K": K, "didt": didt, "switching_gain": ks, "boundary_layer": phi}
    ctrl = make_controller("NONSYNC", PAPER.motor, DT, {"smc": smc, "v_max_V": V_MAX})
    for k in range(2):
        v, parts = ctrl.step(TH_R[k], DTH_R[k], DDTH_R[k], TH[k], W[k], CUR[k])
        want, sigma = _smc_by_hand(k, C, K, didt, ks, phi)
        assert_allclose(parts["surface"], sigma, rtol=1e-14, atol=1e-15)
        assert_allclose(v, want, rtol=1e-12, atol=0)
        assert not parts["saturated"].any()


@pytest.mark.parametrize("didt, ks", SMC_CASES)
def test_the_settings_select_the_same_smc_in_the_compiled_step_and_the_law(didt, ks):
    """The settings ``smc.didt`` / ``smc.switching_gain`` through make_law: the law's Python
    step and its CasADi step (PaperLaw.symbolic, as the compiled loop calls it) both give
    eq. (12) of those options, period after period (the compiled step's state carries the
    last current)."""
    C, K, phi = 3.0, 12.0, 0.05
    law = rrr.make_law("NONSYNC", {"smc": {"C": C, "K": K, "didt": didt,
                                           "switching_gain": ks, "boundary_layer": phi}})
    ctx = _context(law)
    sym = law.symbolic(ctx)
    step = sym.build()
    state = np.array(sym.state0, dtype=float)
    law.reset(ctx)
    arrays = {"theta_m": TH_R, "dtheta_m": DTH_R, "ddtheta_m": DDTH_R}
    for k in range(2):
        want, _ = _smc_by_hand(k, C, K, didt, ks, phi)
        out = step(state=state, reference=np.r_[TH_R[k], DTH_R[k], DDTH_R[k]],
                   measurement=np.r_[TH[k], W[k], CUR[k]], constants=sym.constants)
        assert_allclose(np.asarray(out["voltage"]).ravel(), want, rtol=1e-12, atol=0)
        state = np.asarray(out["state_next"]).ravel()
        v, record = law.step(k, k * DT, Reference(arrays, k, 0),
                             Measurement(TH[k], W[k], CUR[k]))
        assert_allclose(v, want, rtol=1e-12, atol=0)
        assert_allclose(record["v_track_V"], want, rtol=1e-12, atol=0)


def test_the_measured_didt_term_is_not_negligible_in_these_states():
    """So the tests above would see it dropped: at the second period it changes V by more
    than 1e-6 relative, as does the switching term."""
    base, _ = _smc_by_hand(1, 3.0, 12.0, "neglect", 0.0, 0.05)
    for didt, ks in SMC_CASES[1:]:
        other, _ = _smc_by_hand(1, 3.0, 12.0, didt, ks, 0.05)
        assert np.all(np.abs(other - base) > 1e-6 * np.abs(base))


# -- the PIDNNC, eq. (34), its clip and its guard ----------------------------------------------

E = np.array([0.3, 0.1, -0.2])  # joint tracking errors [rad]


def _pidnn_by_hand(e, sign0=1, eta_max=None, q_min=1e-12, w_out0=1.0, learning=True):
    """The first step of eqs. (14)-(34) from the initial weights w_ij = 0.1, with eps_min =
    -1, eps_max = 1 (so in_j = eps_j, K_j = 1): eta, its source code, the next hidden
    weights (3 actuators x 3 neurons x 2 inputs) and the voltages."""
    e = np.asarray(e, dtype=float)
    others = [(1, 2), (2, 0), (0, 1)]
    etas, sources, W_next, u = [], [], [], []
    for k, (m, n) in enumerate(others):
        eps = np.array([e[k] - e[m], e[k] - e[n]])
        x = (eps + 1.0) - 1.0  # eq. (16), range [-1, 1]
        p = sign0 * eps.sum()  # eq. (23), the initial sign
        S = 3 * w_out0 / 0.1  # sum_i w_i / w_ij
        q = p * np.sum(x**2)  # eq. (31)
        A, B = S * eps.sum(), 2 * S**2
        if not learning:
            eta, source = 0.0, 3
        elif abs(q) < q_min or B == 0:
            eta, source = 0.0, 1
        else:
            eta, source = -A / (B * q), 0  # eq. (34)
        if eta_max is not None and abs(eta) > eta_max:
            eta, source = float(np.sign(eta)) * eta_max, 2
        etas.append(eta)
        sources.append(source)
        W_next.append(0.1 + eta * p * w_out0 * np.tile(x, (3, 1)))  # eq. (22)
        u.append(1e-5 * w_out0 * 3 * 0.1 * x.sum())  # a1 = a2 = a3 at the first step
    return np.array(etas), np.array(sources), np.array(W_next), np.array(u)


def _python_pidnn(e, **settings):
    net = PIDNN(PIDNNSettings(eps_min=-1.0, eps_max=1.0, **settings))
    u, row = net.step(e)
    rec = {k: v[0] for k, v in PIDNN.unpack([row]).items()}
    return rec, np.array(net.W), u, net.guard_hits


def _compiled_pidnn(e, **settings):
    """The PIDNNC of SYNC2's CasADi step (as the compiled loop builds it from the settings):
    the first step with the joint errors e (reference e, measurement 0, N = 1)."""
    law = rrr.make_law("SYNC2", {"pidnn": {"eps_min": -1.0, "eps_max": 1.0, **settings}})
    sym = law.symbolic(_context(law))
    out = sym.build()(state=sym.state0, reference=np.r_[e, np.zeros(6)],
                      measurement=np.zeros(9), constants=sym.constants)
    parts = split_record(np.asarray(out["record"]).ravel(), SYNC2_RECORDS)
    rec = {k: v[0] for k, v in PIDNN.unpack([parts["pidnn_row"]]).items()}
    nxt = np.asarray(out["state_next"]).ravel()[4:]
    W = np.array([nxt[17 * k:17 * k + 6].reshape(3, 2) for k in range(3)])
    hits = {g: int(parts[f"guard_{g}"][0]) for g in PIDNN.GUARDS}
    return rec, W, parts["v_sync_V"], hits


PIDNN_IMPLEMENTATIONS = [pytest.param(_python_pidnn, id="python"),
                         pytest.param(_compiled_pidnn, id="compiled")]


def test_eq_34_gives_etas_of_both_signs_and_sizes_to_clip():
    """The cases below are what they claim: with sign0 = +1 every eta of eq. (34) is
    negative, with -1 positive, and eta_max = 0.1 lies between their sizes."""
    for sign0 in (1, -1):
        eta, source, _, _ = _pidnn_by_hand(E, sign0=sign0)
        assert np.all(np.sign(eta) == -sign0) and np.all(source == 0)
        assert np.sum(np.abs(eta) > 0.1) == 1 and np.sum(np.abs(eta) < 0.1) == 2


@pytest.mark.parametrize("impl", PIDNN_IMPLEMENTATIONS)
@pytest.mark.parametrize("sign0", [1, -1])
@pytest.mark.parametrize("eta_max", [0.01, 0.1])
def test_eta_beyond_eta_max_is_clipped_to_it_with_its_sign_and_source_2(impl, sign0, eta_max):
    rec, W, u, hits = impl(E, sign0=sign0, eta_max=eta_max)
    eta, source, W_next, u_hand = _pidnn_by_hand(E, sign0=sign0, eta_max=eta_max)
    clipped = source == 2
    assert clipped.any()
    assert_array_equal(np.abs(rec["eta"][clipped]), eta_max)  # exactly the bound
    assert_array_equal(np.sign(rec["eta"]), -sign0)
    assert_allclose(rec["eta"], eta, rtol=1e-12, atol=0)
    assert_array_equal(rec["eta_source"], source)
    assert hits["eta_clipped"] == clipped.sum() and hits["q_small"] == 0
    # the weights learn with the clipped eta, eq. (22)
    assert_allclose(W, W_next, rtol=1e-12, atol=0)
    assert_allclose(u, u_hand, rtol=1e-12, atol=0)


#: e_1 = (e_2 + e_3) / 2 makes eps_1 = -eps_2 for actuator 1: p = 0 and q = 0
E_Q0 = np.array([0.1, 0.0, 0.2])


@pytest.mark.parametrize("impl", PIDNN_IMPLEMENTATIONS)
@pytest.mark.parametrize("case", [
    pytest.param({"e": E_Q0}, id="q=0"),
    pytest.param({"e": E_Q0, "eta_max": 1e-3}, id="q=0,clip-on"),
    # |q| of actuators 1 and 3 is 0.3 * 0.09 = 0.027 (of 2: 0.108): below q_min = 0.04
    pytest.param({"e": np.array([0.1, -0.2, 0.1]), "q_min": 0.04}, id="|q|<q_min"),
    pytest.param({"e": E, "w_out0": 0.0}, id="B=0"),
])
def test_the_q_guard_sets_eta_to_zero_with_source_1(impl, case):
    """|q| < q_min (q = 0 included) or B = 0: eta = 0, no update, source 1, counted; no
    division by zero."""
    case = dict(case)
    e = case.pop("e")
    rec, W, u, hits = impl(e, **case)
    eta, source, W_next, u_hand = _pidnn_by_hand(e, **case)
    assert (source == 1).any()
    assert_array_equal(rec["eta"][source == 1], 0.0)
    assert np.all(np.isfinite(rec["eta"]))
    assert_array_equal(rec["eta_source"], source)
    assert hits["q_small"] == (source == 1).sum()
    assert_allclose(rec["eta"], eta, rtol=1e-12, atol=0)
    assert_allclose(W, W_next, rtol=1e-12, atol=0)
    assert_array_equal(W[source == 1], 0.1)  # no update where guarded
    assert_allclose(u, u_hand, rtol=1e-12, atol=1e-18)  # u ~ 1e-6 V


@pytest.mark.parametrize("impl", PIDNN_IMPLEMENTATIONS)
def test_the_q_guard_is_strict_at_q_min(impl):
    """|q| equal to q_min learns; q_min one float above |q| takes the guard."""
    e = np.array([0.1, -0.2, 0.1])
    x = [1.0 * (v + 1.0) - 1.0 for v in (0.3, 0.0)]  # actuator 1: eps = (0.3, 0.0), eq. (16)
    q1 = 0.30000000000000004 * (x[0] * x[0] + x[1] * x[1])  # p = 0.1 - (-0.2), eq. (31)
    rec, _, _, _ = impl(e, q_min=q1)
    assert rec["q"][0] == q1  # the same float, so the comparison is at the boundary
    assert rec["eta_source"][0] == 0 and rec["eta"][0] != 0.0
    rec, _, _, _ = impl(e, q_min=np.nextafter(q1, np.inf))
    assert rec["eta_source"][0] == 1 and rec["eta"][0] == 0.0


@pytest.mark.parametrize("impl", PIDNN_IMPLEMENTATIONS)
def test_learning_off_is_eta_zero_with_source_3(impl):
    rec, W, _, hits = impl(E, learning=False, eta_max=1e-9)
    assert_array_equal(rec["eta"], 0.0)
    assert_array_equal(rec["eta_source"], 3)
    assert_array_equal(W, 0.1)
    assert hits["q_small"] == 0 and hits["eta_clipped"] == 0


@pytest.mark.parametrize("clip", [True, False])
def test_pidnn_inputs_are_the_sync_errors_of_eqs_14_15_scaled_by_eq_16(clip):
    """eps_k1 = e_k - e_m, eps_k2 = e_k - e_n with (m, n) the other two actuators in cyclic
    order, x = (eps - eps_min) / K_j - 1 with K_j = (eps_max - eps_min) / 2, clipped to
    [-1, 1] when clip_inputs."""
    s = PIDNNSettings(eps_min=-0.25, eps_max=0.75, clip_inputs=clip)
    e = [1, 0, -1]  # integers: the errors are taken as floats
    others = [(1, 2), (2, 0), (0, 1)]
    eps_hand = np.array([[e[k] - e[m], e[k] - e[n]] for k, (m, n) in enumerate(others)])
    x_hand = (eps_hand + 0.25) / 0.5 - 1.0
    eps, x = PIDNN(s).inputs(e)
    assert_array_equal(eps, eps_hand)
    assert_array_equal(x, np.clip(x_hand, -1.0, 1.0) if clip else x_hand)
    assert eps.dtype == x.dtype == np.float64
    assert x_hand.max() > 1.0 and x_hand.min() < -1.0  # the clip matters at both ends


@pytest.mark.parametrize("eps_min, eps_max", [(0.1, 0.1), (0.2, -0.2), (0.0, float("nan"))])
def test_pidnn_settings_refuse_an_eps_range_that_is_empty_or_reversed(eps_min, eps_max):
    with pytest.raises(ValueError, match=rf"^PIDNN eps range \[{eps_min!r}, {eps_max!r}\]: "
                                         r"need eps_min < eps_max$"):
        PIDNNSettings(eps_min=eps_min, eps_max=eps_max)


@pytest.mark.parametrize("sign0", [0, 2, -1.5])
def test_pidnn_settings_refuse_a_sign0_other_than_plus_or_minus_one(sign0):
    with pytest.raises(ValueError, match=rf"^PIDNN sign0 = {sign0!r}: must be \+1 or -1$"):
        PIDNNSettings(sign0=sign0)


@pytest.mark.parametrize("name", ["w_min", "q_min", "du_min"])
@pytest.mark.parametrize("value", [0.0, -1e-3, float("nan")])
def test_pidnn_settings_refuse_a_guard_threshold_that_is_not_positive(name, value):
    with pytest.raises(ValueError, match=rf"^PIDNN {name} = {value!r}: must be positive$"):
        PIDNNSettings(**{name: value})
    assert getattr(PIDNNSettings(**{name: 1e-300}), name) == 1e-300
