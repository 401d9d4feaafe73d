"""``rrr.optimal.tune``'s input checks (each message whole, the bounds of every range, the
order of the checks), the documented defaults handed to the solvers, and the fields and
notes of the result, on short runs."""

import dataclasses
import json
import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

import rrr_analysis as rrr
from rrr_analysis.controllers import LAWS
from rrr_analysis.errors import ConfigError
from rrr_analysis.optimal import TuningResult, tune, tuning

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

K = "control.smc.K"
C = "control.smc.C"
OK = {K: (1.0, 2.0)}


def short(key="2", **more):
    return rrr.get_scenario(key).replace(duration_s=0.2, **more)


def message(call, *args, **kwargs):
    with pytest.raises(ConfigError) as exc:
        call(*args, **kwargs)
    return str(exc.value)


def stronger_motors():
    return dataclasses.replace(rrr.RobotParams.paper(), motor=rrr.Motor(Kt=0.035))


def cost_by_hand(metrics, sync_weight, voltage_weight):
    return (metrics["rms_platform_error_mm"] + sync_weight * 1e3 * metrics["rms_sync_error_rad"]
            + voltage_weight * metrics["rms_voltage_V"])


# -- the law, the scenarios, the parameters --------------------------------------------------

def test_an_unknown_law_is_named_with_the_registered_ones():
    registered = ", ".join(LAWS)  # whatever is registered now, comma-separated
    assert registered.startswith("NONSYNC, SYNC1, SYNC2, ")
    assert message(tuning._check_law, "NOPE") == (
        f"law 'NOPE': unknown (choose from {registered})")
    assert message(tuning._check_law, 3) == f"law 3: unknown (choose from {registered})"
    assert tuning._check_law("SYNC2") == "SYNC2"


def test_tuning_a_tuned_laws_fixed_settings_names_them_and_the_base_law():
    assert message(tune, "NONSYNC-TUNED", "2", {K: (1.0, 2.0), C: (1.0, 2.0)}) == (
        "law 'NONSYNC-TUNED': control.smc.K, control.smc.C is one of its tuned settings; "
        "tune 'NONSYNC' instead")


def test_scenarios_that_are_neither_a_scenario_nor_a_key_nor_a_list():
    assert message(tuning._check_scenarios, 2.5) == (
        "scenarios = 2.5: expected a Scenario, a case key or a list of them")
    assert message(tuning._check_scenarios, []) == (
        "scenarios = []: no scenario given (a Scenario or a case key such as '2')")
    for bad in (None, True, 2.5):
        assert message(tuning._check_scenarios, [bad]) == (
            f"scenarios: {bad!r} is neither a Scenario nor a case key")
    sc = short()
    assert [s.key for s in tuning._check_scenarios(["2", 4, sc])] == ["2", "4", "2"]


def test_parameters_that_are_not_a_dict_of_bounds():
    for bad in ({}, [(K, 1.0, 2.0)]):
        assert message(tuning._check_parameters, bad) == (
            f"parameters = {bad!r}: expected a dict of setting keys to (low, high), e.g. "
            "{'control.smc.K': (0.1, 100.0)}")
    assert message(tuning._check_parameters, {"control.smc.nope": (1.0, 2.0)}) == (
        "parameter 'control.smc.nope': unknown setting (see rrr-report --list-settings)")
    assert message(tuning._check_parameters, {K: ("a", 5.0)}) == (
        "parameter 'control.smc.K': bounds ('a', 5.0): expected (low, high), two numbers")
    assert message(tuning._check_parameters, {K: (1.0,)}) == (
        "parameter 'control.smc.K': bounds (1.0,): expected (low, high), two numbers")


@pytest.mark.parametrize("key, kind", [
    ("control.smc.didt", "a str"),
    ("control.pidnn.sign0", "an int"),
    ("control.pidnn.learning", "a bool"),
    ("initial_pose", "a vector3"),
    ("control.smc", "a group"),
])
def test_a_setting_that_is_not_a_float_is_named_with_its_kind(key, kind):
    assert message(tuning._check_parameters, {key: (1.0, 2.0)}) == (
        f"parameter {key!r}: {kind} setting, not a real number: only float settings can be "
        "tuned")


@pytest.mark.parametrize("bounds", [(1.0, math.inf), (-math.inf, 1.0), (math.nan, 1.0),
                                    (1.0, math.nan)])
def test_bounds_must_both_be_finite(bounds):
    lo, hi = bounds
    assert message(tuning._check_parameters, {"control.pidnn.w_out0": bounds}) == (
        f"parameter 'control.pidnn.w_out0': bounds ({lo!r}, {hi!r}) must be finite")


