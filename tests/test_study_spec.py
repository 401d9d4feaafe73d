"""The study declaration: the TOML format, its checks, the round trip, the fingerprint, and
the scenario of a draw (rrr_analysis.study.spec)."""

import copy
import dataclasses
import pickle
import time

import numpy as np
import pytest

from rrr_analysis.errors import ConfigError
from rrr_analysis.scenarios import get_scenario
from rrr_analysis.study import spec as spec_module
from rrr_analysis.study.spec import Study, Vary

EXAMPLE = """
[study]
name = "SMC robustness to motor mismatch"
description = "the example of the interface"
case = "4"
laws = ["NONSYNC", "SYNC2"]
design = "random"
n = 64
seed = 0
metrics = ["rms_platform_error_mm", "max_voltage_V"]
chunk_size = 16
[study.overrides]
dt_s = 0.01
"control.smc.K" = 20.0
[vary."mismatch.Kb"]
distribution = "uniform"
low = 0.95
high = 1.05
[vary."mismatch.J"]
distribution = "normal"
mean = 1.0
std = 0.1
[vary."mismatch.Ra"]
distribution = "lognormal"
median = 1.0
sigma = 0.05
[vary."mismatch.La"]
distribution = "truncnormal"
mean = 1.0
std = 0.1
low = 0.8
high = 1.2
[vary."seed"]
distribution = "integers"
low = 0
high = 1000
[vary."disturbance.amplitudes_Nm[1]"]
distribution = "uniform"
low = 0.0
high = 2e-5
"""


def base_dict():
    """A small valid study as the parsed TOML (each test changes one thing)."""
    return {"study": {"case": "4", "laws": ["NONSYNC"], "design": "random", "n": 8,
                      "seed": 0, "overrides": {"dt_s": 0.01}},
            "vary": {"mismatch.Kb": {"distribution": "uniform", "low": 0.95, "high": 1.05}}}


def grid_dict():
    return {"study": {"case": "4", "laws": ["NONSYNC"], "design": "grid", "seed": 0},
            "vary": {"mismatch.J": {"grid": [0.8, 1.2, 5]},
                     "smc_substeps": {"values": [1, 2]}}}


@pytest.fixture(scope="module")
def example():
    return Study.from_toml(EXAMPLE)


def _error(data) -> str:
    with pytest.raises(ConfigError) as info:
        Study.from_dict(data)
    message = str(info.value)
    assert "\n" not in message, message  # the CLI prints one line
    return message


# -- reading a study --------------------------------------------------------------------------

def test_the_example_of_the_interface_reads_as_written(example):
    assert example.name == "SMC robustness to motor mismatch"
    assert example.case == "4" and example.laws == ("NONSYNC", "SYNC2")
    assert (example.design, example.n, example.seed) == ("random", 64, 0)
    assert example.metrics == ("rms_platform_error_mm", "max_voltage_V")
    assert example.chunk_size == 16
    assert dict(example.overrides) == {"dt_s": 0.01, "control.smc.K": 20.0}
    # the columns are the keys as written, in file order
    assert example.keys == ("mismatch.Kb", "mismatch.J", "mismatch.Ra", "mismatch.La", "seed",
                            "disturbance.amplitudes_Nm[1]")
    assert example.vary[3].params == {"mean": 1.0, "std": 0.1, "low": 0.8, "high": 1.2}
    assert example.vary[4].integer and not example.vary[0].integer
    assert example.n_draws == 64 and example.draws().shape == (64, 6)
    assert example.draws().dtype == np.float64


def test_the_optional_fields_take_their_defaults():
    study = Study.from_dict(base_dict())
    assert study.metrics is None and study.chunk_size is None
    assert study.name == "" and study.description == ""


def test_a_grid_leaves_n_out_and_gets_the_product_of_its_axes():
    study = Study.from_dict(grid_dict())
    assert study.n == study.n_draws == 10
    assert study.vary[0].grid == tuple(np.linspace(0.8, 1.2, 5))
    data = grid_dict()
    data["study"]["n"] = 10  # or gives the product
    assert Study.from_dict(data) == study


