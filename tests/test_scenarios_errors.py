"""Every refusal of :mod:`rrr_analysis.scenarios`, with its exact message (the input and the
reason), and the few quiet paths next to them: an unchanged trajectory kind, a copy of
settings that are not plain data."""

import json

import numpy as np
import pytest
from reference import exactly

import rrr_analysis as rrr
from rrr_analysis.controllers import ControlSettings
from rrr_analysis.errors import ConfigError
from rrr_analysis.scenarios import COMMON, apply_overrides, paper_trajectory
from rrr_analysis.trajectories import CircleTrajectory, QuinticTrajectory

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib


class Wobble:
    """A user's trajectory: a ``sample`` method and no settings (not a dataclass)."""

    def sample(self, t):
        return CircleTrajectory().sample(t)

    def __repr__(self):
        return "Wobble()"


CIRCLE_FIELDS = ("trajectory.kind, trajectory.centre_m, trajectory.radius_m, "
                 "trajectory.omega_rad_s, trajectory.phi_rad")


# -- paper_trajectory ----------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, message", [
    ({"dt_s": 0.0}, "dt_s = 0.0: must be positive"),
    ({"dt_s": np.float64(-0.01)}, "dt_s = -0.01: must be positive"),
    ({"duration_s": -6}, "duration_s = -6: must be positive"),
    ({"duration_s": float("nan")}, "duration_s = nan: must be positive"),
])
def test_paper_trajectory_refuses_a_period_or_length_that_is_not_positive(kwargs, message):
    with pytest.raises(ValueError, match=exactly(message)):
        paper_trajectory(**kwargs)


# -- apply_overrides and replace: keys ------------------------------------------------------

@pytest.mark.parametrize("key", ["", "control..K", ".dt_s", "dt_s."])
def test_an_empty_part_of_a_setting_name_is_refused(key):
    with pytest.raises(ConfigError, match=exactly(f"setting {key!r}: empty name")):
        rrr.get_scenario("1").replace(**{key: 1.0})


@pytest.mark.parametrize("key, part", [("dt_s.x", "dt_s"), ("control.v_max_V.x", "v_max_V"),
                                       ("control.smc.K.low", "K")])
def test_a_path_through_a_setting_that_is_not_a_group_is_refused(key, part):
    with pytest.raises(ConfigError,
                       match=exactly(f"setting {key!r}: {part!r} is not a group of settings")):
        rrr.get_scenario("1").replace(**{key: 1.0})


def test_settings_that_are_not_plain_data_are_copied_not_shared():
    table, rows = np.array([1.0, 2.0]), ([1.0], [2.0])
    settings = {**COMMON, "table": table, "rows": rows, "pair": (1.0, "a")}
    out = apply_overrides(settings, {"dt_s": 0.005})
    table[0] = 9.0
    rows[0][0] = 9.0
    assert out["table"].tolist() == [1.0, 2.0]
    assert out["rows"] == ([1.0], [2.0])
    assert out["pair"] == (1.0, "a") and out["dt_s"] == 0.005
    assert settings["dt_s"] == COMMON["dt_s"]  # the input is not changed


# -- trajectories in the dict form ----------------------------------------------------------

def test_a_users_trajectory_has_no_dict_form():
    sc = rrr.Scenario(trajectory=Wobble(), duration_s=1.0)
    message = ("trajectory Wobble(): a Wobble has no dict form (only circle, sampled, quintic "
               "do); pass the object to replace()")
    for write in (sc.to_dict, sc.to_json, sc.to_toml):
        with pytest.raises(ConfigError, match=exactly(message)):
            write()
    # the object itself is usable: the scenario samples it
    np.testing.assert_array_equal(sc.reference()[1], CircleTrajectory().sample(
        np.arange(101) * 0.01)[0])


def test_a_field_of_a_users_trajectory_cannot_be_set():
    sc = rrr.Scenario(trajectory=Wobble())
    with pytest.raises(ConfigError, match=exactly(
            "trajectory.radius_m: the trajectory Wobble() has no settings")):
        sc.replace(**{"trajectory.radius_m": 0.02})


@pytest.mark.parametrize("value", [5, [0.5, 0.35], "circle"])
def test_a_trajectory_that_is_neither_a_table_nor_an_object_is_refused(value):
    message = (f"trajectory = {value!r}: expected a table with a 'kind' (circle, sampled, "
               "quintic) or a trajectory object")
    with pytest.raises(ConfigError, match=exactly(message)):
        rrr.Scenario.from_dict({"trajectory": value})
    with pytest.raises(ConfigError, match=exactly(message)):
        rrr.get_scenario("1").replace(trajectory=value)


