"""The checks of a study declaration, message by message, and the values they normalise
(rrr_analysis.study.spec): every message is compared whole, since the CLI prints it as the
one line a user reads to fix the file."""

import numpy as np
import pytest

from rrr_analysis.controllers import LAWS
from rrr_analysis.errors import ConfigError
from rrr_analysis.simulation import METRICS
from rrr_analysis.study.spec import Study, Vary

KB = Vary("mismatch.Kb", "uniform", {"low": 0.95, "high": 1.05})
J = Vary("mismatch.J", "normal", {"mean": 1.0, "std": 0.05})


def fields(**changes):
    """The keyword arguments of a small valid Study, with ``changes``."""
    kw = {"case": "4", "laws": ["NONSYNC"], "design": "random", "n": 8, "seed": 0,
          "overrides": {"dt_s": 0.01}, "vary": [KB]}
    kw.update(changes)
    return kw


def table(**study):
    """A small valid study file as parsed TOML, with ``study`` changed in [study]."""
    data = {"study": {"case": "4", "laws": ["NONSYNC"], "design": "random", "n": 8},
            "vary": {"mismatch.Kb": {"distribution": "uniform", "low": 0.95, "high": 1.05}}}
    data["study"].update(study)
    return data


def message_of(build, *args, **kwargs) -> str:
    with pytest.raises(ConfigError) as info:
        build(*args, **kwargs)
    return str(info.value)


# -- the [study] scalars ----------------------------------------------------------------------

CHOICES = ", ".join(["random", "lhs", "grid", "saltelli"])

SCALAR_MESSAGES = {
    "unknown design": (
        {"design": "sobol"},
        f"study.design = 'sobol': unknown (choose from {CHOICES})"),
    "saltelli n suggests the next power of 2": (
        {"design": "saltelli", "n": 100},
        "study.n = 100: a saltelli design needs a power of 2 (SALib's Sobol' sequence), "
        "e.g. 128"),
    "saltelli n of 5 suggests 8": (
        {"design": "saltelli", "n": 5},
        "study.n = 5: a saltelli design needs a power of 2 (SALib's Sobol' sequence), "
        "e.g. 8"),
    "unknown case": (
        {"case": "9"}, "study.case = '9': unknown (choose from 1, 2, 3, 4)"),
    "a numpy integer is not a case key": (
        {"case": np.int64(4)},
        f"study.case = {np.int64(4)!r}: unknown (choose from 1, 2, 3, 4)"),
    "unknown law": (
        {"laws": ["NONSYNC", "SYNC9"]},
        f"study.laws: law 'SYNC9' is unknown (choose from {', '.join(LAWS)})"),
    "laws as a set": (
        {"laws": {"NONSYNC"}}, "study.laws = {'NONSYNC'}: expected a list of law names"),
    "no laws": ({"laws": []}, "study.laws = []: name at least one law"),
    "unknown metric": (
        {"metrics": ["rms_error"]},
        f"study.metrics: metric 'rms_error' is unknown (choose from {', '.join(METRICS)})"),
    "no metrics": (
        {"metrics": []},
        "study.metrics = []: name at least one metric (or leave it out for all)"),
    "chunk_size not a number": (
        {"chunk_size": "16"}, "study.chunk_size = '16': expected a whole number"),
    "chunk_size not whole": (
        {"chunk_size": 2.5}, "study.chunk_size = 2.5: expected a whole number"),
    "chunk_size below 1": ({"chunk_size": 0}, "study.chunk_size = 0: must be >= 1"),
}


@pytest.mark.parametrize("changes, expected", SCALAR_MESSAGES.values(),
                         ids=SCALAR_MESSAGES.keys())
def test_a_bad_study_field_gives_its_whole_message(changes, expected):
    assert message_of(Study, **fields(**changes)) == expected


def test_the_smallest_values_allowed_are_taken():
    # n = 1 is a power of 2 (2^0) for saltelli: n (d + 2) = 3 draws of one key
    study = Study(**fields(design="saltelli", n=1))
    assert (study.n, study.n_draws) == (1, 3)
    for n in (2, 4, 8, 16, 64):
        assert Study(**fields(design="saltelli", n=n)).n_draws == n * 3
    assert Study(**fields(chunk_size=1)).chunk_size == 1