def test_saltelli_has_n_d_plus_2_draws():
    data = base_dict()
    data["study"].update(design="saltelli", n=16)
    data["vary"]["mismatch.J"] = {"distribution": "normal", "mean": 1.0, "std": 0.05}
    study = Study.from_dict(data)
    assert study.n_draws == 16 * 4 and study.draws().shape == (64, 2)


def test_from_toml_reads_a_path_a_string_path_and_text(tmp_path, example):
    path = tmp_path / "study.toml"
    path.write_text(EXAMPLE, encoding="utf-8")
    assert Study.from_toml(path) == example
    assert Study.from_toml(str(path)) == example
    assert Study.from_toml(EXAMPLE) == example


def test_a_byte_order_mark_is_harmless(tmp_path, example):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + EXAMPLE.encode("utf-8"))
    assert Study.from_toml(path) == example


def test_a_missing_file_is_named(tmp_path):
    path = tmp_path / "nothere.toml"
    with pytest.raises(ConfigError, match="nothere.toml.*no such file"):
        Study.from_toml(path)
    with pytest.raises(ConfigError, match="nothere.toml"):
        Study.from_toml(str(path))


def test_a_file_that_is_not_utf8_is_named(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(EXAMPLE.replace("mismatch\"", "mismatch\" # caf\xe9").encode("latin-1")
                     + b"# caf\xe9\n")
    with pytest.raises(ConfigError, match="latin1.toml.*not UTF-8"):
        Study.from_toml(path)


def test_a_folder_is_not_a_study_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot be read"):
        Study.from_toml(tmp_path)


def test_bad_toml_names_the_file_and_the_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[study]\ncase = \n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"bad.toml.*invalid TOML.*line 2") as info:
        Study.from_toml(path)
    assert "\n" not in str(info.value)
    with pytest.raises(ConfigError, match="study TOML: invalid TOML"):
        Study.from_toml("[study]\ncase = \n")


def test_a_bad_study_in_a_file_names_the_file_and_the_key(tmp_path):
    path = tmp_path / "wrong.toml"
    path.write_text(EXAMPLE.replace("std = 0.1\n", "std = -0.1\n", 1), encoding="utf-8")
    with pytest.raises(ConfigError, match=r'wrong.toml.*vary\."mismatch\.J"\.std = -0\.1'):
        Study.from_toml(path)


# -- the checks: one per rule, each naming the key --------------------------------------------

def _set(path, value):
    """A change of base_dict(): the value at a path of keys (None deletes)."""
    def change(data):
        node = data
        for part in path[:-1]:
            node = node[part]
        if value is None:
            del node[path[-1]]
        else:
            node[path[-1]] = value
        return data
    return change


def _vary(key, table, design=None):
    def change(data):
        data["vary"] = {key: table}
        if design:
            data["study"]["design"] = design
            data["study"].pop("n")
        return data
    return change


U = {"distribution": "uniform", "low": 0.9, "high": 1.1}

