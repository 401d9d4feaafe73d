"""The searches inside ``rrr.optimal.tune``: the unit scale against its mapping by hand, the
cost of a run against simulate's metrics, what scipy's ``minimize`` and CasADi's IPOPT are
handed (spied on), what is reported back from them, the rollout function's public names and
weights, and the IPOPT iteration callback as CasADi reads it."""

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
import scipy.optimize
from numpy.testing import assert_allclose

import rrr_analysis as rrr
from rrr_analysis.errors import ConfigError, SimulationDivergedError
from rrr_analysis.optimal import tuning
from rrr_analysis.optimal.tuning import DIVERGED_COST, default_cost, rollout_function, tune

K, C = "control.smc.K", "control.smc.C"
#: K from 10 (the paper's) on a log scale over three decades, C from 2 over two
BOUNDS = {K: (1.0, 1000.0), C: (1.0, 100.0)}
#: the paper's start (K = 10, C = 2) on that unit scale, by hand
U_START = [math.log(10.0) / math.log(1000.0), math.log(2.0) / math.log(100.0)]
#: a pair that NONSYNC's cross rules refuse (the PIDNN's eps range is reversed)
REFUSED = {"control.pidnn.eps_min": 1.0, "control.pidnn.eps_max": 0.5}


def short(key="2", duration_s=0.2):
    return rrr.get_scenario(key).replace(duration_s=duration_s)


def heavier_robot():
    """The paper's robot with 1.5 times the motor inertia: a cost unlike the paper's."""
    paper = rrr.RobotParams.paper()
    return dataclasses.replace(paper, motor=dataclasses.replace(paper.motor,
                                                                J=1.5 * paper.motor.J))


def simulated_cost(sc, params=None, **settings):
    return default_cost(rrr.simulate(sc, "NONSYNC", params=params, **settings).metrics())


# -- the unit scale ------------------------------------------------------------------------

#: log (low > 0), linear (low < 0) and linear (low = 0: no logarithm of zero)
SPECS = [("a", 0.1, 1000.0), ("b", -2.0, 6.0), ("c", 0.0, 4.0)]


def by_hand(u):
    """SPECS' values at unit coordinates u: 0.1 x 10^(4 u), -2 + 8 u, 4 u."""
    return [0.1 * 10.0 ** (4.0 * u[0]), -2.0 + 8.0 * u[1], 4.0 * u[2]]


@pytest.mark.parametrize("u", [[0.25, 0.25, 0.25], [0.5, 0.125, 0.75], [0.9, 0.6, 0.3]])
def test_the_scale_maps_log_and_linear_settings_to_the_unit_box_and_back(u):
    scale = tuning._Scale(SPECS)
    v = scale.values(u)
    assert_allclose(v, by_hand(u), rtol=1e-12, atol=1e-14)
    assert_allclose(scale.unit(by_hand(u)), u, rtol=1e-12)
    assert scale.settings(v) == {"a": pytest.approx(by_hand(u)[0], rel=1e-12),
                                 "b": pytest.approx(by_hand(u)[1], abs=1e-14),
                                 "c": pytest.approx(by_hand(u)[2], rel=1e-12)}


def test_the_scales_symbolic_form_is_its_numeric_one():
    scale = tuning._Scale(SPECS)
    u = ca.MX.sym("u", 3)
    f = ca.Function("values", [u], [ca.vertcat(*scale.symbolic(u))])
    for point in ([0.25, 0.25, 0.25], [0.5, 0.125, 0.75], [0.9, 0.6, 0.3]):
        assert_allclose(np.asarray(f(point)).ravel(), by_hand(point), rtol=1e-12,
                        atol=1e-14)


def test_within_1e7_of_either_end_of_the_unit_scale_is_the_bound_exactly():
    scale = tuning._Scale(SPECS)
    lows, highs = [0.1, -2.0, 0.0], [1000.0, 6.0, 4.0]
    for u in (0.0, 5e-8, -0.5):
        assert list(scale.values([u] * 3)) == lows
    for u in (1.0, 1 - 5e-8, 1.5):
        assert list(scale.values([u] * 3)) == highs
    # at 1e-7 itself the scale is no longer at the bound
    for u in (1e-7, 1 - 1e-7):
        v = scale.values([u] * 3)
        assert_allclose(v, by_hand([u] * 3), rtol=1e-12, atol=1e-14)
        assert all(lo < x < hi for lo, x, hi in zip(lows, v, highs, strict=True))


