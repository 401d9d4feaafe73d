"""The report's value formats one by one (:func:`format_value`'s format names, infinities),
the labels and units read off key names, and :func:`json_text` of values JSON has no form for.
The tables of whole summaries are tested in tests/test_report.py."""

import json
from pathlib import PurePosixPath

import numpy as np
import pytest

from rrr_analysis.report import tables as T

MINUS = "\u2212"


@pytest.mark.parametrize("x, text", [(float("inf"), "\u221e"), (-float("inf"), MINUS + "\u221e"),
                                     (np.float64("-inf"), MINUS + "\u221e")])
def test_infinities_are_signed_infinity_signs(x, text):
    assert T.sig(x) == text


@pytest.mark.parametrize("value, how, text", [
    # a quantity the sweep may not hold: words for None, else 3 or 4 significant digits
    (None, "sig_none", "not within the sweep"),
    (0.0123456, "sig_none", "0.0123"),
    (None, "sig4_none", "not within the sweep"),
    (0.0123456, "sig4_none", "0.01235"),
    # limits of a sweep: none computed at all is a dash (not "none within the sweep")
    (None, "limits", T.DASH),
    ([None, None], "limits", "none within the sweep"),
    ([0.5, 2.0], "limits", "unstable below 0.5000, unstable above 2.000"),
    # text is shown as it is, not rounded
    (1.23456, "text", "1.23456"),
    ("IPOPT: Solve_Succeeded", "text", "IPOPT: Solve_Succeeded"),
    # the default format: booleans in words, numbers to 3 digits, lists joined, else str()
    (True, "sig", "yes"),
    (False, "sig", "no"),
    (7, "sig", "7.00"),
    ([1.0, 0.5], "sig", "1.00, 0.500"),
    ((0.0123456, None), "sig", "0.0123, " + T.DASH),
    ([], "sig", T.DASH),
    ({"lower_m": 0.25, "upper": None}, "sig", "Lower 0.250; Upper " + T.DASH),
    ("converged", "sig", "converged"),
    (PurePosixPath("runs/a.npz"), "sig", "runs/a.npz"),
    ([[0.5, True], "x"], "sig", "0.500, yes, x"),
])
def test_each_format_name(value, how, text):
    assert T.format_value(value, how) == text


@pytest.mark.parametrize("key, label, unit", [
    ("min_distance_m", "Min distance", "m"),
    ("settling_time_s", "Settling time", "s"),
    ("gain_crossover_rad_s", "Gain crossover", "rad/s"),  # _rad_s before _s
    ("decay_rate_per_s", "Decay rate", "1/s"),  # _per_s before _s
    ("peak_voltage_V", "Peak voltage", "V"),
    ("phase_margin_deg", "Phase margin", "deg"),
    ("noise_Hz", "Noise", "Hz"),
    ("dampingRatio", "Damping Ratio", ""),
    ("samples", "Samples", ""),  # ends in s, but not in the unit suffix _s
    ("_s", "S", "s"),  # nothing but a suffix: the key itself stays
])
def test_a_key_no_entry_names_is_labelled_from_its_name_and_unit_suffix(key, label, unit):
    assert T.words(key) == label
    (heading, row), = [T.table_rows({key: 0.5}, ())]
    assert heading == {"label": "Other quantities", "value": "", "unit": "", "heading": True}
    assert row == {"label": label, "value": "0.500", "unit": unit, "heading": False}


def test_a_nested_key_is_labelled_with_its_parents():
    rows = T.table_rows({"step": {"rise_time_s": 0.25}}, (), other_heading="More")
    assert rows == [{"label": "More", "value": "", "unit": "", "heading": True},
                    {"label": "Step: Rise time", "value": "0.250", "unit": "s",
                     "heading": False}]


@pytest.mark.parametrize("obj, text", [([1, 2.5], "[1, 2.5]"), ({}, "{}"), ("a", '"a"'),
                                       (None, "null"), (3, "3")])
def test_json_text_of_anything_but_a_table_is_plain_json(obj, text):
    assert T.json_text(obj) == text


def test_json_text_writes_numpy_values_as_numbers_and_other_objects_as_text():
    meta = {"n": np.int64(3), "ok": np.bool_(True), "a": np.arange(2.0), "path":
            PurePosixPath("a/b"), "pair": (1, 2)}
    text = T.json_text(meta)
    assert text == ('{\n "n": 3,\n "ok": true,\n "a": [0.0, 1.0],\n "path": "a/b",\n'
                    ' "pair": [1, 2]\n}')
    assert json.loads(text) == {"n": 3, "ok": True, "a": [0.0, 1.0], "path": "a/b",
                                "pair": [1, 2]}
