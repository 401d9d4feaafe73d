"""The one-paragraph summary of an optimal-control solution and the controller runs beside
it (rrr_analysis.optimal.summary): the text written out against records built by hand, and
the runs against simulate called directly."""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_array_equal

import rrr_analysis as rrr
from rrr_analysis.controllers import LAWS, register_law
from rrr_analysis.optimal.summary import (
    PROBLEMS,
    active_text,
    compare_controllers,
    ocp_record,
    summary_text,
)


def _record(problem, inputs, **result):
    res = {"duration_s": 6.0, "cost": 0.125,
           "stats": {"solver": "ipopt", "status": "Solve_Succeeded", "iterations": 17,
                     "wall_s": 0.4321},
           "active": {"current": 0.25, "voltage": 0.0}}
    res.update(result)
    return {"problem": problem, "inputs": inputs, "result": res,
            "metrics": {"rms_platform_error_mm": 0.012345}}


def _flat(text):
    """The paragraph without its line breaks (summary_text wraps at 92 columns)."""
    assert max(len(line) for line in text.splitlines()) <= 92
    return " ".join(text.split())


LIMITS = "ipopt: Solve_Succeeded after 17 iterations in 0.432 s; limits at their bound: " \
         "current at 25% of the samples."


@pytest.mark.parametrize("problem, inputs, head", [
    ("bound", {"case": "2"},
     "Tracking bound on case 2 (6 s): RMS platform error 0.01235 mm (cost 0.125 mm^2)."),
    ("bound", {"case": None},
     "Tracking bound on the paper's robot (6 s): RMS platform error 0.01235 mm (cost 0.125 "
     "mm^2)."),
    ("bound", {},
     "Tracking bound on the paper's robot (6 s): RMS platform error 0.01235 mm (cost 0.125 "
     "mm^2)."),
    ("time-optimal", {"case": 3, "intervals": 40},
     "Time-optimal traversal of case 3's path in 40 intervals: 6 s (cost 0.125)."),
    ("point-to-point", {"start": [0.5, 0.35, 0.0], "goal": [0.52, 0.36, 0.1],
                        "objective": "energy"},
     "Point to point from [0.5, 0.35, 0.0] to [0.52, 0.36, 0.1] (energy): 6 s, cost 0.125."),
])
def test_the_summary_names_the_problem_its_case_and_its_numbers(problem, inputs, head):
    assert _flat(summary_text(_record(problem, inputs))) == f"{head} {LIMITS}"


def test_the_summary_without_a_wall_time_says_zero_and_without_active_limits_none():
    rec = _record("time-optimal", {"case": "1", "intervals": 8},
                  stats={"solver": "fatrop", "status": "Maximum_Iterations_Exceeded",
                         "iterations": 3000}, active={"current": 0.0})
    assert _flat(summary_text(rec)) == (
        "Time-optimal traversal of case 1's path in 8 intervals: 6 s (cost 0.125). fatrop: "
        "Maximum_Iterations_Exceeded after 3000 iterations in 0 s; limits at their bound: "
        "none.")


def test_the_summary_gives_each_controllers_ratio_or_divergence_and_the_files():
    rec = _record("bound", {"case": "4"})
    rec["controllers"] = {"NONSYNC": {"rms_ratio_to_bound": 12.345},
                          "SYNC1": {"diverged_at_s": 1.23456, "rms_ratio_to_bound": None},
                          "SYNC2": {"rms_ratio_to_bound": None}}
    text = _flat(summary_text(rec, files=["solution.json", "solution.npz"], out="ocp/run"))
    assert text.endswith(
        "Each controller's RMS platform error against the bound's: NONSYNC 12.3 x, SYNC1 "
        "diverged at t = 1.23 s. Wrote solution.json, solution.npz in ocp/run/.")
    assert _flat(summary_text(rec, files=["a.json"])).endswith("Wrote a.json.")
    assert "Wrote" not in summary_text(rec)


def _short(case=2):
    return rrr.get_scenario(case).replace(duration_s=0.2)


def test_compare_controllers_runs_each_on_the_robot_it_is_given():
    paper = rrr.RobotParams()
    params = dataclasses.replace(paper, motor=dataclasses.replace(paper.motor,
                                                                  Ra=1.3 * paper.motor.Ra))
    sc = _short()
    runs, diverged = compare_controllers(sc, ["NONSYNC", "SYNC2"], params=params)
    assert list(runs) == ["NONSYNC", "SYNC2"] and diverged == {}
    for name, run in runs.items():
        assert_array_equal(run.pose, rrr.simulate(sc, name, params=params).pose)
        assert not np.array_equal(run.pose, rrr.simulate(sc, name).pose), name


