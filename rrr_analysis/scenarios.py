"""Reference trajectories of the paper's test cases (section 4)."""

from __future__ import annotations

import numpy as np

__all__ = ["PAPER_DT_S", "PAPER_DURATION_S", "reference_circle", "paper_trajectory"]

PAPER_DT_S = 0.01
PAPER_DURATION_S = 6.0


def reference_circle(t, centre_m=(0.5, 0.35), radius_m=0.03, omega_rad_s=np.pi / 3,
                     phi_rad=0.0):
    """The paper's reference: x = 0.5 + 0.03 cos(pi t / 3), y = 0.35 + 0.03 sin(pi t / 3),
    phi = 0.

    Parameters
    ----------
    t : array_like
        Times, s.

    Returns
    -------
    pose, pose_dot, pose_ddot : ndarray, shape (len(t), 3)
        Pose (m, m, rad) and its first and second time derivatives.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    c, s = np.cos(omega_rad_s * t), np.sin(omega_rad_s * t)
    zero, one = np.zeros_like(t), np.ones_like(t)
    pose = np.stack([centre_m[0] + radius_m * c, centre_m[1] + radius_m * s, phi_rad * one], 1)
    vel = np.stack([-radius_m * omega_rad_s * s, radius_m * omega_rad_s * c, zero], 1)
    acc = np.stack([-radius_m * omega_rad_s**2 * c, -radius_m * omega_rad_s**2 * s, zero], 1)
    return pose, vel, acc


def paper_trajectory(dt_s=PAPER_DT_S, duration_s=PAPER_DURATION_S):
    """Sample times t = k dt, k = 0..duration/dt, and the reference poses there."""
    if not dt_s > 0:
        raise ValueError(f"dt_s = {dt_s!r}: must be positive")
    if not duration_s > 0:
        raise ValueError(f"duration_s = {duration_s!r}: must be positive")
    t = np.arange(int(round(duration_s / dt_s)) + 1) * dt_s
    return t, reference_circle(t)[0]
