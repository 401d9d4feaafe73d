"""What the trajectory objects give a user beyond their formulas: the fields stored as the
floats the docstrings promise (so the objects compare, hash and print the same whatever
type the input had), double precision whatever the times' dtype, the documented boundary
of a zero radius, the errors naming the field, the rest velocity of a quintic, and the
parabola through three samples.  Each test was written against a mutant that survived the
other tests (mutmut)."""

import re

import numpy as np
import pytest
from numpy.testing import assert_allclose
from reference import exactly

from rrr_analysis.errors import ConfigError
from rrr_analysis.trajectories import (
    CircleTrajectory,
    QuinticTrajectory,
    SampledTrajectory,
)


def _all_python_floats(values):
    return all(type(v) is float for v in values)


# -- CircleTrajectory -----------------------------------------------------------------------


def test_times_in_single_precision_are_computed_in_double():
    # times in float32 (e.g. read from a float32 file) are taken at their exact value and
    # the circle is evaluated in float64, not in float32 (~1e-8 m off)
    t32 = np.array([0.1, 1.5, 2.7, 5.3], dtype=np.float32)
    t = t32.astype(np.float64)
    c = CircleTrajectory(centre_m=(0.45, 0.3), radius_m=0.02, omega_rad_s=1.3, phi_rad=0.1)
    pose, vel, acc = c.sample(t32)
    for a in (pose, vel, acc):
        assert a.dtype == np.float64
    assert_allclose(pose[:, 0], 0.45 + 0.02 * np.cos(1.3 * t), rtol=0, atol=1e-15)
    assert_allclose(pose[:, 1], 0.3 + 0.02 * np.sin(1.3 * t), rtol=0, atol=1e-15)
    assert_allclose(vel[:, 1], 0.02 * 1.3 * np.cos(1.3 * t), rtol=0, atol=1e-15)
    assert_allclose(acc[:, 0], -0.02 * 1.3**2 * np.cos(1.3 * t), rtol=0, atol=1e-15)


@pytest.mark.parametrize("centre", [[1, 0], np.array([1.0, 0.0]), (np.int64(1), np.float32(0))])
def test_a_circle_stores_its_centre_as_a_tuple_of_floats(centre):
    c = CircleTrajectory(centre_m=centre, radius_m=1, omega_rad_s=np.float32(2), phi_rad=0)
    assert type(c.centre_m) is tuple and c.centre_m == (1.0, 0.0)
    assert _all_python_floats(c.centre_m)
    canonical = CircleTrajectory(centre_m=(1.0, 0.0), radius_m=1.0, omega_rad_s=2.0,
                                 phi_rad=0.0)
    assert c == canonical and hash(c) == hash(canonical) and repr(c) == repr(canonical)


def test_a_circle_of_radius_zero_is_allowed_and_stays_at_its_centre():
    # documented: radius r >= 0; r = 0 holds the platform at the centre
    c = CircleTrajectory(centre_m=(0.5, 0.35), radius_m=0.0, phi_rad=0.2)
    pose, vel, acc = c.sample([0.0, 1.0, 2.5])
    assert_allclose(pose, np.tile([0.5, 0.35, 0.2], (3, 1)), rtol=0, atol=0)
    assert np.all(vel == 0) and np.all(acc == 0)
    with pytest.raises(ConfigError, match=re.escape("radius_m = -1e-12: must be >= 0")):
        CircleTrajectory(radius_m=-1e-12)


# -- QuinticTrajectory ----------------------------------------------------------------------


def test_a_quintic_stores_its_poses_and_times_as_floats():
    q = QuinticTrajectory(start=[1, 0, 0], goal=np.array([2.0, 0.5, 0.25]), duration_s=2,
                          t_start_s=np.int64(1))
    assert type(q.start) is tuple and q.start == (1.0, 0.0, 0.0)
    assert type(q.goal) is tuple and q.goal == (2.0, 0.5, 0.25)
    assert _all_python_floats(q.start + q.goal)
    assert type(q.duration_s) is float and q.duration_s == 2.0
    assert type(q.t_start_s) is float and q.t_start_s == 1.0
    canonical = QuinticTrajectory((1.0, 0.0, 0.0), (2.0, 0.5, 0.25), 2.0, 1.0)
    assert q == canonical and hash(q) == hash(canonical) and repr(q) == repr(canonical)


@pytest.mark.parametrize(("duration", "message"), [
    ("2", "duration_s = '2': expected a number, got str"),
    (True, "duration_s = True: expected a number, got bool"),
    (float("nan"), "duration_s = nan: must be finite"),
])
def test_a_quintic_duration_that_is_not_a_finite_number_is_named(duration, message):
    with pytest.raises(ConfigError, match=exactly(message)):
        QuinticTrajectory((0.5, 0.35, 0.0), (0.52, 0.35, 0.1), duration)


def test_a_quintic_at_rest_has_a_plain_zero_velocity_and_acceleration():
    # a move towards smaller x and phi: before and after the motion the velocity and the
    # acceleration are the literal 0.0 of "at rest", printed as 0., never -0.
    q = QuinticTrajectory((0.52, 0.35, 0.1), (0.50, 0.35, 0.0), duration_s=2.0, t_start_s=0.5)
    pose, vel, acc = q.sample([0.0, 0.25, 3.0, 4.0])
    for a in (vel, acc):
        assert np.all(a == 0.0) and not np.any(np.signbit(a))
        assert np.array2string(np.round(a[0], 4)) == "[0. 0. 0.]"
    assert_allclose(pose, [q.start, q.start, q.goal, q.goal], rtol=0, atol=1e-15)


# -- SampledTrajectory ----------------------------------------------------------------------


def test_a_sampled_trajectory_stores_its_samples_as_tuples_of_floats():
    t_s = np.arange(3)  # integers
    poses = np.array([[1, 0, 0], [2, 1, 0], [4, 1, 1]])
    s = SampledTrajectory(t_s=t_s, poses=poses)
    assert type(s.t_s) is tuple and s.t_s == (0.0, 1.0, 2.0) and _all_python_floats(s.t_s)
    assert type(s.poses) is tuple and all(type(p) is tuple for p in s.poses)
    assert s.poses == ((1.0, 0.0, 0.0), (2.0, 1.0, 0.0), (4.0, 1.0, 1.0))
    assert all(_all_python_floats(p) for p in s.poses)
    canonical = SampledTrajectory((0.0, 1.0, 2.0),
                                  ((1.0, 0.0, 0.0), (2.0, 1.0, 0.0), (4.0, 1.0, 1.0)))
    assert s == canonical and hash(s) == hash(canonical) and repr(s) == repr(canonical)


def test_three_samples_are_the_parabola_through_them():
    # the not-a-knot cubic spline through three points is the parabola through them
    t_s = np.array([0.0, 1.0, 3.0])
    poses = np.array([[0.50, 0.35, 0.0], [0.51, 0.37, 0.1], [0.50, 0.36, -0.05]])
    s = SampledTrajectory(tuple(t_s), tuple(map(tuple, poses)))
    tt = np.array([0.3, 1.0, 2.0, 2.9])
    pose, vel, acc = s.sample(tt)
    for k in range(3):
        c2, c1, c0 = np.polyfit(t_s, poses[:, k], 2)
        assert_allclose(pose[:, k], c2 * tt**2 + c1 * tt + c0, rtol=0, atol=1e-12)
        assert_allclose(vel[:, k], 2 * c2 * tt + c1, rtol=0, atol=1e-12)
        assert_allclose(acc[:, k], np.full_like(tt, 2 * c2), rtol=0, atol=1e-12)
