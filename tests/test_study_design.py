"""The designs of a study and their draws, against the definitions of the distributions, and
Sobol' indices on the Ishigami function (rrr_analysis.study.design, .sobol)."""

import itertools
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy import stats

from rrr_analysis.errors import ConfigError
from rrr_analysis.study.design import draws, unit_samples
from rrr_analysis.study.sobol import sobol_indices
from rrr_analysis.study.spec import Study, Vary

#: the distributions of the interface, each with scipy's frozen distribution of the same
#: definition (the reference the draws are tested against)
CASES = {
    "uniform": (Vary("mismatch.Kb", "uniform", {"low": 0.95, "high": 1.05}),
                stats.uniform(loc=0.95, scale=0.1)),
    "normal": (Vary("mismatch.J", "normal", {"mean": 1.0, "std": 0.1}),
               stats.norm(loc=1.0, scale=0.1)),
    "lognormal": (Vary("mismatch.Ra", "lognormal", {"median": 2.0, "sigma": 0.3}),
                  stats.lognorm(s=0.3, scale=2.0)),
    "truncnormal": (Vary("mismatch.La", "truncnormal", {"mean": 1.0, "std": 0.1,
                                                        "low": 0.85, "high": 1.3}),
                    stats.truncnorm(-1.5, 3.0, loc=1.0, scale=0.1)),
}
N_KS = 20000


# -- the distributions ------------------------------------------------------------------------

@pytest.mark.parametrize("design", ["random", "lhs"])
@pytest.mark.parametrize("name", CASES)
def test_the_draws_follow_the_declared_distribution(name, design):
    vary, reference = CASES[name]
    x = draws([vary], design, N_KS, seed=11)[:, 0]
    assert stats.kstest(x, reference.cdf).pvalue > 1e-3
    # and the moments, to a few standard errors
    assert abs(x.mean() - reference.mean()) < 5 * reference.std() / math.sqrt(N_KS)
    assert_allclose(x.std(), reference.std(), rtol=0.05)


@pytest.mark.parametrize("name", CASES)
def test_the_ppf_is_the_reference_inverse_cdf(name):
    vary, reference = CASES[name]
    u = np.array([0.001, 0.025, 0.1, 0.25, 0.5, 0.75, 0.9, 0.975, 0.999])
    assert_allclose(vary.ppf(u), reference.ppf(u), rtol=1e-12, atol=1e-14)


def test_the_ppf_at_known_quantiles():
    uniform, normal, lognormal = (CASES[k][0] for k in ("uniform", "normal", "lognormal"))
    assert_allclose(uniform.ppf(np.array([0.0, 0.25, 1.0])), [0.95, 0.975, 1.05])
    assert_allclose(normal.ppf(np.array([0.5, 0.975])), [1.0, 1.0 + 0.1 * 1.959963984540054])
    # median, and one sigma of the log above it
    assert_allclose(lognormal.ppf(np.array([0.5, stats.norm.cdf(1.0)])),
                    [2.0, 2.0 * math.exp(0.3)])


def test_truncnormal_stays_inside_its_bounds():
    # a mean outside the bounds and a wide spread: the draws still keep to [low, high]
    for params in ({"mean": 1.0, "std": 0.1, "low": 0.8, "high": 1.2},
                   {"mean": 0.5, "std": 1.0, "low": 0.8, "high": 1.2},
                   {"mean": 1.0, "std": 0.01, "low": 1.05, "high": 1.2}):
        vary = Vary("mismatch.La", "truncnormal", params)
        x = draws([vary], "random", 5000, seed=3)[:, 0]
        assert x.min() >= params["low"] and x.max() <= params["high"]
        assert_allclose(vary.ppf(np.array([0.0, 1.0])), [params["low"], params["high"]])
    symmetric = Vary("mismatch.La", "truncnormal", {"mean": 1.0, "std": 0.1, "low": 0.8,
                                                    "high": 1.2})
    assert_allclose(symmetric.ppf(np.array([0.5])), [1.0])


