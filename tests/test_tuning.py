"""``rrr.optimal.tune`` and ``rrr-tune``: the search lowers the cost and simulate reproduces
it, the symbolic rollout is simulate's closed loop (values and derivatives), bounds, the
robust mean, bad input, divergence and Ctrl-C."""

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

import rrr_analysis as rrr
from rrr_analysis import cli
from rrr_analysis.controllers import LAWS
from rrr_analysis.errors import ConfigError
from rrr_analysis.optimal import TuningResult, tune, tuning
from rrr_analysis.optimal.tuning import DIVERGED_COST, default_cost, rollout_function

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

KC = ("control.smc.K", "control.smc.C")
#: wide enough to hold NONSYNC's interior optimum (about K = 676, C = 115 on case 2)
WIDE = {"control.smc.K": (1.0, 1000.0), "control.smc.C": (1.0, 1000.0)}


def short(key="2", duration_s=1.0, **more):
    return rrr.get_scenario(key).replace(duration_s=duration_s, **more)


def simulated_cost(sc, law="NONSYNC", **settings):
    return default_cost(rrr.simulate(sc, law, **settings).metrics())


@pytest.fixture(scope="module")
def nonsync_wide():
    return tune("NONSYNC", short(), WIDE)


def test_the_gradient_search_lowers_the_cost_and_simulate_reproduces_it(nonsync_wide):
    res = nonsync_wide
    assert isinstance(res, TuningResult)
    assert res.method == "gradient" and res.success, res.status
    assert res.cost_best < 0.5 * res.cost_initial
    assert res.cost_initial == pytest.approx(simulated_cost(short()), rel=1e-12)
    assert res.cost_best == pytest.approx(simulated_cost(short(), **res.best_settings),
                                          rel=1e-12)
    # the solver's last iterate is the rollout's cost at the optimum: simulate's to rounding
    assert res.history[-1]["cost"] == pytest.approx(res.cost_best, rel=1e-9)
    assert res.history[0]["settings"] == pytest.approx({"control.smc.K": 10.0,
                                                        "control.smc.C": 2.0})
    assert res.at_bound == [] and res.start_settings == {"control.smc.K": 10.0,
                                                         "control.smc.C": 2.0}


def test_the_gradient_optimum_is_a_minimum_of_simulates_cost(nonsync_wide):
    """No 1 % step of either gain lowers the simulated cost: the optimum is simulate's."""
    best = nonsync_wide.best_settings
    for key in KC:
        for factor in (0.99, 1.01):
            moved = {**best, key: best[key] * factor}
            assert simulated_cost(short(), **moved) > nonsync_wide.cost_best - 1e-9


@pytest.mark.parametrize("key, K, C", [("1", 10.0, 2.0), ("2", 37.0, 4.5), ("4", 300.0, 90.0),
                                       ("2", 1000.0, 1.0)])
def test_the_rollout_is_simulates_closed_loop(key, K, C):
    sc = short(key, 2.0)
    f = rollout_function("NONSYNC", sc, KC)
    out = f(np.array([K, C]))
    m = rrr.simulate(sc, "NONSYNC", **{"control.smc.K": K, "control.smc.C": C}).metrics()
    assert_allclose([float(v) for v in out],
                    [default_cost(m), m["rms_platform_error_mm"], m["rms_sync_error_rad"],
                     m["rms_voltage_V"]], rtol=1e-11)


def test_the_rollouts_gradient_against_finite_differences_of_simulate():
    import casadi as ca

    sc = short(duration_s=2.0)
    f = rollout_function("NONSYNC", sc, KC)
    p = ca.MX.sym("p", 2)
    grad = ca.Function("g", [p], [ca.gradient(f(p)[0], p)])
    x = np.array([30.0, 5.0])
    g = np.asarray(grad(x)).ravel()
    fd = []
    for i in range(2):
        h = 1e-5 * x[i]
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        fd.append((simulated_cost(sc, **dict(zip(KC, up, strict=True)))
                   - simulated_cost(sc, **dict(zip(KC, down, strict=True)))) / (2 * h))
    assert_allclose(g, fd, rtol=1e-5)
    assert np.all(g < 0)  # both gains still too low there


def test_bounds_are_respected_and_an_active_bound_is_exact():
    bounds = {"control.smc.K": (5.0, 20.0), "control.smc.C": (1.0, 3.0)}
    res = tune("NONSYNC", short(), bounds)
    assert res.best_settings == {"control.smc.K": 20.0, "control.smc.C": 3.0}
    assert sorted(res.at_bound) == sorted(KC)
    for entry in res.history:
        for key, (lo, hi) in bounds.items():
            assert lo <= entry["settings"][key] <= hi
    assert res.cost_best < res.cost_initial