def test_low_must_be_below_high():
    for lo, hi in ((2.0, 1.0), (5.0, 5.0)):
        assert message(tuning._check_parameters, {K: (lo, hi)}) == (
            f"parameter 'control.smc.K': low = {lo!r} must be below high = {hi!r}")


def test_the_bounds_of_each_settings_allowed_range():
    # an open low end refuses its own value, a closed one takes it
    assert message(tuning._check_parameters, {K: (0.0, 5.0)}) == (
        "parameter 'control.smc.K': low = 0.0 is outside the setting's allowed range (0, inf)")
    assert message(tuning._check_parameters, {"control.smc.switching_gain": (-1e-3, 1.0)}) \
        == ("parameter 'control.smc.switching_gain': low = -0.001 is outside the setting's "
            "allowed range [0, inf)")
    assert tuning._check_parameters({"control.smc.switching_gain": (0.0, 1.0)}) == [
        ("control.smc.switching_gain", 0.0, 1.0)]
    # dt_s is (0, 1]: its high end is closed
    assert tuning._check_parameters({"dt_s": (1e-4, 1.0)}) == [("dt_s", 1e-4, 1.0)]
    assert message(tuning._check_parameters, {"dt_s": (1e-4, 1.5)}) == (
        "parameter 'dt_s': high = 1.5 is outside the setting's allowed range (0, 1]")
    # every key in order, bounds as floats; an unbounded setting takes any finite range
    assert tuning._check_parameters({C: (1, 3), "control.pidnn.w_out0": (-1e6, 1e6)}) == [
        (C, 1.0, 3.0), ("control.pidnn.w_out0", -1e6, 1e6)]


def test_an_optional_setting_left_out_has_no_start():
    sc = short()
    for key in ("gear_ratio", "mismatch.J"):  # a leaf left out; a whole group left out
        assert message(tuning._setting_value, sc, key) == (
            f"parameter {key!r}: scenario '2' has no value for it (an optional setting left "
            f"out: set it first, e.g. --set {key}=...)")
    assert message(tune, "NONSYNC", sc, {"mismatch.J": (0.5, 2.0)}) == (
        "parameter 'mismatch.J': scenario '2' has no value for it (an optional setting left "
        "out: set it first, e.g. --set mismatch.J=...)")
    assert tuning._setting_value(sc.replace(**{"mismatch.J": 1.5}), "mismatch.J") == 1.5
    assert tuning._setting_value(sc, K) == 10.0


# -- tune's own arguments ----------------------------------------------------------------------

def test_an_unknown_method_is_named_with_the_searches():
    assert message(tune, "NONSYNC", "2", OK, method="BFGS") == (
        "method = 'BFGS': choose from auto, gradient, Powell, Nelder-Mead")


def test_a_cost_that_is_not_a_function():
    assert message(tune, "NONSYNC", "2", OK, cost=3) == (
        "cost = 3: expected a function of a run's metrics (or None for the default)")


@pytest.mark.parametrize("name", ["sync_weight", "voltage_weight"])
@pytest.mark.parametrize("value", [-1.0, -1, math.inf, math.nan, True, None, "1"])
def test_a_cost_weight_must_be_a_finite_number_at_least_zero(name, value):
    assert message(tune, "NONSYNC", "2", OK, **{name: value}) == (
        f"{name} = {value!r}: must be a finite number >= 0")


@pytest.mark.parametrize("name", ["max_iter", "max_evaluations"])
@pytest.mark.parametrize("value", [0, -3, 1.5, 2.0, True, None])
def test_a_solver_limit_must_be_a_whole_number_at_least_one(name, value):
    assert message(tune, "NONSYNC", "2", OK, **{name: value}) == (
        f"{name} = {value!r}: must be a whole number >= 1")


@pytest.mark.parametrize("value", [0, 0.0, -1e-6, None, "1e-6"])
def test_the_tolerance_must_be_positive(value):
    assert message(tune, "NONSYNC", "2", OK, tol=value) == f"tol = {value!r}: must be positive"


def test_the_checks_run_in_their_order_before_any_simulation(monkeypatch):
    def no_simulation(*args, **kwargs):
        raise AssertionError("simulated")

    monkeypatch.setattr(tuning._Evaluator, "run", no_simulation)
    bad = dict(law="NOPE", scenarios=[], parameters={}, method="BFGS", cost=3,
               sync_weight=-1.0, max_iter=0, tol=0.0)
    expected = [
        "law 'NOPE': unknown",
        "scenarios = []: no scenario given",
        "parameters = {}: expected a dict",
        "method = 'BFGS': choose from",
        "cost = 3: expected a function",
        "sync_weight = -1.0: must be",
        "max_iter = 0: must be",
        "tol = 0.0: must be positive",
    ]
    good = dict(law="NONSYNC", scenarios="2", parameters=OK, method="auto", cost=None,
                sync_weight=0.1, max_iter=100, tol=1e-6)
    for i, start in enumerate(expected):
        # the first i inputs good, the rest bad: the first bad one is the one named
        args = {k: (good[k] if j < i else bad[k]) for j, k in enumerate(bad)}
        assert message(tune, **args).startswith(start)
    assert message(tune, "NONSYNC", "3", OK, method="gradient").startswith(
        "method = 'gradient': not available for law 'NONSYNC': ")


