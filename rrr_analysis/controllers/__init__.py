"""Control laws: the paper's three controllers, a registry of law factories, and the
settings every law reads.

The engine drives any :class:`~rrr_analysis.controllers.law.ControlLaw`; the registry turns
a name into one::

    law = make_law("SYNC2", ControlSettings())     # or make_law("SYNC2", {"smc": {"K": 20}})
    register_law("MYLAW", lambda settings: MyLaw(settings))

The paper's controllers are also available one control period at a time, without the
engine (the form the laws are built on)::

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
import functools
from dataclasses import dataclass, field

import numpy as np

from ..params import Motor
from .anfis import ANFIS, ANFISSettings, FuzzyPD, FuzzySettings
from .law import ControlLaw, LawContext, Measurement, Reference
from .lqr import LQRLaw
from .mpc import MPCLaw
from .nmpc import NMPCLaw
from .open_loop import OpenLoopLaw
from .optimal_settings import LQRSettings, MPCSettings, NMPCSettings
from .pidnn import PIDNN, PIDNNSettings
from .smc import SMC, SMCSettings
from .tvlqr import ScheduledLQRLaw

__all__ = ["CONTROLLERS", "Controller", "make_controller", "SMCSettings", "PIDNNSettings",
           "FuzzySettings", "ANFISSettings", "LQRSettings", "MPCSettings", "NMPCSettings",
           "default_settings", "SETTINGS_CLASSES",
           "ControlSettings", "ControlLaw", "LawContext", "Reference", "Measurement",
           "PaperLaw", "SymbolicLaw", "LAWS", "make_law", "register_law", "OpenLoopLaw",
           "LQRLaw", "ScheduledLQRLaw", "MPCLaw", "NMPCLaw"]

#: names of the paper's three controllers (:class:`PaperLaw`, :func:`make_controller`):
#: NONSYNC (SMC of eq. 12), SYNC1 (fuzzy PD + ANFIS), SYNC2 (SMC + PIDNNC, eqs. 13-34)
CONTROLLERS = ("NONSYNC", "SYNC1", "SYNC2")

SETTINGS_CLASSES = {"smc": SMCSettings, "pidnn": PIDNNSettings, "fuzzy": FuzzySettings,
                    "anfis": ANFISSettings, "lqr": LQRSettings, "mpc": MPCSettings,
                    "nmpc": NMPCSettings}


def default_settings(overrides: dict | None = None) -> dict:
    """Every controller setting with its default and ``overrides`` merged in, as a nested dict.

    This is what a run actually used (the ``control`` table of a result's settings): one
    dict per settings group (``smc``, ``pidnn``, ``fuzzy``, ``anfis``, ``lqr``, ``mpc``,
    ``nmpc``; fields as in :class:`~rrr_analysis.controllers.smc.SMCSettings`,
    :class:`LQRSettings`, ...) and the amplifier limit ``v_max_V`` [V].  Each overridden
    group is checked by its settings class.

    Parameters
    ----------
    overrides : dict or None, optional
        Group name -> dict of the settings to change, and/or ``"v_max_V"`` -> a number
        (not checked here: :meth:`ControlSettings.from_dict` checks it).  Default None:
        the paper's defaults.

    Returns
    -------
    dict
        Group name -> {setting: value}, plus ``"v_max_V"`` [V]; a fresh copy (editing it
        changes no default).

    Raises
    ------
    ValueError
        For an unknown group or setting, a group that is not a dict, or a value its
        settings class rejects.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> s = rrr.default_settings({"smc": {"K": 20.0}})
    >>> s["smc"]
    {'K': 20.0, 'C': 2.0, 'didt': 'neglect', 'switching_gain': 0.0, 'boundary_layer': 0.05}
    >>> s["v_max_V"], s["pidnn"]["learning"]
    (24.0, True)
    >>> rrr.default_settings({"smc": {"Q": 1.0}})
    Traceback (most recent call last):
    ...
    ValueError: unknown smc setting(s) ['Q'] (known: C, K, boundary_layer, didt, switching_gain)
    """
    out = {name: dict(values) for name, values in _defaults().items()}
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
            out[group] = _fields(_build(group, {**out[group], **values}))
    return out


def _fields(settings) -> dict:
    """A settings object's fields as a dict: :func:`dataclasses.asdict` of these flat
    classes (numbers, strings, tuples), a study's thousands of draws at a tenth of its
    cost."""
    return {name: list(v) if isinstance(v := getattr(settings, name), list) else v
            for name in _field_names(type(settings))}


@functools.cache
def _field_names(cls) -> tuple:
    return tuple(f.name for f in dataclasses.fields(cls))


@functools.lru_cache(maxsize=1)
def _defaults() -> dict:
    """Every settings class's defaults (read-only: callers copy)."""
    return {name: _fields(cls()) for name, cls in SETTINGS_CLASSES.items()}


class Controller:
    """A tracking law plus an optional synchronization law, with voltage saturation.

    Built by :func:`make_controller` (see there for an example); :class:`PaperLaw` wraps
    one for the engine.

    Parameters
    ----------
    name : str
        The controller's name (:data:`CONTROLLERS`).
    tracking : object
        The tracking law (SMC of eq. (12), or the fuzzy PD of SYNC1): its
        ``voltage(theta_r, dtheta_r, ddtheta_r, theta, omega, current)`` gives the
        tracking voltages (3,) [V] and the SMC's sliding surface (3,) [rad/s] (the
        fuzzy PD: the shaft angle error [rad]).
    sync : object or None
        The synchronization law (PIDNNC or ANFIS), or None (NONSYNC).
    v_max_V : float
        The saturation limit [V]: voltages are clipped to +/- this.
    gear_ratio : float, optional
        Motor shaft angle per joint angle, N [-].  Default 1.0.
    """

    def __init__(self, name, tracking, sync, v_max_V, gear_ratio=1.0):
        self.name, self.tracking, self.sync, self.v_max = name, tracking, sync, v_max_V
        self.gear_ratio = gear_ratio

    def reset(self):
        """Clear the laws' state (the SMC's last current, the network's weights)."""
        self.tracking.reset()
        if self.sync is not None:
            self.sync.reset()

    @property
    def guard_hits(self) -> dict:
        """Counts of the synchronization law's guards so far (empty without one)."""
        return dict(self.sync.guard_hits) if self.sync is not None else {}

    def sync_voltage(self, theta_r, theta):
        """The synchronization law's voltage and record for one control period.

        Synchronization is between the joints: it reads joint errors (motor shaft errors /
        N) and its voltage is scaled by N.  Advances the sync law's state.

        Parameters
        ----------
        theta_r : numpy.ndarray
            Reference motor shaft angles, shape (3,) [rad].
        theta : numpy.ndarray
            Measured motor shaft angles, shape (3,) [rad].

        Returns
        -------
        v_sync : numpy.ndarray
            Synchronization voltages, shape (3,) [V] (zeros without a sync law).
        record : dict, list or None
            The sync law's record of this period (None without a sync law).
        """
        if self.sync is None:
            return np.zeros(3), None
        v_sync, record = self.sync.step((theta_r - theta) / self.gear_ratio)
        return v_sync * self.gear_ratio, record

    def step(self, theta_r, dtheta_r, ddtheta_r, theta, omega, current, sync=None):
        """One control period, or one tracking update with a held sync voltage (multirate).

        Parameters
        ----------
        theta_r : numpy.ndarray
            Reference motor shaft angles, shape (3,) [rad].
        dtheta_r : numpy.ndarray
            Reference motor shaft rates, shape (3,) [rad/s].
        ddtheta_r : numpy.ndarray
            Reference motor shaft accelerations, shape (3,) [rad/s^2].
        theta : numpy.ndarray
            Measured motor shaft angles, shape (3,) [rad].
        omega : numpy.ndarray
            Measured motor shaft rates, shape (3,) [rad/s].
        current : numpy.ndarray
            Measured motor currents, shape (3,) [A].
        sync : tuple or None, optional
            ``(v_sync, record)`` from :meth:`sync_voltage`, held over the tracking
            updates of one control period; None (the default) runs the sync law now.

        Returns
        -------
        voltage : numpy.ndarray
            The tracking plus sync voltages clipped to +/- ``v_max_V``, shape (3,) [V].
        parts : dict
            ``v_track_V`` (3,) [V], ``surface`` (the SMC's sliding surface (3,)
            [rad/s]; the fuzzy PD's shaft angle error [rad]),
            ``saturated`` (3,) bool, and with a sync law ``v_sync_V`` (3,) [V] and its
            ``record``.
        """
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
        if self.sync is not None and saturated.any():
            self.sync.anti_windup(v, saturated)  # the sync law's own business
        parts["saturated"] = saturated
        return np.minimum(np.maximum(v, -self.v_max), self.v_max), parts


def _build(kind, overrides):
    cls = SETTINGS_CLASSES[kind]
    data = dict(overrides or {})
    known = set(_field_names(cls))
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
    """Build ``NONSYNC``, ``SYNC1`` or ``SYNC2`` for the nominal ``motor``, to step by hand.

    The paper's controllers one control period at a time, without the engine (the form
    :class:`PaperLaw` is built on).  References and measurements are at the motor shaft;
    with a gear ratio N the fuzzy and synchronization laws read joint errors (shaft errors
    / N) and their voltages are scaled by N, so their settings mean the same on every
    plant.  The returned controller's ``step(theta_r, dtheta_r, ddtheta_r, theta, omega,
    current)`` takes six arrays of shape (3,) (reference angle [rad], rate [rad/s] and
    acceleration [rad/s^2]; measured angle [rad], rate [rad/s], current [A]) and returns
    the saturated voltages (3,) [V] and a dict of parts (``v_track_V``, ``surface`` (the
    SMC's sigma of eq. 7 [rad/s]; for SYNC1 the shaft angle error [rad]), ``saturated``,
    and with a sync law ``v_sync_V`` and its ``record``).  It keeps the sync law's state
    between calls; ``reset()`` clears it.

    Parameters
    ----------
    name : {"NONSYNC", "SYNC1", "SYNC2"}
        Which controller (:data:`CONTROLLERS`).
    motor : Motor
        The nominal motor the law is designed on (e.g. ``RobotParams().motor``).
    dt_s : float
        Control period [s] (the SMC's di/dt backward difference uses it).
    settings : dict or None, optional
        Nested overrides of :func:`default_settings`, e.g. ``{"smc": {"K": 20.0},
        "pidnn": {"eps_max": 0.1}, "v_max_V": 12.0}``.  Default None: the paper's values,
        24 V limit.
    gear_ratio : float, optional
        Motor shaft angle per joint angle, N [-].  Default 1.0 (the decoupled plant).

    Returns
    -------
    Controller
        The tracking law (SMC or fuzzy PD), the optional synchronization law (PIDNNC or
        ANFIS) and the saturation at +/- ``v_max_V``.

    Raises
    ------
    ValueError
        For an unknown name or settings group, a non-positive ``dt_s`` or ``v_max_V``, or
        a setting its settings class rejects.

    Examples
    --------
    One period of NONSYNC with a 0.1 rad error on the first motor, at rest:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> motor = rrr.RobotParams().motor
    >>> ctrl = rrr.make_controller("NONSYNC", motor, dt_s=0.01)
    >>> z = np.zeros(3)
    >>> v, parts = ctrl.step(np.array([0.1, 0.0, 0.0]), z, z, z, z, z)
    >>> print(np.round(v * 1e3, 4))  # mV
    [0.2804 0.     0.    ]
    >>> parts["surface"]  # sigma = e' + C e, rad/s
    array([0.2, 0. , 0. ])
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


# -- the settings of every law, typed ---------------------------------------------------------

@dataclass(frozen=True)
class ControlSettings:
    """Every controller setting of a scenario: the amplifier's limit and one object per law part.

    The defaults are the paper's (see ``rrr-report --list-settings``).  Frozen: change a
    copy with :func:`dataclasses.replace`, or build one from overrides with
    :meth:`from_dict`.  A scenario's ``control`` table is one of these; every registered
    law factory takes one (:func:`make_law`).

    Parameters
    ----------
    v_max_V : float, optional
        The amplifier's limit [V]: voltages saturate at +/- this.  Default 24.0.
    smc : SMCSettings, optional
        The sliding-mode tracking law of eq. (12) (NONSYNC, SYNC2).
    pidnn : PIDNNSettings, optional
        The PIDNN synchronization controller of eqs. (13)-(34) (SYNC2).
    fuzzy : FuzzySettings, optional
        The fuzzy PD tracking law (SYNC1).
    anfis : ANFISSettings, optional
        The ANFIS synchronization law (SYNC1).
    lqr : LQRSettings, optional
        The quadratic cost of LQR, SYNC-LQR, MPC and SYNC-MPC.
    mpc : MPCSettings, optional
        The linear MPC (MPC, SYNC-MPC).
    nmpc : NMPCSettings, optional
        The nonlinear MPC (NMPC).

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> s = rrr.ControlSettings.from_dict({"smc": {"K": 20.0}, "v_max_V": 12})
    >>> s.smc.K, s.smc.C, s.v_max_V
    (20.0, 2.0, 12.0)
    >>> rrr.ControlSettings.from_dict(s.to_dict()) == s
    True
    """

    v_max_V: float = 24.0
    smc: SMCSettings = field(default_factory=SMCSettings)
    pidnn: PIDNNSettings = field(default_factory=PIDNNSettings)
    fuzzy: FuzzySettings = field(default_factory=FuzzySettings)
    anfis: ANFISSettings = field(default_factory=ANFISSettings)
    lqr: LQRSettings = field(default_factory=LQRSettings)
    mpc: MPCSettings = field(default_factory=MPCSettings)
    nmpc: NMPCSettings = field(default_factory=NMPCSettings)

    def to_dict(self) -> dict:
        """Every setting as a nested dict (the form of :func:`default_settings`).

        Returns
        -------
        dict
            ``"v_max_V"`` [V] and one {setting: value} dict per group; :meth:`from_dict`
            of it gives back an equal object.
        """
        out = {name: _fields(getattr(self, name)) for name in SETTINGS_CLASSES}
        return {"v_max_V": self.v_max_V, **out}

    @classmethod
    def from_dict(cls, data: dict | None) -> ControlSettings:
        """From a nested dict of overrides of the defaults (checked by the settings classes).

        Parameters
        ----------
        data : dict or None
            Group name -> {setting: value}, and/or ``"v_max_V"`` [V] (the form of
            :func:`default_settings`; missing entries keep their defaults).  None: all
            defaults.

        Returns
        -------
        ControlSettings
            The defaults with ``data`` applied.

        Raises
        ------
        ValueError
            For an unknown group or setting, a value its settings class rejects, or a
            ``v_max_V`` that is not a positive number.
        """
        full = default_settings(data)
        v_max = full["v_max_V"]
        if isinstance(v_max, bool) or not (isinstance(v_max, (int, float)) and v_max > 0):
            raise ValueError(f"v_max_V = {v_max!r}: must be a positive number of volts")
        return cls(v_max_V=float(v_max),
                   **{name: _build(name, full[name]) for name in SETTINGS_CLASSES})


# -- the paper's controllers as laws ------------------------------------------------------------

class PaperLaw:
    """``NONSYNC``, ``SYNC1`` or ``SYNC2`` through the :class:`ControlLaw` protocol.

    The synchronization law runs once per control period and its voltage is held while the
    tracking law runs every law period (multirate, ``smc_substeps`` > 1).  Records per
    control period: ``v_track_V``, ``v_sync_V``, ``saturated``, and the synchronization
    law's internals (for SYNC2 the PIDNNC's eta, p, q, S, V2, ... and the realized
    dV2 = V2(t+1) - V2(t); for SYNC1 the ANFIS's eps and u_sync_V).  With
    ``engine="auto"`` :func:`rrr_analysis.simulate` runs it as one compiled loop
    (:meth:`symbolic`), bitwise equal to the step-by-step run.

    Parameters
    ----------
    name : {"NONSYNC", "SYNC1", "SYNC2"}
        Which of the paper's controllers (:data:`CONTROLLERS`).
    settings : ControlSettings or None, optional
        Its settings (the amplifier limit comes from the run's context instead).  Default
        None: the paper's values.

    Attributes
    ----------
    preview : int
        0: the law reads no reference samples ahead.
    name : str
        The controller's name.
    settings : ControlSettings
        The settings it is built with at every :meth:`reset`.
    controller : Controller or None
        The controller of the current run (:func:`make_controller`), None before the first
        :meth:`reset`.

    Raises
    ------
    ValueError
        For a name not in :data:`CONTROLLERS`.

    Examples
    --------
    SYNC2 on case 1 for 0.5 s, and the guards of its learning rate that fired (step by
    step here; the default ``engine="auto"`` first compiles the loop, about a second, and
    gives bitwise the same result):

    >>> import rrr_analysis as rrr
    >>> law = rrr.PaperLaw("SYNC2")
    >>> result = rrr.simulate(1, law, duration_s=0.5, engine="python")
    >>> print(f"{result.metrics()['final_platform_error_mm']:.2f} mm")
    21.24 mm
    >>> result.internals["eta"].shape  # (control periods, actuators)
    (50, 3)
    >>> sorted(law.guard_hits)
    ['du_small', 'eta_clipped', 'q_small', 'w_small']
    """

    preview = 0

    def __init__(self, name: str, settings: ControlSettings | None = None):
        if name not in CONTROLLERS:
            raise ValueError(f"controller {name!r}: unknown (choose from "
                             f"{', '.join(CONTROLLERS)})")
        self.name = name
        self.settings = settings if settings is not None else ControlSettings()
        self.controller = None
        self._compiled_guard_hits = None

    def __repr__(self):
        return f"PaperLaw({self.name!r})"

    def reset(self, context: LawContext):
        """Build a fresh controller for the run (all learning state cleared).

        Parameters
        ----------
        context : LawContext
            The run: nominal motor, law period ``dt_s`` [s], amplifier limit ``v_max_V``
            [V], gear ratio and ``substeps``.
        """
        overrides = {**self.settings.to_dict(), "v_max_V": context.v_max_V}
        self.controller = make_controller(self.name, context.motor, context.dt_s, overrides,
                                          gear_ratio=context.gear_ratio)
        self._substeps = context.substeps
        self._sync = None
        self._compiled_guard_hits = None

    @property
    def guard_hits(self) -> dict:
        """How often each guard of the synchronization law's learning rate fired in the run.

        For SYNC2 the PIDNNC's counts (``w_small``: a weight replaced by +/- w_min,
        ``q_small``, ``du_small``, ``eta_clipped``; per step and actuator), from the
        compiled loop or the Python steps alike; empty for NONSYNC, SYNC1 and before a run.
        """
        if self._compiled_guard_hits is not None:
            return dict(self._compiled_guard_hits)
        return self.controller.guard_hits if self.controller is not None else {}

    def step(self, k, t, reference, measurement):
        """One law period: the sync voltage is updated every control period, then held.

        Parameters
        ----------
        k : int
            Index of the law period (the sync law runs when ``k % substeps == 0``).
        t : float
            Time of the step [s] (not used: the laws are time-invariant).
        reference : Reference
            The reference at this step (``theta_m`` [rad], ``dtheta_m`` [rad/s],
            ``ddtheta_m`` [rad/s^2] are read).
        measurement : Measurement
            The measured ``theta_m`` [rad], ``omega_m`` [rad/s] and ``current`` [A].

        Returns
        -------
        voltage : numpy.ndarray
            Saturated motor voltages, shape (3,) [V].
        record : dict
            ``v_track_V``, ``saturated`` and, with a sync law, ``v_sync_V`` and its
            internals (the PIDNNC's packed row ``pidnn_row``, unpacked by :meth:`finish`).
        """
        ctrl = self.controller
        if k % self._substeps == 0:  # the sync law once per control period, then held
            self._sync = ctrl.sync_voltage(reference.theta_m, measurement.theta_m)
        v, parts = ctrl.step(reference.theta_m, reference.dtheta_m, reference.ddtheta_m,
                             measurement.theta_m, measurement.omega_m, measurement.current,
                             sync=self._sync)
        record = {"v_track_V": parts["v_track_V"], "saturated": parts["saturated"]}
        if ctrl.sync is not None:
            record["v_sync_V"] = parts["v_sync_V"]
            if isinstance(ctrl.sync, PIDNN):
                record["pidnn_row"] = parts["record"]
            else:
                record.update(parts["record"])
        return v, record

    def symbolic(self, context: LawContext):
        """The law as one CasADi step for the engine's compiled loop, or None.

        NONSYNC and SYNC2 (every SMC and PIDNNC setting; see
        :mod:`rrr_analysis.controllers.symbolic`): the same arithmetic in the same order as
        the Python law, so the compiled loop gives the Python steps' results.  SYNC1
        (every fuzzy and ANFIS setting; see :mod:`rrr_analysis.controllers.symbolic_anfis`)
        likewise, numpy's summation order and numpy's exp included.

        Parameters
        ----------
        context : LawContext
            The run (nominal motor, ``dt_s`` [s], ``v_max_V`` [V], gear ratio,
            ``substeps``).

        Returns
        -------
        SymbolicLaw or None
            The step's builder, structure key, initial state, constants and record
            layout; None for a multirate run (``substeps`` > 1, run step by step) and for
            a subclass that overrides :meth:`step` (its own step is the law, run step by
            step).
        """
        from . import symbolic

        if context.substeps != 1 or type(self).step is not PaperLaw.step:
            return None
        if self.name == "SYNC1":
            return self._symbolic_sync1(context)
        s = self.settings.smc
        smc = SMC(context.motor, s, context.dt_s)
        constants = [smc._gain, smc._w_coeff, smc._di_coeff, s.C, s.K, s.switching_gain,
                     s.boundary_layer, context.dt_s, context.v_max_V]
        structure = (s.didt == "measured", bool(s.switching_gain))
        if self.name == "NONSYNC":
            return SymbolicLaw(build=functools.partial(symbolic.smc_step, *structure),
                               key=("NONSYNC", *structure), state0=np.zeros(4),
                               constants=np.array(constants),
                               records=(("v_track_V", 3), ("saturated", 3)))
        p = self.settings.pidnn
        net = PIDNN(p)
        constants += [net.Kj, net._in_gain, p.eps_min, p.output_gain_V, p.w_min, p.q_min,
                      p.du_min, p.eta_max if p.eta_max is not None else 0.0, p.w_out0,
                      context.gear_ratio, 2.0]
        structure += (p.clip_inputs, p.eta_max is not None, p.learning)
        return SymbolicLaw(build=functools.partial(symbolic.sync2_step, *structure),
                           key=("SYNC2", *structure),
                           state0=np.array([0.0] * 4 + symbolic.pidnn_state0(p)),
                           constants=np.array(constants), records=symbolic.SYNC2_RECORDS)

    def _symbolic_sync1(self, context: LawContext):
        from . import symbolic_anfis as sa

        fz, an = self.settings.fuzzy, self.settings.anfis
        structure = (bool(fz.feedforward), bool(an.lr_premise), sa.NUMPY_EXP)
        fuzzy = FuzzyPD(context.motor, fz, context.gear_ratio)
        return SymbolicLaw(build=functools.partial(sa.sync1_step, *structure),
                           key=("SYNC1", *structure), state0=sa.sync1_state0(an),
                           constants=sa.sync1_constants(fuzzy, an, context.v_max_V),
                           records=sa.SYNC1_RECORDS)

    def finish(self, internals: dict) -> dict:
        """The collected records, with the PIDNNC's rows unpacked into named arrays.

        Called by the engine once after the run; the guard counts of a compiled run are
        summed into :attr:`guard_hits` (and removed from the records), and SYNC1's
        compiled ``eps`` is reshaped to (steps, 3, 2).

        Parameters
        ----------
        internals : dict
            Record name -> array stacked over the control periods (edited in place).

        Returns
        -------
        dict
            ``internals``, for SYNC2 with the PIDNNC's named arrays (``eta``, ``S``,
            ``V2``, ...) and ``realized_dV2`` = diff of ``V2``, shape (steps - 1, 3).
        """
        counts = {key[6:]: int(round(internals.pop(key).sum())) for key in list(internals)
                  if key.startswith("guard_")}
        if counts:
            self._compiled_guard_hits = counts
        eps = internals.get("eps")
        if self.name == "SYNC1" and eps is not None and eps.ndim == 2:  # a compiled run's
            internals["eps"] = eps.reshape(len(eps), 3, 2)  # rows: (k, j) row-major
        rows = internals.pop("pidnn_row", None)
        if rows is not None and len(rows):
            internals.update(PIDNN.unpack(rows))
            internals["realized_dV2"] = np.diff(internals["V2"], axis=0)
        return internals


@dataclass(frozen=True, eq=False)
class SymbolicLaw:
    """A law's step as a CasADi function, for the engine's compiled loop.

    ``build()`` returns ``step(state, reference, measurement, constants) -> (voltage (3),
    state_next, record)``: reference = (theta_m, dtheta_m, ddtheta_m), measurement =
    (theta_m, omega_m, current), each 3 values at the motor shafts; ``record`` stacks the
    ``records`` (name, width) in order.  ``key`` names the structure (one compiled loop per
    key); ``constants`` are the numbers (gains, limits) passed in at run time.
    """

    build: object
    key: tuple
    state0: np.ndarray
    constants: np.ndarray
    records: tuple


#: registered law factories: name -> factory(ControlSettings) -> ControlLaw
LAWS: dict = {name: functools.partial(PaperLaw, name) for name in CONTROLLERS}
LAWS["LQR"] = functools.partial(LQRLaw, sync=False)
LAWS["SYNC-LQR"] = ScheduledLQRLaw  # time-varying along the trajectory on the multibody plant
LAWS["MPC"] = functools.partial(MPCLaw, sync=False)
LAWS["SYNC-MPC"] = functools.partial(MPCLaw, sync=True)
LAWS["NMPC"] = NMPCLaw


# called at import only (for LAWS), where mutmut cannot switch a mutant in
def _register_tuned():  # pragma: no mutate block
    from .tuned import TUNED, TUNED_SUFFIX, tuned_factory

    for name in TUNED:
        LAWS[name + TUNED_SUFFIX] = tuned_factory(name)


def register_law(name: str, factory, *, replace: bool = False):
    """Register ``factory(settings: ControlSettings) -> ControlLaw`` under ``name``.

    A registered name works wherever a controller is named in this Python process:
    :func:`make_law`, :func:`rrr_analysis.simulate`, batches, studies run here and reports
    (whose worker processes are forked from this one).  Other processes (the command line,
    a study's Dask workers) know only what they register themselves, e.g. on importing the
    module that defines the law.  The name must not contain the separators of a list of
    names such as ``--controllers``.

    Parameters
    ----------
    name : str
        The law's name: non-empty, without commas, whitespace or ``=``.
    factory : callable
        ``factory(settings)`` -> a new :class:`ControlLaw`, given the scenario's
        :class:`ControlSettings` (a class whose constructor takes the settings works).
    replace : bool, optional
        Replace a law registered under ``name`` already.  Default False.

    Raises
    ------
    ValueError
        When ``name`` is taken (pass ``replace=True`` to replace it), empty or contains a
        comma, whitespace or ``=``, or ``factory`` is not callable.

    Examples
    --------
    A law that holds the motors at zero volts, by name:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> class ZeroLaw:
    ...     preview = 0
    ...     def __init__(self, settings):
    ...         self.settings = settings
    ...     def reset(self, context):
    ...         pass
    ...     def step(self, k, t, reference, measurement):
    ...         return np.zeros(3), None
    >>> rrr.register_law("ZERO", ZeroLaw)
    >>> result = rrr.simulate(1, "ZERO", duration_s=0.1)
    >>> float(abs(result.voltage).max())
    0.0
    >>> rrr.register_law("ZERO", ZeroLaw)
    Traceback (most recent call last):
    ...
    ValueError: law 'ZERO' is registered already (replace=True replaces it)
    >>> del rrr.LAWS["ZERO"]  # unregister
    """
    if not isinstance(name, str) or not name or any(c in name for c in ", \t\n="):
        raise ValueError(f"law name {name!r}: must be a non-empty string without commas, "
                         "spaces or '=' (it is given in lists such as --controllers)")
    if name in LAWS and not replace:
        raise ValueError(f"law {name!r} is registered already (replace=True replaces it)")
    if not callable(factory):
        raise ValueError(f"law {name!r}: the factory {factory!r} is not callable")
    LAWS[name] = factory


def make_law(name: str, settings=None):
    """The registered law ``name`` (:data:`LAWS`) built with ``settings``.

    Parameters
    ----------
    name : str
        A registered law: ``NONSYNC``, ``SYNC1``, ``SYNC2``, ``LQR``, ``SYNC-LQR``,
        ``MPC``, ``SYNC-MPC``, ``NMPC``, the ``-TUNED`` variants, or one added by
        :func:`register_law`.
    settings : ControlSettings, dict or None, optional
        A :class:`ControlSettings`, a nested dict of overrides of the defaults such as
        ``{"smc": {"K": 20.0}}`` (:meth:`ControlSettings.from_dict`), or None (the
        default) for the paper's values.

    Returns
    -------
    ControlLaw
        A new law object.  Laws keep state between steps: one object serves many runs
        one after another (each starts with ``reset``), not two at once.

    Raises
    ------
    ConfigError
        For an unknown name or a bad setting.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> law = rrr.make_law("SYNC2", {"smc": {"K": 20.0}})
    >>> law, law.settings.smc.K
    (PaperLaw('SYNC2'), 20.0)
    >>> rrr.make_law("PID")
    Traceback (most recent call last):
    ...
    rrr_analysis.errors.ConfigError: controller 'PID': unknown (choose from ...)
    """
    from ..errors import ConfigError

    if name not in LAWS:
        raise ConfigError(f"controller {name!r}: unknown (choose from {', '.join(LAWS)})")
    if not isinstance(settings, ControlSettings):
        try:
            settings = ControlSettings.from_dict(settings)
        except ValueError as exc:
            raise ConfigError(f"control: {exc}") from None
    return LAWS[name](settings)


_register_tuned()
