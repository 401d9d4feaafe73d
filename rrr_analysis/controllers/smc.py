"""Sliding-mode tracking control of one DC motor per actuator, eqs. (7)-(12).

Derivation (the printed eqs. (9)-(11) confuse derivative orders; see derivations/).  With
e = theta_r - theta, eq. (7) is sigma = e' + C e, so sigma' = theta_r'' - theta'' + C e'.
Eq. (6) solved for the current, i = (V - Kb w - La di/dt) / Ra, put into eq. (5):

    theta'' = Kt/(Ra J) V - (Ra b + Kb Kt)/(Ra J) w - La Kt/(Ra J) di/dt.

The reaching law (8), ``sigma' = -K |sigma| sign(sigma) = -K sigma``, then gives eq. (12):

    V = (Ra J / Kt) [theta_r'' + C theta_r' + ((Ra b + Kb Kt)/(Ra J) - C) w
                     + (La Kt/(Ra J)) di/dt + K sigma].

With di/dt exact the voltage cancels out of this equation (V enters di/dt through eq. (6)):
the law is only causal with di/dt taken from past measurements, or neglected (La -> 0, the
electrical time constant La/Ra = 0.25 ms against the 10 ms control period).  Both are
settings; neglecting it is the default.  The closed loop then has sigma' = -K sigma: the
tracking error obeys e'' + (C + K) e' + C K e = 0, poles -C and -K.

An optional switching term ``switching_gain * sat(sigma / boundary_layer)`` (a true sliding
mode with a boundary layer) is an extension, off by default.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import Motor

__all__ = ["SMCSettings", "SMC"]


@dataclass(frozen=True)
class SMCSettings:
    """Settings of the SMC (the paper's values: K = 10, C = 2).

    The group ``smc`` of :class:`~rrr_analysis.controllers.ControlSettings`; the design
    error dynamics are e'' + (C + K) e' + C K e = 0, poles -C and -K.

    Parameters
    ----------
    K : float, optional
        Reaching gain of eq. (8) [1/s], > 0.  Default 10.0.
    C : float, optional
        Slope of the sliding surface sigma = e' + C e, eq. (7) [1/s], > 0.  Default 2.0.
    didt : {'neglect', 'measured'}, optional
        The di/dt term of eq. (12): dropped (the default), or the backward difference of
        the measured current over the control period.
    switching_gain : float, optional
        Gain of the optional discontinuous term [rad/s^2], >= 0.  Default 0.0 (off).
    boundary_layer : float, optional
        Width of its boundary layer in sigma [rad/s], > 0.  Default 0.05.

    Raises
    ------
    ValueError
        For a non-positive K, C or boundary layer, a negative switching gain, or an
        unknown ``didt``.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> law = rrr.make_law("NONSYNC", {"smc": {"K": 20.0, "C": 4.0}})
    >>> law.settings.smc
    SMCSettings(K=20.0, C=4.0, didt='neglect', switching_gain=0.0, boundary_layer=0.05)
    """

    K: float = 10.0
    C: float = 2.0
    didt: str = "neglect"
    switching_gain: float = 0.0
    boundary_layer: float = 0.05

    def __post_init__(self):
        if not (self.K > 0 and self.C > 0):
            raise ValueError(f"SMC gains K = {self.K!r}, C = {self.C!r}: must be positive")
        if self.didt not in ("neglect", "measured"):
            raise ValueError(f"SMC didt = {self.didt!r}: choose 'neglect' or 'measured'")
        if self.switching_gain < 0 or not self.boundary_layer > 0:
            raise ValueError("SMC switching_gain must be >= 0 and boundary_layer > 0, got "
                             f"{self.switching_gain!r}, {self.boundary_layer!r}")


class SMC:
    """The SMC voltage law of eq. (12) for the three actuators at once (arrays of 3)."""

    def __init__(self, motor: Motor, settings: SMCSettings, dt_s: float):
        self.m, self.s, self.dt = motor, settings, dt_s
        m = motor
        self._gain = m.Ra * m.J / m.Kt  # V per rad/s^2
        self._w_coeff = (m.Ra * m.b + m.Kb * m.Kt) / (m.Ra * m.J) - settings.C
        self._di_coeff = m.La * m.Kt / (m.Ra * m.J)
        self.reset()

    def reset(self):
        self._i_prev = None

    def voltage(self, theta_r, dtheta_r, ddtheta_r, theta, omega, current):
        """Returns (V, sigma) for the actuators (all arrays of shape (3,))."""
        s = self.s
        e, de = theta_r - theta, dtheta_r - omega
        sigma = de + s.C * e  # eq. (7)
        bracket = ddtheta_r + s.C * dtheta_r + self._w_coeff * omega + s.K * sigma
        if s.didt == "measured":
            if self._i_prev is not None:
                bracket = bracket + self._di_coeff * (current - self._i_prev) / self.dt
            self._i_prev = np.array(current, dtype=float)
        if s.switching_gain:
            bracket = bracket + s.switching_gain * np.clip(sigma / s.boundary_layer, -1, 1)
        return self._gain * bracket, sigma
