"""Scenarios at the edges of their settings: the trajectory's fields by dotted key, the exact
refusals, a case's settings resolved, the reference circle's angle, the workspace check on a
robot given, and the cache of the paper's scenarios.

The references: the messages the settings documentation promises (the key, the value, the
known keys), ``json.dumps`` of ``to_dict``, ``check_trajectory`` of ``reference()`` called
directly, and a robot too short to reach the paper's circle.
"""

import dataclasses
import json
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose
from reference import exactly

import rrr_analysis as rrr
from rrr_analysis import scenarios as S
from rrr_analysis.errors import ConfigError
from rrr_analysis.params import Geometry, RobotParams
from rrr_analysis.trajectories import CircleTrajectory
from rrr_analysis.workspace import check_trajectory

KINDS = "circle, sampled, quintic"
CIRCLE_KNOWN = ("trajectory.centre_m, trajectory.radius_m, trajectory.omega_rad_s, "
                "trajectory.phi_rad")
SAMPLED = {"kind": "sampled", "t_s": [0.0, 3.0, 6.0],
           "poses": [[0.5, 0.35, 0.0], [0.51, 0.35, 0.0], [0.5, 0.36, 0.0]]}


def _refused(message, **overrides):
    with pytest.raises(ConfigError, match=exactly(message)):
        rrr.get_scenario(1).replace(**overrides)


def test_a_dotted_trajectory_key_names_one_field_only():
    """``trajectory.radius_m.x`` and ``trajectory.x.radius_m`` are no fields: refused with the
    whole key, not read as ``radius_m``."""
    for key in ("trajectory.radius_m.x", "trajectory.x.radius_m"):
        _refused(f"unknown setting {key!r} = 0.02 for CircleTrajectory (known: "
                 f"{CIRCLE_KNOWN})", **{key: 0.02})
    sc = rrr.get_scenario(1).replace(**{"trajectory.radius_m": 0.02})
    assert sc.trajectory.radius_m == 0.02


def test_a_list_for_a_trajectory_field_becomes_a_tuple():
    sc = rrr.get_scenario(1).replace(**{"trajectory.centre_m": [0.5, 0.36]})
    assert type(sc.trajectory.centre_m) is tuple and sc.trajectory.centre_m == (0.5, 0.36)
    hash(sc)


def test_the_refusals_of_a_trajectory_kind_name_the_kinds():
    _refused(f"trajectory.kind = 'spiral': unknown (choose from {KINDS})",
             **{"trajectory.kind": "spiral"})
    _refused("trajectory.kind = 'quintic': another kind of trajectory needs its own fields: "
             "give the whole table, e.g. --set 'trajectory={\"kind\": \"quintic\", ...}'",
             **{"trajectory.kind": "quintic"})
    _refused(f"trajectory = 5: expected a table with a 'kind' ({KINDS}) or a trajectory "
             "object", trajectory=5)
    _refused(f"trajectory.kind = 'spiral': unknown (choose from {KINDS})",
             trajectory={"kind": "spiral"})
    assert rrr.get_scenario(1).replace(**{"trajectory.kind": "circle"}).trajectory == \
        rrr.get_scenario(1).trajectory


@dataclasses.dataclass(frozen=True)
class _MyCircle(CircleTrajectory):
    """A user's trajectory class: a dataclass, but not one of the kinds."""


def test_the_kind_of_a_users_trajectory_class_is_none_of_the_kinds():
    sc = rrr.get_scenario(1).replace(trajectory=_MyCircle())
    with pytest.raises(ConfigError, match="^trajectory.kind = 'circle': another kind"):
        sc.replace(**{"trajectory.kind": "circle"})


def test_a_sampled_trajectorys_private_fields_are_not_settings():
    """``SampledTrajectory._spline`` (its cache) is neither listed nor settable."""
    sc = rrr.get_scenario(1).replace(trajectory=SAMPLED)
    _refused("unknown setting 'trajectory._spline' = 1 for a sampled trajectory (known: "
             "trajectory.kind, trajectory.t_s, trajectory.poses)",
             trajectory={**SAMPLED, "_spline": 1})
    with pytest.raises(ConfigError, match=re.escape(
            "unknown setting 'trajectory.nope' = 1 for SampledTrajectory (known: "
            "trajectory.t_s, trajectory.poses)")):
        sc.replace(**{"trajectory.nope": 1})
    later = sc.replace(**{"trajectory.t_s": [0.0, 2.0, 6.0]})
    assert later.trajectory.t_s == (0.0, 2.0, 6.0)
    assert later.trajectory.poses == tuple(map(tuple, SAMPLED["poses"]))


def test_a_circles_unknown_field_lists_the_known_ones():
    _refused(f"unknown setting 'trajectory.nope' = 1 for CircleTrajectory (known: "
             f"{CIRCLE_KNOWN})", **{"trajectory.nope": 1})