def test_a_value_outside_the_bounds_is_at_the_end_of_the_unit_scale():
    scale = tuning._Scale(SPECS)
    assert list(scale.unit([0.01, -5.0, -1.0])) == [0.0, 0.0, 0.0]
    assert list(scale.unit([1e4, 7.0, 4.5])) == [1.0, 1.0, 1.0]


@pytest.mark.parametrize("low, width", [(9.868842363928767e-05, 1.0854747669146495e-09),
                                        (0.00012044035867351663, 3.1145482390665273e-09),
                                        (344.27452206011316, 1.9319305681377974e-12)])
def test_the_values_stay_within_a_narrow_range_to_the_last_bit(low, width):
    """A range a billionth wide: exp(log(.)) rounds past its ends, the values do not."""
    high = low * (1 + width)
    scale = tuning._Scale([("k", low, high)])
    for u in np.concatenate([[1e-7, 1 - 1e-7], np.linspace(1e-7, 1 - 1e-7, 201)]):
        (v,) = scale.values([u])
        assert low <= v <= high


# -- the cost of settings, by simulate ----------------------------------------------------

def test_a_run_costs_the_mean_of_the_default_cost_over_the_scenarios_on_the_given_robot():
    scs, robot = [short("2"), short("4")], heavier_robot()
    ev = tuning._Evaluator("NONSYNC", scs, default_cost, robot)
    cost, metrics = ev.run({K: 20.0})
    runs = [rrr.simulate(sc, "NONSYNC", params=robot, **{K: 20.0}).metrics() for sc in scs]
    each = [default_cost(m) for m in runs]
    assert cost == pytest.approx(np.mean(each), rel=1e-12)
    assert metrics == [{"scenario": "2", "cost": pytest.approx(each[0], rel=1e-12), **runs[0]},
                       {"scenario": "4", "cost": pytest.approx(each[1], rel=1e-12), **runs[1]}]
    paper = np.mean([simulated_cost(sc, **{K: 20.0}) for sc in scs])
    assert abs(cost - paper) > 1e-3 * paper  # the robot given is the one simulated


def test_a_refused_combination_is_bad_input_unless_asked_and_then_twice_the_diverged_cost():
    scs = [short("2"), short("4")]
    ev = tuning._Evaluator("NONSYNC", scs, default_cost, None)
    with pytest.raises(ConfigError) as direct:
        rrr.simulate(scs[0], "NONSYNC", **REFUSED)
    with pytest.raises(ConfigError, match="eps_min < eps_max"):
        ev.run(REFUSED)
    cost, metrics = ev.run(REFUSED, strict=False)
    assert cost == 2 * DIVERGED_COST
    assert metrics == [{"scenario": key, "cost": 2 * DIVERGED_COST,
                        "refused": str(direct.value)} for key in ("2", "4")]


def test_a_diverged_run_costs_more_the_earlier_it_diverges_in_the_run():
    scs = [short("2"), short("4")]
    gains = {K: 2000.0, C: 2000.0}
    ev = tuning._Evaluator("NONSYNC", scs, default_cost, None)
    cost, metrics = ev.run(gains)
    expected = []
    for sc in scs:
        with pytest.raises(SimulationDivergedError) as exc:
            rrr.simulate(sc, "NONSYNC", **gains)
        t = exc.value.time_s
        assert 0 < t < 0.2
        expected.append({"scenario": sc.key, "cost": DIVERGED_COST * (2.0 - t / 0.2),
                         "diverged_at_s": t, "diverged": exc.value.where})
    assert metrics == expected
    assert cost == pytest.approx(np.mean([m["cost"] for m in expected]), rel=1e-12)


def test_a_cost_function_returning_nan_is_an_error_naming_the_scenario():
    ev = tuning._Evaluator("NONSYNC", [short("4")], lambda m: float("nan"), None)
    with pytest.raises(ConfigError, match=r"cost.*nan.*'4'"):
        ev.run({K: 20.0})


# -- the derivative-free search: what scipy is handed and what comes back ------------------

