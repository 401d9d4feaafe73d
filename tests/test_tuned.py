"""The -TUNED laws: the recorded optima of scripts/tune_laws.py, re-simulated."""

import numpy as np
import pytest

import rrr_analysis as rrr
from rrr_analysis.controllers import ControlSettings
from rrr_analysis.controllers.tuned import TUNED, tuned_settings
from rrr_analysis.optimal.tuning import default_cost


@pytest.mark.parametrize("law", sorted(TUNED))
def test_the_recorded_optimum_is_what_simulate_gives(law):
    """Each record's costs are the mean default cost of simulate runs over its scenarios,
    at the paper's settings and at the tuned ones, and the tuned one is lower: the record
    is neither stale nor hand-edited."""
    rec = TUNED[law]
    w = rec["cost_weights"]

    def cost(settings):
        return np.mean([default_cost(rrr.simulate(c, law, **settings).metrics(), **w)
                        for c in rec["scenarios"]])

    assert cost(rec["best_settings"]) == pytest.approx(rec["cost_best"], rel=1e-9)
    assert cost({}) == pytest.approx(rec["cost_initial"], rel=1e-9)
    assert rec["cost_best"] < rec["cost_initial"]
    for key, value in rec["best_settings"].items():
        low, high = rec["parameters"][key]
        assert low <= value <= high


def test_a_tuned_law_is_its_law_with_the_tuned_keys_over_the_scenario():
    """NONSYNC-TUNED runs NONSYNC with the tuned K and C; the scenario's other settings
    (here the measured di/dt) stay; the voltages equal NONSYNC's run at those settings."""
    law = rrr.make_law("NONSYNC-TUNED", {"smc": {"didt": "measured"}})
    smc = law.settings.smc
    best = TUNED["NONSYNC"]["best_settings"]
    assert (smc.K, smc.C, smc.didt) == (best["control.smc.K"], best["control.smc.C"],
                                        "measured")
    a = rrr.simulate("2", "NONSYNC-TUNED", duration_s=0.5)
    b = rrr.simulate("2", "NONSYNC", duration_s=0.5, **best)
    np.testing.assert_array_equal(a.voltage, b.voltage)


def test_tuned_settings_sets_only_the_named_keys():
    base = ControlSettings.from_dict({"pidnn": {"eps_max": 0.2}})
    out = tuned_settings(base, {"control.smc.K": 3.0, "control.pidnn.output_gain_V": 0.5})
    assert out.smc.K == 3.0 and out.pidnn.output_gain_V == 0.5
    assert out.pidnn.eps_max == 0.2 and out.smc.C == base.smc.C


def test_a_tuned_key_set_otherwise_is_refused_not_ignored():
    """Asking NONSYNC-TUNED for another K contradicts the law: a ConfigError naming the
    key, never a run that silently ignores it; tuning a tuned key is refused the same way."""
    from rrr_analysis.errors import ConfigError

    with pytest.raises(ConfigError, match=r"NONSYNC-TUNED: control\.smc\.K = 20\.0: a tuned"):
        rrr.simulate("2", "NONSYNC-TUNED", duration_s=0.1, **{"control.smc.K": 20.0})
    with pytest.raises(ConfigError, match=r"control\.smc\.C is one of its tuned settings"):
        rrr.tune("NONSYNC-TUNED", ["2"], {"control.smc.C": (1.0, 100.0)})
    # a key it does not tune is the scenario's (SYNC2-TUNED tunes no pidnn.eps_max)
    law = rrr.make_law("SYNC2-TUNED", {"pidnn": {"eps_max": 0.2}})
    assert law.settings.pidnn.eps_max == 0.2


def test_a_tuned_key_below_a_setting_is_refused_naming_the_setting_it_asks_for():
    """control.<group>.<name>: the group is the first part and the rest is the name, which
    the settings then refuse, by name."""
    with pytest.raises(ValueError, match=r"^unknown smc setting\(s\) \['K\.x'\] \(known: "):
        tuned_settings(rrr.ControlSettings(), {"control.smc.K.x": 1.0})


def test_every_clashing_tuned_key_is_named_with_its_value_and_the_tuned_one():
    from rrr_analysis.errors import ConfigError

    best = TUNED["NONSYNC"]["best_settings"]
    msg = (f"NONSYNC-TUNED: control.smc.K, control.smc.C = 20.0, 3.0: a tuned setting of "
           f"this law (tuned: control.smc.K = {best['control.smc.K']:.6g}, control.smc.C = "
           f"{best['control.smc.C']:.6g}); set it on NONSYNC instead")
    with pytest.raises(ConfigError) as exc:
        rrr.make_law("NONSYNC-TUNED", {"smc": {"K": 20.0, "C": 3.0}})
    assert str(exc.value) == msg