def test_a_case_resolves_its_settings_with_overrides_checked():
    case = S.get_case("1")
    before = json.dumps(case.settings, sort_keys=True, default=str)
    assert case.resolved()["dt_s"] == case.settings["dt_s"]
    out = case.resolved({"dt_s": 0.001, "control.smc.K": 12.0})
    assert out["dt_s"] == 0.001 and out["control"]["smc"]["K"] == 12.0
    assert json.dumps(case.settings, sort_keys=True, default=str) == before
    with pytest.raises(ConfigError, match="dt_s"):
        case.resolved({"dt_s": -1.0})


def test_the_reference_circle_carries_its_platform_angle():
    t = np.array([0.0, 1.5, 3.0])
    pose, vel, acc = S.reference_circle(t, phi_rad=0.3)
    assert_allclose(pose[:, 2], 0.3)
    assert_allclose(vel[:, 2], 0.0) and assert_allclose(acc[:, 2], 0.0)
    assert_allclose(pose[0, :2], [0.53, 0.35])


def test_the_workspace_check_uses_the_robot_and_the_options_given():
    """On a robot whose links are too short for the paper's circle the check fails; the
    options (here the working mode) reach ``check_trajectory``."""
    sc = rrr.get_scenario(1)
    short = RobotParams(geometry=Geometry(link1=(0.15, 0.15, 0.15), link2=(0.2, 0.2, 0.2)))
    assert sc.check_workspace().inside_workspace
    assert not sc.check_workspace(short).inside_workspace
    mode = (-1, 1, -1)
    ours = sc.check_workspace(mode=mode, distance_samples=8)
    direct = check_trajectory(*sc.reference(), mode=mode, distance_samples=8)
    default = sc.check_workspace(distance_samples=8)
    key = ("min_abs_det_A_normalized", "min_abs_det_B_normalized", "min_distance_type_I_m",
           "min_distance_type_II_m")
    assert [getattr(ours, k) for k in key] == [getattr(direct, k) for k in key]
    assert [getattr(ours, k) for k in key] != [getattr(default, k) for k in key]


def test_a_paper_scenario_is_built_once():
    assert rrr.get_scenario(3) is rrr.get_scenario("3")
    assert rrr.get_scenario(1) is not rrr.get_scenario(3)


def test_to_json_is_the_dict_indented_by_two():
    sc = rrr.get_scenario(3)
    assert sc.to_json() == json.dumps(sc.to_dict(), indent=2)
    assert sc.to_json().startswith('{\n  "key": "3",\n')


def test_an_unknown_case_names_the_known_ones():
    with pytest.raises(ConfigError, match=r"^case '9': unknown \(choose from 1, 2, 3, 4\)$"):
        S.get_case("9")
    assert S.get_case(4) is S.CASES["4"]


def test_an_unknown_setting_lists_the_known_ones_and_the_also_known():
    with pytest.raises(ConfigError, match=r"^unknown setting 'c' = 3 \(known: a, b, d, e\)$"):
        S.apply_overrides({"a": 1, "b": 2}, {"c": 3}, also_known=("d", "e"))


def test_an_unset_disturbance_starts_from_the_papers_by_dotted_key():
    """``disturbance.<key>`` on a case without a disturbance fills the rest from the paper's
    (Table 2, case 2); another unset group starts empty."""
    out = S.apply_overrides({"disturbance": None, "control": None},
                            {"disturbance.noise_std_Nm": [0.0], "control.smc.K": 2.0})
    assert out["disturbance"] == {**S.PAPER_DISTURBANCE, "noise_std_Nm": [0.0]}
    assert out["control"] == {"smc": {"K": 2.0}}


def test_an_unknown_disturbance_key_lists_the_disturbances():
    known = ", ".join("disturbance." + k for k in S.PAPER_DISTURBANCE)
    for base in ({"disturbance": None}, {"disturbance": dict(S.PAPER_DISTURBANCE)}):
        with pytest.raises(ConfigError, match=exactly(
                f"unknown setting 'disturbance.bogus' (known: {known})")):
            S.apply_overrides(base, {"disturbance.bogus": 1.0})


def test_overrides_are_copied_into_the_settings_not_shared():
    """A dict merged into a dict setting is copied to its leaves: changing the result later
    leaves the caller's overrides alone."""
    overrides = {"disturbance": {"amplitudes_Nm": [1.0, 2.0, 3.0]}}
    out = S.apply_overrides({"disturbance": dict(S.PAPER_DISTURBANCE)}, overrides)
    out["disturbance"]["amplitudes_Nm"].append(4.0)
    assert overrides == {"disturbance": {"amplitudes_Nm": [1.0, 2.0, 3.0]}}
    out = S.apply_overrides({"disturbance": None}, overrides)  # no dict to merge into
    out["disturbance"]["amplitudes_Nm"].append(4.0)
    assert overrides == {"disturbance": {"amplitudes_Nm": [1.0, 2.0, 3.0]}}


class _Quiet:
    """A user's disturbance: an object with ``torques`` and no settings table."""

    def torques(self, t, rng):
        return np.zeros((len(t), 3))


