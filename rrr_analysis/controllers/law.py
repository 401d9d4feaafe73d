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
    """What the engine needs of a controller: ``preview``, ``reset`` and ``step``.

    A structural protocol (:class:`typing.Protocol`, runtime-checkable): any object with
    these members is a law, no subclassing needed; ``isinstance(obj, ControlLaw)`` checks
    that they are there.  :func:`rrr_analysis.simulate` calls ``reset`` once per run, then
    ``step`` once per law period ``context.dt_s``, holds the returned voltages over the
    period and applies the amplifier's limit +/- ``context.v_max_V`` (see the module
    docstring for the records).  Angles, rates and voltages are at the motor shafts.

    Attributes
    ----------
    preview : int
        How many reference samples after the current one ``step`` reads (0: none; a law
        without the attribute reads none); the engine then fills
        ``reference.preview_<name>`` with ``preview + 1`` rows.

    See Also
    --------
    rrr_analysis.make_law : A registered law by name.
    rrr_analysis.register_law : Make a law available by name (scenarios, studies).

    Examples
    --------
    A PD law on each motor shaft, saturating itself and recording its voltage; it runs on
    the paper's case 1 (decoupled plant) for 0.5 s:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> class PDLaw:
    ...     preview = 0
    ...     def __init__(self, kp_V_per_rad=5.0, kd_V_s_per_rad=0.05):
    ...         self.kp, self.kd = kp_V_per_rad, kd_V_s_per_rad
    ...     def reset(self, context):
    ...         self.v_max = context.v_max_V
    ...     def step(self, k, t, reference, measurement):
    ...         e = reference.theta_m - measurement.theta_m
    ...         de = reference.dtheta_m - measurement.omega_m
    ...         v = np.clip(self.kp * e + self.kd * de, -self.v_max, self.v_max)
    ...         return v, {"v_track_V": v}
    >>> isinstance(PDLaw(), rrr.ControlLaw)
    True
    >>> result = rrr.simulate(1, PDLaw(), duration_s=0.5)
    >>> result.controller, result.voltage.shape
    ('PDLaw', (50, 3))
    >>> print(f"{result.metrics()['final_platform_error_mm']:.3f} mm")
    0.596 mm
    """

    #: how many reference samples after the current one ``step`` reads (0: none; a law
    #: without the attribute reads none)
    preview: int

    def reset(self, context: LawContext) -> None:
        """Prepare a run: read the nominal plant, the period, the limits; clear all state.

        Called once per run, before the first :meth:`step` (a law object can run many
        times: every run starts from ``reset``).

        Parameters
        ----------
        context : LawContext
            The run's nominal robot and plant, law period ``dt_s`` [s], gear ratio,
            amplifier limit ``v_max_V`` [V], trajectory and settings.
        """

    def step(self, k: int, t: float, reference: Reference,
             measurement: Measurement) -> tuple[np.ndarray, dict]:
        """The voltages (3,) to hold over the next period, and a record of this step.

        Parameters
        ----------
        k : int
            Index of the step, 0 at the start of the run (law periods).
        t : float
            Time of the step, ``k * context.dt_s`` [s].
        reference : Reference
            The reference at this step (motor shaft angles, rates, accelerations and the
            platform pose; the preview rows when ``preview`` > 0).
        measurement : Measurement
            What the sensors give at this step (motor shaft angles [rad], rates [rad/s],
            currents [A], and the platform pose on the multibody plant).

        Returns
        -------
        voltage : numpy.ndarray
            The motor voltages to hold until the next step, shape (3,) [V] (the engine
            limits them to +/- ``context.v_max_V``).
        record : dict or None
            Numbers or arrays to keep for this step (stacked over the control periods into
            ``SimulationResult.internals``; ``v_track_V``, ``v_sync_V`` and ``saturated``
            fill the result's own arrays), or None for none.
        """