RULES = {
    "unknown table": (_set(("extra",), 1), ["extra = 1", "unknown table"]),
    "no [study]": (_set(("study",), None), ["[study]"]),
    "unknown study key": (_set(("study", "sead"), 1), ["study.sead = 1", "unknown"]),
    "missing case": (_set(("study", "case"), None), ["missing study.case"]),
    "missing n": (_set(("study", "n"), None), ["missing study.n"]),
    "unknown design": (_set(("study", "design"), "sobol"), ["study.design = 'sobol'"]),
    "n not whole": (_set(("study", "n"), 2.5), ["study.n = 2.5", "whole"]),
    "n a switch": (_set(("study", "n"), True), ["study.n = True"]),
    "n below 1": (_set(("study", "n"), 0), ["study.n = 0", ">= 1"]),
    "saltelli n not a power of 2": (
        lambda d: {**d, "study": {**d["study"], "design": "saltelli", "n": 100}},
        ["study.n = 100", "power of 2"]),
    "masses on the decoupled plant": (_vary("mismatch.mass_platform", U),
                                      ["mismatch.mass_platform", "no links", "multibody"]),
    "seed negative": (_set(("study", "seed"), -1), ["study.seed = -1", ">= 0"]),
    "seed not whole": (_set(("study", "seed"), 0.5), ["study.seed = 0.5"]),
    "unknown case": (_set(("study", "case"), "9"), ["study.case = '9'", "unknown"]),
    "unknown law": (_set(("study", "laws"), ["NONSYNC", "SYNC9"]),
                    ["study.laws", "'SYNC9'", "unknown"]),
    "laws not a list": (_set(("study", "laws"), "SYNC2"), ["study.laws = 'SYNC2'", "list"]),
    "no laws": (_set(("study", "laws"), []), ["study.laws = []"]),
    "a law twice": (_set(("study", "laws"), ["SYNC2", "SYNC2"]), ["study.laws", "twice"]),
    "unknown metric": (_set(("study", "metrics"), ["rms_error"]),
                       ["study.metrics", "'rms_error'"]),
    "no metrics": (_set(("study", "metrics"), []), ["study.metrics = []"]),
    "chunk_size below 1": (_set(("study", "chunk_size"), 0), ["study.chunk_size = 0"]),
    "name not text": (_set(("study", "name"), 3), ["study.name = 3"]),
    "bad override value": (_set(("study", "overrides"), {"dt_s": -1.0}),
                           ["study.overrides", "dt_s = -1.0"]),
    "unknown override": (_set(("study", "overrides"), {"mismatch.Kx": 1.0}),
                         ["study.overrides", "mismatch.Kx"]),
    "overrides not a table": (_set(("study", "overrides"), [1]), ["study.overrides = [1]"]),
    "override not plain data": (_set(("study", "overrides"), {"dt_s": object()}),
                                ['study.overrides."dt_s"', "plain data"]),
    "nothing varied": (_set(("vary",), {}), ["vary", "at least one"]),
    "vary not tables": (_set(("vary",), [1]), ["vary = [1]"]),
    "varied key not a table": (_vary("mismatch.Kb", 1.0), ['vary."mismatch.Kb" = 1.0']),
    "unknown varied key": (_vary("mismatch.Kx", U), ['vary."mismatch.Kx"', "unknown setting"]),
    "varied key not a number": (_vary("plant", U), ['vary."plant"', "str"]),
    "varied key a group": (_vary("mismatch", U), ['vary."mismatch"', "table"]),
    "index on a number": (_vary("dt_s[0]", U), ['vary."dt_s[0]"', "index"]),
    "index past the end": (_vary("disturbance.amplitudes_Nm[3]", U),
                           ['vary."disturbance.amplitudes_Nm[3]"', "past the end"]),
    "unquoted dotted key": (lambda d: {**d, "vary": {"mismatch": {"Kb": U}}},
                            ['vary."mismatch"', 'vary."mismatch.Kb"']),
    "distribution not text": (_vary("mismatch.Kb", {"distribution": ["uniform"]}),
                              ['vary."mismatch.Kb".distribution = [\'uniform\']']),
    "unknown distribution": (_vary("mismatch.Kb", {"distribution": "gauss", "mean": 1}),
                             ['vary."mismatch.Kb".distribution = \'gauss\'', "unknown"]),
    "missing parameter": (_vary("mismatch.Kb", {"distribution": "uniform", "low": 0.9}),
                          ['vary."mismatch.Kb"', "needs high"]),
    "unknown parameter": (_vary("mismatch.Kb", {**U, "std": 0.1}),
                          ['vary."mismatch.Kb".std = 0.1', "not a parameter"]),
    "parameter not a number": (_vary("mismatch.Kb", {**U, "low": "0.9"}),
                               ['vary."mismatch.Kb".low = \'0.9\'', "number"]),
    "parameter not finite": (_vary("mismatch.Kb", {**U, "high": float("inf")}),
                             ['vary."mismatch.Kb".high = inf', "finite"]),
    "uniform low >= high": (_vary("mismatch.Kb", {**U, "low": 1.1}),
                            ['vary."mismatch.Kb".low = 1.1', "< high = 1.1"]),
    "normal std <= 0": (_vary("mismatch.J", {"distribution": "normal", "mean": 1.0,
                                             "std": 0.0}), ['vary."mismatch.J".std = 0.0']),
    "lognormal sigma <= 0": (_vary("mismatch.J", {"distribution": "lognormal", "median": 1.0,
                                                  "sigma": -0.1}),
                             ['vary."mismatch.J".sigma = -0.1', "> 0"]),
    "truncnormal std <= 0": (_vary("mismatch.J", {"distribution": "truncnormal", "mean": 1.0,
                                                  "std": -1.0, "low": 0.8, "high": 1.2}),
                             ['vary."mismatch.J".std = -1.0']),
    "truncnormal low >= high": (_vary("mismatch.J", {"distribution": "truncnormal",
                                                     "mean": 1.0, "std": 0.1, "low": 1.2,
                                                     "high": 0.8}),
                                ['vary."mismatch.J".low = 1.2', "< high = 0.8"]),
    "integers low > high": (_vary("seed", {"distribution": "integers", "low": 5, "high": 4}),
                            ['vary."seed".low = 5', "<= high = 4"]),
    "integers not whole": (_vary("seed", {"distribution": "integers", "low": 0.5, "high": 4}),
                           ['vary."seed".low = 0.5', "whole"]),
    "a whole-number setting drawn continuously": (
        _vary("seed", {"distribution": "uniform", "low": 0, "high": 10}),
        ['vary."seed".distribution = \'uniform\'', "integers"]),
    "a whole-number setting on a grid of fractions": (
        _vary("smc_substeps", {"values": [1, 1.5]}, design="grid"),
        ['vary."smc_substeps".values[1] = 1.5', "whole"]),
    "grid axis on a random design": (_vary("mismatch.Kb", {"grid": [0.9, 1.1, 3]}),
                                     ['vary."mismatch.Kb"', "design = \"grid\""]),
    "distribution on a grid design": (_vary("mismatch.Kb", U, design="grid"),
                                      ['vary."mismatch.Kb".distribution = \'uniform\'',
                                       "grid axes"]),
    "grid count below 1": (_vary("mismatch.Kb", {"grid": [0.9, 1.1, 0]}, design="grid"),
                           ['vary."mismatch.Kb".grid[2] (count) = 0', ">= 1"]),
    "grid not start, stop, count": (_vary("mismatch.Kb", {"grid": [0.9, 1.1]}, design="grid"),
                                    ['vary."mismatch.Kb".grid = [0.9, 1.1]']),
    "grid count not whole": (_vary("mismatch.Kb", {"grid": [0.9, 1.1, 2.5]}, design="grid"),
                             ['vary."mismatch.Kb".grid[2] (count) = 2.5']),
    "grid and values": (_vary("mismatch.Kb", {"grid": [0.9, 1.1, 3], "values": [1.0]},
                              design="grid"), ['vary."mismatch.Kb"', "not both"]),
    "no values": (_vary("mismatch.Kb", {"values": []}, design="grid"),
                  ['vary."mismatch.Kb".values = []']),
    "grid with a distribution": (_vary("mismatch.Kb", {**U, "values": [1.0]}, design="grid"),
                                 ['vary."mismatch.Kb"', "not both"]),
    "grid n not the product": (
        lambda d: {**grid_dict(), "study": {**grid_dict()["study"], "n": 7}},
        ["study.n = 7", "10"]),
    "centre not allowed": (_vary("mismatch.J", {"distribution": "normal", "mean": -1.0,
                                                "std": 0.1}),
                           ['vary."mismatch.J"', "centre -1.0", "mismatch.J = -1.0"]),
    "a list and its entry": (
        lambda d: {**d, "vary": {"disturbance.amplitudes_Nm": U,
                                 "disturbance.amplitudes_Nm[1]": U}},
        ['vary."disturbance.amplitudes_Nm[1]"', 'vary."disturbance.amplitudes_Nm"']),
    "varied and fixed": (_set(("study", "overrides"), {"mismatch.Kb": 1.0}),
                         ['vary."mismatch.Kb"', "study.overrides"]),
}


