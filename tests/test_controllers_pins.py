"""The controller settings' defaults and refusals word for word, and the Controller's step.

The references: the amplifier limit the settings documentation gives (24 V, the default of
:class:`rrr_analysis.ControlSettings`), the messages the docstrings of
:func:`rrr_analysis.default_settings` and :func:`rrr_analysis.controllers.make_controller`
promise (the input, the reason, the known names), :func:`dataclasses.asdict` for a settings
table, and for :class:`rrr_analysis.controllers.Controller` its documented step: the
saturation at +/- ``v_max_V``, a held sync voltage used as given, and the sync law fed joint
errors (shaft errors / N) and scaled by N, checked against the same network fed by hand.
"""

import dataclasses

import numpy as np
import pytest
from reference import exactly

from rrr_analysis import controllers as C
from rrr_analysis.params import RobotParams


def _refused(message, call, *args):
    with pytest.raises(ValueError, match=exactly(message)):
        call(*args)


def test_the_default_amplifier_limit_is_24_volts():
    assert C.default_settings()["v_max_V"] == 24.0 == C.ControlSettings().v_max_V
    assert C.default_settings({"v_max_V": 12.0})["v_max_V"] == 12.0


def test_an_unknown_group_names_the_known_ones():
    _refused("unknown controller setting group 'bogus' (known: smc, pidnn, fuzzy, anfis, "
             "lqr, mpc, nmpc, v_max_V)", C.default_settings, {"bogus": {}})


def test_a_group_that_is_not_a_table_is_refused():
    _refused("control.smc = 5: expected a table of settings", C.default_settings,
             {"smc": 5})


def test_unknown_settings_of_a_group_are_named_sorted_with_the_known_ones():
    _refused("unknown smc setting(s) ['A', 'Q'] (known: C, K, boundary_layer, didt, "
             "switching_gain)", C.default_settings, {"smc": {"Q": 1, "A": 2}})


def test_a_value_of_the_wrong_type_names_the_group_and_the_reason():
    _refused("control.smc = {'K': 'a', 'C': 2.0, 'didt': 'neglect', 'switching_gain': 0.0, "
             "'boundary_layer': 0.05}: '>' not supported between instances of 'str' and "
             "'int'", C.default_settings, {"smc": {"K": "a"}})


def test_a_group_of_none_keeps_its_defaults():
    assert C.default_settings({"smc": None})["smc"] == C.default_settings()["smc"]


def test_an_unknown_controller_names_the_paper_ones():
    _refused("controller 'X': unknown (choose from NONSYNC, SYNC1, SYNC2)",
             C.make_controller, "X", RobotParams.paper().motor, 0.01)


def test_make_controller_refuses_a_period_a_limit_and_groups_it_cannot_use():
    motor = RobotParams.paper().motor
    _refused("dt_s = 0.0: must be positive", C.make_controller, "NONSYNC", motor, 0.0)
    _refused("dt_s = -0.01: must be positive", C.make_controller, "SYNC2", motor, -0.01)
    _refused("unknown controller setting group(s) ['bogus', 'zz']", C.make_controller,
             "NONSYNC", motor, 0.01, {"zz": {}, "bogus": {}, "smc": {}})
    _refused("v_max_V = 0.0: must be positive", C.make_controller, "SYNC2", motor, 0.01,
             {"v_max_V": 0})


def test_make_controller_defaults_to_the_24_volt_limit_and_no_gearing():
    motor = RobotParams.paper().motor
    ctrl = C.make_controller("SYNC2", motor, 0.01)
    assert (ctrl.v_max, ctrl.gear_ratio) == (24.0, 1.0)
    assert C.make_controller("NONSYNC", motor, 0.01, {"v_max_V": 12}).v_max == 12.0
    assert C.Controller("NONSYNC", ctrl.tracking, None, 24.0).gear_ratio == 1.0


class _ConstantTracking:
    """A tracking law that asks for the same voltages every period."""

    def __init__(self, volts):
        self.volts = np.asarray(volts, dtype=float)

    def voltage(self, *signals):
        return self.volts.copy(), np.zeros(3)

    def reset(self):
        pass


def test_a_voltage_at_the_limit_is_not_saturated_and_one_beyond_it_is_clipped():
    ctrl = C.Controller("NONSYNC", _ConstantTracking([24.0, -24.0, -24.5]), None, 24.0)
    v, parts = ctrl.step(*[np.zeros(3)] * 6)
    assert parts["saturated"].tolist() == [False, False, True]
    np.testing.assert_array_equal(v, [24.0, -24.0, -24.0])


def _signals():
    theta_r = np.array([0.3, -0.2, 0.1])
    return theta_r, np.full(3, 0.5), np.zeros(3), theta_r - [0.02, 0.05, -0.01], \
        np.zeros(3), np.full(3, 0.1)


def test_the_sync_law_reads_joint_errors_and_is_scaled_by_the_gear_ratio():
    motor, n = RobotParams.paper().motor, 2.0
    ctrl = C.make_controller("SYNC2", motor, 0.01, gear_ratio=n)
    net = C.PIDNN(C.ControlSettings().pidnn)  # the same network, fed by hand
    theta_r, dtheta_r, ddtheta_r, theta, omega, current = _signals()
    v, parts = ctrl.step(theta_r, dtheta_r, ddtheta_r, theta, omega, current)
    v_sync, _ = net.step((theta_r - theta) / n)
    np.testing.assert_allclose(parts["v_sync_V"], n * v_sync, rtol=1e-12, atol=0)
    assert np.abs(v_sync).max() > 0
    np.testing.assert_allclose(v, parts["v_track_V"] + parts["v_sync_V"], rtol=1e-12)


