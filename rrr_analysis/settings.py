"""The one typed description of every run setting, and its validator.

Every setting a case, ``simulate(**overrides)`` or ``rrr-report --set`` accepts is a
:class:`Setting` here, with its type, unit, allowed range and default.  A run's settings
are validated once, before any work, by :func:`validate_settings`; ``rrr-report
--list-settings`` prints :func:`describe_settings`.  The controller settings are read off
the settings dataclasses of :mod:`rrr_analysis.controllers` (their defaults are the
dataclass defaults), with units and ranges from the table below.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

from .controllers.optimal_settings import NLP_SOLVERS, QP_SOLVERS, NMPCSettings
from .errors import ConfigError
from .trajectories import SinusoidDisturbance

__all__ = ["Setting", "SETTINGS", "validate_settings", "describe_settings", "DISTURBANCE_KEYS",
           "MISMATCH_KEYS", "MOTOR_MISMATCH_KEYS", "MASS_MISMATCH_KEYS",
           "TRAJECTORY_SETTINGS"]


@dataclass(frozen=True)
class Setting:
    """One run setting: its key, type, unit, allowed range and default.

    The entries of :data:`SETTINGS` (and of ``TRAJECTORY_SETTINGS``); :meth:`check`
    validates one value, :func:`validate_settings` a whole run's settings.

    Parameters
    ----------
    key : str
        Dotted path (``"control.smc.K"``).
    kind : str
        ``float``, ``int``, ``bool``, ``str``, ``vector3`` (three floats), ``vector2``,
        ``list`` or ``group`` (a table of further settings, or ``null`` for none).
    unit : str
        SI unit, ``""`` when dimensionless.
    default : object
        The value a case starts from (the paper's, where it gives one).
    doc : str
        What the setting means, in a few words (the last column of
        :func:`describe_settings`).
    low : float or None, optional
        Lower bound of the allowed range; None (default) for none [the setting's
        ``unit``].
    high : float or None, optional
        Upper bound of the allowed range (closed); None (default) for none [the
        setting's ``unit``].
    low_open : bool, optional
        Make the lower bound strict (> instead of >=); default False.
    choices : tuple or None, optional
        Allowed values of a ``str``; None (default) for any text.
    optional : bool, optional
        ``null`` (None) is allowed and means "the documented default behaviour"; default
        False.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> s = rrr.SETTINGS["dt_s"]
    >>> s.kind, s.unit, s.default, s.allowed()
    ('float', 's', 0.01, '(0, 1]')
    >>> s.check(0.005)
    0.005
    """

    key: str
    kind: str
    unit: str
    default: object
    doc: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple | None = None
    optional: bool = False

    def allowed(self) -> str:
        """Describe the allowed values in words.

        Returns
        -------
        str
            The choices (``'rk4' | 'cvodes'``), ``true | false``, or the range in interval
            notation (``(0, 1]``, ``whole number in [1, inf)``), with ``or null`` when the
            setting is optional.

        Examples
        --------
        >>> import rrr_analysis as rrr
        >>> rrr.SETTINGS["gear_ratio"].allowed()
        '(0, inf) or null'
        >>> rrr.SETTINGS["plant"].allowed()
        "'decoupled' | 'multibody'"
        """
        if self.choices:
            text = " | ".join(repr(c) for c in self.choices)
        elif self.kind == "bool":
            text = "true | false"
        elif self.kind == "group":
            text = "table"
        elif self.kind == "str":
            text = "text"
        elif self.kind == "list":
            text = "list"
        else:
            lo = "-inf" if self.low is None else f"{self.low:g}"
            hi = "inf" if self.high is None else f"{self.high:g}"
            text = f"{'(' if self.low_open or self.low is None else '['}{lo}, {hi}" \
                   f"{']' if self.high is not None else ')'}"
            if self.kind == "int":
                text = f"whole number in {text}"
            if self.kind in ("vector2", "vector3"):
                text = f"{self.kind[-1]} values in {text}"
        return text + (" or null" if self.optional else "")

    def check(self, value, key=None):
        """Convert ``value`` to the setting's type, checking its type and range.

        Handles the kinds of :data:`SETTINGS` (``float``, ``int``, ``bool``, ``str``,
        ``vector3``); the ``vector2`` and ``list`` trajectory settings are checked by the
        trajectory classes instead, and this method rejects their values.

        Parameters
        ----------
        value : object
            The value to check (as read from TOML or JSON, or given in Python).
        key : str or None, optional
            The key to name in the error message; default the setting's own ``key``.

        Returns
        -------
        object
            The value as a ``float``, ``int``, ``bool``, ``str`` or list of 3 floats (a
            ``vector3``); None for an optional setting given None.

        Raises
        ------
        ConfigError
            When the value does not fit, naming the key and the value.

        Examples
        --------
        >>> import rrr_analysis as rrr
        >>> rrr.SETTINGS["initial_pose"].check((0.5, 0.35, 0))
        [0.5, 0.35, 0.0]
        >>> rrr.SETTINGS["control.smc.K"].check(0)
        Traceback (most recent call last):
        ...
        rrr_analysis.errors.ConfigError: control.smc.K = 0.0: must be > 0
        """
        key = key or self.key
        if value is None:
            if self.optional:
                return None
            raise ConfigError(f"{key} = null: a value is required ({self.allowed()})")
        if self.kind == "vector3":
            if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__") \
                    or len(value) != 3:
                raise ConfigError(f"{key} = {value!r}: expected a list of 3 numbers")
            return [self._scalar(v, f"{key}[{i}]", "float") for i, v in enumerate(value)]
        return self._scalar(value, key, self.kind)

    def _scalar(self, value, key, kind):
        if kind == "bool":
            if not isinstance(value, bool):
                raise ConfigError(f"{key} = {value!r}: expected true or false")
            return value
        if kind == "str":
            if not isinstance(value, str):
                raise ConfigError(f"{key} = {value!r}: expected one of {self.allowed()}")
            if self.choices and value not in self.choices:
                raise ConfigError(f"{key} = {value!r}: unknown (choose from "
                                  f"{', '.join(self.choices)})")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            what = "a whole number" if kind == "int" else "a number"
            raise ConfigError(f"{key} = {value!r}: expected {what}, got "
                              f"{type(value).__name__}")
        if not math.isfinite(value):
            raise ConfigError(f"{key} = {value!r}: must be finite")
        if kind == "int":
            if isinstance(value, float) and not value.is_integer():
                raise ConfigError(f"{key} = {value!r}: expected a whole number")
            value = int(value)
        else:
            value = float(value)
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            raise ConfigError(f"{key} = {value!r}: must be {'>' if self.low_open else '>='} "
                              f"{self.low:g}")
        if self.high is not None and value > self.high:
            raise ConfigError(f"{key} = {value!r}: must be <= {self.high:g}")
        if self.choices and value not in self.choices:
            raise ConfigError(f"{key} = {value!r}: must be one of {self.allowed()}")
        return value


def _s(key, kind, unit, default, doc, **kw):
    return Setting(key, kind, unit, default, doc, **kw)


#: the disturbance group: one sinusoid per actuator plus white noise, at the motor shafts
DISTURBANCE_KEYS = ("amplitudes_Nm", "frequencies_Hz", "phases_rad", "noise_std_Nm")
#: motor parameters that a mismatch may scale (true = factor x nominal)
MOTOR_MISMATCH_KEYS = ("J", "Kt", "Kb", "Ra", "b", "La")
#: masses that a mismatch may scale: the body's mass and, where it is given, its inertia (a
#: uniformly heavier body); the decoupled plant has no links, so only the multibody one feels
#: them, and there each distinct value builds and compiles a plant of its own (the motor
#: parameters are inputs of one compiled plant)
MASS_MISMATCH_KEYS = ("mass_link1", "mass_link2", "mass_platform")
#: plant parameters that a mismatch may scale (true = factor x nominal)
MISMATCH_KEYS = MOTOR_MISMATCH_KEYS + MASS_MISMATCH_KEYS

#: case 2's disturbance: the defaults of the disturbance object itself
_DISTURBANCE = {f.name: list(f.default) for f in dataclasses.fields(SinusoidDisturbance)}

_TOP = [
    _s("dt_s", "float", "s", 0.01, "control period", low=0.0, low_open=True, high=1.0),
    _s("duration_s", "float", "s", 6.0, "length of the run", low=0.0, low_open=True),
    _s("plant", "str", "", "decoupled", "plant model", choices=("decoupled", "multibody")),
    _s("gear_ratio", "float", "", None, "motor shaft angle per joint angle (null: 1 for the "
       "decoupled plant, 130 for the multibody one)", low=0.0, low_open=True, optional=True),
    _s("initial_pose", "vector3", "m, m, rad", [0.5, 0.35, 0.0], "platform pose at rest at "
       "t = 0"),
    _s("seed", "int", "", 0, "seed of the disturbance noise", low=0),
    _s("disturbance", "group", "", None, "load torques at the motor shafts (null: none; a "
       "table starts from case 2's values)", optional=True),
    _s("disturbance.amplitudes_Nm", "vector3", "N m", _DISTURBANCE["amplitudes_Nm"],
       "sinusoid amplitude per actuator"),
    _s("disturbance.frequencies_Hz", "vector3", "Hz", _DISTURBANCE["frequencies_Hz"],
       "sinusoid frequency per actuator (cycles per second)", low=0.0),
    _s("disturbance.phases_rad", "vector3", "rad", _DISTURBANCE["phases_rad"],
       "sinusoid phase"),
    _s("disturbance.noise_std_Nm", "vector3", "N m", _DISTURBANCE["noise_std_Nm"],
       "standard deviation of the white noise per control period", low=0.0),
    _s("mismatch", "group", "", None, "true plant parameters as factors of the controller's "
       "nominal ones (null: none)", optional=True),
    *[_s(f"mismatch.{k}", "float", "", 1.0, f"true {k} / nominal {k}", low=0.0, low_open=True)
      for k in MOTOR_MISMATCH_KEYS],
    *[_s(f"mismatch.{k}", "float", "", 1.0, f"true / nominal {k[5:]} mass (and inertia, where "
         "given; multibody plant only)", low=0.0, low_open=True) for k in MASS_MISMATCH_KEYS],
    _s("integrator", "str", "", "rk4", "multibody plant: compiled fixed-step RK4, or CVODES "
       "(BDF, for checking); the decoupled plant is always stepped exactly (ZOH)",
       choices=("rk4", "cvodes")),
    _s("substeps", "int", "", None, "RK4 substeps per tracking-law period (null: 0.5 ms "
       "substeps)", low=1, optional=True),
    _s("smc_substeps", "int", "", 1, "tracking-law updates per control period (multirate)",
       low=1),
    _s("control", "group", "", {}, "controller settings (below)"),
    _s("control.v_max_V", "float", "V", 24.0, "voltage saturation", low=0.0, low_open=True),
]

#: units and ranges of the controller settings: (unit, low, low_open, high, choices)
_CONTROL_META = {
    "smc.K": ("1/s", 0.0, True, None, None),
    "smc.C": ("1/s", 0.0, True, None, None),
    "smc.didt": ("", None, False, None, ("neglect", "measured")),
    "smc.switching_gain": ("rad/s^2", 0.0, False, None, None),
    "smc.boundary_layer": ("rad/s", 0.0, True, None, None),
    "pidnn.eps_min": ("rad", None, False, None, None),
    "pidnn.eps_max": ("rad", None, False, None, None),
    "pidnn.output_gain_V": ("V", 0.0, False, None, None),
    "pidnn.w_min": ("", 0.0, True, None, None),
    "pidnn.q_min": ("", 0.0, True, None, None),
    "pidnn.du_min": ("V", 0.0, True, None, None),
    "pidnn.sign0": ("", None, False, None, (-1, 1)),
    "pidnn.eta_max": ("", 0.0, True, None, None),
    "fuzzy.e_scale": ("rad", 0.0, True, None, None),
    "fuzzy.de_scale": ("rad/s", 0.0, True, None, None),
    "fuzzy.bandwidth": ("1/s", 0.0, True, None, None),
    "fuzzy.gain_V": ("V", 0.0, False, None, None),
    "anfis.eps_scale": ("rad", 0.0, True, None, None),
    "anfis.sigma": ("", 0.0, True, None, None),
    "anfis.gain_V": ("V", 0.0, False, None, None),
    "anfis.lr_consequent": ("", 0.0, False, None, None),
    "anfis.lr_premise": ("", 0.0, False, None, None),
    "lqr.q_angle": ("1/rad^2", 0.0, True, None, None),
    "lqr.q_rate": ("s^2/rad^2", 0.0, False, None, None),
    "lqr.q_current": ("1/A^2", 0.0, False, None, None),
    "lqr.q_integral": ("1/(rad^2 s^2)", 0.0, False, None, None),
    "lqr.r_voltage": ("1/V^2", 0.0, True, None, None),
    "lqr.sync_weight": ("1/rad^2", 0.0, False, None, None),
    "mpc.horizon": ("", 1, False, None, None),
    "mpc.solver": ("", None, False, None, QP_SOLVERS),
    "mpc.terminal": ("", None, False, None, ("riccati", "none")),
    "mpc.max_iter": ("", 1, False, None, None),
    "nmpc.horizon": ("", 1, False, None, None),
    "nmpc.solver": ("", None, False, None, NLP_SOLVERS),
    "nmpc.max_iter": ("", 1, False, None, None),
    "nmpc.qp_solver": ("", None, False, None, NMPCSettings.QP_SOLVERS),
    "nmpc.model_substeps": ("", 1, False, None, None),
}


_CONTROL_DOCS = {
    'smc.K': 'reaching gain of eq. (8)',
    'smc.C': 'slope of the sliding surface, eq. (7)',
    'smc.didt': 'the di/dt term of eq. (12): dropped, or the measured current differenced',
    'smc.switching_gain': 'gain of the optional boundary-layer switching term (0: off)',
    'smc.boundary_layer': "width of the switching term's boundary layer in sigma",
    'pidnn.eps_min': 'lower end of the joint sync-error range mapped onto [-1, 1] (eq. 16)',
    'pidnn.eps_max': 'upper end of that range',
    'pidnn.w_hidden0': 'initial hidden weights w_ij',
    'pidnn.w_out0': 'initial (fixed) output weights w_i',
    'pidnn.output_gain_V': 'volts per unit of network output (the paper gives no unit)',
    'pidnn.clip_inputs': 'clip the network inputs to [-1, 1]',
    'pidnn.w_min': 'guard: smallest |w_ij| divided by',
    'pidnn.q_min': 'guard: smallest |q| of eq. (34) divided by',
    'pidnn.du_min': 'guard: smallest |du| in sgn(dy/du)',
    'pidnn.sign0': 'initial sgn(dy/du), +1 or -1',
    'pidnn.eta_max': 'optional bound on |eta| (null: eq. (34) as printed)',
    'pidnn.learning': 'learn the hidden weights (false: eta = 0, the initial network)',
    'fuzzy.e_scale': "joint error at which the fuzzy PD's rule base saturates",
    'fuzzy.de_scale': 'joint-rate error at which it saturates',
    'fuzzy.bandwidth': 'bandwidth lambda of the fuzzy PD',
    'fuzzy.gain_V': 'output gain (null: 2 lambda e_scale Kb)',
    'fuzzy.feedforward': "back-EMF feedforward Kb theta_r'",
    'anfis.eps_scale': 'sync error that normalizes the ANFIS inputs, at the joints',
    'anfis.sigma': 'initial width of the Gaussian memberships (normalized)',
    'anfis.gain_V': 'volts per unit of ANFIS output',
    'anfis.lr_consequent': 'learning rate of the consequent parameters',
    'anfis.lr_premise': 'learning rate of the premise parameters',
    'lqr.q_angle': 'LQR/MPC weight on the joint angle error squared',
    'lqr.q_rate': 'LQR/MPC weight on the joint rate error squared',
    'lqr.q_current': 'LQR/MPC weight on the motor current error squared',
    'lqr.q_integral': 'LQR/MPC weight on the integrated joint error squared',
    'lqr.r_voltage': 'LQR/MPC weight on the voltage about its feedforward squared',
    'lqr.sync_weight': 'SYNC-LQR/SYNC-MPC weight on each (e_i - e_j)^2 at the joints',
    'lqr.anti_windup': 'stop integrating while the voltage saturates that way',
    'mpc.horizon': 'linear MPC prediction horizon, control periods',
    'mpc.solver': "linear MPC's QP solver (CasADi conic)",
    'mpc.terminal': "terminal cost: the LQR's Riccati solution, or none",
    'mpc.current_limit': "constrain the predicted currents to the motor's i_max_A",
    'mpc.max_iter': "iteration limit of the MPC's QP solver",
    'mpc.condensed': 'linear MPC QP in the inputs alone (dense), else states and inputs',
    'mpc.model_defect': "predict the reference's defect from the preview",
    'nmpc.horizon': 'nonlinear MPC prediction horizon, control periods',
    'nmpc.solver': "NLP solver of the NMPC's full solve (rti false)",
    'nmpc.rti': 'real-time iteration: one SQP iteration per sample',
    'nmpc.max_iter': 'NMPC iteration limit when rti is false',
    'nmpc.qp_solver': "QP solver of the NMPC's real-time iteration (CasADi conic)",
    'nmpc.model_substeps': 'RK4 substeps per period of the multibody prediction model '
                           "(null: the simulator's)",
}


def _control_settings():
    from .controllers import SETTINGS_CLASSES

    out = []
    for group, cls in SETTINGS_CLASSES.items():
        out.append(_s(f"control.{group}", "group", "", {}, (cls.__doc__ or "").split("\n")[0]))
        for f in dataclasses.fields(cls):
            ann = str(f.type).replace(" ", "")
            optional = ann.endswith("|None") or ann.startswith("Optional")
            kind = ann.replace("|None", "").replace("Optional[", "").rstrip("]")
            unit, low, low_open, high, choices = _CONTROL_META.get(
                f"{group}.{f.name}", ("", None, False, None, None))
            doc = _CONTROL_DOCS.get(f"{group}.{f.name}", f.name.replace("_", " "))
            out.append(_s(f"control.{group}.{f.name}", kind, unit, f.default, doc,
                          low=low, low_open=low_open, high=high, choices=choices,
                          optional=optional))
    return out


def _all():
    return {s.key: s for s in _TOP + _control_settings()}


#: every run setting (top level, disturbance, mismatch and controller settings) by dotted
#: key, such as ``"dt_s"`` or ``"control.smc.K"``: a :class:`Setting` with its unit and range
SETTINGS: dict[str, Setting] = _all()


@functools.cache
def _children(prefix):
    """The settings directly under ``prefix`` by name (read-only: shared by every call)."""
    n = prefix.count(".")  # prefix is "" or ends with a dot
    return {k.split(".")[n]: s for k, s in SETTINGS.items()
            if k.startswith(prefix) and k.count(".") == n}


def _check_group(prefix, data, label):
    """Validate the table ``data`` of the group ``prefix`` ('' for the top level)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{label} = {data!r}: expected a table of settings")
    known = _children(prefix + "." if prefix else "")
    out = {}
    for name, value in data.items():
        key = f"{prefix}.{name}" if prefix else str(name)
        if name not in known:
            raise ConfigError(f"unknown setting {key!r} = {value!r} (known: "
                              f"{', '.join((prefix + '.' if prefix else '') + k for k in known)})")
        s = known[name]
        if s.kind == "group":
            out[name] = None if value is None and s.optional else _check_group(key, value, key)
        else:
            out[name] = s.check(value, key)
    return out


def validate_settings(settings: dict) -> dict:
    """Check a run's settings and return a checked copy.

    Every key must be known (:data:`SETTINGS`), every value of its type and in its range,
    and the cross-setting rules of the controllers must hold (``eps_min < eps_max``, ...).
    A ``disturbance`` table is completed with case 2's values; an empty ``mismatch`` table
    becomes None.

    Parameters
    ----------
    settings : dict
        The run's settings: every top-level key of :data:`SETTINGS` (``dt_s``,
        ``duration_s``, ``plant``, ...), with nested tables for ``disturbance``,
        ``mismatch`` and ``control``; values in the units of :func:`describe_settings`.

    Returns
    -------
    dict
        A new dict of the converted values (floats, ints, lists); the input is not
        modified.

    Raises
    ------
    ConfigError
        Naming the first offending key and its value: an unknown or missing key, a value
        of the wrong type or out of range, or a broken cross-setting rule.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> case = rrr.get_case("1")
    >>> checked = rrr.validate_settings({**case.settings, "dt_s": 0.005})
    >>> checked["dt_s"], checked["plant"]
    (0.005, 'decoupled')
    >>> rrr.validate_settings({**case.settings, "dt": 0.005})
    Traceback (most recent call last):
    ...
    rrr_analysis.errors.ConfigError: unknown setting 'dt' = 0.005 (known: dt_s, ...)
    """
    out = _check_group("", settings, "settings")
    missing = [k for k in _children("") if k not in out]
    if missing:
        raise ConfigError(f"settings: missing {', '.join(missing)}")
    d = out.get("disturbance")
    if d is not None:
        defaults = {k: SETTINGS[f"disturbance.{k}"].default for k in DISTURBANCE_KEYS}
        out["disturbance"] = {**defaults, **d}
    if out.get("mismatch") is not None and not out["mismatch"]:
        out["mismatch"] = None
    # cross-setting rules of the controllers (eps_min < eps_max, ...): build them once
    from .controllers import default_settings

    try:
        default_settings(out.get("control") or {})
    except ValueError as exc:
        raise ConfigError(f"control: {exc}") from None
    return out


#: the reference trajectory's settings (a scenario's ``trajectory``; validated by the
#: trajectory classes themselves): one table, whose ``kind`` picks the fields
TRAJECTORY_SETTINGS = [
    _s("trajectory.kind", "str", "", "circle", "the reference: the paper's circle, samples "
       "through a C2 spline, or a rest-to-rest quintic (change it with the whole table)",
       choices=("circle", "sampled", "quintic")),
    _s("trajectory.centre_m", "vector2", "m", [0.5, 0.35], "circle: centre (x, y)"),
    _s("trajectory.radius_m", "float", "m", 0.03, "circle: radius", low=0.0),
    _s("trajectory.omega_rad_s", "float", "rad/s", 1.0471975511965976,
       "circle: angular speed (pi/3)"),
    _s("trajectory.phi_rad", "float", "rad", 0.0, "circle: platform orientation"),
    _s("trajectory.csv", "str", "", None, "sampled: a CSV file t,x,y,phi (s, m, m, rad)",
       optional=True),
    _s("trajectory.t_s", "list", "s", None, "sampled: sample times (instead of csv)",
       optional=True),
    _s("trajectory.poses", "list", "m, m, rad", None, "sampled: poses at t_s", optional=True),
    _s("trajectory.start", "vector3", "m, m, rad", None, "quintic: start pose", optional=True),
    _s("trajectory.goal", "vector3", "m, m, rad", None, "quintic: goal pose", optional=True),
    _s("trajectory.duration_s", "float", "s", None, "quintic: time of the motion",
       low=0.0, low_open=True, optional=True),
    _s("trajectory.t_start_s", "float", "s", 0.0, "quintic: time the motion starts"),
]


def describe_settings() -> str:
    """Describe every setting as a plain-text table: key, default, type, unit, allowed, meaning.

    What ``rrr-report --list-settings`` prints: one row per setting of :data:`SETTINGS`
    and of the trajectory table (groups other than ``disturbance`` and ``mismatch`` are
    left out), units as in the settings (``-`` when dimensionless).

    Returns
    -------
    str
        The table, a header line then one line per setting, columns aligned.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> table = rrr.describe_settings()
    >>> print(table.splitlines()[1])
    dt_s  0.01  float  s  (0, 1]  control period
    """
    rows = [("key", "default", "type", "unit", "allowed", "meaning")]
    for s in [*SETTINGS.values(), *TRAJECTORY_SETTINGS]:
        if s.kind == "group" and s.key not in ("disturbance", "mismatch"):
            continue
        default = "null" if s.default is None else (
            str(s.default).lower() if isinstance(s.default, bool) else
            repr(s.default) if isinstance(s.default, str) else str(s.default))
        rows.append((s.key, default, s.kind, s.unit or "-", s.allowed(), s.doc))
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    lines = []
    for r in rows:
        cells = (c.ljust(w) for c, w in zip(r[:5], widths, strict=True))
        lines.append("  ".join(cells) + "  " + r[5])
    return "\n".join(lines)