def test_a_sampled_trajectory_takes_a_csv_or_samples_not_both(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("t,x,y,phi\n0,0.5,0.35,0\n1,0.51,0.35,0\n")
    with pytest.raises(ConfigError, match=exactly(
            "trajectory: a sampled trajectory takes either csv or t_s and poses, not both")):
        rrr.get_scenario("1").replace(trajectory={"kind": "sampled", "csv": str(path),
                                                  "t_s": [0.0, 1.0]})
    # the csv alone is the file's samples
    sc = rrr.get_scenario("1").replace(trajectory={"kind": "sampled", "csv": str(path)})
    assert sc.trajectory.t_s == (0.0, 1.0) and sc.trajectory.poses[1] == (0.51, 0.35, 0.0)


@pytest.mark.parametrize("table, message", [
    ({"kind": "circle", "radius": 0.02},
     f"unknown setting 'trajectory.radius' = 0.02 for a circle trajectory (known: "
     f"{CIRCLE_FIELDS})"),
    ({"radius": 0.02}, f"unknown setting 'trajectory.radius' = 0.02 for a circle trajectory "
     f"(known: {CIRCLE_FIELDS})"),  # the kind defaults to circle
    ({"kind": "quintic", "zeta": 1, "alpha": 2, "start": [0.5, 0.35, 0], "goal": [0.5, 0.36, 0],
      "duration_s": 1.0},  # the first unknown name in sorted order
     "unknown setting 'trajectory.alpha' = 2 for a quintic trajectory (known: trajectory.kind, "
     "trajectory.start, trajectory.goal, trajectory.duration_s, trajectory.t_start_s)"),
])
def test_an_unknown_trajectory_field_is_refused_naming_the_known_ones(table, message):
    with pytest.raises(ConfigError, match=exactly(message)):
        rrr.get_scenario("1").replace(trajectory=table)


@pytest.mark.parametrize("table, message", [
    ({"kind": "sampled", "t_s": [0.0], "poses": [[0.5, 0.35, 0.0]]},
     "trajectory (SampledTrajectory): t_s: need at least 2 sample times, got 1"),
    ({"kind": "sampled", "t_s": [0.0, 1.0], "poses": [[0.5, 0.35, 0.0], [0.5, "y", 0.0]]},
     "trajectory (SampledTrajectory): poses: expected shape (2, 3), one (x m, y m, phi rad) "
     "per sample time, got rows that are not all 3 numbers"),
    ({"kind": "circle", "radius_m": -0.01}, "trajectory.radius_m = -0.01: must be >= 0"),
    ({"kind": "circle", "centre_m": ["a", "b"]},
     "trajectory.centre_m = ('a', 'b'): expected 2 finite numbers"),
])
def test_a_bad_trajectory_field_is_named_with_the_trajectory(table, message):
    with pytest.raises(ConfigError, match=exactly(message)):
        rrr.get_scenario("1").replace(trajectory=table)


def test_setting_the_kind_a_trajectory_already_has_changes_nothing():
    sc = rrr.get_scenario("1")
    same = sc.replace(**{"trajectory.kind": "circle"})
    assert same.trajectory is sc.trajectory
    moved = sc.replace(**{"trajectory.kind": "circle", "trajectory.radius_m": 0.02})
    assert moved.trajectory == CircleTrajectory(radius_m=0.02)
    q = sc.replace(trajectory=QuinticTrajectory((0.5, 0.35, 0.0), (0.52, 0.35, 0.0), 1.0))
    assert q.replace(**{"trajectory.kind": "quintic"}).trajectory is q.trajectory
    with pytest.raises(ConfigError, match=r"^trajectory\.kind = 'circle': another kind"):
        q.replace(**{"trajectory.kind": "circle"})


# -- Scenario ---------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, message", [
    ({"trajectory": 5}, "trajectory = 5: needs a sample(t) method"),
    ({"trajectory": {"kind": "circle"}},
     "trajectory = {'kind': 'circle'}: needs a sample(t) method"),
    ({"disturbance": "noise"}, "disturbance = 'noise': needs a torques(t, rng) method"),
    ({"control": {"smc": {"K": 20.0}}},
     "control = {'smc': {'K': 20.0}}: expected ControlSettings"),
])
def test_a_scenario_refuses_objects_without_the_interface(kwargs, message):
    with pytest.raises(ConfigError, match=exactly(message)):
        rrr.Scenario(**kwargs)


def test_the_objects_of_the_interface_are_taken():
    class Kick:
        def torques(self, t, rng):
            return np.ones((len(t), 3))

    sc = rrr.Scenario(trajectory=Wobble(), disturbance=Kick(),
                      control=ControlSettings(v_max_V=12.0))
    assert isinstance(sc.disturbance, Kick) and sc.control.v_max_V == 12.0


@pytest.mark.parametrize("data", [[("dt_s", 0.01)], "dt_s = 0.01", None])
def test_from_dict_refuses_anything_but_a_table(data):
    with pytest.raises(ConfigError,
                       match=exactly(f"scenario = {data!r}: expected a table of settings")):
        rrr.Scenario.from_dict(data)


def test_json_that_is_not_a_table_is_refused():
    with pytest.raises(ConfigError, match=exactly("scenario = [1, 2]: expected a table of "
                                                  "settings")):
        rrr.Scenario.from_json(json.dumps([1, 2]))


@pytest.mark.parametrize("text", ["dt_s = ", "dt_s = 0.01\ndt_s = 0.02\n", "[control\n"])
def test_toml_that_does_not_parse_is_a_config_error_with_the_parsers_reason(text):
    with pytest.raises(tomllib.TOMLDecodeError) as parse:
        tomllib.loads(text)
    with pytest.raises(ConfigError, match=exactly(f"scenario TOML: {parse.value}")):
        rrr.Scenario.from_toml(text)