class MinimizeSpy:
    """Stands in for ``scipy.optimize.minimize``: records its arguments, runs the real one."""

    def __init__(self, monkeypatch):
        self.real = scipy.optimize.minimize
        self.calls = []
        monkeypatch.setattr(scipy.optimize, "minimize", self)

    def __call__(self, fun, x0, **kwargs):
        out = self.real(fun, x0, **kwargs)
        self.calls.append({"fun": fun, "x0": np.array(x0, dtype=float), **kwargs,
                           "result": out})
        return out


@pytest.mark.parametrize("method, tols", [("Powell", {"xtol": 1e-3, "ftol": 1e-3}),
                                          ("Nelder-Mead", {"xatol": 1e-3, "fatol": 1e-3})])
def test_the_derivative_free_search_hands_scipy_its_method_bounds_and_limits(
        monkeypatch, method, tols):
    spy = MinimizeSpy(monkeypatch)
    res = tune("NONSYNC", short(), BOUNDS, method=method, max_evaluations=6, tol=1e-3)
    (call,) = spy.calls
    assert call["method"] == method
    assert call["bounds"] == [(0.0, 1.0), (0.0, 1.0)]
    assert call["options"] == {"maxfev": 6, **tols}
    assert_allclose(call["x0"], U_START, rtol=1e-12)
    out = call["result"]
    assert out.nfev <= 6  # the limit is scipy's
    assert res.status == str(out.message) and res.success is bool(out.success)
    assert res.iterations == out.nit
    assert res.evaluations == len(res.history) <= 7


class Quadratic:
    """An evaluator whose cost is (log10 K - log10 30)^2 + (log10 C - 1)^2, counting runs."""

    def __init__(self):
        self.runs = []

    def cost(self, settings):
        return ((math.log10(settings[K]) - math.log10(30.0)) ** 2
                + (math.log10(settings[C]) - 1.0) ** 2)

    def run(self, settings, strict=True):
        self.runs.append(dict(settings))
        return self.cost(settings), []


def search(monkeypatch, method, max_evaluations):
    spy = MinimizeSpy(monkeypatch)
    scale = tuning._Scale([(K, *BOUNDS[K]), (C, *BOUNDS[C])])
    ev, history = Quadratic(), []
    u0 = np.array(U_START)
    out = tuning._scipy_search(method, ev, scale, u0, ev.cost({K: 10.0, C: 2.0}),
                               max_evaluations, 1e-8, history)
    return out, spy.calls[0], ev, history, scale


@pytest.mark.parametrize("method", ["Powell", "Nelder-Mead"])
def test_a_converged_search_reports_scipys_success_iterations_and_best_point(monkeypatch,
                                                                             method):
    (u_best, status, success, iterations, evaluations), call, ev, history, scale = search(
        monkeypatch, method, 400)
    out = call["result"]
    assert out.success and success is True and status == str(out.message)
    assert iterations == out.nit > 0
    # the quadratic's minimum, K = 30 and C = 10, on the unit scale by hand
    assert_allclose(u_best, [math.log(30.0) / math.log(1000.0), 0.5], atol=1e-4)
    # one history entry per point simulated, the start first and simulated once
    assert evaluations == len(history) == len(ev.runs) + 1
    assert history[0]["cost"] == ev.cost({K: 10.0, C: 2.0})
    assert history[0]["settings"] == pytest.approx({K: 10.0, C: 2.0}, rel=1e-12)
    assert history[0]["settings"] not in [h["settings"] for h in history[1:]]
    points = [tuple(h["settings"].values()) for h in history]
    assert len(set(points)) == len(points)
    for h in history:
        assert h["cost"] == pytest.approx(ev.cost(h["settings"]), rel=1e-12, abs=1e-15)


def test_a_search_stopped_before_its_first_iteration_reports_none(monkeypatch):
    (_, _, success, iterations, evaluations), call, ev, history, _ = search(
        monkeypatch, "Powell", 2)
    assert call["result"].nit == 0 and iterations == 0
    assert success is False and evaluations == len(history) == len(ev.runs) + 1