def test_a_held_sync_voltage_is_used_as_given_and_none_runs_the_sync_law():
    motor = RobotParams.paper().motor
    a, b = (C.make_controller("SYNC2", motor, 0.01) for _ in range(2))
    signals = _signals()
    held = b.sync_voltage(signals[0], signals[3])
    np.testing.assert_array_equal(a.step(*signals)[0], b.step(*signals, sync=held)[0])
    zero = (np.zeros(3), None)
    v, parts = a.step(*signals, sync=zero)
    np.testing.assert_array_equal(v, parts["v_track_V"])


def test_a_nonsync_controller_has_zero_sync_voltage_and_resets():
    ctrl = C.make_controller("NONSYNC", RobotParams.paper().motor, 0.01)
    v_sync, record = ctrl.sync_voltage(np.ones(3), np.zeros(3))
    assert v_sync.shape == (3,) and not v_sync.any() and record is None
    ctrl.reset()  # nothing to clear but the SMC's


def test_reset_clears_the_sync_laws_state():
    signals = _signals()
    ctrl = C.make_controller("SYNC2", RobotParams.paper().motor, 0.01)
    first = ctrl.step(*signals)[1]["v_sync_V"]
    later = [ctrl.step(*signals)[1]["v_sync_V"] for _ in range(3)][-1]
    assert not np.array_equal(first, later)  # the network learned
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.step(*signals)[1]["v_sync_V"], first)


def test_a_settings_table_is_its_objects_asdict_with_a_list_copied():
    weights = [0.1, 0.2, 0.3]
    table = C.default_settings({"pidnn": {"w_hidden0": weights}})["pidnn"]
    assert table == dataclasses.asdict(C.PIDNNSettings(w_hidden0=weights))
    assert table["w_hidden0"] == weights and table["w_hidden0"] is not weights


def test_a_controller_is_named_by_what_it_was_built_as():
    motor = RobotParams.paper().motor
    assert [C.make_controller(n, motor, 0.01).name for n in C.CONTROLLERS] == \
        list(C.CONTROLLERS)


@pytest.mark.parametrize("v_max", [0, -1.0, True, "24"])
def test_settings_refuse_a_limit_that_is_not_a_positive_number(v_max):
    _refused(f"v_max_V = {v_max!r}: must be a positive number of volts",
             C.ControlSettings.from_dict, {"v_max_V": v_max})


def test_a_paper_law_of_an_unknown_name_names_the_papers():
    _refused("controller 'LQR2': unknown (choose from NONSYNC, SYNC1, SYNC2)", C.PaperLaw,
             "LQR2")


@pytest.fixture
def registry():
    """The law registry, restored after the test."""
    saved = dict(C.LAWS)
    yield C.LAWS
    C.LAWS.clear()
    C.LAWS.update(saved)


def _factory(settings):
    return C.PaperLaw("NONSYNC", settings)


@pytest.mark.parametrize("name", ["", "A,B", "A B", "A\tB", "A\nB", "A=B", 7, None])
def test_a_law_name_a_list_could_not_hold_is_refused(registry, name):
    before = dict(registry)
    _refused(f"law name {name!r}: must be a non-empty string without commas, spaces or '=' "
             "(it is given in lists such as --controllers)", C.register_law, name, _factory)
    assert registry == before


def test_a_taken_name_needs_replace_and_a_factory_must_be_callable(registry):
    _refused("law 'NONSYNC' is registered already (replace=True replaces it)",
             C.register_law, "NONSYNC", _factory)
    _refused("law 'MAX-SYNC': the factory 42 is not callable", C.register_law, "MAX-SYNC", 42)
    assert "MAX-SYNC" not in registry
    C.register_law("MAX-SYNC", _factory)
    C.register_law("SYNC2", _factory, replace=True)
    assert registry["MAX-SYNC"] is _factory and registry["SYNC2"] is _factory
    law = C.make_law("SYNC2", {"smc": {"K": 20.0}})
    assert (law.name, law.settings.smc.K) == ("NONSYNC", 20.0)


def test_make_law_names_an_unknown_law_and_a_bad_setting_as_config_errors():
    from rrr_analysis.errors import ConfigError

    with pytest.raises(ConfigError, match=exactly(
            f"controller 'PID': unknown (choose from {', '.join(C.LAWS)})")):
        C.make_law("PID")
    with pytest.raises(ConfigError, match=exactly(
            "control: unknown smc setting(s) ['Q'] (known: C, K, boundary_layer, didt, "
            "switching_gain)")):
        C.make_law("SYNC2", {"smc": {"Q": 1}})
    settings = C.ControlSettings.from_dict({"pidnn": {"learning": False}})
    assert C.make_law("SYNC2", settings).settings is settings
    assert C.make_law("SYNC1").settings == C.ControlSettings()


def test_a_paper_law_before_its_first_run_has_no_controller_and_no_guard_hits():
    law = C.PaperLaw("SYNC2")
    assert law.controller is None and law.guard_hits == {}
    assert law.settings == C.ControlSettings()