def test_whole_number_fields_given_as_floats_are_the_same_study():
    canonical = Study(**fields(n=8, seed=3, chunk_size=16))
    study = Study(**fields(n=8.0, seed=np.int64(3), chunk_size=16.0, case=4,
                           laws=("NONSYNC",)))
    # stored as the types a study file gives (int, and the case key as text)
    assert (study.n, study.seed, study.chunk_size, study.case) == (8, 3, 16, "4")
    assert [type(v) for v in (study.n, study.seed, study.chunk_size, study.case)] == \
        [int, int, int, str]
    assert study.to_dict() == canonical.to_dict()
    assert study.fingerprint() == canonical.fingerprint()


def test_the_varied_keys_given_as_a_list_are_stored_as_a_tuple():
    study = Study(**fields(vary=[KB, J]))
    assert type(study.vary) is tuple and study.vary == (KB, J)
    assert hash(study) == hash(Study(**fields(vary=(KB, J))))


def test_the_description_is_read_from_the_file():
    study = Study.from_dict(table(name="a title", description="what it shows"))
    assert (study.name, study.description) == ("a title", "what it shows")
    assert study.to_dict()["study"]["description"] == "what it shows"


# -- the varied keys and the overrides --------------------------------------------------------

VARY_MESSAGES = {
    "vary not Vary objects": (
        {"vary": [1]}, "vary = [1]: expected a list of Vary"),
    "nothing varied": (
        {"vary": []},
        'vary: a study varies at least one setting (add a [vary."key"] table)'),
    "a distribution on a grid design": (
        {"design": "grid", "n": 1},
        "vary.\"mismatch.Kb\".distribution = 'uniform': a grid design takes grid axes "
        "(grid = [start, stop, count] or values = [...]), not distributions"),
    "an entry, then its whole list": (
        {"vary": [Vary("disturbance.amplitudes_Nm[1]", "uniform", {"low": 0.0, "high": 1.0}),
                  Vary("disturbance.amplitudes_Nm", "uniform", {"low": 0.0, "high": 1.0})]},
        'vary."disturbance.amplitudes_Nm": disturbance.amplitudes_Nm is varied by '
        'vary."disturbance.amplitudes_Nm[1]" already'),
    "one entry twice": (
        {"vary": [Vary("disturbance.amplitudes_Nm[1]", "uniform", {"low": 0.0, "high": 1.0}),
                  Vary("disturbance.amplitudes_Nm[1]", "uniform", {"low": 0.0, "high": 2.0})]},
        'vary."disturbance.amplitudes_Nm[1]": disturbance.amplitudes_Nm is varied by '
        'vary."disturbance.amplitudes_Nm[1]" already'),
    "overrides not a table": (
        {"overrides": [1]}, "study.overrides = [1]: expected a table of dotted settings"),
    "varied and fixed": (
        {"overrides": {"dt_s": 0.01, "mismatch.Kb": 1.0}},
        'vary."mismatch.Kb": also fixed in [study.overrides] '
        '(study.overrides."mismatch.Kb" = 1.0); remove one'),
    "override key not text": (
        {"overrides": {1: 2.0}},
        "study.overrides: key 1 = 2.0: expected a dotted setting name"),
    "override not plain data": (
        {"overrides": {"dt_s": {1, 2}}},
        'study.overrides."dt_s" = {1, 2}: not plain data (numbers, text, true/false, lists '
        'and tables)'),
    "override not a finite number": (
        {"overrides": {"dt_s": float("nan")}},
        'study.overrides."dt_s" = nan: not plain data (numbers, text, true/false, lists '
        'and tables)'),
    "masses on the decoupled plant": (
        {"vary": [Vary("mismatch.mass_platform", "uniform", {"low": 0.9, "high": 1.1})]},
        'vary."mismatch.mass_platform": the decoupled plant has no links and ignores the '
        'masses; vary them with plant = "multibody" in [study.overrides]'),
    "an indexed key the trajectory lacks": (
        {"vary": [Vary("trajectory.start[0]", "uniform", {"low": 0.4, "high": 0.6})]},
        'vary."trajectory.start[0]": the base scenario\'s trajectory (CircleTrajectory) '
        "has no start"),
}


@pytest.mark.parametrize("changes, expected", VARY_MESSAGES.values(), ids=VARY_MESSAGES.keys())
def test_a_bad_varied_key_or_override_gives_its_whole_message(changes, expected):
    assert message_of(Study, **fields(**changes)) == expected