def test_a_point_outside_the_unit_box_costs_its_bound_and_is_run_once(monkeypatch):
    _, call, ev, history, _ = search(monkeypatch, "Powell", 2)
    f = call["fun"]
    for outside, inside, settings in (([-0.5, 0.5], [0.0, 0.5], {K: 1.0, C: 10.0}),
                                      ([0.5, 1.5], [0.5, 1.0], {K: math.sqrt(1000.0), C: 100.0})):
        n = len(ev.runs)
        assert f(np.array(outside)) == pytest.approx(ev.cost(settings), rel=1e-12)
        assert f(np.array(inside)) == f(np.array(outside))
        assert len(ev.runs) == n + 1 and len(history) == n + 2
        assert ev.runs[-1] == pytest.approx(settings, rel=1e-12)


def test_a_refused_point_of_the_search_is_a_high_cost_not_an_error():
    """eps_min searched up past the scenario's eps_max = 0.05: the cross rule refuses it."""
    res = tune("NONSYNC", short(), {"control.pidnn.eps_min": (-1.0, 1.0)}, max_evaluations=8)
    assert res.method == "Powell"
    refused = [h for h in res.history if h["settings"]["control.pidnn.eps_min"] >= 0.05]
    assert refused and all(h["cost"] == 2 * DIVERGED_COST for h in refused)
    assert res.best_settings["control.pidnn.eps_min"] < 0.05


# -- the gradient search: what IPOPT is handed and what comes back -------------------------

class NlpsolSpy:
    """Stands in for ``casadi.nlpsol``: records the solver built and the calls it gets."""

    def __init__(self, monkeypatch):
        self.real = ca.nlpsol
        self.built = []
        monkeypatch.setattr(ca, "nlpsol", self)

    def __call__(self, name, plugin, nlp, opts):
        spy = self

        class Solver:
            def __init__(self):
                self.solver = spy.real(name, plugin, nlp, opts)
                self.calls = []

            def __call__(self, **kwargs):
                self.calls.append(kwargs)
                return self.solver(**kwargs)

            def stats(self):
                return self.solver.stats()

        solver = Solver()
        self.built.append({"plugin": plugin, "nlp": nlp, "opts": opts, "solver": solver})
        return solver


def test_the_gradient_search_hands_ipopt_its_limit_tolerance_and_a_quasi_newton_hessian(
        monkeypatch):
    spy = NlpsolSpy(monkeypatch)
    tune("NONSYNC", short(), BOUNDS, max_iter=3, tol=1e-5)
    (built,) = spy.built
    assert built["plugin"] == "ipopt"
    opts = built["opts"]
    assert opts["ipopt"]["max_iter"] == 3 and opts["ipopt"]["tol"] == 1e-5
    # IPOPT reads option values whatever their case
    assert opts["ipopt"]["hessian_approximation"].lower() == "limited-memory"
    cb = opts["iteration_callback"]
    assert isinstance(cb, ca.Callback) and cb.n_in() == ca.nlpsol_n_out() and cb.n_out() == 1


def test_the_gradient_search_starts_at_the_start_within_the_unit_box(monkeypatch):
    spy = NlpsolSpy(monkeypatch)
    tune("NONSYNC", short(), BOUNDS, max_iter=2)
    (call,) = spy.built[0]["solver"].calls
    assert float(call["lbx"]) == 0.0 and float(call["ubx"]) == 1.0
    assert_allclose(np.asarray(call["x0"], dtype=float).ravel(), U_START, rtol=1e-12)


def test_the_gradient_search_reports_ipopts_status_iterations_and_evaluations(monkeypatch):
    spy = NlpsolSpy(monkeypatch)
    res = tune("NONSYNC", short(), BOUNDS, max_iter=3)
    stats = spy.built[0]["solver"].stats()
    assert res.status == "Maximum_Iterations_Exceeded" and res.success is False
    assert res.iterations == 3
    assert len(res.history) == 4  # the start and one entry per iteration
    assert res.evaluations == stats["n_call_nlp_f"] > len(res.history)


def test_the_gradient_search_is_silent(capfd):
    tune("NONSYNC", short(), BOUNDS, max_iter=3)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_the_gradient_iterates_cost_the_mean_over_the_scenarios_on_the_given_robot():
    scs, robot = [short("2"), short("4")], heavier_robot()
    res = tune("NONSYNC", scs, BOUNDS, max_iter=2, params=robot)
    start = res.history[0]
    assert start["settings"] == pytest.approx({K: 10.0, C: 2.0}, rel=1e-12)
    expected = np.mean([simulated_cost(sc, robot, **start["settings"]) for sc in scs])
    assert start["cost"] == pytest.approx(expected, rel=1e-9)
    for h in res.history[1:]:
        each = [simulated_cost(sc, robot, **h["settings"]) for sc in scs]
        assert h["cost"] == pytest.approx(np.mean(each), rel=1e-9)


