"""The pose constraints of optimal control (rrr_analysis.optimal.constraints), in-process.

Every quantity is checked against the kinematics recomputed here with numpy (elbow by
atan2/acos, the loop-closure Jacobians written out by hand), for a robot that is NOT the
paper's (other link lengths, a smaller platform, another working mode), so that a
parameter set or a mode that is not passed on shows.
"""

import dataclasses
import math
import re

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_analysis.errors import ConfigError
from rrr_analysis.optimal.constraints import (
    add_singularity_margin,
    floor_activity,
    keep_in_workspace,
    pose_measures,
    workspace_guard,
)
from rrr_analysis.params import RobotParams

PAPER = RobotParams.paper()
_S3 = math.sqrt(3.0) / 2.0
#: links of 0.375 and 0.5 m (reach annulus 0.125 to 0.875 m, all exact in binary), platform
#: joints on a circle of 0.125 m at 180, 300 and 60 deg, and the mode (1, -1, 1): every
#: geometric number differs from the paper's robot.
OTHER = dataclasses.replace(PAPER, geometry=dataclasses.replace(
    PAPER.geometry, link1=(0.375,) * 3, link2=(0.5,) * 3,
    platform=((-0.125, 0.0), (0.0625, -0.125 * _S3), (0.0625, 0.125 * _S3)), mode=(1, -1, 1)))
#: a mode of OTHER's other than its default
FLIPPED = (-1, 1, -1)


def _hand(params, pose, mode):
    """det_A_n, det_B_n and the reach margins (3,) of one pose, from the geometry alone."""
    g = params.geometry
    A, c = np.array(g.base, float), np.array(g.platform, float)
    l1, l2 = np.array(g.link1), np.array(g.link2)
    x, y, phi = pose
    R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    jac_A, b, margin = np.zeros((3, 3)), np.zeros(3), np.zeros(3)
    for i in range(3):
        Rc = R @ c[i]
        d = np.array([x, y]) + Rc - A[i]
        dn = np.hypot(*d)
        cos_arg = np.clip((l1[i] ** 2 - l2[i] ** 2 + dn**2) / (2 * l1[i] * dn), -1, 1)
        t = np.arctan2(d[1], d[0]) + mode[i] * np.arccos(cos_arg)
        u = l1[i] * np.array([np.cos(t), np.sin(t)])  # A_i -> B_i
        v = d - u  # B_i -> C_i
        # residual |C - B|^2 - l2^2: d/d(x, y, phi) = 2 v . (1, 0), (0, 1), d(R c)/d phi
        jac_A[i] = [2 * v[0], 2 * v[1], 2 * v @ np.array([-Rc[1], Rc[0]])]
        b[i] = -2 * (u[0] * v[1] - u[1] * v[0])  # d/d theta_i = -2 v . perp(u)
        margin[i] = min(dn - abs(l1[i] - l2[i]), l1[i] + l2[i] - dn)
    L = np.mean(np.linalg.norm(c, axis=1))
    det_A_n = np.linalg.det(jac_A) / (np.prod(2 * l2) * L)
    det_B_n = np.prod(b) / np.prod(2 * l1 * l2)
    return det_A_n, det_B_n, margin


#: poses inside OTHER's workspace; in FLIPPED, det_A_n > 0 at the first and < 0 at the second
POSES = np.array([[0.5, 0.3, 0.1], [0.45, 0.25, -0.3]])
#: quiet, and a bound on the iterations so that an infeasible problem fails fast
IPOPT = {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 100}


def _value(opti, expr, poses, pose):
    """The value of ``expr`` with the pose variable ``pose`` (3, N) set to ``poses`` (N, 3)."""
    return np.asarray(opti.value(expr, [pose == ca.DM(poses.T)]), dtype=float)


def _violations(opti, pose, poses):
    """Each constraint's violation at ``poses``: how far g is outside [lbg, ubg]."""
    g, lo, hi = (np.asarray(_value(opti, e, poses, pose), dtype=float).ravel()
                 for e in (opti.g, opti.lbg, opti.ubg))
    return np.maximum(np.maximum(lo - g, g - hi), 0.0)


# -- pose_measures ----------------------------------------------------------------------------

@pytest.mark.parametrize("params, mode", [(OTHER, None), (OTHER, FLIPPED),
                                          (PAPER, (-1, 1, 1))])
def test_pose_measures_are_those_of_the_given_robot_and_mode(params, mode):
    out = pose_measures(ca.DM(POSES.T), params, mode)
    m = params.geometry.mode if mode is None else mode
    hand = [_hand(params, p, m) for p in POSES]
    assert_allclose(np.asarray(out["det_A_n"]).ravel(), [h[0] for h in hand], rtol=1e-9)
    assert_allclose(np.asarray(out["det_B_n"]).ravel(), [h[1] for h in hand], rtol=1e-9)
    assert_allclose(np.asarray(out["margin"]), np.array([h[2] for h in hand]).T, atol=1e-12)


