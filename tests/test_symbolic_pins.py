"""The symbolic model's Functions (``rrr_analysis.kinematics.model``) by their documented
names, and at the edges of their formulas.

The references: the names and signatures listed in ``KinematicModel``'s docstring, numpy's
own conversion of the inputs, the stretched and folded chain written out (theta_i points at
C_i, or away from it), and the subsets of the measures recomputed from the full Function.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_analysis import kinematics as kin
from rrr_analysis.params import Geometry, RobotParams

HOME = np.array([0.5, 0.35, 0.0])

# attribute, Function name, inputs, outputs: as the class docstring lists them
SIGNATURES = [
    ("residual", "loop_closure", ["pose", "theta"], ["residual"]),
    ("jacobians", "jacobians", ["pose", "theta"], ["A", "B"]),
    ("jacobians_flat", "jacobians_flat", ["pose", "theta"], ["A", "B"]),
    ("ik", "ik", ["pose", "mode"], ["theta", "link2_relative", "platform_relative",
                                    "link2_absolute", "distance", "margin"]),
    ("measures", "singularity_measures", ["pose", "mode"],
     ["theta", "margin", "A_h", "B_diag", "det_A", "det_B", "det_A_n", "det_B_n"]),
    ("ik_rates", "ik_rates", ["pose", "pose_dot", "pose_ddot", "mode"],
     ["theta", "theta_dot", "theta_ddot", "margin"]),
    ("reach", "reach_margin", ["pose"], ["margin"]),
    ("det_A_margin", "det_A_margin", ["pose", "mode"], ["margin", "det_A_n"]),
    ("fk_newton", "fk", ["pose0", "theta"], ["pose"]),
    ("fk_unrolled", "fk_unrolled", ["pose0", "theta"], ["pose"]),
]


@pytest.mark.parametrize("attr, name, inputs, outputs", SIGNATURES)
def test_every_function_has_its_documented_name_and_signature(attr, name, inputs, outputs):
    km = kin.model()  # in the test, not at import: a mutant of the builder must reach it
    f = getattr(km, attr)
    assert (f.name(), f.name_in(), f.name_out()) == (name, inputs, outputs)
    out = outputs[0] if len(outputs) == 1 else f"({', '.join(outputs)})"
    assert f"``{name}({', '.join(inputs)}) -> {out}``" in " ".join(km.__doc__.split())


def test_the_model_of_a_robot_carries_its_geometry():
    robot = RobotParams(geometry=Geometry(link1=(0.41, 0.4, 0.39)))
    assert kin.model(robot).params.geometry == robot.geometry
    assert kin.model().params.geometry == RobotParams.paper().geometry


def test_the_cheap_subsets_equal_the_full_measures():
    km = kin.model()
    rng = np.random.default_rng(3)
    poses = HOME + rng.uniform(-0.15, 0.15, (40, 3)) * [1, 1, 3]
    mode = [1, -1, 1]
    full = km.evaluate(km.measures, pose=poses, mode=mode)
    sub = km.evaluate(km.det_A_margin, pose=poses, mode=mode)
    assert_allclose(sub["margin"], full["margin"], rtol=0, atol=0)
    assert_allclose(sub["det_A_n"], full["det_A_n"], rtol=0, atol=0)
    assert_allclose(km.evaluate(km.reach, pose=poses)["margin"], full["margin"], rtol=0, atol=0)
    assert np.ptp(full["det_A_n"]) > 0.1  # the poses are not all alike


@pytest.mark.parametrize("call", [
    lambda v: kin.inverse_kinematics(v),
    lambda v: kin.forward_kinematics(v, HOME),
])
def test_a_missing_value_is_named_as_non_finite(call):
    """None converts to NaN (numpy's float conversion), which is refused by name, rather
    than an object array that fails inside numpy."""
    with pytest.raises(ValueError, match=r"^(pose|theta) contains non-finite values: "
                                         r"\[0\.5, None, 0\.0\]$"):
        call([0.5, None, 0.0])


# chain 1 out of reach by rounding alone (margin about -1e-13): stretched, and folded
STRETCHED = np.array([0.8550368783852553, 0.8178345280340688, -0.138])
FOLDED = np.array([0.24917706563357317, 0.3091697503208082, 0.248])


@pytest.mark.parametrize("pose, away", [(STRETCHED, 0.0), (FOLDED, np.pi)])
def test_a_chain_just_out_of_reach_is_stretched_or_folded_not_nan(pose, away):
    """The acos argument is clamped to [-1, 1]: past the reach by rounding, theta_1 points at
    C_1 (stretched) or away from it (folded), in either mode, instead of being NaN."""
    g, km = RobotParams.paper().geometry, kin.model()
    C = pose[:2] + np.array([[np.cos(pose[2]), -np.sin(pose[2])],
                             [np.sin(pose[2]), np.cos(pose[2])]]) @ g.platform_array[0]
    d = C - g.base_array[0]
    for mode in ([1, 1, 1], [-1, 1, 1]):
        out = km.ik(pose=pose, mode=mode)
        assert -1e-12 < float(out["margin"][0]) < 0
        theta = float(out["theta"][0])
        assert np.isfinite(theta)
        assert abs(np.angle(np.exp(1j * (theta - np.arctan2(d[1], d[0]) - away)))) < 1e-5
