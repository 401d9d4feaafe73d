"""The gradient search's preconditions and the NONSYNC constants it differentiates by: each
reason the symbolic rollout is unavailable with its whole message, and K, C and the SMC's
rate coefficient written into the law's constants as the SMC computes them."""

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from rrr_analysis import controllers
from rrr_analysis.controllers import PaperLaw
from rrr_analysis.controllers.symbolic import SMC_CONSTANTS
from rrr_analysis.optimal.rollout import (
    GRADIENT_PARAMETERS,
    _gradient_unavailable,
    _plants,
    _smc_constants,
)
from rrr_analysis.params import RobotParams
from rrr_analysis.scenarios import get_scenario

KC = ["control.smc.K", "control.smc.C"]


def test_the_gradient_search_covers_nonsyncs_k_and_c_only():
    assert GRADIENT_PARAMETERS == {"NONSYNC": ("control.smc.K", "control.smc.C")}


@pytest.mark.parametrize("keys", [KC, ["control.smc.K"], ["control.smc.C"]])
def test_nonsync_on_the_decoupled_plant_at_one_rate_has_a_symbolic_rollout(keys):
    assert _gradient_unavailable("NONSYNC", [get_scenario("1"), get_scenario("2")], keys,
                                 False) is None


def test_a_users_cost_has_no_symbolic_form():
    assert _gradient_unavailable("NONSYNC", [get_scenario("2")], KC, True) == (
        "a user's cost function has no symbolic form")


@pytest.mark.parametrize("law", ["SYNC1", "SYNC2", "LQR"])
def test_a_law_without_a_differentiable_closed_loop_is_named(law):
    assert _gradient_unavailable(law, [get_scenario("2")], KC, False) == (
        f"law {law!r} has no differentiable closed loop (the gradient search covers NONSYNC)")


@pytest.mark.parametrize("factory", [
    # another of the paper's laws under the name, and a law of a user's that is named so
    lambda settings: PaperLaw("SYNC1", settings),
    lambda settings: SimpleNamespace(name="NONSYNC")])
def test_a_law_registered_anew_under_the_name_has_no_symbolic_closed_loop(monkeypatch, factory):
    monkeypatch.setitem(controllers.LAWS, "NONSYNC", factory)
    assert _gradient_unavailable("NONSYNC", [get_scenario("2")], KC, False) == (
        "law 'NONSYNC' is registered anew and has no symbolic closed loop here")


def test_the_laws_own_factory_is_probed_with_the_first_scenarios_settings(monkeypatch):
    seen = []
    own = controllers.LAWS["NONSYNC"]
    monkeypatch.setitem(controllers.LAWS, "NONSYNC",
                        lambda settings: seen.append(settings) or own(settings))
    sc = get_scenario("2").replace(**{"control.smc.K": 7.0})
    assert _gradient_unavailable("NONSYNC", [sc, get_scenario("1")], KC, False) is None
    assert seen == [sc.control]


def test_the_settings_it_cannot_differentiate_by_are_named_all():
    keys = ["control.smc.K", "control.smc.didt", "dt_s"]
    assert _gradient_unavailable("NONSYNC", [get_scenario("2")], keys, False) == (
        "law 'NONSYNC': the gradient search differentiates by control.smc.K, control.smc.C, "
        "not control.smc.didt, dt_s")


@pytest.mark.parametrize("order", [0, 1])
def test_a_multibody_scenario_anywhere_in_the_list_is_named(order):
    scs = [get_scenario("2"), get_scenario("3")][::1 if order else -1]
    assert _gradient_unavailable("NONSYNC", scs, KC, False) == (
        "scenario '3': the multibody plant's rollout is searched without derivatives (the "
        "gradient search covers the decoupled plant)")


def test_a_multirate_scenario_is_named_with_its_substeps():
    sc = get_scenario("2").replace(smc_substeps=4)
    assert _gradient_unavailable("NONSYNC", [get_scenario("1"), sc], KC, False) == (
        f"scenario {sc.key!r}: smc_substeps = 4 (multirate)")


def test_the_checks_come_in_order_cost_law_keys_then_scenarios():
    multibody = [get_scenario("3")]
    assert _gradient_unavailable("SYNC1", multibody, ["dt_s"], True).startswith("a user's")
    assert _gradient_unavailable("SYNC1", multibody, ["dt_s"], False).startswith("law 'SYNC1'")
    assert "not dt_s" in _gradient_unavailable("NONSYNC", multibody, ["dt_s"], False)


CONSTANTS = [float(i + 1) for i in range(len(SMC_CONSTANTS))]