class _NaNAfter(rrr.PaperLaw):
    """NONSYNC whose voltage is NaN from step 5 on: the run diverges there."""

    def __init__(self, settings=None):
        super().__init__("NONSYNC", settings)

    def step(self, k, t, reference, measurement):
        v, record = super().step(k, t, reference, measurement)
        return (np.full(3, np.nan) if k >= 5 else v), record


@pytest.fixture
def nan_law():
    register_law("TEST-NAN-AFTER-5", _NaNAfter)
    yield "TEST-NAN-AFTER-5"
    LAWS.pop("TEST-NAN-AFTER-5")


def test_compare_controllers_records_a_divergence_at_its_time(nan_law):
    sc = _short(1)
    with pytest.raises(rrr.SimulationDivergedError) as exc:
        rrr.simulate(sc, nan_law)
    runs, diverged = compare_controllers(sc, ["NONSYNC", nan_law])
    assert list(runs) == ["NONSYNC"]
    assert diverged == {nan_law: exc.value.time_s}
    assert exc.value.time_s == pytest.approx(0.05)


def test_the_active_limits_are_those_above_zero_with_their_share_in_percent():
    assert active_text({"current": 0.125, "voltage": 0.0, "speed": 1.0}) == \
        "current at 12% of the samples, speed at 100% of the samples"
    assert active_text({"current": 0.0}) == active_text({}) == "none"


def test_the_paragraph_breaks_between_words_at_92_columns_never_inside_one():
    """Greedy lines of at most 92 columns; a hyphenated word is never split at its hyphens
    and a word longer than a line is kept whole on a line of its own."""
    long_name = "solution-" + "x" * 100 + ".json"
    rec = _record("point-to-point", {"start": "rest-to-rest", "goal": "far-pose",
                                     "objective": "time-energy-trade-off"})
    lines = summary_text(rec, files=["a-b-c-d.json", long_name, "e-f-g.npz"],
                         out="runs/one").splitlines()
    paragraph = ("Point to point from rest-to-rest to far-pose (time-energy-trade-off): "
                 f"6 s, cost 0.125. {LIMITS} Wrote a-b-c-d.json, {long_name}, e-f-g.npz in "
                 "runs/one/.")
    # broken only at spaces: the lines joined by a space are the paragraph
    assert " ".join(lines) == paragraph
    assert f"{long_name}," in lines
    for line, nxt in zip(lines, lines[1:], strict=False):
        assert len(line) <= 92 or line == f"{long_name},", line
        # greedy: the next line's first word would not have fitted (the first line is 86
        # columns and "ipopt:" 6: 93 with the space)
        assert len(line) + 1 + len(nxt.split()[0]) > 92, (line, nxt)


class _Result:
    """What ocp_record reads of a result: its metrics and its plain data."""

    def __init__(self, rms_mm, data=None):
        self._m = {"rms_platform_error_mm": rms_mm, "max_platform_error_mm": 2 * rms_mm}
        self._data = data

    def metrics(self):
        return dict(self._m)

    def to_dict(self):
        return self._data


@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_a_record_holds_the_problem_its_description_inputs_result_and_metrics(problem):
    inputs = {"case": "2", "limits": {"i_max_A": 5.0}}
    rec = ocp_record(problem, _Result(0.25, data={"cost": 1.5}), inputs)
    assert rec == {"problem": problem, "description": PROBLEMS[problem], "inputs": inputs,
                   "result": {"cost": 1.5},
                   "metrics": {"rms_platform_error_mm": 0.25, "max_platform_error_mm": 0.5}}


@pytest.mark.parametrize("own, ratio", [(0.5, 3.0), (2.0, 0.75), (0.0, None)])
def test_each_controllers_rms_is_recorded_against_the_bound_and_a_divergence_by_its_time(
        own, ratio):
    runs = {"NONSYNC": _Result(1.5)}
    rec = ocp_record("bound", _Result(own), {}, runs=runs, diverged={"SYNC1": 0.42})
    assert rec["controllers"] == {
        "NONSYNC": {"rms_platform_error_mm": 1.5, "rms_ratio_to_bound": ratio,
                    "metrics": {"rms_platform_error_mm": 1.5, "max_platform_error_mm": 3.0}},
        "SYNC1": {"diverged_at_s": 0.42}}


def test_a_record_with_only_diverged_controllers_lists_them_and_one_without_any_has_none():
    rec = ocp_record("bound", _Result(1.0), {}, diverged={"SYNC2": 0.1})
    assert rec["controllers"] == {"SYNC2": {"diverged_at_s": 0.1}}
    assert "controllers" not in ocp_record("bound", _Result(1.0), {})
    assert ocp_record("bound", _Result(1.0), {}, runs={})["controllers"] == {}
