"""Reference trajectories and load-torque disturbances as objects with one small interface.

A trajectory has ``sample(t) -> (pose, pose_dot, pose_ddot)``, arrays (len(t), 3) in
(m, m, rad) and their first and second time derivatives; a disturbance has
``torques(t, rng) -> (len(t), 3)``, load torques in N m at the motor shafts, held over each
sample.  Both are frozen dataclasses, so they can be part of a frozen scenario and compared.

- :class:`CircleTrajectory`: the paper's reference (any centre, radius, speed, orientation).
- :class:`SampledTrajectory`: samples ``t, x, y, phi`` (a CSV file) through a cubic spline,
  continuous in its first and second derivatives.
- :class:`QuinticTrajectory`: rest to rest between two poses, zero velocity and
  acceleration at both ends.
- :class:`SinusoidDisturbance`: one sinusoid per actuator plus white noise (case 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import ConfigError, TrajectoryError

__all__ = ["CircleTrajectory", "SampledTrajectory", "QuinticTrajectory",
           "SinusoidDisturbance", "NoDisturbance"]


def _times(t) -> np.ndarray:
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1:
        raise TrajectoryError(f"t: expected a 1-D array of times, got shape {t.shape}")
    return t


def _number(name, value) -> float:
    """``value`` as a finite float, or a :class:`ConfigError` naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                           np.floating)):
        raise ConfigError(f"{name} = {value!r}: expected a number, got "
                          f"{type(value).__name__}")
    if not np.isfinite(value):
        raise ConfigError(f"{name} = {float(value)!r}: must be finite")  # nan, not np.float64(nan)
    return float(value)