@pytest.mark.parametrize("change, expected", RULES.values(), ids=RULES.keys())
def test_every_rule_raises_one_line_naming_the_key(change, expected):
    message = _error(change(copy.deepcopy(base_dict())))
    for text in expected:
        assert text in message, (text, message)


def test_integers_low_equal_to_high_is_one_value():
    data = _vary("seed", {"distribution": "integers", "low": 7, "high": 7})(base_dict())
    assert set(Study.from_dict(data).draws()[:, 0]) == {7.0}


def test_a_draw_outside_the_allowed_range_fails_its_run_not_the_study():
    data = _vary("mismatch.J", {"distribution": "normal", "mean": 0.1, "std": 1.0})(base_dict())
    study = Study.from_dict(data)  # centred where J may be
    assert (study.draws()[:, 0] <= 0).any()
    with pytest.raises(ConfigError, match=r"mismatch\.J = -"):
        study.scenario([-0.5])


def test_vary_built_directly_is_checked_too():
    with pytest.raises(ConfigError, match=r'vary\."mismatch\.Kb"\.high'):
        Vary("mismatch.Kb", "uniform", {"low": 1.0, "high": "x"}, None)
    with pytest.raises(ConfigError, match="either a distribution or a grid"):
        Vary("mismatch.Kb", None, {}, None)
    with pytest.raises(ConfigError, match="not both"):
        Vary("mismatch.Kb", "uniform", {"low": 0.9, "high": 1.1}, (1.0,))