def test_integers_are_inclusive_of_both_ends_and_equally_likely():
    vary = Vary("seed", "integers", {"low": 3, "high": 7})
    x = draws([vary], "random", 10000, seed=5)[:, 0]
    assert vary.integer and np.all(x == np.round(x))
    values, counts = np.unique(x, return_counts=True)
    assert_array_equal(values, [3, 4, 5, 6, 7])
    assert stats.chisquare(counts).pvalue > 1e-3
    # the unit interval in five equal strata, u = 1 in the top one
    assert_array_equal(vary.ppf(np.array([0.0, 0.2 - 1e-12, 0.2, 0.8, 1 - 1e-12, 1.0])),
                       [3, 3, 4, 7, 7, 7])


def test_the_unbounded_ppfs_stay_finite_at_the_ends_of_the_unit_interval():
    for name in ("normal", "lognormal"):
        assert np.all(np.isfinite(CASES[name][0].ppf(np.array([0.0, 1.0]))))


def test_the_ppf_refuses_samples_outside_the_unit_interval():
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        CASES["normal"][0].ppf(np.array([0.5, 1.5]))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        CASES["uniform"][0].ppf(np.array([np.nan]))
    with pytest.raises(ValueError, match="grid axis"):
        Vary("mismatch.J", None, {}, (1.0, 2.0)).ppf(np.array([0.5]))


# -- the designs ------------------------------------------------------------------------------

def test_random_is_numpy_default_rng():
    assert_array_equal(unit_samples("random", 3, 10, 42),
                       np.random.default_rng(42).random((10, 3)))


def test_lhs_has_one_point_in_every_stratum_of_every_column():
    n, d = 50, 4
    u = unit_samples("lhs", d, n, seed=7)
    assert u.shape == (n, d)
    for j in range(d):
        assert_array_equal(np.sort(np.floor(u[:, j] * n)), np.arange(n))
    # the strata carry through the inverse CDFs: one draw in each n-quantile bin
    vary = [CASES[k][0] for k in CASES]
    x = draws(vary, "lhs", n, seed=7)
    for j, k in enumerate(CASES):
        strata = np.floor(CASES[k][1].cdf(x[:, j]) * n).clip(0, n - 1)
        assert_array_equal(np.sort(strata), np.arange(n))


def test_lhs_is_scipys_latin_hypercube():
    from scipy.stats import qmc

    assert_array_equal(unit_samples("lhs", 2, 16, 9), qmc.LatinHypercube(2, seed=9).random(16))


def test_saltelli_is_salibs_sample():
    from SALib.sample import sobol

    problem = {"num_vars": 2, "names": ["a", "b"], "bounds": [[0.0, 1.0]] * 2}
    u = unit_samples("saltelli", 2, 32, 4)
    assert u.shape == (32 * 4, 2)
    assert_array_equal(u, sobol.sample(problem, 32, calc_second_order=False, seed=4))


@pytest.mark.parametrize("design", ["random", "lhs", "saltelli"])
def test_the_same_seed_gives_the_same_draws_and_another_seed_others(design):
    vary = [CASES["normal"][0], Vary("seed", "integers", {"low": 0, "high": 10 ** 6})]
    a = draws(vary, design, 64, seed=1)
    assert_array_equal(a, draws(vary, design, 64, seed=1))
    b = draws(vary, design, 64, seed=2)
    assert a.shape == b.shape and not np.any(a[:, 0] == b[:, 0])


def test_the_draws_of_a_study_depend_on_its_seed_alone():
    text = """
    [study]
    case = "4"
    laws = ["NONSYNC"]
    design = "lhs"
    n = 32
    seed = 3
    [vary."mismatch.J"]
    distribution = "normal"
    mean = 1.0
    std = 0.1
    """
    a, b = Study.from_toml(text), Study.from_toml(text)
    assert a.draws() is not b.draws()
    assert_array_equal(a.draws(), b.draws())
    # the first rows of a random design do not depend on how many follow (a longer study
    # extends a shorter one); a chunk is a slice of the whole
    c = Study.from_toml(text.replace('"lhs"', '"random"'))
    d = Study.from_toml(text.replace('"lhs"', '"random"').replace("n = 32", "n = 64"))
    assert_array_equal(c.draws(), d.draws()[:32])