def test_a_users_disturbance_object_stays_until_an_object_or_a_table_replaces_it():
    d = _Quiet()
    sc = rrr.get_scenario(1).replace(disturbance=d)
    assert sc.disturbance is d and sc.settings()["disturbance"] is None
    assert sc.replace(dt_s=0.005).disturbance is d
    with pytest.raises(ConfigError, match=exactly(
            "disturbance: the scenario's disturbance is an object without settings; replace "
            "it with an object or a table")):
        sc.replace(**{"disturbance.amplitudes_Nm": [1e-5, 2e-5, 3e-5]})
    table = sc.replace(disturbance={"amplitudes_Nm": [1e-5, 2e-5, 3e-5]}).disturbance
    assert table == S.SinusoidDisturbance(**{**S.PAPER_DISTURBANCE,
                                             "amplitudes_Nm": (1e-5, 2e-5, 3e-5)})
    assert type(sc.replace(disturbance=None).disturbance) is S.NoDisturbance
    paper = rrr.get_scenario(2).disturbance
    assert sc.replace(disturbance=paper).disturbance == paper
    assert rrr.get_scenario(2).replace(disturbance=d).disturbance is d


def test_no_trajectory_is_refused_not_read_as_the_default():
    _refused(f"trajectory = None: expected a table with a 'kind' ({KINDS}) or a trajectory "
             "object", trajectory=None)


def test_a_disturbance_table_merges_into_the_scenarios_own():
    """A table given for ``disturbance`` changes its keys and keeps the scenario's others,
    not the defaults."""
    sc = rrr.get_scenario(2).replace(**{"disturbance.frequencies_Hz": [1.0, 2.0, 3.0]})
    d = sc.replace(disturbance={"amplitudes_Nm": [1e-5, 2e-5, 3e-5]}).disturbance
    assert d.frequencies_Hz == (1.0, 2.0, 3.0) and d.amplitudes_Nm == (1e-5, 2e-5, 3e-5)
    assert d.noise_std_Nm == S.PAPER_DISTURBANCE["noise_std_Nm"]


def test_every_setting_of_a_table_reaches_the_scenario():
    """Each setting of ``from_dict`` lands in its own field (none left at its default)."""
    sc = S.Scenario.from_dict({
        "dt_s": 0.005, "duration_s": 1.0, "plant": "multibody", "gear_ratio": 100.0,
        "integrator": "cvodes", "substeps": 4, "smc_substeps": 2, "seed": 3,
        "initial_pose": [0.51, 0.36, 0.01], "mismatch": {"J": 1.1}, "key": "k", "title": 7})
    got = {f: getattr(sc, f) for f in ("dt_s", "duration_s", "plant", "gear_ratio",
                                       "integrator", "substeps", "smc_substeps", "seed",
                                       "initial_pose", "key", "title")}
    assert got == {"dt_s": 0.005, "duration_s": 1.0, "plant": "multibody",
                   "gear_ratio": 100.0, "integrator": "cvodes", "substeps": 4,
                   "smc_substeps": 2, "seed": 3, "initial_pose": (0.51, 0.36, 0.01),
                   "key": "k", "title": "7"}
    assert sc.mismatch == S.Mismatch(J=1.1)
    assert S.Scenario.from_dict(sc.to_dict()) == sc


@pytest.mark.parametrize("pose", [[0.52, 0.35, 0.0], np.array([0.52, 0.35, 0.0])])
def test_an_initial_pose_becomes_a_tuple(pose):
    sc = S.Scenario(initial_pose=pose)
    assert type(sc.initial_pose) is tuple and sc.initial_pose == (0.52, 0.35, 0.0)
    hash(sc)


def test_a_users_disturbance_has_no_dict_form():
    class Q(_Quiet):
        def __repr__(self):
            return "Q()"

    with pytest.raises(ConfigError, match=exactly(
            "disturbance Q(): a Q has no dict form; pass the object to replace()")):
        rrr.get_scenario(1).replace(disturbance=Q()).to_dict()


def test_a_rule_across_controller_settings_is_a_config_error_under_control():
    with pytest.raises(ConfigError, match=exactly(
            "control: MPC solver = 'hpipm' with condensed = true: hpipm takes the sparse QP "
            "(set condensed = false)")):
        S.Scenario.from_dict({"control": {"mpc": {"condensed": True, "solver": "hpipm"}}})


def test_replace_sets_the_metadata():
    sc = rrr.get_scenario(2).replace(key="mine", title="Mine", description="Case 2, mine.")
    assert (sc.key, sc.title, sc.description) == ("mine", "Mine", "Case 2, mine.")
    assert sc.disturbance == rrr.get_scenario(2).disturbance


def test_an_unknown_setting_of_replace_lists_the_trajectory_too():
    _refused("unknown setting 'bogus' = 1 (known: dt_s, duration_s, plant, gear_ratio, "
             "initial_pose, seed, disturbance, mismatch, integrator, substeps, smc_substeps, "
             "control, trajectory)", bogus=1)