def test_a_study_built_directly_is_checked_too():
    study = Study.from_dict(base_dict())
    with pytest.raises(ConfigError, match="study.design"):
        dataclasses.replace(study, design="halton")
    with pytest.raises(ConfigError, match="study.laws"):
        dataclasses.replace(study, laws=("NOPE",))


# -- round trip, fingerprint, immutability ----------------------------------------------------

@pytest.mark.parametrize("data", [lambda: Study.from_toml(EXAMPLE).to_dict(), grid_dict,
                                  base_dict], ids=["example", "grid", "small"])
def test_to_dict_and_from_dict_round_trip_exactly(data):
    study = Study.from_dict(data())
    again = Study.from_dict(study.to_dict())
    assert again == study
    assert again.to_dict() == study.to_dict()
    assert again.fingerprint() == study.fingerprint()
    np.testing.assert_array_equal(again.draws(), study.draws())


def test_to_dict_is_json_and_toml_ready(example):
    import json

    import tomli_w

    text = tomli_w.dumps(example.to_dict())
    assert Study.from_toml(text) == example
    assert Study.from_dict(json.loads(json.dumps(example.to_dict()))) == example


def test_the_fingerprint_is_stable_across_reads(tmp_path, example):
    path = tmp_path / "s.toml"
    path.write_text(EXAMPLE, encoding="utf-8")
    assert Study.from_toml(path).fingerprint() == example.fingerprint()
    assert len(example.fingerprint()) == 64 and int(example.fingerprint(), 16) >= 0


def _changed_studies(study):
    """One study per field, each differing from ``study`` in that field alone."""
    vary = list(study.vary)
    other_vary = [Vary("mismatch.Kb", "uniform", {"low": 0.95, "high": 1.06}), *vary[1:]]
    return {
        "case": dataclasses.replace(study, case="2",
                                    overrides={"dt_s": 0.01, "control.smc.K": 20.0}),
        "laws": dataclasses.replace(study, laws=("NONSYNC",)),
        "design": dataclasses.replace(study, design="lhs"),
        "n": dataclasses.replace(study, n=65),
        "seed": dataclasses.replace(study, seed=1),
        "overrides": dataclasses.replace(study, overrides={"dt_s": 0.01,
                                                           "control.smc.K": 21.0}),
        "vary params": dataclasses.replace(study, vary=tuple(other_vary)),
        "vary order": dataclasses.replace(study, vary=(vary[1], vary[0], *vary[2:])),
        "vary fewer": dataclasses.replace(study, vary=tuple(vary[:-1])),
        "metrics": dataclasses.replace(study, metrics=None),
        "chunk_size": dataclasses.replace(study, chunk_size=17),
        "name": dataclasses.replace(study, name="another"),
        "description": dataclasses.replace(study, description="another"),
    }


