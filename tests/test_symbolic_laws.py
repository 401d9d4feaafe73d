"""The paper's laws as CasADi steps (``rrr_analysis.controllers.symbolic``), one step at a time,
against the Python laws at the edges the closed-loop runs do not reach.

The references: :meth:`PIDNN.step` over the error sequences of ``test_pidnn_step`` with its
guards at their boundaries (|du| = du_min, |w| = w_min, w = 0, |eta| = eta_max, dy = 0,
a subnormal dy), and :meth:`Controller.step`'s saturation for a voltage at the limit (not
saturated) and beyond it.
The compiled step is driven with the reference angle as the error (measured angles zero) and
a limit too high to saturate, so its synchronization part sees exactly the errors fed by hand.
"""

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from reference import split_record
from test_pidnn_step import E_SEQ, W_DISTINCT, _by_hand, _run, _two_steps_du

from rrr_analysis.controllers import ControlSettings, PaperLaw
from rrr_analysis.controllers.law import LawContext
from rrr_analysis.controllers.pidnn import PIDNN, PIDNNSettings
from rrr_analysis.controllers.symbolic import _PER_K, SYNC2_RECORDS, smc_step
from rrr_analysis.params import RobotParams


def _context(v_max_V=1e9, gear_ratio=1.0):
    return LawContext(params=RobotParams.paper(), plant_name="decoupled",
                      gear_ratio=gear_ratio, dt_s=0.01, control_period_s=0.01, substeps=1,
                      v_max_V=v_max_V, trajectory=None, settings=None,
                      plant_factory=lambda: None)


def _compiled_sync2(errors, pidnn, gear_ratio=1.0, W0=None):
    """SYNC2's compiled step over ``errors`` (steps x 3, at the joints), from the hidden
    weights ``W0`` (3 x 3 x 2; None: the settings'): per step the sync voltages at the joints
    (v_sync / N), the PIDNNC's packed row and its guard counts."""
    law = PaperLaw("SYNC2", ControlSettings(pidnn=pidnn))
    sym = law.symbolic(_context(gear_ratio=gear_ratio))
    step, state = sym.build(), sym.state0.copy()
    if W0 is not None:  # the state's layout: 4 of the SMC, then per actuator W row-major
        for k in range(3):
            state[4 + k * _PER_K:4 + k * _PER_K + 6] = np.ravel(W0[k])
    us, rows, hits = [], [], dict.fromkeys(PIDNN.GUARDS, 0)
    for e in np.asarray(errors, dtype=float):
        ref = np.r_[gear_ratio * e, np.zeros(6)]
        v, state, record = (np.asarray(a).ravel() for a in step(state, ref, np.zeros(9),
                                                                 sym.constants))
        rec = split_record(record, SYNC2_RECORDS)
        us.append(rec["v_sync_V"] / gear_ratio)
        rows.append(rec["pidnn_row"])
        for g in PIDNN.GUARDS:
            hits[g] += int(rec[f"guard_{g}"][0])
    return np.array(us), np.array(rows), hits


def _assert_compiled_is_python(errors, pidnn, gear_ratio=1.0, W0=None):
    us, rows, hits = _compiled_sync2(errors, pidnn, gear_ratio, W0)
    us_p, rec_p, net = _run(errors, pidnn, W0)
    rec = PIDNN.unpack(rows)
    assert_array_equal(us, us_p)
    for name in rec_p:
        assert_array_equal(rec[name], rec_p[name], err_msg=name)
    assert hits == net.guard_hits
    return rec, hits


BASE = dict(eps_min=-0.5, eps_max=0.5, output_gain_V=0.5, w_hidden0=0.125)


@pytest.mark.parametrize("learning, clip_inputs", [(True, True), (False, False)])
def test_the_compiled_pidnn_follows_the_python_steps(learning, clip_inputs):
    settings = PIDNNSettings(**BASE, learning=learning, clip_inputs=clip_inputs)
    rec, _ = _assert_compiled_is_python(3 * E_SEQ, settings, gear_ratio=2.5)
    assert np.abs(rec["eta"]).max() > 0 if learning else not rec["eta"].any()
    if not clip_inputs:
        assert np.abs(rec["inputs"]).max() > 1  # an input outside [-1, 1] is kept


@pytest.mark.parametrize("learning", [True, False])
def test_the_compiled_pidnn_with_distinct_hidden_weights_follows_the_python_steps(learning):
    """Every hidden neuron and input its own weight (the layout of the step's state), so a
    swapped index in eqs. (17)-(18) or (22) changes the voltages of the following steps."""
    settings = PIDNNSettings(**BASE, learning=learning)
    _assert_compiled_is_python(E_SEQ, settings, W0=W_DISTINCT)


