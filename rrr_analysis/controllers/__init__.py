"""The paper's three controllers behind one small interface.

A controller maps references and measurements (motor shaft coordinates, arrays of 3) to
saturated voltages, one control period at a time::

    ctrl = make_controller("SYNC2", motor, dt_s=0.01)
    v, parts = ctrl.step(theta_r, dtheta_r, ddtheta_r, theta, omega, current)

- ``NONSYNC``: the three SMCs of eq. (12) alone.
- ``SYNC2``: SMC + PIDNNC with the Lyapunov learning rate (eqs. 13-34).
- ``SYNC1``: fuzzy PD tracking + online-trained ANFIS synchronization (a reconstruction of
  the paper's ref. 2, see :mod:`.anfis`).

Voltages saturate at +/- ``v_max_V`` (default 24 V); the PIDNNC's integral neuron stops
integrating while the saturation holds in the direction it pushes (anti-windup).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..params import Motor
from .anfis import ANFIS, ANFISSettings, FuzzyPD, FuzzySettings
from .pidnn import PIDNN, PIDNNSettings
from .smc import SMC, SMCSettings

__all__ = ["CONTROLLERS", "Controller", "make_controller", "SMCSettings", "PIDNNSettings",
           "FuzzySettings", "ANFISSettings", "default_settings", "SETTINGS_CLASSES"]

CONTROLLERS = ("NONSYNC", "SYNC1", "SYNC2")

SETTINGS_CLASSES = {"smc": SMCSettings, "pidnn": PIDNNSettings, "fuzzy": FuzzySettings,
             "anfis": ANFISSettings}


def default_settings(overrides: dict | None = None) -> dict:
    """Every controller setting with its default (and ``overrides`` merged in), as a nested
    dict: what a run actually used.

    Raises
    ------
    ValueError
        For an unknown group or setting, or a value its settings class rejects.
    """
    out = {name: dataclasses.asdict(cls()) for name, cls in SETTINGS_CLASSES.items()}
    out["v_max_V"] = 24.0
    for group, values in (overrides or {}).items():
        if group == "v_max_V":
            out[group] = values
        elif group not in SETTINGS_CLASSES:
            raise ValueError(f"unknown controller setting group {group!r} (known: "
                             f"{', '.join(SETTINGS_CLASSES)}, v_max_V)")
        elif values is not None:
            if not isinstance(values, dict):
                raise ValueError(f"control.{group} = {values!r}: expected a table of settings")
            out[group] = dataclasses.asdict(_build(group, {**out[group], **values}))
    return out


class Controller:
    """A tracking law plus an optional synchronization law, with voltage saturation."""

    def __init__(self, name, tracking, sync, v_max_V, gear_ratio=1.0):
        self.name, self.tracking, self.sync, self.v_max = name, tracking, sync, v_max_V
        self.gear_ratio = gear_ratio

    def reset(self):
        self.tracking.reset()
        if self.sync is not None:
            self.sync.reset()

    @property
    def guard_hits(self) -> dict:
        return dict(self.sync.guard_hits) if self.sync is not None else {}

    def sync_voltage(self, theta_r, theta):
        """The synchronization law's voltage and record for one control period, or
        (zeros, None) without one.  Synchronization is between the joints: it reads joint
        errors (motor shaft errors / N) and its voltage is scaled by N."""
        if self.sync is None:
            return np.zeros(3), None
        v_sync, record = self.sync.step((theta_r - theta) / self.gear_ratio)
        return v_sync * self.gear_ratio, record

    def step(self, theta_r, dtheta_r, ddtheta_r, theta, omega, current, sync=None):
        """One control period, or one tracking update with ``sync`` = (v_sync, record) held
        from :meth:`sync_voltage` (multirate).  Returns (saturated voltage (3,), parts dict
        with the tracking and sync voltages and the sync law's record)."""
        v_track, surface = self.tracking.voltage(theta_r, dtheta_r, ddtheta_r, theta, omega,
                                                 current)
        parts = {"v_track_V": v_track, "surface": surface}
        v = v_track
        if self.sync is not None:
            v_sync, record = sync if sync is not None else self.sync_voltage(theta_r, theta)
            parts["v_sync_V"] = v_sync
            parts["record"] = record
            v = v + v_sync
        saturated = np.abs(v) > self.v_max
        if isinstance(self.sync, PIDNN) and saturated.any():
            w1 = np.array([row[0] for row in self.sync.wo])
            pushing = np.sign(self.sync.integral_increment() * w1) == np.sign(v)
            self.sync.hold_integral(saturated & pushing)
        parts["saturated"] = saturated
        return np.minimum(np.maximum(v, -self.v_max), self.v_max), parts


def _build(kind, overrides):
    cls = SETTINGS_CLASSES[kind]
    data = dict(overrides or {})
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"unknown {kind} setting(s) {sorted(unknown)} (known: "
                         f"{', '.join(sorted(known))})")
    try:
        return cls(**data)
    except TypeError as exc:  # a comparison on a value of the wrong type
        raise ValueError(f"control.{kind} = {data!r}: {exc}") from None


def make_controller(name, motor: Motor, dt_s: float, settings: dict | None = None,
                    gear_ratio: float = 1.0):
    """Build ``NONSYNC``, ``SYNC1`` or ``SYNC2`` for the nominal ``motor``.

    References and measurements are at the motor shaft; with a gear ratio N the fuzzy and
    synchronization laws read joint errors (shaft errors / N) and their voltages are scaled
    by N, so their settings mean the same on every plant.

    ``settings`` is a nested dict overriding :func:`default_settings`, e.g.
    ``{"smc": {"K": 20.0}, "pidnn": {"eps_max": 0.1}, "v_max_V": 12.0}``.
    """
    if name not in CONTROLLERS:
        raise ValueError(f"controller {name!r}: unknown (choose from {', '.join(CONTROLLERS)})")
    if not dt_s > 0:
        raise ValueError(f"dt_s = {dt_s!r}: must be positive")
    settings = dict(settings or {})
    unknown = set(settings) - set(SETTINGS_CLASSES) - {"v_max_V"}
    if unknown:
        raise ValueError(f"unknown controller setting group(s) {sorted(unknown)}")
    v_max = float(settings.get("v_max_V", 24.0))
    if not v_max > 0:
        raise ValueError(f"v_max_V = {v_max!r}: must be positive")
    if name == "SYNC1":
        tracking = FuzzyPD(motor, _build("fuzzy", settings.get("fuzzy")), gear_ratio)
        sync = ANFIS(_build("anfis", settings.get("anfis")))
    else:
        tracking = SMC(motor, _build("smc", settings.get("smc")), dt_s)
        sync = PIDNN(_build("pidnn", settings.get("pidnn"))) if name == "SYNC2" else None
    return Controller(name, tracking, sync, v_max, gear_ratio)