def test_a_start_outside_the_bounds_is_clipped_and_said():
    res = tune("NONSYNC", short(), {"control.smc.K": (20.0, 50.0)})
    assert res.start_settings == {"control.smc.K": 20.0}
    assert len(res.notes) == 1 and "control.smc.K" in res.notes[0]
    assert res.cost_initial == pytest.approx(simulated_cost(short()), rel=1e-12)  # K = 10
    assert res.best_settings["control.smc.K"] == 50.0


def test_the_robust_form_is_the_mean_over_the_scenarios():
    scs = [short("2"), short("4")]
    res = tune("NONSYNC", scs, WIDE)
    assert res.method == "gradient"
    assert [m["scenario"] for m in res.metrics] == ["2", "4"]
    each = [simulated_cost(sc, **res.best_settings) for sc in scs]
    assert [m["cost"] for m in res.metrics] == pytest.approx(each, rel=1e-12)
    assert res.cost_best == pytest.approx(np.mean(each), rel=1e-12)
    assert res.cost_initial == pytest.approx(np.mean([simulated_cost(sc) for sc in scs]),
                                             rel=1e-12)
    # the mean's optimum is not case 2's alone
    alone = tune("NONSYNC", scs[0], WIDE)
    assert abs(alone.best_settings["control.smc.K"] - res.best_settings["control.smc.K"]) > 1


@pytest.mark.parametrize("law, bounds, method", [
    ("SYNC2", {"control.pidnn.output_gain_V": (1e-7, 1e-2)}, "auto"),
    ("SYNC1", {"control.anfis.gain_V": (1e-4, 1.0)}, "Nelder-Mead"),
])
def test_the_derivative_free_search_lowers_the_cost_of_a_non_smooth_law(law, bounds, method):
    sc = short()
    res = tune(law, sc, bounds, method=method, max_evaluations=40)
    assert res.method == ("Powell" if method == "auto" else method)
    assert res.cost_best < res.cost_initial - 0.2
    assert res.cost_best == pytest.approx(simulated_cost(sc, law, **res.best_settings),
                                          rel=1e-12)
    assert res.cost_best == pytest.approx(min(h["cost"] for h in res.history), rel=1e-12)
    assert res.evaluations == len(res.history) <= 41
    (key, (lo, hi)), = bounds.items()
    assert all(lo <= h["settings"][key] <= hi for h in res.history)


def test_any_registered_law_is_tuned_through_simulate(monkeypatch):
    class P:
        """A proportional-derivative law reading control.smc.K as its gain."""

        preview = 0

        def __init__(self, settings):
            self.k = settings.smc.K

        def reset(self, context):
            pass

        def step(self, k, t, reference, measurement):
            e = reference.theta_m - measurement.theta_m
            de = reference.dtheta_m - measurement.omega_m
            return np.clip(1e-3 * self.k * e + 1e-4 * de, -24, 24), {}

    monkeypatch.setitem(LAWS, "TUNE-P", P)
    res = tune("TUNE-P", short(), {"control.smc.K": (0.1, 100.0)}, max_evaluations=30)
    assert res.method == "Powell"
    assert res.cost_best < res.cost_initial
    with pytest.raises(ConfigError, match="TUNE-P"):
        tune("TUNE-P", short(), {"control.smc.K": (0.1, 100.0)}, method="gradient")


def test_a_divergent_run_is_a_high_cost_not_a_crash():
    sc = short()
    res = tune("NONSYNC", sc, {"control.smc.K": (1.0, 5000.0), "control.smc.C": (1.0, 5000.0)},
               method="Powell", max_evaluations=30)
    costs = [h["cost"] for h in res.history]
    assert max(costs) > DIVERGED_COST  # the search went where the loop diverges
    assert res.cost_best < res.cost_initial < DIVERGED_COST
    ev = tuning._Evaluator("NONSYNC", [sc], default_cost, None)
    cost, (m,) = ev.run({"control.smc.K": 2000.0, "control.smc.C": 2000.0})
    assert cost == pytest.approx(DIVERGED_COST * (2 - m["diverged_at_s"] / 1.0))


def test_a_users_cost_is_searched_without_derivatives():
    res = tune("NONSYNC", short(), {"control.smc.K": (1.0, 100.0)},
               cost=lambda m: m["rms_voltage_V"] * 1e3, max_evaluations=25)
    assert res.method == "Powell" and res.cost_weights is None
    assert res.cost_best <= res.cost_initial
    with pytest.raises(ConfigError, match="cost"):
        tune("NONSYNC", short(), {"control.smc.K": (1.0, 100.0)}, cost=len, method="gradient")