# -- add_singularity_margin -------------------------------------------------------------------

@pytest.mark.parametrize("mode", [None, FLIPPED])
def test_singularity_floors_are_the_determinants_signed_as_at_the_pose_at(mode):
    """Each floor is s det (1, N) with s the sign at ``at``, bounded by its delta."""
    opti = ca.Opti()
    pose = opti.variable(3, 2)
    floors = add_singularity_margin(opti, pose, OTHER, mode, delta_I=0.05, delta_II=0.02,
                                    at=POSES[0])
    m = OTHER.geometry.mode if mode is None else mode
    hand = np.array([_hand(OTHER, p, m)[:2] for p in POSES])  # rows: nodes; det_A_n, det_B_n
    assert set(floors) == {"delta_I", "delta_II"}
    for key, col, delta in (("delta_II", 0, 0.02), ("delta_I", 1, 0.05)):
        expr, bound = floors[key]
        assert bound == delta
        sign = np.sign(hand[0, col])
        assert_allclose(_value(opti, expr, POSES, pose).ravel(), sign * hand[:, col],
                        rtol=1e-9)


def test_the_singularity_constraint_is_signed_determinant_at_least_delta():
    """At poses where some nodes are closer to a locus than the margin, the constraints added
    are violated by exactly delta - s det there and satisfied elsewhere."""
    opti = ca.Opti()
    pose = opti.variable(3, 2)
    # in FLIPPED: |det_A_n| = 0.321, 0.653 and |det_B_n| = 0.697, 0.782 at the two poses
    delta_II, delta_I = 0.5, 0.75
    add_singularity_margin(opti, pose, OTHER, FLIPPED, delta_I=delta_I, delta_II=delta_II,
                           at=POSES[1])
    hand = np.array([_hand(OTHER, p, FLIPPED)[:2] for p in POSES])
    s = np.sign(hand[1])  # the signs at the second pose
    expected = np.concatenate([np.maximum(delta_II - s[0] * hand[:, 0], 0),
                               np.maximum(delta_I - s[1] * hand[:, 1], 0)])
    # node 0 violates both: type II by 0.5 + 0.321 (the other side), type I by 0.053
    assert np.count_nonzero(expected) == 2 and expected[0] > delta_II
    assert_allclose(np.sort(_violations(opti, pose, POSES)), np.sort(expected), atol=1e-9)


def test_the_default_side_is_that_of_the_first_node_at_the_initial_guess():
    opti = ca.Opti()
    pose = opti.variable(3, 2)
    opti.set_initial(pose, POSES.T)  # det_A_n > 0 at node 0, < 0 at node 1 (FLIPPED)
    floors = add_singularity_margin(opti, pose, OTHER, FLIPPED, delta_II=0.1)
    det_A = np.array([_hand(OTHER, p, FLIPPED)[0] for p in POSES])
    assert det_A[0] > 0 > det_A[1]
    assert_allclose(np.asarray(opti.value(floors["delta_II"][0], opti.initial())).ravel(),
                    det_A, rtol=1e-9)


@pytest.mark.parametrize("deltas", [{"delta_I": 0.1}, {"delta_II": 0.1},
                                    {"delta_I": 0.1, "delta_II": 0.2}, {}])
def test_a_floor_is_added_for_each_margin_given_and_for_none_other(deltas):
    opti = ca.Opti()
    pose = opti.variable(3, 2)
    floors = add_singularity_margin(opti, pose, OTHER, **deltas, at=POSES[0])
    assert set(floors) == set(deltas)
    assert {k: b for k, (_, b) in floors.items()} == deltas
    assert opti.ng == 2 * len(deltas)  # one constraint per node and margin


@pytest.mark.parametrize("zero", [0, 0.0])
def test_a_zero_margin_is_accepted_as_the_side_alone(zero):
    opti = ca.Opti()
    pose = opti.variable(3, 1)
    floors = add_singularity_margin(opti, pose, OTHER, delta_I=zero, delta_II=zero,
                                    at=POSES[0])
    assert {k: b for k, (_, b) in floors.items()} == {"delta_I": 0.0, "delta_II": 0.0}
    assert all(type(b) is float for _, b in floors.values())


@pytest.mark.parametrize("key", ["delta_I", "delta_II"])
@pytest.mark.parametrize("value", [-0.1, -1e-300, math.nan, math.inf, True, "0.1", [0.1]])
def test_a_margin_that_is_not_a_number_at_least_zero_is_refused_by_name(key, value):
    opti = ca.Opti()
    pose = opti.variable(3, 1)
    message = f"{key} = {value!r}: must be a number >= 0"
    with pytest.raises(ConfigError, match=f"^{re.escape(message)}$"):
        add_singularity_margin(opti, pose, OTHER, **{key: value}, at=POSES[0])