@dataclass(frozen=True, eq=False)
class LawContext:
    """What a law knows about the run before it starts (the argument of ``reset``).

    The engine (:func:`rrr_analysis.simulate`) builds it from the scenario and the nominal
    plant and passes it to :meth:`ControlLaw.reset`; a law reads from it what it needs and
    keeps nothing else of the run.

    Parameters
    ----------
    params : RobotParams
        The nominal robot: the law's model (a mismatched plant differs from it).
    plant_name : {"decoupled", "multibody"}
        The plant's model (the nominal :attr:`plant` is built on first use).
    gear_ratio : float
        Motor shaft angle per joint angle, N [-] (1 on the decoupled plant).
    dt_s : float
        The period at which ``step`` is called [s].
    control_period_s : float
        The period at which results are recorded, ``dt_s * substeps`` [s].
    substeps : int
        ``step`` calls per control period (the setting ``smc_substeps``).
    v_max_V : float
        The amplifier's limit [V]: the engine clips the law's voltages to +/- this.
    trajectory : object
        The scenario's reference trajectory (``sample(t)``, e.g. a
        :class:`~rrr_analysis.trajectories.CircleTrajectory`).
    settings : ControlSettings
        The scenario's controller settings.
    plant_factory : callable, optional
        Builds the nominal plant (used by :attr:`plant`).  Default None (no plant).
    n_steps : int or None, optional
        How many times ``step`` is called in the run (None outside the engine, the
        default): a law that plans over the whole run (a time-varying LQR) reads it.

    Examples
    --------
    A law that keeps its context shows what the engine passes (case 1, decoupled plant,
    10 ms period, 0.05 s):

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> class Spy:
    ...     preview = 0
    ...     def reset(self, context):
    ...         self.context = context
    ...     def step(self, k, t, reference, measurement):
    ...         return np.zeros(3), None
    >>> spy = Spy()
    >>> _ = rrr.simulate(1, spy, duration_s=0.05)
    >>> c = spy.context
    >>> c.plant_name, c.dt_s, c.substeps, c.v_max_V, c.gear_ratio, c.n_steps
    ('decoupled', 0.01, 1, 24.0, 1.0, 5)
    >>> type(c.plant).__name__, c.motor.Kt
    ('DecoupledPlant', 0.0302)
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
        """The nominal :class:`~rrr_analysis.dynamics.Plant`, built on first use.

        The decoupled plant has an exact ``zoh``; :func:`~rrr_analysis.dynamics.linearize`
        works on either plant.
        """
        return self.plant_factory()

    @property
    def motor(self):
        """The nominal motor (:class:`~rrr_analysis.params.Motor`, ``params.motor``)."""
        return self.params.motor


class Reference:
    """The reference at one step, at the motor shafts and in task space.

    A read-only view of one row of the run's sampled reference; the engine builds one per
    step and passes it to :meth:`ControlLaw.step`.  Its attributes, each a
    :class:`numpy.ndarray`:

    - ``theta_m`` (3,): motor shaft angles [rad] (N times the joint angles);
    - ``dtheta_m``, ``ddtheta_m`` (3,): their first and second derivatives [rad/s],
      [rad/s^2];
    - ``pose`` (3,): platform pose (x [m], y [m], phi [rad]) in the base frame;
    - ``pose_dot``, ``pose_ddot`` (3,): its derivatives ([m/s, m/s, rad/s], [m/s^2,
      m/s^2, rad/s^2]);
    - ``preview_<name>`` (preview + 1, 3): the same quantity from this step on, one row
      per law period (the trajectory is sampled past the end of the run, so the preview is
      always full).

    An unknown name raises AttributeError naming the known ones.

    Parameters
    ----------
    arrays : dict
        Name -> the whole run's samples of that quantity, shape (steps + preview + 1, 3),
        units as above.
    i : int
        The step this view shows (a row of ``arrays``).
    n : int
        The law's preview: rows after ``i`` that ``preview_<name>`` includes.

    Examples
    --------
    Laws receive a reference from the engine; one can also be built by hand:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> theta = np.arange(12.0).reshape(4, 3)
    >>> ref = rrr.Reference({"theta_m": theta}, 1, 2)
    >>> ref.theta_m
    array([3., 4., 5.])
    >>> ref.preview_theta_m.shape
    (3, 3)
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
    """What the sensors give at one step, at the motor shafts.

    The engine passes one to :meth:`ControlLaw.step`; the parameters are its attributes.

    Parameters
    ----------
    theta_m : numpy.ndarray
        Motor shaft angles, shape (3,) [rad], unwrapped (N times the joint angles).
    omega_m : numpy.ndarray
        Motor shaft rates, shape (3,) [rad/s].
    current : numpy.ndarray
        Motor currents, shape (3,) [A].
    pose : numpy.ndarray or None, optional
        Platform pose (x [m], y [m], phi [rad]), shape (3,), on the multibody plant; None
        (the default) on the decoupled plant, whose pose is not measured.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> m = rrr.Measurement(np.zeros(3), np.ones(3), np.full(3, 0.5))
    >>> m.omega_m, m.pose
    (array([1., 1., 1.]), None)
    """

    __slots__ = ("theta_m", "omega_m", "current", "pose")

    def __init__(self, theta_m, omega_m, current, pose=None):
        self.theta_m, self.omega_m, self.current, self.pose = theta_m, omega_m, current, pose

    def __repr__(self):
        return (f"Measurement(theta_m={self.theta_m!r}, omega_m={self.omega_m!r}, "
                f"current={self.current!r}, pose={self.pose!r})")
