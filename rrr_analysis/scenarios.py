"""Reference trajectories, disturbances and the registry of the paper's test cases (section 4)."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError
from .settings import DISTURBANCE_KEYS, SETTINGS, validate_settings
from .trajectories import CircleTrajectory, SinusoidDisturbance

__all__ = ["PAPER_DT_S", "PAPER_DURATION_S", "reference_circle", "paper_trajectory", "COMMON",
           "PAPER_DISTURBANCE", "PAPER_MISMATCH", "Case", "CASES", "get_case",
           "apply_overrides", "disturbance_torques"]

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
    return CircleTrajectory(centre_m, radius_m, omega_rad_s, phi_rad).sample(t)


def paper_trajectory(dt_s=PAPER_DT_S, duration_s=PAPER_DURATION_S):
    """Sample times t = k dt, k = 0..duration/dt, and the reference poses there."""
    if not dt_s > 0:
        raise ValueError(f"dt_s = {dt_s!r}: must be positive")
    if not duration_s > 0:
        raise ValueError(f"duration_s = {duration_s!r}: must be positive")
    t = np.arange(int(round(duration_s / dt_s)) + 1) * dt_s
    return t, reference_circle(t)[0]


# -- the registry of test cases ---------------------------------------------------------------

#: settings every case starts from: the defaults of :data:`rrr_analysis.settings.SETTINGS`
#: (SI units; ``rrr-report --list-settings`` prints them with their types and ranges)
COMMON = {k: copy.deepcopy(v.default) for k, v in SETTINGS.items() if "." not in k}

#: case 2's disturbance (Fig. 7).  The scale is the motor's own: the viscous torque b w at
#: the reference's peak joint speed is 1.34e-5 N m s x 0.18 rad/s = 2.4e-6 N m, and with the
#: paper's gains the SMC's static stiffness against a shaft torque is only
#: J K C = 2.7e-4 N m/rad (rotor inertia x reaching gain x surface slope).  Amplitudes of
#: about four times that viscous torque (1e-5 N m, 0.3 mA of current) are worth tens of mrad
#: of tracking error in the continuous design: the size of error the paper's Fig. 9 shows,
#: without leaving the workspace.  Noise: white, per control period, on the first source.
PAPER_DISTURBANCE = {k: tuple(SETTINGS[f"disturbance.{k}"].default)
                     for k in DISTURBANCE_KEYS}

#: case 4's plant: a heavier rotor and a weaker, hotter motor than the controller assumes
PAPER_MISMATCH = {"J": 1.2, "Kt": 0.8, "Ra": 1.2}


@dataclass(frozen=True)
class Case:
    """A named test case: a title, a description and its full settings."""

    key: str
    title: str
    description: str
    settings: dict

    def resolved(self, overrides=None) -> dict:
        """The settings with ``overrides`` applied (see :func:`apply_overrides`), checked
        against :data:`rrr_analysis.settings.SETTINGS`.

        Raises
        ------
        ConfigError
            Naming the first unknown key or bad value.
        """
        return validate_settings(apply_overrides(self.settings, overrides or {}))


def _case(key, title, description, **changes):
    settings = copy.deepcopy(COMMON)
    settings.update(copy.deepcopy(changes))
    return Case(key, title, description, settings)


CASES = {
    "1": _case("1", "Ideal", "Table 2, case 1: no disturbance."),
    "2": _case("2", "Disturbed",
               "Table 2, case 2: load torques on all actuators, three sinusoids of different "
               "frequencies and white noise on the first (Fig. 7).",
               disturbance=PAPER_DISTURBANCE),
    "3": _case("3", "Disturbed, multibody plant",
               "Case 2 on the closed-chain multibody plant: the actuators are coupled "
               "through the mechanism and geared (N = 130).",
               disturbance=PAPER_DISTURBANCE, plant="multibody"),
    "4": _case("4", "Disturbed, model mismatch",
               "Case 2 with the plant's J, Kt and Ra off the controller's nominal values "
               "(J x 1.2, Kt x 0.8, Ra x 1.2).",
               disturbance=PAPER_DISTURBANCE, mismatch=PAPER_MISMATCH),
}


def get_case(key) -> Case:
    """The case registered under ``key`` ('1', '2', ...; an int works too)."""
    k = str(key)
    if k not in CASES:
        raise ConfigError(f"case {key!r}: unknown (choose from {', '.join(CASES)})")
    return CASES[k]


def apply_overrides(settings: dict, overrides: dict) -> dict:
    """A copy of ``settings`` with ``overrides`` applied.

    Keys are setting names (``dt_s``), or dotted paths into nested settings
    (``"disturbance.amplitudes_Nm"``, ``"control.smc.K"``); a dict value merges into a
    dict setting.  Controller settings are checked when the controller is built.

    Raises
    ------
    ValueError
        For an unknown top-level or nested key.
    """
    out = copy.deepcopy(settings)
    for key, value in overrides.items():
        path = key.split(".")
        if not key or any(not p for p in path):
            raise ConfigError(f"setting {key!r}: empty name")
        if path[0] not in out:
            raise ConfigError(f"unknown setting {key!r} (known: {', '.join(out)})")
        node = out
        for part in path[:-1]:
            if node.get(part) is None:
                # an unset group starts from its documented default
                node[part] = copy.deepcopy(PAPER_DISTURBANCE) if part == "disturbance" else {}
            node = node[part]
            if not isinstance(node, dict):
                raise ConfigError(f"setting {key!r}: {part!r} is not a group of settings")
        leaf = path[-1]
        if path[0] == "disturbance" and len(path) == 2 and leaf not in PAPER_DISTURBANCE:
            raise ConfigError(f"unknown setting {key!r} (known: "
                              f"{', '.join('disturbance.' + k for k in PAPER_DISTURBANCE)})")
        if isinstance(value, dict) and isinstance(node.get(leaf), dict):
            node[leaf] = {**node[leaf], **copy.deepcopy(value)}
        else:
            node[leaf] = copy.deepcopy(value)
    return out


def disturbance_torques(settings: dict, t_s: np.ndarray, rng: np.random.Generator):
    """Load torques (len(t), 3) in N m at the sample times, held over each sample."""
    d = settings.get("disturbance")
    if d is None:
        return np.zeros((len(t_s), 3))
    return SinusoidDisturbance(**{**PAPER_DISTURBANCE, **d}).torques(t_s, rng)