@pytest.mark.parametrize("args, match", [
    (("NOPE", "2", {"control.smc.K": (1.0, 2.0)}), "NOPE"),
    (("NONSYNC", "2", {"control.smc.nope": (1.0, 2.0)}), "control.smc.nope"),
    (("NONSYNC", "2", {"control.smc.didt": (1.0, 2.0)}), "control.smc.didt"),
    (("NONSYNC", "2", {"control.pidnn.sign0": (-1.0, 1.0)}), "control.pidnn.sign0"),
    (("NONSYNC", "2", {"control.smc.K": (100.0, 0.1)}), "control.smc.K.*below"),
    (("NONSYNC", "2", {"control.smc.K": (5.0, 5.0)}), "control.smc.K"),
    (("NONSYNC", "2", {"control.smc.K": (0.0, 5.0)}), "control.smc.K.*allowed range"),
    (("NONSYNC", "2", {"dt_s": (1e-3, 2.0)}), "dt_s.*allowed range"),
    (("NONSYNC", "2", {"control.smc.K": ("a", 5.0)}), "control.smc.K"),
    (("NONSYNC", "2", {}), "parameters"),
    (("NONSYNC", [], {"control.smc.K": (1.0, 2.0)}), "scenario"),
    (("NONSYNC", "9", {"control.smc.K": (1.0, 2.0)}), "'9'"),
    (("NONSYNC", "2", {"control.fuzzy.gain_V": (1.0, 2.0)}), "control.fuzzy.gain_V"),
])
def test_bad_input_is_a_config_error_naming_it(args, match):
    with pytest.raises(ConfigError, match=match):
        tune(*args)


def test_bad_method_and_gradient_where_there_is_none():
    with pytest.raises(ConfigError, match="method"):
        tune("NONSYNC", "2", {"control.smc.K": (1.0, 2.0)}, method="BFGS")
    with pytest.raises(ConfigError, match="SYNC2"):
        tune("SYNC2", "2", {"control.smc.K": (1.0, 2.0)}, method="gradient")
    with pytest.raises(ConfigError, match="multibody"):
        tune("NONSYNC", "3", {"control.smc.K": (1.0, 2.0)}, method="gradient")
    with pytest.raises(ConfigError, match="control.pidnn.output_gain_V"):
        tune("NONSYNC", "2", {"control.pidnn.output_gain_V": (0.0, 1.0)}, method="gradient")


def test_ctrl_c_stops_the_gradient_search(monkeypatch):
    calls = []
    real = tuning._interrupt.check

    def check():
        calls.append(1)
        if len(calls) == 5:  # in the solver's iterations
            raise KeyboardInterrupt()
        real()

    monkeypatch.setattr(tuning._interrupt, "check", check)
    with pytest.raises(KeyboardInterrupt):
        tune("NONSYNC", short(), WIDE)
    assert len(calls) == 5  # stopped at once: no further iteration or simulate


def test_a_ctrl_c_that_the_solvers_cpp_code_swallows_stops_the_search(monkeypatch):
    """A real SIGINT, sent while IPOPT runs (from its first iteration on): CasADi swallows
    it into a failed solve, and tune raises KeyboardInterrupt all the same."""
    import os
    import signal
    import sys
    import threading

    calls = []
    real = tuning._interrupt.check

    def check():
        if sys._getframe(1).f_code.co_name == "eval":  # the solver's iteration callback
            calls.append(1)
            if len(calls) == 1:  # the first iteration; the solver evaluates the rollout next
                threading.Timer(0.01, os.kill, (os.getpid(), signal.SIGINT)).start()
        real()

    runs = []
    real_run = tuning._Evaluator.run

    def run(self, settings, strict=True):
        runs.append(settings)
        return real_run(self, settings, strict)

    monkeypatch.setattr(tuning._interrupt, "check", check)
    monkeypatch.setattr(tuning._Evaluator, "run", run)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with pytest.raises(KeyboardInterrupt):
        tune("NONSYNC", short(duration_s=10.0), WIDE)
    assert len(runs) == 2  # the start's runs: none after the solver was stopped
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_the_result_as_json_toml_and_set_strings(nonsync_wide):
    res = nonsync_wide
    data = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert data["best_settings"] == res.best_settings
    assert data["parameters"]["control.smc.K"] == [1.0, 1000.0]
    assert cli.parse_settings(res.overrides()) == res.best_settings
    toml = tomllib.loads(res.to_toml())
    assert toml == {"control": {"smc": {"K": res.best_settings["control.smc.K"],
                                        "C": res.best_settings["control.smc.C"]}}}
    sc = rrr.Scenario.from_toml(res.to_toml())
    assert sc.control.smc.K == res.best_settings["control.smc.K"]
    assert sc.control.smc.C == res.best_settings["control.smc.C"]


