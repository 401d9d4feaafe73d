"""The trajectory and disturbance objects' less common inputs: two samples (a straight line),
times that are not 1-D, and every documented refusal, each an error naming the field and the
reason (numbers shown as numbers: ``nan``, not ``np.float64(nan)``)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from reference import exactly

from rrr_analysis.errors import ConfigError, TrajectoryError
from rrr_analysis.trajectories import (
    CircleTrajectory,
    NoDisturbance,
    QuinticTrajectory,
    SampledTrajectory,
    SinusoidDisturbance,
)

P0, P1 = (0.50, 0.35, 0.0), (0.54, 0.33, 0.2)
THREE = ((0.5, 0.35, 0.0), (0.51, 0.36, 0.05), (0.52, 0.35, 0.0))


# -- SampledTrajectory through two samples -------------------------------------------------

def test_two_samples_are_a_straight_line_at_constant_speed_held_outside():
    traj = SampledTrajectory((1.0, 3.0), (P0, P1))
    t = np.array([0.0, 1.0, 1.5, 2.2, 3.0, 4.0])
    pose, vel, acc = traj.sample(t)
    p = np.array([P0, P1])
    # linear interpolation per coordinate, clamped at the ends (numpy's own interp)
    expected = np.stack([np.interp(t, [1.0, 3.0], p[:, k]) for k in range(3)], 1)
    assert_allclose(pose, expected, rtol=0, atol=1e-15)
    inside = (t >= 1.0) & (t <= 3.0)
    slope = (p[1] - p[0]) / 2.0  # (p1 - p0) / (t1 - t0)
    assert_allclose(vel[inside], np.broadcast_to(slope, (inside.sum(), 3)), rtol=1e-13)
    assert np.all(vel[~inside] == 0)  # at rest before and after the samples
    assert np.all(acc == 0)


# -- the times a trajectory or disturbance is sampled at -----------------------------------

@pytest.mark.parametrize("sample", [
    CircleTrajectory().sample,
    QuinticTrajectory(P0, P1, 1.0).sample,
    SampledTrajectory((0.0, 1.0, 2.0), THREE).sample,
    SampledTrajectory((0.0, 1.0), (P0, P1)).sample,
    NoDisturbance().torques,
    lambda t: SinusoidDisturbance().torques(t, np.random.default_rng(0)),
], ids=["circle", "quintic", "sampled", "line", "none", "sinusoids"])
def test_times_that_are_not_one_dimensional_are_refused_with_their_shape(sample):
    with pytest.raises(TrajectoryError,
                       match=exactly("t: expected a 1-D array of times, got shape (2, 2)")):
        sample(np.zeros((2, 2)))


# -- refusals, each naming its field --------------------------------------------------------

@pytest.mark.parametrize("centre", [(0.5, 0.35, 0.0), (np.nan, 0.35), ("a", "b"), {"x": 0.5},
                                    None])
def test_a_circle_centre_that_is_not_two_finite_numbers_is_a_config_error(centre):
    with pytest.raises(ConfigError,
                       match=exactly(f"centre_m = {centre!r}: expected 2 finite numbers")):
        CircleTrajectory(centre_m=centre)


@pytest.mark.parametrize("start, goal, name", [
    (("a", 0.0, 0.0), P1, "start"), (P0, (0.5, 0.35), "goal"), (P0, [[0.5], 0.3, 0], "goal")])
def test_a_quintic_pose_that_is_not_three_finite_numbers_is_a_config_error(start, goal, name):
    value = start if name == "start" else goal
    with pytest.raises(ConfigError, match=exactly(
            f"{name} = {value!r}: expected 3 finite numbers (x m, y m, phi rad)")):
        QuinticTrajectory(start, goal, 1.0)


@pytest.mark.parametrize("make, message", [
    (lambda: CircleTrajectory(radius_m=np.float64("nan")), "radius_m = nan: must be finite"),
    (lambda: CircleTrajectory(omega_rad_s=np.float32("inf")),
     "omega_rad_s = inf: must be finite"),
    (lambda: QuinticTrajectory(P0, P1, np.float64(-1.0)), "duration_s = -1.0: must be positive"),
    (lambda: QuinticTrajectory(P0, P1, 1.0, t_start_s="0"),
     "t_start_s = '0': expected a number, got str"),
])
def test_a_numpy_number_in_a_message_is_shown_as_the_number(make, message):
    with pytest.raises(ConfigError, match=exactly(message)):
        make()


@pytest.mark.parametrize("t_s, poses, message", [
    (("a", 1.0), (P0, P1), "t_s = ('a', 1.0): expected a sequence of sample times (numbers, s)"),
    (1.0, (P0, P1), "t_s = 1.0: expected a sequence of sample times (numbers, s)"),
    (((0.0, 1.0), (2.0, 3.0)), (P0, P1),
     "t_s = ((0.0, 1.0), (2.0, 3.0)): expected a sequence of sample times (numbers, s)"),
    ((0.0,), (P0,), "t_s: need at least 2 sample times, got 1"),
    ((0.0, 1.0), ((0.5, 0.35), (0.5, 0.36)),
     "poses: expected shape (2, 3), one (x m, y m, phi rad) per sample time, got shape (2, 2)"),
    ((0.0, 1.0, 2.0), (P0, P1),
     "poses: expected shape (3, 3), one (x m, y m, phi rad) per sample time, got shape (2, 3)"),
    ((0.0, 1.0), (P0, (0.5, 0.36)), "poses: expected shape (2, 3), one (x m, y m, phi rad) "
     "per sample time, got rows that are not all 3 numbers"),
    ((0.0, 1.0), (P0, ("x", 0.3, 0.0)), "poses: expected shape (2, 3), one (x m, y m, phi rad) "
     "per sample time, got rows that are not all 3 numbers"),
    ((0.0, 1.0, np.nan), THREE, "t_s[2] = nan: must be finite"),
    ((0.0, 1.0, 2.0), (P0, P1, (np.inf, 0.35, 0.0)), "poses[2] = [inf, 0.35, 0.0]: must be finite"),
    ((0.0, 2.0, 1.0), THREE, "t_s must increase: t[2] = 1.0 after t[1] = 2.0"),
    ((0.0, 1.0, 1.0), THREE, "t_s must increase: t[2] = 1.0 after t[1] = 1.0"),
])
def test_bad_samples_are_a_trajectory_error_naming_the_sample(t_s, poses, message):
    with pytest.raises(TrajectoryError, match=exactly(message)):
        SampledTrajectory(t_s, poses)


@pytest.mark.parametrize("field, value, reason", [
    ("amplitudes_Nm", (1e-5, 2e-5), "expected 3 values"),
    ("frequencies_Hz", ((0.5,), 0.8, 1.3), "expected 3 numbers"),
    ("noise_std_Nm", ("a", 0.0, 0.0), "expected 3 numbers"),
    ("phases_rad", (0.0, np.nan, 0.0), "must be finite"),
    ("amplitudes_Nm", (1e-5, np.inf, 0.0), "must be finite"),
    ("noise_std_Nm", (0.0, -1e-6, 0.0), "must be >= 0"),
    ("frequencies_Hz", (0.5, 0.8, -1.3), "must be >= 0"),
])
def test_a_bad_disturbance_field_is_a_config_error_naming_it(field, value, reason):
    with pytest.raises(ConfigError, match=exactly(f"disturbance.{field} = {value!r}: {reason}")):
        SinusoidDisturbance(**{field: value})


def test_negative_amplitudes_and_phases_are_allowed():
    """Only frequencies and noise levels have a sign rule: a negative amplitude is a sinusoid
    of the opposite sign."""
    t = np.array([0.3, 0.7])
    d = SinusoidDisturbance(amplitudes_Nm=(-1e-5, 0.0, 0.0), phases_rad=(-0.5, 0.0, 0.0),
                            noise_std_Nm=(0.0, 0.0, 0.0))
    assert_allclose(d.torques(t, np.random.default_rng(0))[:, 0],
                    -1e-5 * np.sin(2 * np.pi * 0.5 * t - 0.5), rtol=1e-12)