# -- the defaults handed to the solvers --------------------------------------------------------

def test_the_gradient_search_runs_ipopt_with_the_documented_defaults(monkeypatch):
    import casadi

    seen = {}

    class Stop(Exception):
        pass

    def nlpsol(name, plugin, problem, opts):
        seen.update(plugin=plugin, opts=opts)
        raise Stop

    monkeypatch.setattr(casadi, "nlpsol", nlpsol)
    with pytest.raises(Stop):
        tune("NONSYNC", short(), {K: (1.0, 100.0)})
    assert seen["plugin"] == "ipopt"
    assert seen["opts"]["ipopt"]["max_iter"] == 100
    assert seen["opts"]["ipopt"]["tol"] == 1e-6


@pytest.fixture  # each test runs its own tune: a mutation run credits a call to the test making it
def powell_stopped_at_once():
    """Powell on two scenarios, another robot and a user's cost, the defaults otherwise;
    scipy's minimize stands in, recording what it is given and stopping at the start."""
    import scipy.optimize

    seen = {}

    def minimize(f, x0, method=None, bounds=None, options=None):
        seen.update(method=method, x0=np.array(x0), bounds=bounds, options=options,
                    f0=f(x0))
        return SimpleNamespace(x=np.array(x0), message="stopped at the start",
                               success=False, nit=7)

    params = stronger_motors()
    scs = [short("2"), short("4")]

    def users_cost(m):
        return 1e3 * m["max_platform_error_mm"]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(scipy.optimize, "minimize", minimize)
        res = tune("NONSYNC", scs, {K: (1.0, 100.0), C: (1.0, 50.0)}, cost=users_cost,
                   method="Powell", params=params)
    return res, seen, scs, params, users_cost


def test_powell_is_handed_its_method_bounds_start_and_the_documented_limits(
        powell_stopped_at_once):
    res, seen, *_ = powell_stopped_at_once
    assert seen["method"] == "Powell"
    assert seen["options"] == {"maxfev": 200, "xtol": 1e-6, "ftol": 1e-6}
    assert seen["bounds"] == [(0.0, 1.0), (0.0, 1.0)]
    # the start K = 10, C = 2 on the log scales of (1, 100) and (1, 50)
    np.testing.assert_allclose(seen["x0"], [0.5, math.log(2.0) / math.log(50.0)], rtol=1e-12)
    assert res.status == "stopped at the start" and res.success is False
    assert res.iterations == 7 and res.evaluations == 1


def test_every_run_of_the_search_is_the_users_cost_on_the_given_robot(powell_stopped_at_once):
    res, seen, scs, params, users_cost = powell_stopped_at_once
    own = [users_cost(rrr.simulate(sc, "NONSYNC", params=params).metrics()) for sc in scs]
    start = {K: 10.0, C: 2.0}
    at_start = [users_cost(rrr.simulate(sc, "NONSYNC", params=params, **start).metrics())
                for sc in scs]
    assert [m["scenario"] for m in res.metrics_initial] == ["2", "4"]
    assert [m["cost"] for m in res.metrics_initial] == pytest.approx(own, rel=1e-12)
    assert res.cost_initial == pytest.approx(np.mean(own), rel=1e-12)
    assert seen["f0"] == pytest.approx(np.mean(at_start), rel=1e-12)
    assert res.start_settings == start
    assert res.best_settings == pytest.approx(start, rel=1e-15)  # through the log scale
    assert [m["scenario"] for m in res.metrics] == ["2", "4"]
    assert res.cost_best == pytest.approx(np.mean(at_start), rel=1e-12)
    assert res.cost_weights is None and res.method == "Powell" and res.notes == []
    assert res.scenarios == ["2", "4"] and res.law == "NONSYNC"


# -- the result ---------------------------------------------------------------------------------

@pytest.fixture  # each test runs its own tune: a mutation run credits a call to the test making it
def gradient_cut_short():
    """One IPOPT iteration from K = 10 at the top of (1, 10), where the cost still falls
    with K: the interior iterate is worse than the start, which is kept."""
    sc = short()
    params = stronger_motors()
    before = time.perf_counter()
    res = tune("NONSYNC", sc, {K: (1.0, 10.0)}, sync_weight=0.0, voltage_weight=2.0,
               max_iter=1, params=params)
    elapsed = time.perf_counter() - before
    return res, sc, params, elapsed


