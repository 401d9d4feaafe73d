"""The varied keys and designs of a study, message by message and value by value
(rrr_analysis.study.design): every message is compared whole (the CLI prints it as the one
line a user reads to fix the file), the draws against numpy / scipy / SALib called here with
the same seed, and the frozen parameter table by its documented equality and hashing."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy import stats
from scipy.stats import qmc

from rrr_analysis.errors import ConfigError
from rrr_analysis.study.design import draws, unit_samples
from rrr_analysis.study.spec import Study, Vary

J = Vary("mismatch.J", "normal", {"mean": 1.0, "std": 0.1})
DESIGN_CHOICES = "random, lhs, grid, saltelli"
DISTRIBUTION_CHOICES = "uniform, normal, lognormal, truncnormal, integers"


def message_of(build, *args, **kwargs) -> str:
    with pytest.raises(ConfigError) as info:
        build(*args, **kwargs)
    return str(info.value)


# -- the designs ------------------------------------------------------------------------------

UNIT_SAMPLE_MESSAGES = {
    "unknown design": (("sobol", 2, 8, 0),
                       f"design = 'sobol': unknown (choose from {DESIGN_CHOICES})"),
    "no keys": (("random", 0, 8, 0), "d = 0: expected a whole number >= 1"),
    "fractional d": (("random", 2.5, 8, 0), "d = 2.5: expected a whole number >= 1"),
    "no samples": (("random", 2, 0, 0), "n = 0: expected a whole number >= 1"),
    "n given as a switch": (("random", 2, True, 0), "n = True: expected a whole number >= 1"),
    "fractional n": (("lhs", 2, 4.0, 0), "n = 4.0: expected a whole number >= 1"),
    "negative seed": (("random", 2, 8, -1), "seed = -1: expected a whole number >= 0"),
    "saltelli n not a power of 2": (
        ("saltelli", 2, 100, 0),
        "n = 100: a saltelli design needs a power of 2 (SALib's Sobol' sequence)"),
    "the grid has no unit samples": (
        ("grid", 2, 8, 0), "design = 'grid': a grid has axes of values, not unit samples"),
}


@pytest.mark.parametrize("case", UNIT_SAMPLE_MESSAGES)
def test_unit_samples_refuse_a_bad_design_naming_what_is_wrong(case):
    args, expected = UNIT_SAMPLE_MESSAGES[case]
    assert message_of(unit_samples, *args) == expected


def test_a_single_sample_is_a_valid_design():
    # n = 1 is the smallest n (>= 1), and 1 = 2^0 is a power of 2 for saltelli
    from SALib.sample import sobol

    assert_array_equal(unit_samples("random", 2, 1, 3), np.random.default_rng(3).random((1, 2)))
    problem = {"num_vars": 2, "names": ["a", "b"], "bounds": [[0.0, 1.0]] * 2}
    assert_array_equal(unit_samples("saltelli", 2, 1, 3),
                       sobol.sample(problem, 1, calc_second_order=False, seed=3))


def test_draws_map_each_column_of_the_unit_samples_through_its_own_ppf():
    # the columns are scipy's inverse CDFs of the same Latin hypercube, in key order
    kb = Vary("mismatch.Kb", "uniform", {"low": 0.9, "high": 1.1})
    ra = Vary("mismatch.Ra", "lognormal", {"median": 2.0, "sigma": 0.3})
    x = draws([kb, J, ra], "lhs", 16, seed=5)
    u = qmc.LatinHypercube(3, seed=5).random(16)
    assert x.dtype == np.float64
    assert_allclose(x[:, 0], stats.uniform(0.9, 0.2).ppf(u[:, 0]), rtol=1e-14)
    assert_allclose(x[:, 1], stats.norm(1.0, 0.1).ppf(u[:, 1]), rtol=1e-12)
    assert_allclose(x[:, 2], stats.lognorm(s=0.3, scale=2.0).ppf(u[:, 2]), rtol=1e-12)


DRAWS_MESSAGES = {
    "no keys": (([], "random", 8, 0), "vary: a design needs at least one varied key"),
    "a distribution in a grid": (
        ([Vary("mismatch.Kt", None, {}, (1.0, 2.0)), J], "grid", 2, 0),
        "design = 'grid': every varied key needs a grid axis"),
    "a grid axis in a random design": (
        ([Vary("mismatch.Kt", None, {}, (1.0, 2.0))], "lhs", 2, 0),
        "design = 'lhs': grid axes need design = 'grid'"),
    "n not the grid's size": (
        ([Vary("mismatch.Kt", None, {}, (1.0, 2.0))], "grid", 3, 0),
        "n = 3: a grid of these axes has 2 points"),
}


@pytest.mark.parametrize("case", DRAWS_MESSAGES)
def test_draws_refuse_keys_that_do_not_fit_the_design_naming_why(case):
    args, expected = DRAWS_MESSAGES[case]
    assert message_of(draws, *args) == expected


# -- the varied keys --------------------------------------------------------------------------

VARY_MESSAGES = {
    "empty key": (("", "normal", {"mean": 1.0, "std": 0.1}),
                  'vary."": a varied key is a non-empty dotted setting name'),
    "key not text": ((5, "normal", {"mean": 1.0, "std": 0.1}),
                     'vary."5": a varied key is a non-empty dotted setting name'),
    "unknown setting": (
        ("mismatch.nope", "normal", {"mean": 1.0, "std": 0.1}),
        "vary.\"mismatch.nope\": unknown setting 'mismatch.nope' (rrr-report "
        "--list-settings prints them)"),
    "a table of settings": (
        ("disturbance", "uniform", {"low": 0.0, "high": 1.0}),
        'vary."disturbance": disturbance is a table of settings; only numbers and lists of '
        "numbers can be varied"),
    "a text setting": (
        ("plant", "uniform", {"low": 0.0, "high": 1.0}),
        'vary."plant": plant is a str; only numbers and lists of numbers can be varied'),
    "an index on a number": (
        ("mismatch.J[0]", "uniform", {"low": 0.0, "high": 1.0}),
        'vary."mismatch.J[0]": mismatch.J is a number, not a list: it takes no index'),
    "an index past the end": (
        ("disturbance.amplitudes_Nm[3]", "uniform", {"low": 0.0, "high": 1.0}),
        'vary."disturbance.amplitudes_Nm[3]": index 3 is past the end of '
        "disturbance.amplitudes_Nm (a list of 3: indices 0 to 2)"),
    "neither a distribution nor a grid": (
        ("mismatch.J", None),
        'vary."mismatch.J": give either a distribution or a grid axis, not neither'),
    "both a distribution and a grid": (
        ("mismatch.J", "normal", {"mean": 1.0, "std": 0.1}, (1.0,)),
        'vary."mismatch.J": give either a distribution or a grid axis, not both'),
    "unknown distribution": (
        ("mismatch.J", "beta", {"a": 1.0}),
        f"vary.\"mismatch.J\".distribution = 'beta': unknown (choose from "
        f"{DISTRIBUTION_CHOICES})"),
    "continuous draw of a whole-number setting": (
        ("seed", "normal", {"mean": 1.0, "std": 0.1}),
        "vary.\"seed\".distribution = 'normal': seed is a whole-number setting; use "
        'distribution = "integers" (or a grid of whole numbers)'),
    "parameters not a table": (
        ("mismatch.J", "normal", [1.0, 0.1]),
        'vary."mismatch.J": parameters [1.0, 0.1]: expected a table'),
    "unknown parameter": (
        ("mismatch.J", "truncnormal", {"mean": 1.0, "sd": 0.1}),
        'vary."mismatch.J".sd = 0.1: not a parameter of truncnormal (it takes mean, std, '
        "low, high)"),
    "missing parameters": (
        ("mismatch.J", "truncnormal", {"mean": 1.0, "std": 0.1}),
        "vary.\"mismatch.J\": distribution 'truncnormal' needs low, high"),
    "a parameter not a number": (
        ("mismatch.J", "uniform", {"low": "a", "high": 2.0}),
        "vary.\"mismatch.J\".low = 'a': expected a number"),
    "an integers parameter not a number": (
        ("seed", "integers", {"low": "a", "high": 2}),
        "vary.\"seed\".low = 'a': expected a whole number"),
    "a numpy fraction for integers": (
        ("seed", "integers", {"low": np.float32(2.5), "high": 5}),
        'vary."seed".low = 2.5: expected a whole number'),
    "a numpy infinity": (
        ("mismatch.J", "uniform", {"low": 0.5, "high": np.float64(np.inf)}),
        'vary."mismatch.J".high = inf: must be finite'),
    "a grid axis with parameters": (
        ("mismatch.J", None, {"low": 1.0, "high": 2.0}, (1.0,)),
        'vary."mismatch.J": a grid axis takes no distribution parameters (got low, high)'),
    "a grid axis of text": (
        ("mismatch.J", None, {}, "abc"),
        "vary.\"mismatch.J\".values = 'abc': expected a list of numbers"),
    "a grid axis of one number": (
        ("mismatch.J", None, {}, 5),
        'vary."mismatch.J".values = 5: expected a list of numbers'),
}


@pytest.mark.parametrize("case", VARY_MESSAGES)
def test_a_bad_varied_key_is_refused_naming_it_and_what_is_wrong(case):
    args, expected = VARY_MESSAGES[case]
    assert message_of(Vary, *args) == expected


FROM_TABLE_MESSAGES = {
    "not a table": (5, 'vary."mismatch.J" = 5: expected a table (distribution and its '
                       "parameters, or grid/values)"),
    "no distribution": ({"mean": 1.0}, 'vary."mismatch.J": no distribution, grid or values'),
    "grid and values": ({"grid": [0.5, 1.5, 3], "values": [1.0]},
                        'vary."mismatch.J": give grid = [start, stop, count] or values, '
                        "not both"),
    "grid and a distribution": ({"grid": [0.5, 1.5, 3], "distribution": "normal"},
                                'vary."mismatch.J": give a distribution or a grid axis, not '
                                "both"),
    "grid and a parameter": ({"grid": [0.5, 1.5, 3], "low": 0.5},
                             'vary."mismatch.J".low = 0.5: a grid axis takes only grid or '
                             "values"),
    "values one number": ({"values": 5},
                          'vary."mismatch.J".values = 5: expected a list of numbers'),
    "values a set": ({"values": {1.0}},
                     'vary."mismatch.J".values = {1.0}: expected a list of numbers'),
    "values text": ({"values": "ab"},
                    "vary.\"mismatch.J\".values = 'ab': expected a list of numbers"),
    "grid start not a number": ({"grid": ["a", 1.5, 3]},
                                "vary.\"mismatch.J\".grid[0] (start) = 'a': expected a number"),
    "grid stop not a number": ({"grid": [0.5, "b", 3]},
                               "vary.\"mismatch.J\".grid[1] (stop) = 'b': expected a number"),
    "grid count not whole": ({"grid": [0.5, 1.5, 2.5]},
                             'vary."mismatch.J".grid[2] (count) = 2.5: expected a whole number'),
    "grid count zero": ({"grid": [0.5, 1.5, 0]},
                        'vary."mismatch.J".grid[2] (count) = 0: must be >= 1'),
}


@pytest.mark.parametrize("case", FROM_TABLE_MESSAGES)
def test_a_bad_vary_table_is_refused_naming_the_key_and_the_entry(case):
    table, expected = FROM_TABLE_MESSAGES[case]
    assert message_of(Vary.from_table, "mismatch.J", table) == expected


def test_a_grid_axis_is_stored_as_a_tuple_of_floats_with_an_empty_parameter_table():
    # whole numbers and numpy scalars become floats: what the tables and files show
    for given in ([1, 2], (np.int64(1), np.float64(2.0))):
        axis = Vary("mismatch.J", None, {}, given)
        assert type(axis.grid) is tuple and [type(v) for v in axis.grid] == [float, float]
        assert repr(axis.grid) == "(1.0, 2.0)"
        assert axis.to_table() == {"values": [1.0, 2.0]}
        assert axis.params == {} and len(axis.params) == 0
        assert hash(axis) == hash(Vary("mismatch.J", None, {}, (1.0, 2.0)))
    table = Vary.from_table("mismatch.J", {"values": [1, 2]})
    assert repr(table.grid) == "(1.0, 2.0)" and table.params == {}


# -- the inverse CDFs -------------------------------------------------------------------------

def test_the_ppf_refuses_samples_outside_the_unit_interval_counting_them():
    # 0 and 1 are inside; 1.5 and -0.5 are the two outside, 1.5 the first
    with pytest.raises(ValueError) as info:
        J.ppf(np.array([0.0, 1.5, 1.0, -0.5]))
    assert str(info.value) == ('vary."mismatch.J": unit samples must be in [0, 1] (2 are not, '
                               f"e.g. {np.float64(1.5)!r})")


def test_the_ppf_of_a_grid_axis_is_refused_naming_the_key():
    with pytest.raises(ValueError) as info:
        Vary("mismatch.J", None, {}, (1.0, 2.0)).ppf(np.array([0.5]))
    assert str(info.value) == 'vary."mismatch.J": a grid axis has no distribution'


@pytest.mark.parametrize("u", [np.array([0.25, 0.5], dtype=np.float32), [0, 1]])
def test_the_ppf_is_float64_whatever_the_samples_dtype(u):
    kb = Vary("mismatch.Kb", "uniform", {"low": 0.9, "high": 1.1})
    x = kb.ppf(u)
    u64 = np.asarray(u, dtype=np.float64)
    assert x.dtype == np.float64
    assert_array_equal(x, 0.9 + u64 * (1.1 - 0.9))


def test_the_lognormal_ppf_at_zero_is_its_smallest_positive_quantile():
    # u = 0 is moved to the smallest double, not to -inf (which would draw a zero)
    ra = Vary("mismatch.Ra", "lognormal", {"median": 2.0, "sigma": 0.3})
    tiny = np.nextafter(0.0, 1.0)
    x = ra.ppf(np.array([0.0, 1.0]))
    assert x[0] > 0.0
    assert_allclose(x, stats.lognorm(s=0.3, scale=2.0).ppf([tiny, 1.0 - 2.0 ** -53]),
                    rtol=1e-12)


@pytest.mark.parametrize("params", [
    # scipy's truncnorm.ppf(0) is 8e-17 below low here, and ppf(1) 2e-16 above high next
    {"mean": 1.0, "std": 0.1, "low": 0.15, "high": 1.3},
    {"mean": 1.0, "std": 0.3, "low": 0.85, "high": 1.7},
])
def test_the_truncnormal_ppf_is_scipys_kept_exactly_inside_the_bounds(params):
    vary = Vary("mismatch.La", "truncnormal", params)
    mean, std, low, high = (params[k] for k in ("mean", "std", "low", "high"))
    u = np.array([0.0, 0.1, 0.5, 0.9, 1.0])
    reference = stats.truncnorm((low - mean) / std, (high - mean) / std, loc=mean,
                                scale=std).ppf(u)
    x = vary.ppf(u)
    assert x[0] == low and x[-1] == high
    assert_allclose(x, reference, rtol=1e-14, atol=0)


# -- the frozen parameter table ---------------------------------------------------------------

def test_the_parameters_compare_by_content_and_to_any_mapping():
    assert J.params == {"mean": 1.0, "std": 0.1}
    assert J.params != {"mean": 1.0, "std": 0.2}
    assert J.params != 5 and J.params != [("mean", 1.0), ("std", 0.1)]
    assert J != Vary("mismatch.J", "normal", {"mean": 1.0, "std": 0.2})


def test_the_parameters_hash_by_content():
    same = Vary("mismatch.J", "normal", {"std": 0.1, "mean": 1.0})
    other = Vary("mismatch.J", "normal", {"mean": 1.0, "std": 0.2})
    assert same == J and hash(same.params) == hash(J.params) and hash(same) == hash(J)
    # distinct contents: distinct hashes (a collision of the two is a 2^-64 chance)
    assert hash(other.params) != hash(J.params) and hash(other) != hash(J)
    assert len({J, same, other}) == 2


def test_equal_studies_hash_equal_whatever_the_order_of_their_overrides():
    kw = {"case": "4", "laws": ["NONSYNC"], "design": "random", "n": 8, "seed": 0,
          "vary": [J]}
    a = Study(overrides={"dt_s": 0.01, "mismatch.Kt": 1.1}, **kw)
    b = Study(overrides={"mismatch.Kt": 1.1, "dt_s": 0.01}, **kw)
    assert a == b and hash(a) == hash(b)
    c = Study(overrides={"dt_s": 0.01, "mismatch.Kt": 1.2}, **kw)
    assert a != c and hash(a) != hash(c)


def test_the_parameters_show_as_a_plain_table():
    assert repr(J.params) == "{'mean': 1.0, 'std': 0.1}"
    assert repr(J) == ("Vary(key='mismatch.J', distribution='normal', "
                       "params={'mean': 1.0, 'std': 0.1}, grid=None)")
    assert math.isclose(J.centre, 1.0)
