"""PIDNN.step over several steps against eqs. (14)-(34) recomputed by hand, with distinct
weights per neuron and input so that every index matters, and the guards at their
boundaries."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from rrr_analysis.controllers.pidnn import PIDNN, PIDNNSettings

#: distinct dyadic hidden weights w_ij [k][i][j] (i: integral, proportional, derivative)
W_DISTINCT = [[[0.5, -0.25], [0.125, 0.75], [-0.375, 0.0625]],
              [[0.25, 0.5], [-0.625, 0.125], [0.875, -0.5]],
              [[-0.75, 0.375], [0.25, -0.125], [0.5, 0.625]]]
#: distinct dyadic output weights w_i [k][i]
WO_DISTINCT = [[1.0, -0.5, 0.25], [0.75, 2.0, -1.5], [-0.25, 1.25, 0.5]]


def _by_hand(errors, settings, W0, wo):
    """Eqs. (14)-(34) for the error sequence ``errors`` (steps x 3), from the hidden weights
    W0 (3 x 3 x 2) and output weights wo (3 x 3): per step the voltages, the record (as
    named in PIDNN.RECORD) and the guard counts, and the final hidden weights."""
    s = settings
    Kj = (s.eps_max - s.eps_min) / 2.0  # eq. (27)
    W = np.array(W0, dtype=float)
    wo = np.array(wo, dtype=float)
    a1 = np.zeros(3)
    prev_x, prev_W3 = np.zeros((3, 2)), W[:, 2, :].copy()
    sign = np.full((3, 2), float(s.sign0))
    prev_y, u1, u2 = None, np.zeros(3), np.zeros(3)  # u(t-1), u(t-2)
    hits = dict.fromkeys(PIDNN.GUARDS, 0)
    us, recs = [], []
    for e in np.asarray(errors, dtype=float):
        rec = {name: [] for name, _ in PIDNN.RECORD}
        u = np.zeros(3)
        y = np.array([[e[(k + 1) % 3], e[(k + 2) % 3]] for k in range(3)])
        for k in range(3):
            eps = e[k] - y[k]  # eqs. (14)-(15): e_k - e_m, e_k - e_n
            x = (eps - s.eps_min) / Kj - 1.0  # eq. (16)
            if s.clip_inputs:
                x = np.clip(x, -1.0, 1.0)
            if prev_y is not None:  # sgn(dy_j / du_k) of eq. (21)
                du = u1[k] - u2[k]
                for j in range(2):
                    dy = y[k, j] - prev_y[k, j]
                    if abs(du) >= s.du_min and dy != 0.0:
                        sign[k, j] = np.sign(dy) * np.sign(du)
                    else:
                        hits["du_small"] += 1
            p = np.dot(eps, sign[k])  # eq. (23)
            small = np.abs(W[k]) < s.w_min
            hits["w_small"] += int(small.sum())
            Wg = np.where(small, np.where(W[k] < 0, -s.w_min, s.w_min), W[k])
            S = (wo[k][:, None] / Wg).sum(axis=0)  # S_j = sum_i w_i / w_ij
            q = p * np.sum(x**2)  # eq. (31)
            K = Kj * S
            if not s.learning:
                eta, source = 0.0, 3
            elif abs(q) < s.q_min or np.sum(K**2) == 0.0:
                eta, source = 0.0, 1
                hits["q_small"] += 1
            else:
                eta, source = -np.sum(eps * K) / (np.sum(K**2) * q), 0  # eq. (34)
            if s.eta_max is not None and abs(eta) > s.eta_max:
                eta, source = float(np.clip(eta, -s.eta_max, s.eta_max)), 2
                hits["eta_clipped"] += 1
            d_eps = K * q * eta  # eq. (33)
            # eq. (17) with w(t), eq. (18)
            a1[k] = a1[k] + W[k, 0] @ x
            a2 = W[k, 1] @ x
            a3 = W[k, 2] @ x - prev_W3[k] @ prev_x[k]
            u[k] = s.output_gain_V * (wo[k] @ np.array([a1[k], a2, a3]))
            prev_W3[k], prev_x[k] = W[k, 2].copy(), x
            W[k] = W[k] + eta * p * np.outer(wo[k], x)  # eq. (22)
            for name, value in (("eta", eta), ("p", p), ("q", q), ("S", S), ("eps", eps),
                                ("inputs", x), ("pred_d_eps", d_eps),
                                ("pred_dV2", np.sum(eps * d_eps + 0.5 * d_eps**2)),  # (25)
                                ("V2", 0.5 * np.sum(eps**2)),  # eq. (24)
                                ("u_sync_V", u[k]), ("w_pinned", small.sum(axis=0)),
                                ("eta_source", source)):
                rec[name].append(value)
        prev_y, u2, u1 = y, u1, u
        us.append(u)
        recs.append({name: np.array(v, dtype=float) for name, v in rec.items()})
    return np.array(us), recs, hits, W


def _run(errors, settings, W0=None, wo=None):
    net = PIDNN(settings)
    if W0 is not None:
        for k in range(3):
            for i in range(3):
                for j in range(2):
                    net.W[k][i][j] = W0[k][i][j]
    if wo is not None:
        for k in range(3):
            for i in range(3):
                net.wo[k][i] = wo[k][i]
    us, rows = [], []
    for e in errors:
        u, row = net.step(e)
        us.append(u)
        rows.append(row)
    return np.array(us), PIDNN.unpack(rows), net


def _assert_as_by_hand(errors, settings, W0, wo):
    us, rec, net = _run(errors, settings, W0, wo)
    us_h, recs_h, hits_h, W_h = _by_hand(errors, settings, W0, wo)
    assert_allclose(us, us_h, rtol=1e-12, atol=1e-15)
    for name, _ in PIDNN.RECORD:
        assert_allclose(rec[name], np.array([r[name] for r in recs_h]), rtol=1e-12,
                        atol=1e-15, err_msg=name)
    assert_allclose(np.array(net.W), W_h, rtol=1e-12, atol=1e-15)
    assert net.guard_hits == hits_h
    return rec, recs_h


#: four steps of errors [rad] that move every actuator, so that dy_j and du_k change sign
E_SEQ = np.array([[0.25, -0.125, 0.0625], [0.125, 0.1875, -0.25],
                  [-0.0625, 0.25, 0.125], [0.375, -0.25, -0.125]])


@pytest.mark.parametrize("learning", [True, False])
def test_steps_with_distinct_weights_follow_eqs_14_to_34(learning):
    """Every neuron and input has its own hidden and output weight, so a swapped index in
    eqs. (17)-(18) or (22) changes the voltages and records of the following steps."""
    settings = PIDNNSettings(eps_min=-0.5, eps_max=0.5, output_gain_V=0.5, learning=learning)
    rec, _ = _assert_as_by_hand(E_SEQ, settings, W_DISTINCT, WO_DISTINCT)
    signs = np.sign(rec["p"] * rec["eps"].sum(axis=2))
    assert (signs < 0).any()  # the sign of dy/du has flipped somewhere (p != eps_1 + eps_2)


def test_steps_from_the_default_weights_follow_eqs_14_to_34():
    """From the settings' scalar initial weights (w_ij = w_hidden0, w_i = w_out0), over
    four steps: every voltage, record, guard count and the learnt weights."""
    s = PIDNNSettings(eps_min=-0.5, eps_max=0.5, output_gain_V=0.5, w_hidden0=0.125)
    W0 = [[[s.w_hidden0] * 2] * 3] * 3
    wo = [[s.w_out0] * 3] * 3
    _assert_as_by_hand(E_SEQ, s, W0, wo)


def test_reset_gives_the_papers_weight_shapes_and_restores_them():
    """3 actuators x 3 hidden neurons x 2 inputs of w_hidden0, 3 x 3 output weights of
    w_out0, also after steps and a reset."""
    s = PIDNNSettings(w_hidden0=0.25, w_out0=0.5)
    net = PIDNN(s)
    for _ in range(2):
        assert_array_equal(np.array(net.W), np.full((3, 3, 2), 0.25))
        assert_array_equal(np.array(net.wo), np.full((3, 3), 0.5))
        for e in E_SEQ:
            net.step(e)
        net.reset()


def test_no_integration_to_undo_before_the_first_step():
    """After reset nothing has been integrated: the increment is zero, holding it keeps
    the integral neurons at zero, and the first step is that of a fresh network."""
    s = PIDNNSettings(eps_min=-0.5, eps_max=0.5, output_gain_V=0.5)
    net = PIDNN(s)
    assert_array_equal(net.integral_increment(), 0.0)
    net.hold_integral(np.ones(3, dtype=bool))
    u, _ = net.step(E_SEQ[0])
    u_fresh, _ = PIDNN(s).step(E_SEQ[0])
    assert_array_equal(u, u_fresh)


def _two_steps_du(e1, settings):
    """u_k after the first step (= du_k of the second, u(t-2) = 0), by hand."""
    W0 = [[[settings.w_hidden0] * 2] * 3] * 3
    us, _, _, _ = _by_hand([e1], settings, W0, [[settings.w_out0] * 3] * 3)
    return us[0]


def test_the_sign_of_dy_du_updates_at_du_equal_to_du_min():
    """|du_k| = du_min is not below the guard: the sign is updated (here flipped to -1)."""
    e1, e2 = E_SEQ[0], np.array([0.125, -0.25, -0.125])
    base = PIDNNSettings(eps_min=-0.5, eps_max=0.5, output_gain_V=0.5, w_hidden0=0.125)
    du = _two_steps_du(e1, base)
    assert_array_equal(PIDNN(base).step(e1)[0], du)  # the same floats: du_min is the boundary
    s = PIDNNSettings(eps_min=-0.5, eps_max=0.5, output_gain_V=0.5, w_hidden0=0.125,
                      du_min=abs(du[0]))
    W0, wo = [[[0.125] * 2] * 3] * 3, [[1.0] * 3] * 3
    rec, recs_h = _assert_as_by_hand([e1, e2], s, W0, wo)
    dy = np.array([e2[1] - e1[1], e2[2] - e1[2]])  # actuator 1: y = (e_2, e_3)
    assert np.all(np.sign(dy * du[0]) == -1.0)
    eps = e2[0] - e2[1:]
    assert_allclose(rec["p"][1, 0], -eps.sum(), rtol=1e-15)  # both signs flipped


def test_a_zero_dy_keeps_the_last_sign_and_counts_it():
    """dy_j = 0 (e_m unchanged) with a large |du|: sgn(dy/du) is undefined, the sign keeps
    sign0 and the du guard counts it."""
    s = PIDNNSettings(eps_min=-0.5, eps_max=0.5, output_gain_V=0.5, w_hidden0=0.125)
    e1 = E_SEQ[0]
    e2 = np.array([0.125, e1[1], e1[2]])  # only actuator 1 moves
    rec, _ = _assert_as_by_hand([e1, e2], s, [[[0.125] * 2] * 3] * 3, [[1.0] * 3] * 3)
    # actuator 1 sees y = (e_2, e_3) unchanged: p = eps_1 + eps_2 with sign0 = +1
    assert_allclose(rec["p"][1, 0], np.sum(e2[0] - e2[1:]), rtol=1e-15)
    du = _two_steps_du(e1, s)
    assert abs(du[0]) >= s.du_min


@pytest.mark.parametrize("dy, gain", [
    # dy / du underflows to 0 (du = u(t-1) > 2), dy du does not: the sign stays +1
    pytest.param(5e-324, 64.0, id="dy/du-underflows"),
    # dy du underflows to -0.0 (du < 0.5), still negative: the sign is -1
    pytest.param(-5e-324, 0.5, id="dy*du=-0"),
])
def test_the_sign_of_dy_du_is_right_for_a_subnormal_dy(dy, gain):
    """sgn(dy_j / du_k) of eq. (21) for the smallest dy: e_2 moves from 0 by one subnormal,
    seen by actuator 1 as dy_1 (du_1 > 0)."""
    s = PIDNNSettings(eps_min=-0.5, eps_max=0.5, output_gain_V=gain)
    e1 = np.array([0.25, 0.0, 0.0625])
    e2 = np.array([0.125, dy, 0.0625])
    du = _two_steps_du(e1, s)[0]
    assert du > 0
    assert (dy / du == 0.0) if dy > 0 else (dy * du == 0.0)  # the case is what it claims
    _, rec, _ = _run([e1, e2], s)
    # actuator 1: eps = (e_1 - e_2, e_1 - e_3), sign_1 = sgn(dy) (du > 0), sign_2 kept (+1,
    # e_3 unchanged)
    eps = e2[0] - e2[1:]
    assert rec["p"][1, 0] == np.sign(dy) * eps[0] + eps[1]


@pytest.mark.parametrize("w_hidden0, pinned", [
    pytest.param(2.0**-10, 0, id="w=w_min-not-pinned"),
    pytest.param(0.0, 3, id="w=0-pinned-to-+w_min"),
])
def test_the_w_min_guard_is_strict_and_pins_zero_to_plus_w_min(w_hidden0, pinned):
    """|w_ij| = w_min is kept; w_ij = 0 is replaced by +w_min in S_j."""
    s = PIDNNSettings(eps_min=-0.5, eps_max=0.5, w_min=2.0**-10, w_hidden0=w_hidden0)
    _, row = PIDNN(s).step(E_SEQ[0])
    rec = {k: v[0] for k, v in PIDNN.unpack([row]).items()}
    assert_array_equal(rec["w_pinned"], pinned)
    assert_array_equal(rec["S"], 3 * 1.0 / 2.0**-10)  # sum_i w_i / w_min, positive
    _assert_as_by_hand(E_SEQ[:2], s, [[[w_hidden0] * 2] * 3] * 3, [[1.0] * 3] * 3)


def test_an_eta_equal_to_eta_max_is_not_clipped():
    """|eta| = eta_max is within the bound: eq. (34) as computed, source 0, not counted."""
    base = PIDNNSettings(eps_min=-0.5, eps_max=0.5, w_hidden0=0.125)
    W0, wo = [[[0.125] * 2] * 3] * 3, [[1.0] * 3] * 3
    _, recs_h, _, _ = _by_hand(E_SEQ[:1], base, W0, wo)
    eta0 = recs_h[0]["eta"][0]
    s = PIDNNSettings(eps_min=-0.5, eps_max=0.5, w_hidden0=0.125, eta_max=abs(eta0))
    rec, _ = _assert_as_by_hand(E_SEQ[:1], s, W0, wo)
    assert rec["eta"][0, 0] == eta0  # the same float: the comparison is at the boundary
    assert rec["eta_source"][0, 0] == 0


def test_anti_windup_holds_by_the_integral_neurons_own_output_weight():
    """The integral neuron pushes the voltage v in the direction sign(d a_1 w_1), w_1 its
    own output weight; an integral neuron with w_1 = 0 does not push and is never held."""
    s = PIDNNSettings(eps_min=-0.5, eps_max=0.5, output_gain_V=0.5)
    wo = [[-1.0, 1.0, 1.0], [0.0, 1.0, 1.0], [1.0, -1.0, 1.0]]
    _, _, net = _run(E_SEQ[:1], s, W_DISTINCT, wo)
    inc = net.integral_increment()
    a1_before = np.array(net.a1) - inc
    assert np.all(inc != 0.0)
    v = np.sign(inc)  # the voltage saturated in the direction of d a_1
    net.anti_windup(v, np.ones(3, dtype=bool))
    w1 = np.array([row[0] for row in wo])
    held = np.sign(inc * w1) == np.sign(v)  # actuator 3 only
    assert_array_equal(held, [False, False, True])
    assert_array_equal(net.a1, np.where(held, a1_before, a1_before + inc))
