"""SYNC1: a reconstruction of the ANFIS-based synchronization controller of the paper's
ref. 2 (not available): a fuzzy tracking controller per actuator plus an ANFIS
synchronization compensator trained online by gradient descent, with no stability
condition.  Every structural choice below is a documented setting.

Fuzzy tracking controller (per actuator)
    Inputs e / e_scale and e' / de_scale, each clipped to [-1, 1], with three triangular
    membership functions N, Z, P (peaks -1, 0, 1); nine rules with singleton consequents
    c = clip((i + j) / 2, -1, 1) for the input labels i, j in {-1, 0, 1} (a diagonal PD
    table); product inference and weighted-average defuzzification.  Output
    V = Kb theta_r' (back-EMF feedforward, if ``feedforward``) + gain_V * FLC.
    ``gain_V`` defaults to 2 lambda e_scale Kb, so that near zero the loop closes at about
    lambda (1/s) on the velocity-driven motor; beyond e_scale the rule base saturates,
    which is what makes SYNC1 slower on large errors.

ANFIS compensator (per actuator k, first-order Sugeno)
    Inputs x_j = eps_j / eps_scale (eqs. 14-15), two Gaussian membership functions per
    input (centres -1, +1, width sigma), four rules with linear consequents
    f_r = a_r x_1 + b_r x_2 + c_r (all zero at start), normalized firing strengths, output
    u = gain_V * sum_r wbar_r f_r.  Online gradient descent on E = (eps_1^2 + eps_2^2) / 2
    with the plant sensitivity taken as d eps_j / d u_k = -1 (more voltage reduces the own
    error): consequents with ``lr_consequent``, membership centres and widths with
    ``lr_premise``.

The engine's compiled loop runs SYNC1 through :mod:`.symbolic_anfis`, which repeats the
arithmetic below in numpy's order (summation orders, numpy's exp): a change here needs the
same change there (``tests/test_sync1_symbolic.py`` checks that the two agree bitwise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import Motor
from .pidnn import OTHERS

__all__ = ["FuzzySettings", "FuzzyPD", "ANFISSettings", "ANFIS"]


@dataclass(frozen=True)
class FuzzySettings:
    """Settings of the fuzzy PD tracking controller of SYNC1 (see the module docstring).

    The group ``fuzzy`` of :class:`~rrr_analysis.controllers.ControlSettings`.

    Parameters
    ----------
    e_scale : float, optional
        Joint angle error that saturates the rule base's first input [rad], > 0.
        Default 0.05.
    de_scale : float, optional
        Joint rate error that saturates its second input [rad/s], > 0.  Default 0.5.
    bandwidth : float, optional
        The loop's rate lambda near zero error [1/s], > 0 (sets the default gain).
        Default 1.5.
    gain_V : float or None, optional
        Volts per unit of rule-base output [V] (at the joint; times N at the motor).
        Default None: 2 lambda e_scale Kb.
    feedforward : bool, optional
        Add the back-EMF feedforward Kb theta_r'.  Default True.

    Raises
    ------
    ValueError
        For a non-positive ``e_scale``, ``de_scale`` or ``bandwidth``.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> rrr.make_law("SYNC1", {"fuzzy": {"bandwidth": 3.0}}).settings.fuzzy.bandwidth
    3.0
    """

    e_scale: float = 0.05  # rad at the joint
    de_scale: float = 0.5  # rad/s
    bandwidth: float = 1.5  # lambda, 1/s
    gain_V: float | None = None  # default 2 lambda e_scale Kb
    feedforward: bool = True

    def __post_init__(self):
        if not (self.e_scale > 0 and self.de_scale > 0 and self.bandwidth > 0):
            raise ValueError("fuzzy e_scale, de_scale and bandwidth must be positive, got "
                             f"{self.e_scale!r}, {self.de_scale!r}, {self.bandwidth!r}")


def _tri3(x):
    """Memberships of x in N, Z, P (triangles with peaks -1, 0, 1), x clipped to [-1, 1]."""
    x = np.clip(x, -1.0, 1.0)
    return np.stack([np.maximum(-x, 0.0), 1.0 - np.abs(x), np.maximum(x, 0.0)], axis=-1)


_TABLE = np.clip((np.arange(-1, 2)[:, None] + np.arange(-1, 2)[None, :]) / 2.0, -1, 1)


class FuzzyPD:
    """Fuzzy PD tracking controller of the three actuators."""

    def __init__(self, motor: Motor, settings: FuzzySettings, gear_ratio=1.0):
        self.m, self.s, self.gear_ratio = motor, settings, gear_ratio
        self.gain = (settings.gain_V if settings.gain_V is not None
                     else 2 * settings.bandwidth * settings.e_scale * motor.Kb)

    def reset(self):
        pass

    def output(self, e, de):
        """Normalized rule-base output in [-1, 1] for errors e and rates de (arrays)."""
        mu_e, mu_d = _tri3(e / self.s.e_scale), _tri3(de / self.s.de_scale)
        return np.einsum("ki,kj,ij->k", mu_e, mu_d, _TABLE)

    def voltage(self, theta_r, dtheta_r, ddtheta_r, theta, omega, current):
        e, de = theta_r - theta, dtheta_r - omega
        # the rule base reads joint errors; the gain acts on the motor (N shaft rad per rad)
        v = self.gain * self.gear_ratio * self.output(e / self.gear_ratio, de / self.gear_ratio)
        if self.s.feedforward:
            v = v + self.m.Kb * dtheta_r
        return v, e


@dataclass(frozen=True)
class ANFISSettings:
    """Settings of the ANFIS synchronization compensator of SYNC1 (see the module docstring).

    The group ``anfis`` of :class:`~rrr_analysis.controllers.ControlSettings`.

    Parameters
    ----------
    eps_scale : float, optional
        Joint synchronization error that maps to the input 1 [rad], > 0.  Default 0.05.
    sigma : float, optional
        Initial width of the Gaussian membership functions, in normalized input units
        [-], > 0.  Default 1.0.
    gain_V : float, optional
        Volts per unit of the network's output [V].  Default 0.01.
    lr_consequent : float, optional
        Gradient-descent rate of the rule consequents [-], >= 0.  Default 0.05.
    lr_premise : float, optional
        Gradient-descent rate of the membership centres and widths [-], >= 0 (0: fixed).
        Default 0.005.

    Raises
    ------
    ValueError
        For a non-positive ``eps_scale`` or ``sigma``, or a negative learning rate.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> rrr.make_law("SYNC1", {"anfis": {"lr_premise": 0.0}}).settings.anfis.lr_premise
    0.0
    """

    eps_scale: float = 0.05  # rad at the joints
    sigma: float = 1.0  # initial membership width (normalized)
    gain_V: float = 0.01
    lr_consequent: float = 0.05
    lr_premise: float = 0.005

    def __post_init__(self):
        if not (self.eps_scale > 0 and self.sigma > 0):
            raise ValueError("ANFIS eps_scale and sigma must be positive, got "
                             f"{self.eps_scale!r}, {self.sigma!r}")
        if self.lr_consequent < 0 or self.lr_premise < 0:
            raise ValueError("ANFIS learning rates must be non-negative")


class ANFIS:
    """First-order Sugeno ANFIS, 2 inputs x 2 MFs, trained online; three actuators."""

    # rule r uses MF a of input 1 and MF b of input 2
    RULES = np.array([[0, 0], [0, 1], [1, 0], [1, 1]])

    def __init__(self, settings: ANFISSettings):
        self.s = settings
        self.reset()

    def reset(self):
        self.centre = np.tile(np.array([[-1.0, 1.0], [-1.0, 1.0]]), (3, 1, 1))  # [k, input, mf]
        self.width = np.full((3, 2, 2), self.s.sigma)
        self.conseq = np.zeros((3, 4, 3))  # [k, rule, (a, b, c)]
        self.guard_hits = {}

    def _forward(self, x):
        mu = np.exp(-0.5 * ((x[:, :, None] - self.centre) / self.width) ** 2)  # [k, j, mf]
        w = mu[:, 0, self.RULES[:, 0]] * mu[:, 1, self.RULES[:, 1]]  # [k, r]
        total = np.sum(w, axis=1, keepdims=True)
        # far outside every membership function the rules all vanish: weigh them equally
        wbar = np.where(total > 1e-300, w / np.maximum(total, 1e-300), 0.25)
        f = self.conseq[:, :, 0] * x[:, :1] + self.conseq[:, :, 1] * x[:, 1:] + self.conseq[:, :, 2]
        return mu, w, wbar, f

    def step(self, e):
        s = self.s
        eps = e[:, None] - e[OTHERS]
        # inputs beyond +/- 3 widths of the outer centres carry no more information
        x = np.clip(eps / s.eps_scale, -4.0, 4.0)
        mu, w, wbar, f = self._forward(x)
        u_norm = np.sum(wbar * f, axis=1)
        u = s.gain_V * u_norm
        # gradient descent on E = |eps|^2 / 2 with d eps_j / du = -1 (normalized units)
        g = -np.sum(x, axis=1)  # dE/du_norm
        phi = np.concatenate([x, np.ones((3, 1))], axis=1)  # regressors (x1, x2, 1)
        self.conseq -= s.lr_consequent * g[:, None, None] * wbar[:, :, None] * phi[:, None, :]
        if s.lr_premise:
            # du/dw_r = (f_r - u) / sum(w); rule r = 2 a + b fires mu_1a mu_2b, so
            # du/dmu_1a = sum_b du/dw_ab mu_2b and du/dmu_2b = sum_a du/dw_ab mu_1a
            D = ((f - u_norm[:, None]) / np.maximum(np.sum(w, axis=1, keepdims=True),
                                                     1e-300)).reshape(3, 2, 2)
            du_dmu = np.stack([np.einsum("kab,kb->ka", D, mu[:, 1]),
                               np.einsum("kab,ka->kb", D, mu[:, 0])], axis=1)  # [k, j, mf]
            z = (x[:, :, None] - self.centre) / self.width
            # dmu/dc = mu z / width, dmu/dsigma = mu z^2 / width
            grad = s.lr_premise * g[:, None, None] * du_dmu * mu / self.width
            self.centre -= grad * z
            self.width = np.maximum(self.width - grad * z**2, 0.05)
        return u, {"eps": eps, "u_sync_V": u}

    def anti_windup(self, v, saturated):
        """Nothing to hold: the compensator has no integrator."""

    @staticmethod
    def unpack(rows) -> dict:
        """Named arrays over the steps from the records of ``step``."""
        return {name: np.array([r[name] for r in rows]) for name in ("eps", "u_sync_V")}