def _floats(value):
    """``value`` as an array of floats, or None when it holds something that is not a number
    (a string, a dict, rows of different lengths)."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None


def _pose3(name, value) -> tuple:
    v = _floats(value)
    if v is None or v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ConfigError(f"{name} = {value!r}: expected 3 finite numbers (x m, y m, phi rad)")
    return tuple(float(x) for x in v)


@dataclass(frozen=True)
class CircleTrajectory:
    """A circle at constant speed and orientation: the paper's reference with its defaults.

    x = cx + r cos(w t), y = cy + r sin(w t), phi constant; with the defaults, the paper's
    reference (section 4): centre (0.5, 0.35) m, radius 0.03 m, w = pi/3 rad/s (one turn
    in 6 s, the length of a run), phi = 0.  At t = 0 the platform is at (cx + r, cy), not
    at the centre where a scenario's platform starts by default.

    Parameters
    ----------
    centre_m : tuple of float, optional
        Centre (cx, cy) [m]; default (0.5, 0.35).
    radius_m : float, optional
        Radius r [m], >= 0; default 0.03.
    omega_rad_s : float, optional
        Angular speed w along the circle [rad/s] (negative: clockwise); default pi/3.
    phi_rad : float, optional
        Constant platform orientation [rad]; default 0.

    Raises
    ------
    ConfigError
        For a centre that is not two finite numbers, a value that is not a finite number,
        or a negative radius.

    See Also
    --------
    rrr_analysis.reference_circle : The same reference as a function of the times.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> pose, vel, acc = rrr.CircleTrajectory().sample([0.0, 1.5])
    >>> print(np.round(pose, 4))  # (x [m], y [m], phi [rad]) at t = 0 and a quarter turn
    [[0.53 0.35 0.  ]
     [0.5  0.38 0.  ]]
    >>> print(np.round(vel[0], 4))  # [m/s, m/s, rad/s]: r w along +y
    [0.     0.0314 0.    ]
    >>> rrr.CircleTrajectory(radius_m=0.02, phi_rad=0.1).radius_m
    0.02
    """

    centre_m: tuple = (0.5, 0.35)
    radius_m: float = 0.03
    omega_rad_s: float = np.pi / 3
    phi_rad: float = 0.0

    def __post_init__(self):
        c = _floats(self.centre_m)
        if c is None or c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ConfigError(f"centre_m = {self.centre_m!r}: expected 2 finite numbers")
        object.__setattr__(self, "centre_m", (float(c[0]), float(c[1])))
        for name in ("radius_m", "omega_rad_s", "phi_rad"):
            object.__setattr__(self, name, _number(name, getattr(self, name)))
        if self.radius_m < 0:
            raise ConfigError(f"radius_m = {self.radius_m!r}: must be >= 0")

    def sample(self, t):
        """Pose, velocity and acceleration at the times ``t``.

        Parameters
        ----------
        t : array_like
            Times, a scalar or shape (n,) [s].

        Returns
        -------
        pose : numpy.ndarray
            Poses (x [m], y [m], phi [rad]), shape (n, 3).
        vel : numpy.ndarray
            Their time derivatives, shape (n, 3) [m/s, m/s, rad/s].
        acc : numpy.ndarray
            Their second time derivatives, shape (n, 3) [m/s^2, m/s^2, rad/s^2].

        Raises
        ------
        TrajectoryError
            If ``t`` is not a scalar or a 1-D array.
        """
        t = _times(t)
        w, r = self.omega_rad_s, self.radius_m
        c, s = np.cos(w * t), np.sin(w * t)
        zero, one = np.zeros_like(t), np.ones_like(t)
        pose = np.stack([self.centre_m[0] + r * c, self.centre_m[1] + r * s,
                         self.phi_rad * one], 1)
        vel = np.stack([-r * w * s, r * w * c, zero], 1)
        acc = np.stack([-r * w**2 * c, -r * w**2 * s, zero], 1)
        return pose, vel, acc


@dataclass(frozen=True)
class SampledTrajectory:
    """Poses at given times, interpolated by a cubic spline per coordinate.

    The spline (scipy's ``CubicSpline``, 'not-a-knot' ends) is continuous in position,
    velocity and acceleration; two samples give a straight line at constant speed.
    Outside [t_0, t_end] the end pose is held with zero velocity and acceleration (so
    the velocity jumps there unless the samples start and end at rest).  Build one from a
    CSV file with :meth:`from_csv` (columns ``t,x,y,phi``).

    Parameters
    ----------
    t_s : tuple of float
        Sample times [s], at least 2, strictly increasing and finite.
    poses : tuple of tuple of float
        Poses (x [m], y [m], phi [rad]) at those times, shape (len(t_s), 3).

    Attributes
    ----------
    t_s : tuple of float
        The sample times as floats [s].
    poses : tuple of tuple of float
        The poses as floats, one (x, y, phi) per sample.

    Raises
    ------
    TrajectoryError
        For times or poses that are not numbers, fewer than two samples, poses of the
        wrong shape, non-finite values, or times that do not increase (naming the first
        offending sample).

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> traj = rrr.SampledTrajectory(t_s=(0.0, 1.0, 2.0),
    ...                              poses=((0.50, 0.35, 0.0), (0.51, 0.36, 0.05),
    ...                                     (0.52, 0.35, 0.0)))
    >>> pose, vel, acc = traj.sample([0.5, 1.0, 3.0])
    >>> print(np.round(pose, 4))  # held at the last sample after t = 2 s
    [[0.505  0.3575 0.0375]
     [0.51   0.36   0.05  ]
     [0.52   0.35   0.    ]]
    >>> print(np.round(vel[2], 4))  # at rest outside the samples' times
    [0. 0. 0.]
    """

    t_s: tuple
    poses: tuple
    _spline: object = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        from scipy.interpolate import CubicSpline

        t = _floats(self.t_s)
        if t is None or t.ndim != 1:
            raise TrajectoryError(f"t_s = {self.t_s!r}: expected a sequence of sample times "
                                  "(numbers, s)")
        if len(t) < 2:
            raise TrajectoryError(f"t_s: need at least 2 sample times, got {len(t)}")
        p = _floats(self.poses)
        if p is None or p.shape != (len(t), 3):
            got = "rows that are not all 3 numbers" if p is None else f"shape {p.shape}"
            raise TrajectoryError(f"poses: expected shape ({len(t)}, 3), one (x m, y m, "
                                  f"phi rad) per sample time, got {got}")
        bad_t, bad_p = np.flatnonzero(~np.isfinite(t)), np.flatnonzero(~np.isfinite(p).all(1))
        if bad_t.size:
            raise TrajectoryError(f"t_s[{bad_t[0]}] = {float(t[bad_t[0]])!r}: must be finite")
        if bad_p.size:
            raise TrajectoryError(f"poses[{bad_p[0]}] = {p[bad_p[0]].tolist()!r}: must be "
                                  "finite")
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:  # the times as floats (1.0, not np.float64(1.0))
            raise TrajectoryError(f"t_s must increase: t[{bad[0] + 1}] = "
                                  f"{float(t[bad[0] + 1])!r} after t[{bad[0]}] = "
                                  f"{float(t[bad[0]])!r}")
        object.__setattr__(self, "t_s", tuple(t.tolist()))
        object.__setattr__(self, "poses", tuple(map(tuple, p.tolist())))
        spline = CubicSpline(t, p, axis=0) if len(t) > 2 else None
        object.__setattr__(self, "_spline", (t, p, spline))

    @classmethod
    def from_csv(cls, path) -> SampledTrajectory:
        """Read ``t,x,y,phi`` (s, m, m, rad; header optional) with the toolkit's CSV checks.

        The checks are those of :func:`rrr_analysis.load_trajectory_csv`.

        Parameters
        ----------
        path : str or pathlib.Path
            A UTF-8 CSV file with columns t [s], x [m], y [m], phi [rad].

        Returns
        -------
        SampledTrajectory
            The trajectory through the file's samples.

        Raises
        ------
        TrajectoryError
            Naming the file, line and column at fault (unreadable, not UTF-8, a bad
            header or row, non-finite values, times that do not increase, fewer than two
            rows).
        """
        from .workspace import load_trajectory_csv

        t, poses = load_trajectory_csv(path)
        return cls(tuple(t), tuple(map(tuple, poses)))

    def sample(self, t):
        """Pose, velocity and acceleration at the times ``t``, held at rest outside the samples.

        Parameters
        ----------
        t : array_like
            Times, a scalar or shape (n,) [s].

        Returns
        -------
        pose : numpy.ndarray
            Poses (x [m], y [m], phi [rad]), shape (n, 3).
        vel : numpy.ndarray
            Their time derivatives, shape (n, 3) [m/s, m/s, rad/s].
        acc : numpy.ndarray
            Their second time derivatives, shape (n, 3) [m/s^2, m/s^2, rad/s^2].

        Raises
        ------
        TrajectoryError
            If ``t`` is not a scalar or a 1-D array.
        """
        t = _times(t)
        t0, p0, spline = self._spline
        tc = np.clip(t, t0[0], t0[-1])
        if spline is None:  # two samples: a straight line at constant speed
            slope = (p0[1] - p0[0]) / (t0[1] - t0[0])
            pose = p0[0] + (tc - t0[0])[:, None] * slope
            vel = np.broadcast_to(slope, pose.shape).copy()
            acc = np.zeros_like(pose)
        else:
            pose, vel, acc = spline(tc), spline(tc, 1), spline(tc, 2)
        outside = (t < t0[0]) | (t > t0[-1])
        vel[outside] = 0.0
        acc[outside] = 0.0
        return pose, vel, acc


@dataclass(frozen=True)
class QuinticTrajectory:
    """Rest to rest from ``start`` to ``goal`` along a straight line with a quintic profile.

    p(s) = start + (goal - start)(10 s^3 - 15 s^4 + 6 s^5), s = (t - t0) / T with
    t0 = ``t_start_s`` and T = ``duration_s``, so velocity and acceleration are zero at both
    ends; the pose is held at ``start`` before t0 and at ``goal`` after t0 + T.  The peak
    speed, at mid-motion, is 15/8 (goal - start) / T.

    Parameters
    ----------
    start : tuple of float
        Initial pose (x [m], y [m], phi [rad]).
    goal : tuple of float
        Final pose (x [m], y [m], phi [rad]).
    duration_s : float
        Length T of the motion [s], positive.
    t_start_s : float, optional
        Time t0 the motion begins [s]; default 0.

    Raises
    ------
    ConfigError
        For a pose that is not three finite numbers, a time that is not a finite number,
        or a duration that is not positive.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> move = rrr.QuinticTrajectory(start=(0.5, 0.35, 0.0), goal=(0.52, 0.35, 0.1),
    ...                              duration_s=2.0, t_start_s=0.5)
    >>> pose, vel, acc = move.sample([0.0, 1.5, 3.0])
    >>> print(np.round(pose, 4))  # at start, half-way, at goal
    [[0.5  0.35 0.  ]
     [0.51 0.35 0.05]
     [0.52 0.35 0.1 ]]
    >>> print(np.round(vel[1], 4))  # peak speed 15/8 (goal - start) / T [m/s, m/s, rad/s]
    [0.0188 0.     0.0938]
    """

    start: tuple
    goal: tuple
    duration_s: float
    t_start_s: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "start", _pose3("start", self.start))
        object.__setattr__(self, "goal", _pose3("goal", self.goal))
        object.__setattr__(self, "duration_s", _number("duration_s", self.duration_s))
        object.__setattr__(self, "t_start_s", _number("t_start_s", self.t_start_s))
        if not self.duration_s > 0:
            raise ConfigError(f"duration_s = {self.duration_s!r}: must be positive")

    def sample(self, t):
        """Pose, velocity and acceleration at the times ``t``, at rest before and after.

        Parameters
        ----------
        t : array_like
            Times, a scalar or shape (n,) [s].

        Returns
        -------
        pose : numpy.ndarray
            Poses (x [m], y [m], phi [rad]), shape (n, 3): ``start`` before the motion,
            ``goal`` after it.
        vel : numpy.ndarray
            Their time derivatives, shape (n, 3) [m/s, m/s, rad/s].
        acc : numpy.ndarray
            Their second time derivatives, shape (n, 3) [m/s^2, m/s^2, rad/s^2].

        Raises
        ------
        TrajectoryError
            If ``t`` is not a scalar or a 1-D array.
        """
        t = _times(t)
        T = self.duration_s
        s = np.clip((t - self.t_start_s) / T, 0.0, 1.0)[:, None]
        d = np.asarray(self.goal) - np.asarray(self.start)
        inside = ((t >= self.t_start_s) & (t <= self.t_start_s + T))[:, None]
        pose = np.asarray(self.start) + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
        vel = np.where(inside, d * (30 * s**2 - 60 * s**3 + 30 * s**4) / T, 0.0)
        acc = np.where(inside, d * (60 * s - 180 * s**2 + 120 * s**3) / T**2, 0.0)
        return pose, vel, acc


@dataclass(frozen=True)
class NoDisturbance:
    """No load torque: the disturbance of case 1 and of any scenario without one.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> rrr.NoDisturbance().torques([0.0, 0.01]).tolist()
    [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    >>> rrr.get_scenario("1").disturbance == rrr.NoDisturbance()
    True
    """

    def torques(self, t, rng=None):
        """Zero load torques at the times ``t``.

        Parameters
        ----------
        t : array_like
            Times, a scalar or shape (n,) [s].
        rng : numpy.random.Generator or None, optional
            Unused (no noise); accepted for the common interface.

        Returns
        -------
        numpy.ndarray
            Zeros, shape (n, 3) [N m].
        """
        return np.zeros((len(_times(t)), 3))


@dataclass(frozen=True)
class SinusoidDisturbance:
    """Load torques: one sinusoid per actuator plus white noise, the disturbance of case 2.

    tau_i(t) = a_i sin(2 pi f_i t + phase_i) + noise_i, a torque at motor shaft i (f in Hz,
    cycles per second), with white noise of standard deviation ``noise_std_Nm`` drawn per
    sample from the run's generator (so a scenario's ``seed`` fixes it).  The simulator
    samples it once per control period and holds it over the period.  The defaults are the
    paper's case 2 (Table 2, Fig. 7; noise on the first source only); the README argues
    their scale.

    Parameters
    ----------
    amplitudes_Nm : tuple of float, optional
        Amplitude a_i per actuator [N m]; default (1e-5, 0.75e-5, 0.5e-5).
    frequencies_Hz : tuple of float, optional
        Frequency f_i per actuator [Hz], >= 0; default (0.5, 0.8, 1.3).
    phases_rad : tuple of float, optional
        Phase per actuator [rad]; default (0, 0, 0).
    noise_std_Nm : tuple of float, optional
        Standard deviation of the white noise per actuator [N m], >= 0; default
        (2.5e-6, 0, 0).

    Raises
    ------
    ConfigError
        For a field that is not three finite values, or a negative frequency or noise.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> d = rrr.SinusoidDisturbance(noise_std_Nm=(0.0, 0.0, 0.0))  # case 2 without noise
    >>> print(np.round(d.torques([0.5], np.random.default_rng(0)) * 1e6, 3))  # [uN m]
    [[10.     4.408 -4.045]]
    >>> noisy = rrr.SinusoidDisturbance()  # case 2: the noise repeats with the seed
    >>> a = noisy.torques(np.arange(3) * 0.01, np.random.default_rng(7))
    >>> b = noisy.torques(np.arange(3) * 0.01, np.random.default_rng(7))
    >>> bool(np.array_equal(a, b)), a.shape
    (True, (3, 3))
    """

    amplitudes_Nm: tuple = (1.0e-5, 0.75e-5, 0.5e-5)
    frequencies_Hz: tuple = (0.5, 0.8, 1.3)
    phases_rad: tuple = (0.0, 0.0, 0.0)
    noise_std_Nm: tuple = (2.5e-6, 0.0, 0.0)

    def __post_init__(self):
        for name in ("amplitudes_Nm", "frequencies_Hz", "phases_rad", "noise_std_Nm"):
            v = _floats(getattr(self, name))
            if v is None:
                raise ConfigError(f"disturbance.{name} = {getattr(self, name)!r}: expected 3 "
                                  "numbers")
            if v.shape != (3,):
                raise ConfigError(f"disturbance.{name} = {getattr(self, name)!r}: expected 3 "
                                  "values")
            if not np.all(np.isfinite(v)):
                raise ConfigError(f"disturbance.{name} = {getattr(self, name)!r}: must be "
                                  "finite")
            if name in ("frequencies_Hz", "noise_std_Nm") and np.any(v < 0):
                raise ConfigError(f"disturbance.{name} = {getattr(self, name)!r}: must be "
                                  ">= 0")
            object.__setattr__(self, name, tuple(v.tolist()))

    def torques(self, t, rng):
        """Load torques at the motor shafts at the times ``t``.

        Parameters
        ----------
        t : array_like
            Times, a scalar or shape (n,) [s].
        rng : numpy.random.Generator
            The run's generator, which draws the noise (n x 3 standard normals, even where
            the noise is zero).

        Returns
        -------
        numpy.ndarray
            Torques, shape (n, 3) [N m].
        """
        t = _times(t)
        amp, freq = np.asarray(self.amplitudes_Nm), np.asarray(self.frequencies_Hz)
        phase, noise = np.asarray(self.phases_rad), np.asarray(self.noise_std_Nm)
        tau = amp * np.sin(2 * np.pi * freq * t[:, None] + phase)
        return tau + rng.standard_normal((len(t), 3)) * noise