def test_an_at_pose_on_a_locus_is_refused_with_the_pose_and_the_determinant():
    """At (1, 0, 0) chain 1 of OTHER is stretched straight along +x (|C_1 - A_1| = 0.875 =
    l1 + l2, exact in binary): det_B_n is exactly 0 there.  The paper's robot is not singular
    there.  ``at`` given as integers is shown as the floats it is read as."""
    assert _hand(OTHER, [1.0, 0.0, 0.0], OTHER.geometry.mode)[1] == 0
    assert abs(_hand(PAPER, [1.0, 0.0, 0.0], PAPER.geometry.mode)[1]) > 1e-9
    opti = ca.Opti()
    pose = opti.variable(3, 1)
    message = ("at = [1.0, 0.0, 0.0]: det_B_n = 0 there (a singular pose): no side of the "
               "singularity to keep")
    with pytest.raises(ConfigError, match=f"^{re.escape(message)}$"):
        add_singularity_margin(opti, pose, OTHER, delta_I=0.1, at=[1, 0, 0])


# -- keep_in_workspace, workspace_guard -------------------------------------------------------

def test_keep_in_workspace_stops_a_pose_pulled_out_at_the_boundary():
    """Pulled towards a point out of reach, the pose stops where a chain's reach margin
    (recomputed by hand for OTHER) is 0, the others >= 0; the floor says which is active."""
    opti = ca.Opti()
    pose = opti.variable(3, 1)
    floors = keep_in_workspace(opti, pose, OTHER)
    assert list(floors) == ["workspace"] and floors["workspace"][1] == 0.0
    opti.minimize(ca.sumsqr(pose - ca.DM([1.3, 0.3, 0.0])))
    opti.set_initial(pose, POSES[0])
    opti.solver("ipopt", *IPOPT)
    sol = opti.solve()
    at = np.asarray(sol.value(pose), dtype=float).ravel()
    margin = _hand(OTHER, at, OTHER.geometry.mode)[2]
    assert margin.min() >= -1e-6 and abs(margin.min()) <= 1e-6
    assert_allclose(np.asarray(sol.value(floors["workspace"][0])).ravel(), margin, atol=1e-9)
    assert floor_activity(sol.value, floors) == {
        "workspace": pytest.approx(np.mean(margin <= 1e-6))}


def _guard(poses, params=OTHER):
    return float(workspace_guard(ca.DM(np.atleast_2d(poses).T), params))


def test_workspace_guard_is_zero_inside_even_on_the_boundary():
    # at (0.65, 0.7, 0): |C_1 - A_1| = |(0.525, 0.7)| = 0.875 = l1 + l2, exactly
    on_boundary = np.array([0.65, 0.7, 0.0])
    margin = _hand(OTHER, on_boundary, OTHER.geometry.mode)[2]
    assert margin[0] == 0 and margin[1:].min() > 0.05
    assert _guard(np.vstack([POSES, on_boundary])) == 0.0


def test_workspace_guard_is_nan_when_a_pose_is_outside_this_robots_workspace():
    # (0.65, 0.7, 0) shifted by 1 mm along +x: chain 1 out of OTHER's reach
    outside = np.array([0.651, 0.7, 0.0])
    assert _hand(OTHER, outside, OTHER.geometry.mode)[2].min() < 0
    assert math.isnan(_guard(np.vstack([POSES, outside])))
    # in the paper's workspace, but beyond the 0.875 m reach of OTHER's chain 2 (from
    # A_2 = (1, 0)): the guard is that of the robot it is given
    inside_paper = np.array([0.0, 0.4, 0.0])
    assert _hand(PAPER, inside_paper, PAPER.geometry.mode)[2].min() > 0
    assert _hand(OTHER, inside_paper, OTHER.geometry.mode)[2].min() < 0
    assert _guard(inside_paper, PAPER) == 0.0
    assert math.isnan(_guard(inside_paper))


@pytest.mark.parametrize("bound, tol, width", [
    # within tol * max(1, |bound|) of the bound: tol itself below |bound| = 1 ...
    (0.5, 2.0 ** -10, 2.0 ** -10),
    (-0.25, 2.0 ** -8, 2.0 ** -8),
    # ... and tol * |bound| above it
    (16.0, 2.0 ** -10, 16 * 2.0 ** -10),
    (-64.0, 2.0 ** -12, 64 * 2.0 ** -12),
])
def test_a_floor_is_active_up_to_its_tolerance_relative_to_the_bound_inclusive(bound, tol,
                                                                                width):
    """Values (dyadic, so every sum is exact) at the bound, exactly at bound + width, just
    above it and far above: three of the five are active."""
    edge = bound + width
    values = np.array([bound, edge - width / 2, edge, np.nextafter(edge, np.inf),
                       bound + 10 * width])
    floors = {"f": ("expr", bound)}
    out = floor_activity(lambda expr: values if expr == "expr" else None, floors, tol=tol)
    assert out == {"f": 3 / 5}


def test_floor_activity_defaults_to_a_tolerance_of_1e_6():
    values = np.array([1e-6, 1.5e-6])
    assert floor_activity(lambda expr: values, {"f": (None, 0.0)}) == {"f": 0.5}
