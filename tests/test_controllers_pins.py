"""The controller settings' defaults and refusals, word for word.

The references: the amplifier limit the settings documentation gives (24 V, the default of
:class:`rrr_analysis.ControlSettings`), and the messages the docstrings of
:func:`rrr_analysis.default_settings` and :func:`rrr_analysis.controllers.make_controller`
promise (the input, the reason, the known names).
"""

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