def test_the_grid_is_the_cartesian_product_first_axis_slowest():
    axes = [Vary("mismatch.J", None, {}, (0.8, 1.0, 1.2)),
            Vary("mismatch.Kt", None, {}, (0.9, 1.1)),
            Vary("smc_substeps", None, {}, (1, 2, 3, 4))]
    x = draws(axes, "grid", 24, seed=0)
    assert x.shape == (24, 3) and x.dtype == np.float64
    assert_array_equal(x, np.array(list(itertools.product(*(a.grid for a in axes)))))
    assert_array_equal(x[:8, 0], 0.8)  # the first axis changes slowest
    assert_array_equal(x[:4, 2], [1, 2, 3, 4])  # the last fastest
    with pytest.raises(ConfigError, match="24 points"):
        draws(axes, "grid", 23, seed=0)


def test_a_grid_axis_from_start_stop_count_is_a_linspace():
    vary = Vary.from_table("mismatch.J", {"grid": [0.8, 1.2, 21]})
    assert_allclose(vary.grid, np.linspace(0.8, 1.2, 21), rtol=1e-12, atol=0)
    # written as the user would: no floating-point noise in the tables and files
    assert vary.grid[3] == 0.86 and repr(vary.grid[3]) == "0.86"
    assert Vary.from_table("mismatch.Kb", {"grid": [0.95, 1.05, 41]}).grid[1] == 0.9525
    assert Vary.from_table("mismatch.J", {"grid": [0.8, 1.2, 1]}).grid == (0.8,)


def test_the_designs_refuse_what_they_cannot_do():
    with pytest.raises(ConfigError, match="power of 2"):
        unit_samples("saltelli", 2, 100, 0)
    with pytest.raises(ConfigError, match="unknown"):
        unit_samples("sobol", 2, 8, 0)
    with pytest.raises(ConfigError, match="grid"):
        unit_samples("grid", 2, 8, 0)
    with pytest.raises(ConfigError, match="seed = -1"):
        unit_samples("random", 2, 8, -1)
    with pytest.raises(ConfigError, match="grid axes"):
        draws([Vary("mismatch.J", None, {}, (1.0,))], "random", 8, 0)


# -- Sobol' indices ---------------------------------------------------------------------------

#: Ishigami's function, a = 7, b = 0.1, inputs uniform on [-pi, pi]: its indices are known
#: in closed form (Ishigami and Homma 1990; Saltelli et al., Global Sensitivity Analysis:
#: The Primer, 2008)
ISHIGAMI_S1 = (0.3139, 0.4424, 0.0)
ISHIGAMI_ST = (0.5576, 0.4424, 0.2437)
#: the phases of the disturbance stand for the three inputs: settings on [-pi, pi]
PHASES = tuple(Vary(f"disturbance.phases_rad[{i}]", "uniform", {"low": -math.pi,
                                                                "high": math.pi})
               for i in range(3))


def ishigami(x, a=7.0, b=0.1):
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def test_sobol_indices_of_the_ishigami_function():
    n = 4096
    x = draws(PHASES, "saltelli", n, seed=0)
    assert x.shape == (n * 5, 3) and x.min() >= -math.pi and x.max() <= math.pi
    result = sobol_indices(PHASES, n, ishigami(x), seed=0)
    assert list(result) == [v.key for v in PHASES]
    for v, s1, st in zip(PHASES, ISHIGAMI_S1, ISHIGAMI_ST, strict=True):
        r = result[v.key]
        assert set(r) == {"S1", "S1_conf", "ST", "ST_conf"}
        # inside the 95 % intervals SALib's bootstrap returns (0.02 to 0.05 wide here) ...
        assert abs(r["S1"] - s1) <= r["S1_conf"], (v.key, r)
        assert abs(r["ST"] - st) <= r["ST_conf"], (v.key, r)
        # ... and, tighter, within 0.02 (the largest error over seeds 0-19 is 0.007)
        assert abs(r["S1"] - s1) < 0.02 and abs(r["ST"] - st) < 0.02, (v.key, r)


