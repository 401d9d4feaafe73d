"""The control-law protocol of the closed-loop engine.

A control law is any object with a ``preview`` attribute and two methods::

    class MyLaw:
        preview = 0                       # reference samples it needs beyond the current one

        def reset(self, context):         # once per run, before the first step
            ...

        def step(self, k, t, reference, measurement):
            ...
            return voltage, record        # voltage (3,) in V; record: dict of numbers/arrays

The engine (:func:`rrr_analysis.simulate`) calls ``step`` once per law period
(``context.dt_s``), holds the voltage over the period, and collects every record: the values
under each key are stacked over the control periods into ``SimulationResult.internals``.
Three keys have fixed meanings and fill the result's own arrays when a law gives them:
``v_track_V`` (the tracking part of the voltage), ``v_sync_V`` (the synchronization part)
and ``saturated`` (per actuator, whether the law's voltage was limited).

Saturation and anti-windup are the law's business: the engine applies the amplifier's limit
+/- ``context.v_max_V`` to whatever the law returns (a no-op for laws that saturate
themselves) and nothing else.

Angles, rates and voltages are at the motor shafts (theta_m = N theta, N the gear ratio).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["ControlLaw", "LawContext", "Reference", "Measurement"]


@runtime_checkable
class ControlLaw(Protocol):
    """What the engine needs of a controller (see the module docstring)."""

    #: how many reference samples after the current one ``step`` reads (0: none; a law
    #: without the attribute reads none)
    preview: int

    def reset(self, context: LawContext) -> None:
        """Prepare a run: read the nominal plant, the period, the limits; clear all state."""

    def step(self, k: int, t: float, reference: Reference,
             measurement: Measurement) -> tuple[np.ndarray, dict]:
        """The voltages (3,) to hold over the next period, and a record of this step."""


@dataclass(frozen=True, eq=False)
class LawContext:
    """What a law knows about the run before it starts.

    Attributes
    ----------
    params : RobotParams
        The nominal robot: the law's model (a mismatched plant differs from it).
    plant_name : str
        The plant's model, ``'decoupled'`` or ``'multibody'`` (the nominal :attr:`plant` is
        built on first use).
    gear_ratio : float
        Motor shaft angle per joint angle.
    dt_s : float
        The period at which ``step`` is called, s.
    control_period_s : float
        The period at which results are recorded, s: ``dt_s * substeps``.
    substeps : int
        ``step`` calls per control period (the setting ``smc_substeps``).
    v_max_V : float
        The amplifier's limit, V.
    trajectory : object
        The scenario's reference trajectory (``sample(t)``).
    settings : ControlSettings
        The scenario's controller settings.
    plant_factory : callable
        Builds the nominal plant (used by :attr:`plant`).
    n_steps : int or None
        How many times ``step`` is called in the run (None outside the engine): a law that
        plans over the whole run (a time-varying LQR) reads it.
    """

    params: Any
    plant_name: str
    gear_ratio: float
    dt_s: float
    control_period_s: float
    substeps: int
    v_max_V: float
    trajectory: Any
    settings: Any
    plant_factory: Any = field(repr=False, default=None)
    n_steps: int | None = None

    @functools.cached_property
    def plant(self):
        """The nominal :class:`~rrr_analysis.dynamics.Plant` (with ``zoh`` for the decoupled
        plant; :func:`~rrr_analysis.dynamics.linearize` works on either)."""
        return self.plant_factory()

    @property
    def motor(self):
        """The nominal motor."""
        return self.params.motor


class Reference:
    """The reference at one step, at the motor shafts and in task space.

    ``theta_m``, ``dtheta_m``, ``ddtheta_m`` (3,): motor shaft angle, rad, and its first
    and second derivatives; ``pose``, ``pose_dot``, ``pose_ddot`` (3,): platform pose
    (m, m, rad) and derivatives.  ``preview_<name>`` ((preview + 1, 3)): the same quantity
    from this step on, one row per law period (the trajectory is sampled past the end of
    the run, so the preview is always full).
    """

    __slots__ = ("_arrays", "_i", "_n")

    def __init__(self, arrays, i, n):
        self._arrays, self._i, self._n = arrays, i, n

    def __getattr__(self, name):
        arrays = object.__getattribute__(self, "_arrays")
        i = object.__getattribute__(self, "_i")
        if name.startswith("preview_") and name[8:] in arrays:
            return arrays[name[8:]][i:i + object.__getattribute__(self, "_n") + 1]
        if name in arrays:
            return arrays[name][i]
        raise AttributeError(f"Reference has no {name!r} (known: {', '.join(arrays)}, and "
                             "preview_<name>)")

    def __dir__(self):
        arrays = object.__getattribute__(self, "_arrays")
        return [*arrays, *(f"preview_{k}" for k in arrays)]

    def __repr__(self):
        i = object.__getattribute__(self, "_i")
        n = object.__getattribute__(self, "_n")
        return f"Reference(step {i}, preview {n}: {', '.join(dir(self))})"


class Measurement:
    """What the sensors give at one step: ``theta_m`` (motor shaft angles, rad, unwrapped),
    ``omega_m`` (rad/s), ``current`` (A), each (3,), and ``pose`` (m, m, rad) for the
    multibody plant (None for the decoupled one, whose pose is not measured)."""

    __slots__ = ("theta_m", "omega_m", "current", "pose")

    def __init__(self, theta_m, omega_m, current, pose=None):
        self.theta_m, self.omega_m, self.current, self.pose = theta_m, omega_m, current, pose

    def __repr__(self):
        return (f"Measurement(theta_m={self.theta_m!r}, omega_m={self.omega_m!r}, "
                f"current={self.current!r}, pose={self.pose!r})")
