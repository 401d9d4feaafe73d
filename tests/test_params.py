import math

import pytest

from rrr_analysis.errors import ConfigError
from rrr_analysis.params import Geometry, Motor, RobotParams


def test_paper_values_match_table_1_and_notes():
    p = RobotParams.paper()
    assert p.geometry.link1 == (0.4, 0.4, 0.4)
    assert p.geometry.link2 == (0.6, 0.6, 0.6)
    assert p.motor.Kt == 0.0302 and p.motor.Kb == 0.0946 and p.motor.Ra == 0.316
    assert p.motor.La == 8e-5 and p.motor.J == 1.34e-5 and p.motor.b == 1.34e-5
    assert (p.masses.link1, p.masses.link2, p.masses.platform) == (0.8, 1.2, 1.5)
    # platform side of the notes' platform: 0.2 m circle -> side 0.2 sqrt(3) = 0.346 m
    c = p.geometry.platform
    for i in range(3):
        assert math.dist(c[i], c[(i + 1) % 3]) == pytest.approx(0.2 * math.sqrt(3))
    assert math.dist(p.geometry.base[0], p.geometry.base[2]) == pytest.approx(1.0)
    assert p.geometry.characteristic_length_m == pytest.approx(0.2)


def test_toml_round_trip(tmp_path):
    p = RobotParams.from_dict({"geometry": {"link1": [0.41, 0.4, 0.39], "mode": [1, -1, 1]},
                               "motor": {"Ra": 0.5}})
    path = tmp_path / "robot.toml"
    p.to_toml(path)
    q = RobotParams.from_toml(path)
    assert q == p
    assert q.geometry.mode == (1, -1, 1) and q.motor.Ra == 0.5
    assert q.motor.Kt == RobotParams.paper().motor.Kt


def test_toml_partial_override(tmp_path):
    path = tmp_path / "r.toml"
    path.write_text("[masses]\nplatform = 2.0\n")
    p = RobotParams.from_toml(path)
    assert p.masses.platform == 2.0
    assert p.geometry == Geometry()


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("[geometry]\nlink3 = [1, 2, 3]\n", "geometry.link3"),
        ("[gears]\nN = 3\n", "[gears]"),
        ("[geometry]\nlink1 = [0.4, 0.4]\n", "geometry.link1"),
        ("[geometry]\nlink2 = [0.6, -0.6, 0.6]\n", "geometry.link2[1]"),
        ("[geometry]\nlink1 = \"long\"\n", "geometry.link1"),
        ("[motor]\nKt = \"big\"\n", "motor.Kt"),
        ("[motor]\nJ = 0.0\n", "motor.J"),
        ("[motor]\nLa = true\n", "motor.La"),
        ("[masses]\nlink2 = -1.2\n", "masses.link2"),
        ("[geometry]\nmode = [1, 0, 1]\n", "geometry.mode[1]"),
        ("[geometry]\nbase = [[0, 0], [1, 0], [2, 0]]\n", "collinear"),
        ("[geometry]\nplatform = [[0, 0], [0.1, 0.1], [0.2, 0.2]]\n", "geometry.platform"),
        ("[geometry]\nbase = [[0, 0], [1, 0]]\n", "geometry.base"),
        ("[geometry]\nbase = [[0, 0], [1, 0, 3], [0, 1]]\n", "geometry.base[1]"),
        ("motor = 3\n", "motor"),
        ("[motor\n", "not valid TOML"),
    ],
)
def test_bad_config_names_the_key(tmp_path, text, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        RobotParams.from_toml(path)
    assert fragment in str(err.value)


def test_unreadable_config(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        RobotParams.from_toml(tmp_path / "missing.toml")


def test_direct_construction_is_validated():
    with pytest.raises(ConfigError, match="motor.Ra"):
        Motor(Ra=-1.0)
    with pytest.raises(ConfigError, match="collinear"):
        Geometry(base=((0, 0), (1, 1), (2, 2)))


def test_params_are_hashable_for_caching():
    assert hash(RobotParams.paper()) == hash(RobotParams())


def test_optional_inertias_round_trip(tmp_path):
    p = RobotParams.from_dict({"masses": {"link2_inertia": 0.05}})
    assert p.inertias()[1] == (0.05, 0.05, 0.05)
    assert p.inertias()[0] == pytest.approx((0.8 * 0.4**2 / 12,) * 3)
    assert "platform_inertia" not in p.to_toml()  # unset: the uniform plate
    path = tmp_path / "r.toml"
    p.to_toml(path)
    assert RobotParams.from_toml(path) == p
    with pytest.raises(ConfigError, match="masses.platform_inertia"):
        RobotParams.from_dict({"masses": {"platform_inertia": -1.0}})