def test_sobol_indices_through_a_saltelli_study():
    text = "\n".join([
        "[study]", 'case = "2"', 'laws = ["NONSYNC"]', 'design = "saltelli"', "n = 1024",
        "seed = 5",
        *[f'[vary."disturbance.phases_rad[{i}]"]\ndistribution = "uniform"\n'
          f"low = {-math.pi!r}\nhigh = {math.pi!r}" for i in range(3)]])
    study = Study.from_toml(text)
    result = sobol_indices(study.vary, study.n, ishigami(study.draws()), seed=5)
    for key, s1, st in zip(study.keys, ISHIGAMI_S1, ISHIGAMI_ST, strict=True):
        assert abs(result[key]["S1"] - s1) <= max(result[key]["S1_conf"], 0.02)
        assert abs(result[key]["ST"] - st) <= max(result[key]["ST_conf"], 0.02)


def test_sobol_intervals_are_reproducible_with_seed_zero():
    # SALib seeds its bootstrap only for a truthy seed; seed 0 must not fall back to numpy's
    # global state
    x = draws(PHASES, "saltelli", 256, seed=0)
    y = ishigami(x)
    a = sobol_indices(PHASES, 256, y, seed=0)
    b = sobol_indices(PHASES, 256, y, seed=0)
    assert a == b
    assert sobol_indices(PHASES, 256, y, seed=1) != a


def _salib_indices(y, d, seed, conf_level, num_resamples):
    """SALib's analysis called directly, on the unit problem of ``d`` inputs: the
    reference for what sobol_indices passes on."""
    from SALib.analyze import sobol

    problem = {"num_vars": d, "names": [f"x{j}" for j in range(d)],
               "bounds": [[0.0, 1.0]] * d}
    return sobol.analyze(problem, y, calc_second_order=False, num_resamples=num_resamples,
                         conf_level=conf_level, seed=np.random.default_rng(seed))


@pytest.mark.parametrize("kwargs, reference", [
    # the documented defaults: seed 0, 95 % intervals, 100 bootstrap resamples
    ({}, (0, 0.95, 100)),
    ({"seed": 3, "conf_level": 0.8, "num_resamples": 37}, (3, 0.8, 37)),
])
def test_sobol_indices_pass_their_seed_level_and_resamples_to_salib(kwargs, reference):
    y = ishigami(draws(PHASES, "saltelli", 256, seed=0))
    got = sobol_indices(PHASES, 256, list(y), **kwargs)
    ref = _salib_indices(y, 3, *reference)
    for j, v in enumerate(PHASES):
        for name in ("S1", "S1_conf", "ST", "ST_conf"):
            assert got[v.key][name] == float(ref[name][j]), (v.key, name)


@pytest.mark.parametrize("level", [0.0, 1.0, 1.5, -0.2])
def test_a_confidence_level_outside_zero_to_one_is_refused_naming_it(level):
    y = ishigami(draws(PHASES, "saltelli", 64, seed=0))
    with pytest.raises(ValueError, match=rf"^conf_level = {level!r}: must be in \(0, 1\)$"):
        sobol_indices(PHASES, 64, y, conf_level=level)


def test_a_non_finite_output_raises_naming_how_many():
    n = 64
    y = ishigami(draws(PHASES, "saltelli", n, seed=0))
    y[[3, 10, 200]] = [np.nan, np.inf, np.nan]
    with pytest.raises(ValueError, match=r"^Sobol' indices: 3 of 320 outputs are not finite "
                       r"\(failed runs\); the estimators need every output$"):
        sobol_indices(PHASES, n, y)


def test_sobol_indices_refuse_outputs_of_the_wrong_length_or_constant():
    with pytest.raises(ValueError, match="expected n \\(d \\+ 2\\) = 320"):
        sobol_indices(PHASES, 64, np.ones(319))
    with pytest.raises(ValueError, match=r"^Sobol' indices: the 320 outputs are all 1\.0: no "
                       "variance to apportion$"):
        sobol_indices(PHASES, 64, np.ones(320))