def test_the_fingerprint_changes_with_every_field(example):
    changed = _changed_studies(example)
    names = {f.name for f in dataclasses.fields(Study)}
    assert names <= {k.split()[0] for k in changed}  # every field is tried
    prints = {k: s.fingerprint() for k, s in changed.items()}
    assert example.fingerprint() not in prints.values()
    assert len(set(prints.values())) == len(prints)


def test_a_study_is_frozen_and_hashable(example):
    with pytest.raises(dataclasses.FrozenInstanceError):
        example.n = 3
    with pytest.raises(TypeError):
        example.overrides["dt_s"] = 1.0
    with pytest.raises(TypeError):
        example.vary[0].params["low"] = 0.0
    with pytest.raises(ValueError):
        example.draws()[0, 0] = 1.0  # shared by every caller: read-only
    assert hash(example) == hash(Study.from_toml(EXAMPLE))
    assert hash(Study.from_dict(grid_dict())) == hash(Study.from_dict(grid_dict()))


def test_a_study_pickles_for_the_workers(example):
    again = pickle.loads(pickle.dumps(example))
    assert again == example and again.fingerprint() == example.fingerprint()
    np.testing.assert_array_equal(again.draws(), example.draws())
    assert again.scenario(example.draws()[3]).to_dict() == \
        example.scenario(example.draws()[3]).to_dict()


# -- the scenario of a draw -------------------------------------------------------------------

def test_the_base_scenario_is_the_case_with_the_overrides(example):
    expected = get_scenario("4").replace(**{"dt_s": 0.01, "control.smc.K": 20.0})
    assert example.base_scenario().to_dict() == expected.to_dict()
    assert example.base_scenario() is example.base_scenario()  # built once


def test_scenario_equals_replace_done_by_hand(example):
    base = example.base_scenario()
    for row in example.draws()[:5]:
        kb, j, ra, la, seed, amp1 = row
        amplitudes = list(base.disturbance.amplitudes_Nm)
        amplitudes[1] = amp1
        by_hand = base.replace(**{"mismatch.Kb": kb, "mismatch.J": j, "mismatch.Ra": ra,
                                  "mismatch.La": la, "seed": int(seed),
                                  "disturbance.amplitudes_Nm": amplitudes})
        assert example.scenario(row).to_dict() == by_hand.to_dict()


def test_scenario_takes_a_row_or_a_mapping(example):
    row = example.draws()[2]
    by_key = dict(zip(example.keys, row.tolist(), strict=True))
    assert example.scenario(by_key).to_dict() == example.scenario(row).to_dict()
    assert example.scenario(list(row)).to_dict() == example.scenario(row).to_dict()
    with pytest.raises(ConfigError, match="6 keys"):
        example.scenario(row[:3])
    with pytest.raises(ConfigError, match="missing seed"):
        example.scenario({k: v for k, v in by_key.items() if k != "seed"})


def test_whole_number_settings_get_python_ints():
    study = Study.from_dict(grid_dict())
    for row in study.draws():
        sc = study.scenario(row)
        assert type(sc.smc_substeps) is int and sc.smc_substeps == int(row[1])
    example = Study.from_toml(EXAMPLE)
    sc = example.scenario(example.draws()[0])
    assert type(sc.seed) is int and sc.seed == int(example.draws()[0, 4])
    data = base_dict()
    data["vary"] = {"control.mpc.horizon": {"distribution": "integers", "low": 5, "high": 40},
                    "substeps": {"distribution": "integers", "low": 1, "high": 8}}
    study = Study.from_dict(data)
    assert all(v.integer for v in study.vary)
    for row in study.draws()[:4]:
        sc = study.scenario(row)
        assert type(sc.control.mpc.horizon) is int and sc.control.mpc.horizon == row[0]
        assert type(sc.substeps) is int and sc.substeps == row[1]


def test_an_indexed_key_changes_only_its_entry(example):
    base = example.base_scenario()
    for row in example.draws()[:4]:
        sc = example.scenario(row)
        amp = sc.disturbance.amplitudes_Nm
        assert amp[1] == row[5]
        assert (amp[0], amp[2]) == (base.disturbance.amplitudes_Nm[0],
                                    base.disturbance.amplitudes_Nm[2])
        # the other disturbance settings are the base's
        for name in ("frequencies_Hz", "phases_rad", "noise_std_Nm"):
            assert getattr(sc.disturbance, name) == getattr(base.disturbance, name)