def test_an_indexed_trajectory_key_changes_only_its_entry():
    vary = Vary("trajectory.centre_m[1]", "uniform", {"low": 0.30, "high": 0.40})
    study = Study(**fields(vary=[vary]))
    centre = study.base_scenario().trajectory.centre_m
    assert centre == (0.5, 0.35)  # case 4's circle
    assert study.scenario([0.37]).trajectory.centre_m == (0.5, 0.37)
    assert study.scenario({"trajectory.centre_m[1]": 0.31}).trajectory.centre_m == (0.5, 0.31)


# -- a study file -----------------------------------------------------------------------------

STUDY_KEYS = ("name, description, case, laws, design, n, seed, metrics, chunk_size, "
              "overrides")

FILE_MESSAGES = {
    "not a table": ([1], "study file = [1]: expected a table"),
    "unknown table": (
        {**table(), "extra": 1},
        'extra = 1: unknown table (a study file has [study] and [vary."key"] tables)'),
    "unknown study key": (
        table(sead=1), f"study.sead = 1: unknown (known: {STUDY_KEYS})"),
    "two keys missing": (
        {"study": {"design": "random", "n": 8}, "vary": {}},
        "study: missing study.case, study.laws"),
    "no [vary] tables": (
        {"study": table()["study"]},
        'vary: a study varies at least one setting (add a [vary."key"] table)'),
}


@pytest.mark.parametrize("data, expected", FILE_MESSAGES.values(), ids=FILE_MESSAGES.keys())
def test_a_bad_study_file_gives_its_whole_message(data, expected):
    assert message_of(Study.from_dict, data) == expected


TEXT_MESSAGES = {
    # TOML text is told from a path by a newline or an "=": either alone makes it text
    "text with a newline and no =": (
        "[study]\n[vary]\n",
        "study: missing study.case, study.laws, study.design, study.n"),
    "text with an = and no newline": (
        "study = 1", "study = 1: a study file needs a [study] table"),
    "neither a path nor text": (42, "study source 42: expected a path or TOML text"),
}


@pytest.mark.parametrize("source, expected", TEXT_MESSAGES.values(), ids=TEXT_MESSAGES.keys())
def test_toml_text_gives_the_message_of_the_study_alone(source, expected):
    assert message_of(Study.from_toml, source) == expected


def test_a_folder_gives_the_reason_it_cannot_be_read(tmp_path):
    assert message_of(Study.from_toml, tmp_path) == \
        f"study file {str(tmp_path)!r}: cannot be read (Is a directory)"


def test_a_file_that_is_not_utf8_names_the_offending_byte(tmp_path):
    path = tmp_path / "latin1.toml"
    raw = b'[study]\nname = "caf\xe9"\n'
    path.write_bytes(raw)
    assert message_of(Study.from_toml, path) == \
        f"study file {str(path)!r}: not UTF-8 text (byte {raw.index(0xE9)}: b'\\xe9')"


# -- the scenario of a draw -------------------------------------------------------------------

def test_a_bad_row_gives_its_whole_message():
    study = Study(**fields(vary=[KB, J]))
    assert message_of(study.scenario, [1.0, 1.0, 1.0]) == \
        "draw of 3 values: the study varies 2 keys (mismatch.Kb, mismatch.J)"
    assert message_of(study.scenario, {}) == "draw {}: missing mismatch.Kb, mismatch.J"
    assert message_of(study.scenario, {"mismatch.Kb": 1.0}) == \
        "draw {'mismatch.Kb': 1.0}: missing mismatch.J"
    # every key given, and some more: those are named (an int key too)
    row = {"mismatch.Kb": 1.0, "mismatch.J": 1.0, 3: 2.0, "mismatch.Ra": 1.0}
    assert message_of(study.scenario, row) == \
        f"draw {row!r}: 3, mismatch.Ra not varied"


def test_a_missing_value_in_a_row_is_a_config_error_naming_the_setting():
    # a row read back with a blank (None) is a NaN draw: the run fails with the message
    study = Study(**fields())
    assert message_of(study.scenario, [None]) == "mismatch.Kb = nan: must be finite"


def test_a_row_gives_a_whole_number_setting_an_int_and_refuses_a_fraction():
    # a row that is no draw of the study (given by hand, or read back from a table): 3.0
    # for the seed is the int 3, and 2.5 is refused, not cut to 2
    study = Study(**fields(vary=[Vary("seed", "integers", {"low": 0, "high": 9}), KB]))
    scenario = study.scenario([3.0, 1.0])
    seed = scenario.settings()["seed"]
    assert seed == 3 and type(seed) is int
    assert message_of(study.scenario, [2.5, 1.0]) == "seed = 2.5: expected a whole number"