def test_the_compiled_sign_of_dy_du_updates_at_du_equal_to_du_min():
    e1, e2 = E_SEQ[0], np.array([0.125, -0.25, -0.125])
    du = _two_steps_du(e1, PIDNNSettings(**BASE))
    rec, hits = _assert_compiled_is_python([e1, e2], PIDNNSettings(**BASE,
                                                                    du_min=abs(du[0])))
    eps = e2[0] - e2[1:]
    assert rec["p"][1, 0] == -eps.sum()  # both signs flipped for actuator 1


def test_the_compiled_zero_dy_keeps_the_last_sign_and_counts_it():
    e1 = E_SEQ[0]
    e2 = np.array([0.125, e1[1], e1[2]])  # actuator 1 sees y = (e_2, e_3) unchanged
    rec, hits = _assert_compiled_is_python([e1, e2], PIDNNSettings(**BASE))
    assert rec["p"][1, 0] == np.sum(e2[0] - e2[1:]) and hits["du_small"] >= 2


@pytest.mark.parametrize("dy, gain", [
    pytest.param(5e-324, 64.0, id="dy/du-underflows"),  # the sign stays +1
    pytest.param(-5e-324, 0.5, id="dy*du=-0"),  # still negative: the sign is -1
])
def test_the_compiled_sign_of_dy_du_is_right_for_a_subnormal_dy(dy, gain):
    """e_2 moves from 0 by one subnormal, seen by actuator 1 as dy_1 (du_1 > 0)."""
    e1, e2 = np.array([0.25, 0.0, 0.0625]), np.array([0.125, dy, 0.0625])
    rec, _ = _assert_compiled_is_python([e1, e2], PIDNNSettings(eps_min=-0.5, eps_max=0.5,
                                                                output_gain_V=gain))
    eps = e2[0] - e2[1:]
    assert rec["p"][1, 0] == np.sign(dy) * eps[0] + eps[1]


@pytest.mark.parametrize("w_hidden0, pinned", [(2.0**-10, 0), (0.0, 3), (-2.0**-11, 3)])
def test_the_compiled_w_min_guard_is_strict_and_keeps_the_sign(w_hidden0, pinned):
    s = PIDNNSettings(eps_min=-0.5, eps_max=0.5, w_min=2.0**-10, w_hidden0=w_hidden0)
    rec, hits = _assert_compiled_is_python(E_SEQ[:2], s)
    assert_array_equal(rec["w_pinned"][0], pinned)
    assert_array_equal(rec["S"][0], (1 if w_hidden0 >= 0 else -1) * 3 * 2.0**10)


def test_the_compiled_eta_at_eta_max_is_kept_and_above_it_clipped():
    W0 = [[[0.125] * 2] * 3] * 3
    _, recs, _, _ = _by_hand(E_SEQ[:1], PIDNNSettings(**BASE), W0, [[1.0] * 3] * 3)
    eta0 = recs[0]["eta"]
    at = PIDNNSettings(**BASE, eta_max=float(np.abs(eta0).max()))
    rec, hits = _assert_compiled_is_python(E_SEQ[:1], at)
    assert rec["eta"][0, np.abs(eta0).argmax()] == eta0[np.abs(eta0).argmax()]
    below = PIDNNSettings(**BASE, eta_max=float(np.abs(eta0).min()) / 2)
    rec, hits = _assert_compiled_is_python(E_SEQ[:3], below)
    assert hits["eta_clipped"] >= 3 and np.abs(rec["eta"]).max() == below.eta_max


def test_the_compiled_q_guard_and_a_second_sign0():
    s = PIDNNSettings(**{**BASE, "w_hidden0": 0.5}, q_min=1e-2, sign0=-1)
    rec, hits = _assert_compiled_is_python(E_SEQ, s)
    assert hits["q_small"] > 0 and (rec["eta_source"] == 1).any()


def test_the_compiled_nonsync_saturation_at_the_limit_is_not_saturated():
    """v = gain * ddtheta_r with everything else zero: 24 V at a 24 V limit is kept and not
    flagged, 48 V is clipped and flagged (as :meth:`Controller.step` does)."""
    step = smc_step(False, False)
    constants = np.array([24.0, 0, 0, 2.0, 10.0, 0, 0.05, 0.01, 24.0])  # gain 24, v_max 24
    ref = np.r_[np.zeros(6), 1.0, -1.0, 2.0]
    v, _, record = (np.asarray(a).ravel() for a in step(np.zeros(4), ref, np.zeros(9),
                                                       constants))
    assert_array_equal(v, [24.0, -24.0, 24.0])
    assert_array_equal(record, [24.0, -24.0, 48.0, 0, 0, 1])