def test_a_list_key_without_an_index_sets_every_entry():
    data = _vary("disturbance.frequencies_Hz", {"distribution": "uniform", "low": 0.1,
                                                "high": 2.0})(base_dict())
    study = Study.from_dict(data)
    value = study.draws()[0, 0]
    assert study.scenario([value]).disturbance.frequencies_Hz == (value,) * 3


def test_two_entries_of_one_list_combine_and_follow_the_overrides():
    data = base_dict()
    data["study"]["overrides"] = {"disturbance.phases_rad": [0.1, 0.2, 0.3]}
    data["vary"] = {"disturbance.phases_rad[0]": {"distribution": "uniform", "low": -1.0,
                                                  "high": 1.0},
                    "disturbance.phases_rad[2]": {"distribution": "uniform", "low": 2.0,
                                                  "high": 3.0}}
    study = Study.from_dict(data)
    a, b = study.draws()[0]
    assert study.scenario([a, b]).disturbance.phases_rad == (a, 0.2, b)


def test_an_indexed_key_on_a_case_without_a_disturbance_starts_from_the_defaults():
    data = base_dict()
    data["study"]["case"] = "1"
    data["vary"] = {"disturbance.amplitudes_Nm[2]": {"distribution": "uniform", "low": 0.0,
                                                     "high": 1e-5}}
    study = Study.from_dict(data)
    value = study.draws()[0, 0]
    defaults = get_scenario("2").disturbance.amplitudes_Nm
    assert study.scenario([value]).disturbance.amplitudes_Nm == (*defaults[:2], value)


def test_control_and_trajectory_keys_can_be_varied():
    data = base_dict()
    data["vary"] = {"control.smc.K": {"distribution": "uniform", "low": 10.0, "high": 30.0},
                    "trajectory.radius_m": {"distribution": "uniform", "low": 0.01,
                                            "high": 0.03}}
    study = Study.from_dict(data)
    k, r = study.draws()[0]
    sc = study.scenario([k, r])
    assert sc.control.smc.K == k and sc.trajectory.radius_m == r


def test_scenario_does_not_rebuild_the_base(example, monkeypatch):
    row = example.draws()[1]
    expected = example.scenario(row).to_dict()

    def refuse(*args):
        raise AssertionError("the base scenario was rebuilt")

    monkeypatch.setattr(spec_module, "get_scenario", refuse)
    assert example.scenario(row).to_dict() == expected


def test_scenario_is_about_a_millisecond(example):
    # a study builds thousands; the cost is one Scenario.replace of the varied keys
    rows = example.draws()
    start = time.perf_counter()
    for row in rows:
        example.scenario(row)
    per_call = (time.perf_counter() - start) / len(rows)
    assert per_call < 0.02, f"{per_call * 1e3:.2f} ms per scenario(row)"


def test_the_fingerprint_keeps_the_order_of_the_overrides():
    # the order of overlapping overrides decides the base scenario
    a = base_dict()
    a["study"]["overrides"] = {"mismatch": {"J": 1.2}, "mismatch.J": 1.1}
    b = base_dict()
    b["study"]["overrides"] = {"mismatch.J": 1.1, "mismatch": {"J": 1.2}}
    sa, sb = Study.from_dict(a), Study.from_dict(b)
    assert sa.base_scenario().mismatch.J != sb.base_scenario().mismatch.J
    assert sa.fingerprint() != sb.fingerprint()


def test_the_seed_defaults_to_0_and_masses_vary_on_the_multibody_plant():
    data = Study.from_toml(EXAMPLE).to_dict()
    del data["study"]["seed"]
    assert Study.from_dict(data).seed == 0
    data["study"]["overrides"] = {"plant": "multibody"}
    data["vary"] = {"mismatch.mass_platform": {"distribution": "uniform", "low": 0.9,
                                               "high": 1.1}}
    study = Study.from_dict(data)
    assert study.scenario([1.05]).mismatch.mass_platform == 1.05
