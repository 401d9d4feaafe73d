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
        raise ConfigError(f"{name} = {value!r}: must be finite")
    return float(value)


def _pose3(name, value) -> tuple:
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ConfigError(f"{name} = {value!r}: expected 3 finite numbers (x m, y m, phi rad)")
    return tuple(float(x) for x in v)


@dataclass(frozen=True)
class CircleTrajectory:
    """x = cx + r cos(w t), y = cy + r sin(w t), phi constant: the paper's reference with
    its defaults (centre (0.5, 0.35) m, radius 0.03 m, w = pi/3 rad/s, phi = 0)."""

    centre_m: tuple = (0.5, 0.35)
    radius_m: float = 0.03
    omega_rad_s: float = np.pi / 3
    phi_rad: float = 0.0

    def __post_init__(self):
        c = np.asarray(self.centre_m, dtype=float)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ConfigError(f"centre_m = {self.centre_m!r}: expected 2 finite numbers")
        object.__setattr__(self, "centre_m", (float(c[0]), float(c[1])))
        for name in ("radius_m", "omega_rad_s", "phi_rad"):
            object.__setattr__(self, name, _number(name, getattr(self, name)))
        if self.radius_m < 0:
            raise ConfigError(f"radius_m = {self.radius_m!r}: must be >= 0")

    def sample(self, t):
        """Pose, velocity and acceleration at the times ``t`` (s): three (len(t), 3)
        arrays (m, m, rad and their first and second time derivatives)."""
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
    """Poses at given times, interpolated by a cubic spline per coordinate (continuous in
    position, velocity and acceleration; 'not-a-knot' ends).  Outside [t_0, t_end] the
    pose is held with zero velocity and acceleration.

    Build one from a CSV file with :meth:`from_csv` (columns ``t,x,y,phi``).
    """

    t_s: tuple
    poses: tuple
    _spline: object = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        from scipy.interpolate import CubicSpline

        t = np.asarray(self.t_s, dtype=float)
        p = np.asarray(self.poses, dtype=float)
        if t.ndim != 1 or len(t) < 2:
            raise TrajectoryError(f"t_s: need at least 2 sample times, got {len(t)}")
        if p.shape != (len(t), 3):
            raise TrajectoryError(f"poses: expected shape ({len(t)}, 3), got {p.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise TrajectoryError("t_s and poses must be finite")
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            raise TrajectoryError(f"t_s must increase: t[{bad[0] + 1}] = {t[bad[0] + 1]!r} "
                                  f"after t[{bad[0]}] = {t[bad[0]]!r}")
        object.__setattr__(self, "t_s", tuple(t.tolist()))
        object.__setattr__(self, "poses", tuple(map(tuple, p.tolist())))
        spline = CubicSpline(t, p, axis=0) if len(t) > 2 else None
        object.__setattr__(self, "_spline", (t, p, spline))

    @classmethod
    def from_csv(cls, path) -> SampledTrajectory:
        """Read ``t,x,y,phi`` (s, m, m, rad; header optional) with the toolkit's CSV checks."""
        from .workspace import load_trajectory_csv

        t, poses = load_trajectory_csv(path)
        return cls(tuple(t), tuple(map(tuple, poses)))

    def sample(self, t):
        """Pose, velocity and acceleration at the times ``t`` (s): three (len(t), 3)
        arrays; the end poses are held, at rest, outside the samples' times."""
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
    """Rest to rest from ``start`` to ``goal`` in ``duration_s``, beginning at
    ``t_start_s``: p(s) = start + (goal - start)(10 s^3 - 15 s^4 + 6 s^5), s = (t - t0) / T,
    so velocity and acceleration are zero at both ends.  Held at the ends outside."""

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
        """Pose, velocity and acceleration at the times ``t`` (s): three (len(t), 3)
        arrays; at rest at ``start`` before and at ``goal`` after the motion."""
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
    """No load torque."""

    def torques(self, t, rng=None):
        return np.zeros((len(_times(t)), 3))


@dataclass(frozen=True)
class SinusoidDisturbance:
    """tau_i(t) = a_i sin(2 pi f_i t + phase_i) + noise: one sinusoid per actuator (f in Hz,
    cycles per second) plus white noise of standard deviation ``noise_std_Nm`` per control
    period, drawn from the run's generator.  Defaults: case 2 of the paper (see
    :data:`rrr_analysis.scenarios.PAPER_DISTURBANCE`)."""

    amplitudes_Nm: tuple = (1.0e-5, 0.75e-5, 0.5e-5)
    frequencies_Hz: tuple = (0.5, 0.8, 1.3)
    phases_rad: tuple = (0.0, 0.0, 0.0)
    noise_std_Nm: tuple = (2.5e-6, 0.0, 0.0)

    def __post_init__(self):
        for name in ("amplitudes_Nm", "frequencies_Hz", "phases_rad", "noise_std_Nm"):
            v = np.asarray(getattr(self, name), dtype=float)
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
        t = _times(t)
        amp, freq = np.asarray(self.amplitudes_Nm), np.asarray(self.frequencies_Hz)
        phase, noise = np.asarray(self.phases_rad), np.asarray(self.noise_std_Nm)
        tau = amp * np.sin(2 * np.pi * freq * t[:, None] + phase)
        return tau + rng.standard_normal((len(t), 3)) * noise