# -- the command -------------------------------------------------------------------------------

def run_tune(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.tune_main([str(a) for a in args])
        except SystemExit as exc:
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


def test_the_command_writes_the_result_and_leaves_a_users_files(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "thesis.tex").write_text("mine")
    rc, stdout, stderr = run_tune("NONSYNC", "--case", "2", "--set", "duration_s=1",
                                  "--param", "control.smc.K:1:1000", "--param",
                                  "control.smc.C:1:1000", "--out", out)
    assert rc == 0, stderr
    data = json.loads((out / "tuning.json").read_text())
    direct = tune("NONSYNC", short(), WIDE)
    assert data["cost_best"] == pytest.approx(direct.cost_best, rel=1e-9)
    assert data["best_settings"] == pytest.approx(direct.best_settings, rel=1e-9)
    assert data["inputs"]["cases"] == ["2"] and data["inputs"]["overrides"] == {
        "duration_s": 1}
    assert tomllib.loads((out / "tuned.toml").read_text())["control"]["smc"]["K"] == \
        data["best_settings"]["control.smc.K"]
    assert (out / "thesis.tex").read_text() == "mine"
    assert "--set control.smc.K=" in stdout and "paper's settings" in stdout
    assert sorted(p.name for p in out.iterdir()) == [".rrr_analysis-rrr-tune.json",
                                                     "thesis.tex", "tuned.toml", "tuning.json"]


@pytest.mark.parametrize("args, match", [
    (["--param", "control.smc.K:100:0.1"], "control.smc.K"),
    (["--param", "nope:1:2"], "nope"),
    (["--case", "9", "--param", "control.smc.K:1:2"], "9"),
    (["--param", "control.smc.K:1"], "KEY:LOW:HIGH"),
    ([], "--param"),
])
def test_the_command_refuses_bad_input_in_one_line(tmp_path, args, match):
    out = tmp_path / "o"
    rc, stdout, stderr = run_tune("NONSYNC", *args, "--out", out)
    assert rc == 2
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in stderr
    assert match in lines[0]
    assert not out.exists()


def test_ctrl_c_leaves_the_output_folder_as_it_was(tmp_path, monkeypatch):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("x")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt()

    monkeypatch.setattr(tuning, "tune", interrupted)
    rc, _, stderr = run_tune("NONSYNC", "--param", "control.smc.K:1:2", "--out", out)
    assert rc == 130 and "interrupted" in stderr
    assert [p.name for p in Path(out).iterdir()] == ["keep.txt"]


def test_a_users_cost_above_the_refusal_penalty_never_makes_tune_return_refused_settings():
    """The cross rule eps_min < eps_max refuses most of this range; a refused run costs
    2 DIVERGED_COST = 2e4, less than this cost of any run that finishes (about 2.9e4): the
    search ends on a refused point, and tune keeps the start instead."""
    sc = rrr.get_scenario("2").replace(duration_s=0.2)
    res = tune("SYNC2", sc, {"control.pidnn.eps_min": (-1.0, 1.0)},
               cost=lambda m: 1e3 * m["rms_platform_error_mm"], method="Powell",
               max_evaluations=20)
    assert min(h["cost"] for h in res.history) == 2 * DIVERGED_COST  # the search's pick
    assert res.best_settings == res.start_settings == {"control.pidnn.eps_min": -0.05}
    rrr.simulate(sc, "SYNC2", **res.best_settings)  # runs
    assert res.cost_best == res.cost_initial
    pick = min(res.history, key=lambda h: h["cost"])["settings"]
    with pytest.raises(ConfigError) as refused:
        rrr.simulate(sc, "SYNC2", **pick)
    assert res.notes == [f"the search's optimum {pick} does not run in simulate (scenario "
                         f"'2': refused: {refused.value}): the start is kept"]


def test_the_failed_runs_are_named_with_their_scenario_and_reason():
    from rrr_analysis.optimal.tuning import _failed_runs

    metrics = [{"scenario": "1", "cost": 3.0, "rms_platform_error_mm": 3.0},
               {"scenario": "2", "cost": 2e4, "refused": "control: no"},
               {"scenario": "4", "cost": 1.5e4, "diverged_at_s": 0.25,
                "diverged": "forward kinematics"}]
    assert _failed_runs(metrics) == ["scenario '2': refused: control: no",
                                     "scenario '4': diverged at 0.25 s: forward kinematics"]
    assert _failed_runs(metrics[:1]) == []