# -- the rollout function -----------------------------------------------------------------

def test_the_rollout_functions_names_are_its_documented_ones():
    f = rollout_function("NONSYNC", short(), [K, C])
    assert f.name() == "tuning_rollout"
    assert f.name_in() == ["settings"]
    assert f.name_out() == ["cost", "rms_platform_error_mm", "rms_sync_error_rad",
                            "rms_voltage_V"]
    out = f(settings=[20.0, 3.0])
    m = rrr.simulate(short(), "NONSYNC", **{K: 20.0, C: 3.0}).metrics()
    for name in f.name_out()[1:]:
        assert float(out[name]) == pytest.approx(m[name], rel=1e-11)


def test_the_rollout_cost_weighs_its_outputs_by_the_weights_given():
    f = rollout_function("NONSYNC", short(), [K, C], sync_weight=0.3, voltage_weight=7.0)
    cost, pe, sync, v = (float(x) for x in f([20.0, 3.0]))
    assert cost == pytest.approx(pe + 0.3 * 1e3 * sync + 7.0 * v, rel=1e-13)
    m = rrr.simulate(short(), "NONSYNC", **{K: 20.0, C: 3.0}).metrics()
    assert cost == pytest.approx(default_cost(m, 0.3, 7.0), rel=1e-11)


def test_the_rollout_is_simulates_closed_loop_on_the_robot_given():
    robot = heavier_robot()
    f = rollout_function("NONSYNC", short(), [K], params=robot)
    assert float(f([20.0])[0]) == pytest.approx(simulated_cost(short(), robot, **{K: 20.0}),
                                                rel=1e-11)
    assert float(f([20.0])[0]) != pytest.approx(simulated_cost(short(), **{K: 20.0}),
                                                rel=1e-3)


@pytest.mark.parametrize("law, keys, why", [
    ("SYNC2", [K], "SYNC2.*no differentiable closed loop"),
    ("NONSYNC", ["control.pidnn.output_gain_V"], "differentiates by.*output_gain_V"),
])
def test_a_law_or_key_without_a_symbolic_rollout_is_a_config_error_saying_why(law, keys, why):
    with pytest.raises(ConfigError, match=f"no symbolic rollout: .*{why}"):
        rollout_function(law, short(), keys)


# -- the iteration callback ---------------------------------------------------------------

def test_the_iteration_callback_reads_what_the_solver_writes():
    x = ca.MX.sym("x", 3)
    solver = ca.nlpsol("s", "ipopt", {"x": x, "f": ca.sumsqr(x)})
    cb = tuning._iteration_callback(3, lambda x, f: None)
    assert cb.n_in() == solver.n_out() and cb.n_out() == 1
    assert cb.name_in() == solver.name_out()
    for i in range(cb.n_in()):
        assert cb.sparsity_in(i).size() == solver.sparsity_out(i).size(), cb.name_in(i)
    assert cb.sparsity_out(0).size() == (1, 1)


def test_the_iteration_callback_records_each_iterate_and_its_cost():
    seen = []
    cb = tuning._iteration_callback(2, lambda x, f: seen.append((list(x), f)))
    ret = cb([0.25, 0.75], 3.5, ca.DM(0, 1), [0.0, 0.0], ca.DM(0, 1), ca.DM(0, 0))
    assert float(ret) == 0.0 and cb.interrupt is None
    assert seen == [([0.25, 0.75], 3.5)]


def test_a_keyboard_stop_in_the_iteration_callback_halts_the_solver_and_is_kept():
    def record(x, f):
        raise KeyboardInterrupt()

    cb = tuning._iteration_callback(2, record)
    ret = cb([0.25, 0.75], 3.5, ca.DM(0, 1), [0.0, 0.0], ca.DM(0, 1), ca.DM(0, 0))
    assert float(ret) != 0.0  # non-zero: IPOPT stops
    assert isinstance(cb.interrupt, KeyboardInterrupt)