def _evaluated(values):
    """The constants _smc_constants makes of CONSTANTS, K and C given as numbers."""
    m = RobotParams.paper().motor
    context = SimpleNamespace(motor=m)
    p = ca.MX.sym("p", 2)
    given = {k: p[i] for i, k in enumerate(KC) if k in values}
    expr = _smc_constants(CONSTANTS, context, given)
    f = ca.Function("f", [p], [expr])
    out = np.asarray(f([values.get(KC[0], 0.0), values.get(KC[1], 0.0)])).ravel()
    return m, out


def test_k_and_c_go_into_the_constants_and_the_rate_coefficient_follows_c():
    m, out = _evaluated({"control.smc.K": 12.5, "control.smc.C": 3.25})
    want = list(CONSTANTS)
    want[SMC_CONSTANTS.index("K")] = 12.5
    want[SMC_CONSTANTS.index("C")] = 3.25
    # the SMC's w coefficient: (Ra b + Kb Kt) / (Ra J) - C
    want[SMC_CONSTANTS.index("w_coeff")] = (m.Ra * m.b + m.Kb * m.Kt) / (m.Ra * m.J) - 3.25
    np.testing.assert_allclose(out, want, rtol=1e-15)


def test_k_alone_leaves_c_and_the_rate_coefficient_as_they_were():
    _, out = _evaluated({"control.smc.K": 12.5})
    want = list(CONSTANTS)
    want[SMC_CONSTANTS.index("K")] = 12.5
    np.testing.assert_array_equal(out, want)


def test_c_alone_leaves_k_as_it_was():
    m, out = _evaluated({"control.smc.C": 3.25})
    want = list(CONSTANTS)
    want[SMC_CONSTANTS.index("C")] = 3.25
    want[SMC_CONSTANTS.index("w_coeff")] = (m.Ra * m.b + m.Kb * m.Kt) / (m.Ra * m.J) - 3.25
    np.testing.assert_allclose(out, want, rtol=1e-15)


def test_the_rate_coefficient_is_the_smcs_own_at_the_same_c():
    from rrr_analysis.controllers.smc import SMC

    sc = get_scenario("2")
    smc = SMC(RobotParams.paper().motor, sc.control.smc, sc.dt_s)
    _, out = _evaluated({"control.smc.C": sc.control.smc.C})
    assert out[SMC_CONSTANTS.index("w_coeff")] == pytest.approx(smc._w_coeff, rel=1e-14)


def test_the_true_plant_is_the_nominal_one_unless_the_scenario_has_a_mismatch():
    nominal, true = _plants(get_scenario("2"), None)
    assert true is nominal
    nominal4, true4 = _plants(get_scenario("4"), None)
    assert true4 is not nominal4
    mm = get_scenario("4").mismatch
    assert true4.params.motor.J == pytest.approx(nominal4.params.motor.J * mm.J)


def test_the_rollout_is_simulates_closed_loop_off_every_default():
    """Another robot (other proximal links, the other working mode, a heavier rotor), a gear,
    a switching term, the measured di/dt (the law's state), a lower voltage limit, and a start
    on the other turn of joint 3 from the reference's (its IK angle past -pi, the reference's
    near +pi): the rollout must read each as simulate does."""
    import dataclasses

    import rrr_analysis as rrr
    from rrr_analysis.optimal.tuning import default_cost, rollout_function

    paper = RobotParams.paper()
    robot = dataclasses.replace(
        paper, geometry=dataclasses.replace(paper.geometry, mode=(-1, -1, -1),
                                            link1=(0.41, 0.4, 0.39)),
        motor=dataclasses.replace(paper.motor, J=1.5 * paper.motor.J))
    sc = get_scenario("2").replace(duration_s=0.5, gear_ratio=3.0, substeps=2,
                                   initial_pose=[0.56, 0.35, -0.3],
                                   **{"control.smc.switching_gain": 0.3,
                                      "control.smc.didt": "measured",
                                      "control.v_max_V": 8.0})
    from rrr_analysis.kinematics import inverse_kinematics

    turns = (inverse_kinematics(sc.initial_pose, robot)
             - inverse_kinematics([0.53, 0.35, 0.0], robot)) / (2 * np.pi)  # the circle's start
    assert np.round(turns).tolist() == [0, 0, -1]
    K, C = 40.0, 6.0
    out = rollout_function("NONSYNC", sc, KC, params=robot)(np.array([K, C]))
    m = rrr.simulate(sc, "NONSYNC", params=robot, **{KC[0]: K, KC[1]: C}).metrics()
    np.testing.assert_allclose([float(v) for v in out],
                               [default_cost(m), m["rms_platform_error_mm"],
                                m["rms_sync_error_rad"], m["rms_voltage_V"]], rtol=1e-11)