def test_a_search_cut_short_keeps_its_start_and_says_so(gradient_cut_short):
    res, sc, params, _ = gradient_cut_short

    def cost(**settings):
        m = rrr.simulate(sc, "NONSYNC", params=params, **settings).metrics()
        return cost_by_hand(m, 0.0, 2.0)

    assert res.method == "gradient"
    assert res.status == "Maximum_Iterations_Exceeded" and res.success is False
    assert res.iterations == 1
    optimum = res.history[-1]["settings"]
    assert optimum[K] < 10.0
    assert res.notes == [f"the search's optimum {optimum} costs {cost(**optimum):.6g} in "
                         f"simulate, more than its start ({cost(**{K: 10.0}):.6g}): the start "
                         "is kept"]
    assert res.best_settings == res.start_settings == {K: 10.0}
    assert res.cost_best == pytest.approx(cost(**{K: 10.0}), rel=1e-12)
    assert res.metrics[0]["cost"] == pytest.approx(res.cost_best, rel=1e-12)
    assert res.cost_initial == pytest.approx(cost(), rel=1e-12)
    assert res.at_bound == [K]


def test_the_gradient_searchs_costs_are_simulates_on_the_given_robot(gradient_cut_short):
    res, sc, params, _ = gradient_cut_short
    assert len(res.history) >= 1
    for entry in res.history:
        m = rrr.simulate(sc, "NONSYNC", params=params, **entry["settings"]).metrics()
        assert entry["cost"] == pytest.approx(cost_by_hand(m, 0.0, 2.0), rel=1e-9)


def test_the_result_carries_its_inputs(gradient_cut_short):
    res, _, _, elapsed = gradient_cut_short
    assert isinstance(res, TuningResult)
    assert res.law == "NONSYNC" and res.scenarios == ["2"]
    assert res.parameters == {K: (1.0, 10.0)}
    assert res.cost_weights == {"sync_weight": 0.0, "voltage_weight": 2.0}
    assert 0.0 < res.wall_time_s <= elapsed
    data = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert data["law"] == "NONSYNC" and data["parameters"] == {K: [1.0, 10.0]}
    assert data["cost_weights"] == {"sync_weight": 0.0, "voltage_weight": 2.0}
    assert data["iterations"] == 1 and data["status"] == "Maximum_Iterations_Exceeded"


@pytest.fixture  # each test runs its own tune: a mutation run credits a call to the test making it
def flat_cost():
    """A cost no setting changes: the search cannot leave its start.  K's start (10) is
    clipped to the top of (1, 5); two linear-scale settings start exactly one unit-scale
    tolerance (1e-7) inside their bounds."""
    sc = short(**{"control.smc.switching_gain": 1e-7, "control.lqr.q_rate": 1 - 1e-7})
    bounds = {K: (1.0, 5.0), "control.smc.switching_gain": (0.0, 1.0),
              "control.lqr.q_rate": (0.0, 1.0)}
    return tune("NONSYNC", sc, bounds, cost=lambda m: 1.0, method="Powell", max_evaluations=1)


def test_a_start_outside_the_bounds_is_clipped_and_the_note_says_where(flat_cost):
    res = flat_cost
    start = {K: 5.0, "control.smc.switching_gain": 1e-7, "control.lqr.q_rate": 1 - 1e-7}
    assert res.start_settings == start
    assert res.notes == ["control.smc.K = 10.0 (the scenario's) is outside the bounds: the "
                         "search started from 5.0"]  # and none for the start kept
    assert res.best_settings == start
    assert res.cost_best == res.cost_initial == 1.0


def test_at_bound_names_only_a_value_exactly_on_its_bound(flat_cost):
    # 1e-7 from a bound on the unit scale is not on it: neither value was moved to it
    assert flat_cost.at_bound == [K]
    assert flat_cost.best_settings["control.smc.switching_gain"] == 1e-7
    assert flat_cost.best_settings["control.lqr.q_rate"] == 1 - 1e-7


def test_to_toml_writes_the_nested_tables_to_a_file(flat_cost, tmp_path):
    path = tmp_path / "tuned.toml"
    text = flat_cost.to_toml(path)
    assert path.read_bytes() == text.encode("utf-8")
    assert tomllib.loads(path.read_text(encoding="utf-8")) == {"control": {
        "smc": {"K": 5.0, "switching_gain": 1e-7}, "lqr": {"q_rate": 1 - 1e-7}}}
