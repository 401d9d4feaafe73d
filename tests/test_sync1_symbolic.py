"""SYNC1's compiled step: bitwise the Python law's results, numpy's exp included."""

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_array_equal

import rrr_analysis as rrr
from rrr_analysis import simulation
from rrr_analysis.controllers import make_law, symbolic_anfis
from rrr_analysis.controllers.symbolic_anfis import NUMPY_EXP, svml_exp
from rrr_analysis.scenarios import get_scenario

svml_only = pytest.mark.skipif(NUMPY_EXP != "svml", reason="numpy's exp is not SVML's here")


def _exp_arguments(n, seed):
    """Arguments of SVML's main path (|x| < 707.7), and a few of its rare one."""
    rng = np.random.default_rng(seed)
    return np.concatenate([
        -0.5 * rng.uniform(0.0, 37.6, n) ** 2,  # the ANFIS's arguments, -z^2 / 2
        rng.uniform(-1e-3, 0.0, n), rng.uniform(-707.7, 707.7, n),
        rng.uniform(-1e-15, 1e-15, n // 10), [0.0, -0.0, 1e-300, -707.69, -720.0, -745.0]])


@svml_only
def test_svml_exp_is_numpys_exp_on_a_sample():
    x = _exp_arguments(20_000, 2)  # the million below, in the slow checks
    assert_array_equal(svml_exp(x).view(np.int64), np.exp(x).view(np.int64))


@pytest.mark.slow  # 5 s
@svml_only
def test_svml_exp_is_numpys_exp():
    x = _exp_arguments(1_000_000, 1)
    assert_array_equal(svml_exp(x).view(np.int64), np.exp(x).view(np.int64))
    # and libm's exp is not: the emulation is needed
    assert np.count_nonzero(symbolic_anfis.NUMPY_OPS.exp(x[:20000]) != np.exp(x[:20000])) > 100


@svml_only
def test_svml_exps_rare_range_is_numpys_exp():
    """|x| >= 707.7 (results below 1e-307 or above 1e307): SVML's scalar routine (libm's exp
    differs from it on about 2 in 10^4 of these arguments, by one ulp)."""
    x = np.random.default_rng(3).uniform(-746.0, -707.6, 400_000)
    x = np.concatenate([x, -x[x > -709.8], [-707.7, -708.3964185322641, -745.1332191019411,
                                            -745.14, -800.0, 709.782712893384, 710.0,
                                            -np.inf, np.inf]])
    with np.errstate(over="ignore", invalid="ignore"):
        ours, theirs = svml_exp(x), np.exp(x)
        libm = symbolic_anfis.NUMPY_OPS.exp(x)
    assert_array_equal(ours.view(np.int64), theirs.view(np.int64))
    assert np.count_nonzero(libm != theirs) > 10  # the emulation is needed here too


@svml_only
def test_the_casadi_svml_exp_is_the_numpy_one():
    x, one = ca.SX.sym("x"), ca.SX.sym("one")
    f = ca.Function("e", [x, one], [svml_exp(x, one, symbolic_anfis._casadi_ops())])
    args = _exp_arguments(4000, 2)
    got = np.asarray(f.map(len(args))(args, 1.0)).ravel()
    assert_array_equal(got.view(np.int64), np.exp(args).view(np.int64))


def _assert_same(a, b):
    for name in a._ARRAYS:
        assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert sorted(a.internals) == sorted(b.internals)
    for name in b.internals:
        assert a.internals[name].shape == b.internals[name].shape, name
        assert_array_equal(a.internals[name], b.internals[name], err_msg=name)
    assert a.guard_hits == b.guard_hits


def _compiled(case, **settings):
    """A compiled run, checked to be one (the fused loop is used)."""
    sc = get_scenario(case).replace(**settings)
    law = make_law("SYNC1", sc.control)
    before = len(simulation._FUSED)
    result = rrr.simulate(sc, law)
    assert law.symbolic  # and the loop it built (or found) is SYNC1's
    assert any(k[0][0] == "SYNC1" for k in simulation._FUSED) and \
        len(simulation._FUSED) >= before
    return result


@pytest.mark.parametrize("plant", ["decoupled", "multibody"])
@pytest.mark.parametrize("case", ["1", "2", "3", "4"])
def test_the_compiled_sync1_gives_the_python_steps_results(case, plant):
    a = _compiled(case, plant=plant)
    b = rrr.simulate(case, "SYNC1", plant=plant, engine="python")
    assert len(a.t) > 300
    _assert_same(a, b)
    assert a.internals["eps"].shape == (len(a.t) - 1, 3, 2)
    assert np.any(a.internals["u_sync_V"] != 0)


@pytest.mark.parametrize("plant", ["decoupled", pytest.param("multibody",
                                                             marks=pytest.mark.slow)])
@pytest.mark.parametrize("settings", [
    {"mismatch.J": 1.2, "mismatch.Kt": 0.9},
    {"gear_ratio": 7.3, "mismatch.Ra": 1.1, "control.anfis.gain_V": 0.02,
     "control.anfis.lr_consequent": 0.1, "control.anfis.lr_premise": 0.02,
     "control.anfis.eps_scale": 0.02, "control.fuzzy.e_scale": 0.1,
     "control.fuzzy.de_scale": 0.3},
    # no feedforward, no premise learning; narrow memberships: all four rules vanish
    # (the 0.25 fallback) and exp's arguments reach SVML's rare range
    {"control.fuzzy.feedforward": False, "control.anfis.lr_premise": 0.0,
     "control.anfis.sigma": 0.01, "control.anfis.gain_V": 0.05},
    {"control.v_max_V": 0.05, "control.fuzzy.bandwidth": 4.0},  # saturates
])
def test_the_compiled_sync1_with_other_settings(settings, plant):
    duration = {"duration_s": 3.0} if plant == "multibody" else {}
    a = _compiled(2, plant=plant, **duration, **settings)
    b = rrr.simulate(2, "SYNC1", plant=plant, engine="python", **duration, **settings)
    _assert_same(a, b)
    if "control.v_max_V" in settings:
        assert a.saturated.any()


def _sym(case=2, **settings):
    sc = get_scenario(case).replace(**settings)
    law = make_law("SYNC1", sc.control)
    context = rrr.controllers.LawContext(
        params=rrr.RobotParams.paper(), plant_name=sc.plant, gear_ratio=sc.gear_ratio or 1.0,
        dt_s=sc.dt_s, control_period_s=sc.dt_s, substeps=1, v_max_V=sc.control.v_max_V,
        trajectory=sc.trajectory, settings=sc.control)
    return law.symbolic(context)


def test_numbers_are_constants_and_flags_are_the_structure():
    base = _sym()
    other = _sym(**{"control.anfis.gain_V": 0.05, "control.anfis.lr_consequent": 0.2,
                    "control.anfis.lr_premise": 0.01, "control.anfis.eps_scale": 0.02,
                    "control.anfis.sigma": 0.5, "control.fuzzy.e_scale": 0.02,
                    "control.fuzzy.de_scale": 0.3, "control.fuzzy.bandwidth": 3.0,
                    "control.v_max_V": 12.0, "gear_ratio": 7.3})
    assert other.key == base.key
    assert not np.array_equal(other.constants, base.constants)
    assert not np.array_equal(other.state0, base.state0)  # sigma: the initial widths
    assert _sym(**{"control.fuzzy.feedforward": False}).key != base.key
    assert _sym(**{"control.anfis.lr_premise": 0.0}).key != base.key
    assert len(base.constants) == len(symbolic_anfis.SYNC1_CONSTANTS)


def test_other_numbers_compile_nothing_new():
    rrr.simulate(2, "SYNC1", duration_s=0.5)
    before = dict(simulation._FUSED)
    a = rrr.simulate(2, "SYNC1", duration_s=0.5, **{"control.anfis.lr_consequent": 0.3,
                                                    "control.fuzzy.e_scale": 0.03})
    assert simulation._FUSED.keys() == before.keys()
    assert all(simulation._FUSED[k][0] is before[k][0] for k in before)
    b = rrr.simulate(2, "SYNC1", duration_s=0.5, engine="python",
                     **{"control.anfis.lr_consequent": 0.3, "control.fuzzy.e_scale": 0.03})
    _assert_same(a, b)


def test_multirate_sync1_still_steps_in_python():
    sc = get_scenario(2).replace(smc_substeps=2)
    context = rrr.controllers.LawContext(
        params=rrr.RobotParams.paper(), plant_name=sc.plant, gear_ratio=1.0,
        dt_s=sc.dt_s / 2, control_period_s=sc.dt_s, substeps=2, v_max_V=24.0,
        trajectory=sc.trajectory, settings=sc.control)
    assert make_law("SYNC1", sc.control).symbolic(context) is None
