"""Scenarios: everything a run needs, as one frozen typed object; and the registry of the
paper's test cases (section 4).

A :class:`Scenario` holds the control period and duration, the reference trajectory and the
disturbance (objects with ``sample(t)`` and ``torques(t, rng)``), the initial pose, the
plant settings, the parameter mismatch, the seed and every controller setting::

    sc = get_scenario("2").replace(**{"control.smc.K": 20.0, "dt_s": 1e-3})
    sc.to_dict() == Scenario.from_dict(sc.to_dict()).to_dict()     # JSON and TOML too

Overrides are validated by the one description of every setting,
:data:`rrr_analysis.settings.SETTINGS` (the table ``rrr-report --list-settings`` prints).
"""

from __future__ import annotations

import copy
import dataclasses
import json
from dataclasses import dataclass, field

import numpy as np

from .controllers import ControlSettings
from .errors import ConfigError
from .settings import (
    DISTURBANCE_KEYS,
    MASS_MISMATCH_KEYS,
    MOTOR_MISMATCH_KEYS,
    SETTINGS,
    validate_settings,
)
from .trajectories import (
    CircleTrajectory,
    NoDisturbance,
    QuinticTrajectory,
    SampledTrajectory,
    SinusoidDisturbance,
)

__all__ = ["PAPER_DT_S", "PAPER_DURATION_S", "reference_circle", "paper_trajectory", "COMMON",
           "PAPER_DISTURBANCE", "PAPER_MISMATCH", "Case", "CASES", "get_case",
           "apply_overrides", "disturbance_torques", "Scenario", "Mismatch", "get_scenario",
           "TRAJECTORY_KINDS"]

PAPER_DT_S = 0.01
PAPER_DURATION_S = 6.0


def reference_circle(t, centre_m=(0.5, 0.35), radius_m=0.03, omega_rad_s=np.pi / 3,
                     phi_rad=0.0):
    """The paper's reference circle and its first two time derivatives at the times ``t``.

    With the defaults, the reference of the paper's section 4:
    x = 0.5 + 0.03 cos(pi t / 3), y = 0.35 + 0.03 sin(pi t / 3), phi = 0 (one turn in the
    6 s of a run, starting at (0.53, 0.35)).  The same as
    ``CircleTrajectory(centre_m, radius_m, omega_rad_s, phi_rad).sample(t)``.

    Parameters
    ----------
    t : array_like
        Times, a scalar or shape (n,) [s].
    centre_m : tuple of float, optional
        Centre (cx, cy) of the circle [m]; default (0.5, 0.35).
    radius_m : float, optional
        Radius [m]; default 0.03.
    omega_rad_s : float, optional
        Angular speed along the circle [rad/s]; default pi/3.
    phi_rad : float, optional
        Constant platform orientation [rad]; default 0.

    Returns
    -------
    pose : numpy.ndarray
        Poses (x [m], y [m], phi [rad]), shape (n, 3).
    pose_dot : numpy.ndarray
        Their time derivatives, shape (n, 3) [m/s, m/s, rad/s].
    pose_ddot : numpy.ndarray
        Their second time derivatives, shape (n, 3) [m/s^2, m/s^2, rad/s^2].

    Raises
    ------
    ConfigError
        For a bad centre, radius, speed or orientation (see :class:`CircleTrajectory`).

    See Also
    --------
    CircleTrajectory : The same reference as a scenario's trajectory object.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> pose, pose_dot, pose_ddot = rrr.reference_circle([0.0, 1.5, 3.0])
    >>> print(np.round(pose, 4))
    [[0.53 0.35 0.  ]
     [0.5  0.38 0.  ]
     [0.47 0.35 0.  ]]
    >>> print(f"{np.linalg.norm(pose_ddot[0]):.5f}")  # centripetal r w^2 [m/s^2]
    0.03290
    """
    return CircleTrajectory(centre_m, radius_m, omega_rad_s, phi_rad).sample(t)


def paper_trajectory(dt_s=PAPER_DT_S, duration_s=PAPER_DURATION_S):
    """Sample times t = k dt, k = 0..duration/dt, and the paper's reference poses there.

    The samples of :func:`reference_circle` at the control period: 601 samples over the
    paper's 6 s at its 10 ms, both ends included.

    Parameters
    ----------
    dt_s : float, optional
        Sample (control) period [s]; default 0.01, the paper's.
    duration_s : float, optional
        Length of the run [s]; default 6.0, the paper's.

    Returns
    -------
    t : numpy.ndarray
        Sample times, shape (n + 1,) [s], n = round(duration_s / dt_s).
    poses : numpy.ndarray
        Reference poses (x [m], y [m], phi [rad]), shape (n + 1, 3).

    Raises
    ------
    ValueError
        If ``dt_s`` or ``duration_s`` is not positive.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> t, poses = rrr.paper_trajectory()
    >>> t.shape, poses.shape, float(t[-1])
    ((601,), (601, 3), 6.0)
    >>> t, poses = rrr.paper_trajectory(dt_s=0.5, duration_s=1.5)
    >>> t.tolist()
    [0.0, 0.5, 1.0, 1.5]
    """
    for name, value in (("dt_s", dt_s), ("duration_s", duration_s)):
        if not value > 0:  # a numpy number shown as the number (0.0, not np.float64(0.0))
            shown = value.item() if isinstance(value, np.generic) else value
            raise ValueError(f"{name} = {shown!r}: must be positive")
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
    """A named test case: a title, a description and its full settings.

    The entries of :data:`rrr_analysis.scenarios.CASES`; :func:`get_scenario` turns one
    into a :class:`Scenario`.

    Parameters
    ----------
    key : str
        The case's key in the registry (``"1"`` .. ``"4"``).
    title : str
        A short title (``"Disturbed"``).
    description : str
        What the case is, with its place in the paper (Table 2).
    settings : dict
        Every setting of a run, in the form of :data:`rrr_analysis.settings.SETTINGS`
        (SI units: ``dt_s`` [s], ``initial_pose`` [m, m, rad], ...).

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> case = rrr.get_case("2")
    >>> case.title
    'Disturbed'
    >>> case.settings["disturbance"]["frequencies_Hz"]
    (0.5, 0.8, 1.3)
    >>> case.resolved({"dt_s": 0.005})["dt_s"]
    0.005
    """

    key: str
    title: str
    description: str
    settings: dict

    def resolved(self, overrides=None) -> dict:
        """The case's settings with ``overrides`` applied and checked.

        The check is :func:`rrr_analysis.validate_settings`, against
        :data:`rrr_analysis.settings.SETTINGS` (types, ranges, cross rules).  The case
        itself is not changed.

        Parameters
        ----------
        overrides : dict or None, optional
            Setting names (``"dt_s"``) or dotted paths into nested settings
            (``"disturbance.amplitudes_Nm"``, ``"control.smc.K"``) with their values; a dict
            value merges into a dict setting.  Default None (no change).

        Returns
        -------
        dict
            A new dict of the checked settings.

        Raises
        ------
        ConfigError
            Naming the first unknown key or bad value.
        """
        return validate_settings(apply_overrides(self.settings, overrides or {}))


# called at import only (for CASES), where mutmut cannot switch a mutant in
def _case(key, title, description, **changes):  # pragma: no mutate block
    settings = copy.deepcopy(COMMON)
    settings.update(copy.deepcopy(changes))
    return Case(key, title, description, settings)


#: the registry of test cases, key -> :class:`rrr_analysis.Case`: cases 1 and 2 of the paper's
#: Table 2 (ideal; sinusoidal load torques with noise, Fig. 7), and case 2 on the multibody
#: plant (3) and with a mismatched motor (4)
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
    """The case registered under ``key`` in :data:`rrr_analysis.scenarios.CASES`.

    Parameters
    ----------
    key : str or int
        The case's key, ``"1"`` .. ``"4"`` (an int works too).

    Returns
    -------
    Case
        The registered case itself (shared: do not modify its settings).

    Raises
    ------
    ConfigError
        For an unknown key, naming the known ones.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> rrr.get_case(3).title
    'Disturbed, multibody plant'
    >>> rrr.get_case("9")
    Traceback (most recent call last):
    ...
    rrr_analysis.errors.ConfigError: case '9': unknown (choose from 1, 2, 3, 4)
    """
    k = str(key)
    if k not in CASES:
        raise ConfigError(f"case {key!r}: unknown (choose from {', '.join(CASES)})")
    return CASES[k]


def _copy(value):
    """A deep copy of plain settings data: dicts and lists copied, numbers, strings, None
    and tuples shared (immutable), anything else through :func:`copy.deepcopy` (a study
    copies the settings for every draw: ten times faster than deepcopy alone)."""
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, tuple) and all(v is None or isinstance(v, (bool, int, float, str))
                                        for v in value):
        return value
    return copy.deepcopy(value)


def apply_overrides(settings: dict, overrides: dict, also_known=()) -> dict:
    """A copy of ``settings`` with ``overrides`` applied.

    Keys are setting names (``dt_s``), or dotted paths into nested settings
    (``"disturbance.amplitudes_Nm"``, ``"control.smc.K"``); a dict value merges into a
    dict setting.  Controller settings are checked when the controller is built.

    Raises
    ------
    ConfigError
        For an unknown top-level or nested key, or a path through a setting that is not
        a group.
    """
    out = _copy(settings)
    for key, value in overrides.items():
        path = key.split(".")
        if not key or any(not p for p in path):
            raise ConfigError(f"setting {key!r}: empty name")
        if path[0] not in out:
            raise ConfigError(f"unknown setting {key!r} = {value!r} (known: "
                              f"{', '.join([*out, *also_known])})")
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


# -- the scenario -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Mismatch:
    """The true plant's motor parameters and masses as factors of the controller's nominal ones.

    A scenario's ``mismatch``: the controller is designed on the nominal
    :class:`rrr_analysis.RobotParams`, the plant runs on :meth:`apply` of them (case 4:
    J x 1.2, Kt x 0.8, Ra x 1.2).  Every factor is a pure number, true / nominal.

    Parameters
    ----------
    J : float, optional
        Factor on the rotor inertia [-]; default 1.
    Kt : float, optional
        Factor on the torque constant [-]; default 1.
    Kb : float, optional
        Factor on the back-EMF constant [-]; default 1.
    Ra : float, optional
        Factor on the armature resistance [-]; default 1.
    b : float, optional
        Factor on the viscous friction [-]; default 1.
    La : float, optional
        Factor on the armature inductance [-]; default 1.
    mass_link1 : float, optional
        Factor on the first (actuated) links' mass, and on their inertia [-] (multibody
        plant only); default 1.
    mass_link2 : float, optional
        Factor on the second links' mass and inertia [-] (multibody plant only); default 1.
    mass_platform : float, optional
        Factor on the platform's mass and inertia [-] (multibody plant only); default 1.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> mismatch = rrr.get_scenario("4").mismatch
    >>> mismatch.J, mismatch.Kt, mismatch.Ra
    (1.2, 0.8, 1.2)
    >>> true = mismatch.apply(rrr.RobotParams.paper())
    >>> print(f"{true.motor.J:.4g} {true.motor.Kt:.4g}")  # [kg m^2], [N m/A]
    1.608e-05 0.02416
    """

    J: float = 1.0
    Kt: float = 1.0
    Kb: float = 1.0
    Ra: float = 1.0
    b: float = 1.0
    La: float = 1.0
    mass_link1: float = 1.0
    mass_link2: float = 1.0
    mass_platform: float = 1.0

    def apply(self, params):
        """``params`` with the motor and the masses scaled by these factors.

        A given inertia scales with its body's mass; a default one (None) follows the mass
        by its formula.  The geometry is unchanged.

        Parameters
        ----------
        params : RobotParams
            The nominal parameters.

        Returns
        -------
        RobotParams
            A new parameter set: the true plant's.
        """
        motor = dataclasses.replace(params.motor, **{
            k: getattr(params.motor, k) * getattr(self, k) for k in MOTOR_MISMATCH_KEYS})
        m, scaled = params.masses, {}
        for key in MASS_MISMATCH_KEYS:
            body, factor = key[len("mass_"):], getattr(self, key)
            if factor != 1.0:
                scaled[body] = getattr(m, body) * factor
                inertia = getattr(m, f"{body}_inertia")
                if inertia is not None:
                    scaled[f"{body}_inertia"] = inertia * factor
        masses = dataclasses.replace(m, **scaled) if scaled else m
        return dataclasses.replace(params, motor=motor, masses=masses)


#: trajectory classes a scenario's dict form names by ``kind``
TRAJECTORY_KINDS = {"circle": CircleTrajectory, "sampled": SampledTrajectory,
                    "quintic": QuinticTrajectory}


def _trajectory_to_dict(traj) -> dict:
    for kind, cls in TRAJECTORY_KINDS.items():
        if type(traj) is cls:
            data = {f.name: getattr(traj, f.name) for f in dataclasses.fields(cls)
                    if not f.name.startswith("_")}
            return {"kind": kind, **json.loads(json.dumps(data))}  # tuples -> lists
    raise ConfigError(f"trajectory {traj!r}: a {type(traj).__name__} has no dict form (only "
                      f"{', '.join(TRAJECTORY_KINDS)} do); pass the object to replace()")


def _trajectory_from_dict(data) -> object:
    if not isinstance(data, dict):
        raise ConfigError(f"trajectory = {data!r}: expected a table with a 'kind' "
                          f"({', '.join(TRAJECTORY_KINDS)}) or a trajectory object")
    data = dict(data)
    kind = data.pop("kind", "circle")
    if kind not in TRAJECTORY_KINDS:
        raise ConfigError(f"trajectory.kind = {kind!r}: unknown (choose from "
                          f"{', '.join(TRAJECTORY_KINDS)})")
    cls = TRAJECTORY_KINDS[kind]
    if kind == "sampled" and "csv" in data:  # t,x,y,phi from a file
        if set(data) != {"csv"}:
            raise ConfigError("trajectory: a sampled trajectory takes either csv or t_s and "
                              "poses, not both")
        return SampledTrajectory.from_csv(data["csv"])
    known = [f.name for f in dataclasses.fields(cls) if not f.name.startswith("_")]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(f"unknown setting 'trajectory.{unknown[0]}' = "
                          f"{data[unknown[0]]!r} for a {kind} trajectory (known: "
                          f"{', '.join('trajectory.' + k for k in ['kind', *known])})")
    required = [f.name for f in dataclasses.fields(cls) if not f.name.startswith("_")
                and f.default is dataclasses.MISSING and f.default_factory is
                dataclasses.MISSING]
    missing = [k for k in required if k not in data]
    if missing:
        raise ConfigError(f"trajectory: a {kind} trajectory needs "
                          f"{', '.join('trajectory.' + k for k in missing)}")
    return _build(cls, {k: tuple(map(tuple, v)) if k == "poses" else
                        tuple(v) if isinstance(v, list) else v for k, v in data.items()})


def _build(cls, fields):
    """``cls(**fields)`` with its errors named by their full key (``trajectory.radius_m``)."""
    try:
        return cls(**fields)
    except ConfigError as exc:
        raise ConfigError(f"trajectory.{exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"trajectory ({cls.__name__}): {exc}") from None


#: what :func:`_disturbance_table` gives for a user's disturbance object
_NO_TABLE = object()


def _disturbance_table(d):
    """The settings table of a disturbance object: None for no disturbance, the sinusoids'
    values, or :data:`_NO_TABLE` for a user's object, which has none."""
    if type(d) is NoDisturbance:
        return None
    if type(d) is SinusoidDisturbance:
        return {k: list(getattr(d, k)) for k in DISTURBANCE_KEYS}
    return _NO_TABLE


def _is_trajectory(value) -> bool:
    return callable(getattr(value, "sample", None))


def _is_disturbance(value) -> bool:
    return callable(getattr(value, "torques", None))


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs, typed and frozen.

    Build one with :func:`get_scenario` (a paper's case) and change it with
    :meth:`replace`; a scenario is what :func:`rrr_analysis.simulate` runs.  The settings
    part is checked by :func:`rrr_analysis.validate_settings` when the scenario is made
    (the rules and ranges ``rrr-report --list-settings`` prints), and a scenario
    round-trips through :meth:`to_dict`, JSON and TOML.

    Parameters
    ----------
    dt_s : float, optional
        Control period [s], in (0, 1]; default 0.01 (the paper's).
    duration_s : float, optional
        Length of the run [s], positive; default 6.0 (the paper's).
    trajectory : object, optional
        The reference: any object with ``sample(t) -> (pose, pose_dot, pose_ddot)``,
        arrays (n, 3) in (m, m, rad) and their time derivatives; default the paper's
        :class:`CircleTrajectory`.
    disturbance : object, optional
        Load torques at the motor shafts: any object with
        ``torques(t, rng) -> (n, 3)`` in N m; default :class:`NoDisturbance`.
    initial_pose : tuple of float, optional
        Platform pose (x [m], y [m], phi [rad]) at rest at t = 0; default (0.5, 0.35, 0),
        the circle's centre (the reference starts 0.03 m away, at (0.53, 0.35)).
    plant : {"decoupled", "multibody"}, optional
        The plant model (:func:`rrr_analysis.make_plant`); default ``"decoupled"``.
    gear_ratio : float or None, optional
        Motor shaft angle per joint angle [-]; default None, the plant's default
        (1 decoupled, 130 multibody).
    integrator : {"rk4", "cvodes"}, optional
        How the multibody plant is stepped: compiled fixed-step RK4 (default) or CVODES
        (for checking); the decoupled plant is always stepped exactly (ZOH).
    substeps : int or None, optional
        RK4 substeps per tracking-law period, >= 1; default None (0.5 ms substeps).
    smc_substeps : int, optional
        Tracking-law updates per control period (multirate), >= 1; default 1.
    mismatch : Mismatch or None, optional
        The true plant's motor parameters and masses as factors of the controller's
        nominal ones; default None (no mismatch).
    seed : int, optional
        Seed of the disturbance noise, >= 0; default 0.
    control : ControlSettings, optional
        Every controller setting; default ``ControlSettings()`` (the documented defaults).
    key : str, optional
        Where the scenario came from: a case key, or ``"custom"`` (default).
    title : str, optional
        A short title; default empty.
    description : str, optional
        A description; default empty.

    Raises
    ------
    ConfigError
        For a trajectory without ``sample``, a disturbance without ``torques``, a
        ``control`` that is not a ``ControlSettings``, or a setting out of its range.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> sc = rrr.get_scenario("2").replace(**{"control.smc.K": 20.0, "dt_s": 1e-3})
    >>> sc.key, sc.dt_s, sc.control.smc.K
    ('2', 0.001, 20.0)
    >>> rrr.Scenario.from_json(sc.to_json()) == sc  # a scenario round-trips
    True
    >>> t, poses = sc.replace(duration_s=0.002).reference()
    >>> t.tolist(), poses[0].tolist()
    ([0.0, 0.001, 0.002], [0.53, 0.35, 0.0])
    >>> custom = rrr.Scenario(dt_s=0.005, duration_s=2.0, initial_pose=(0.52, 0.35, 0.0))
    >>> custom.key, custom.plant
    ('custom', 'decoupled')
    """

    dt_s: float = 0.01
    duration_s: float = 6.0
    trajectory: object = field(default_factory=CircleTrajectory)
    disturbance: object = field(default_factory=NoDisturbance)
    initial_pose: tuple = (0.5, 0.35, 0.0)
    plant: str = "decoupled"
    gear_ratio: float | None = None
    integrator: str = "rk4"
    substeps: int | None = None
    smc_substeps: int = 1
    mismatch: Mismatch | None = None
    seed: int = 0
    control: ControlSettings = field(default_factory=ControlSettings)
    key: str = "custom"
    title: str = ""
    description: str = ""

    def __post_init__(self):
        if not _is_trajectory(self.trajectory):
            raise ConfigError(f"trajectory = {self.trajectory!r}: needs a sample(t) method")
        if not _is_disturbance(self.disturbance):
            raise ConfigError(f"disturbance = {self.disturbance!r}: needs a torques(t, rng) "
                              "method")
        if not isinstance(self.control, ControlSettings):
            raise ConfigError(f"control = {self.control!r}: expected ControlSettings")
        # the settings part goes through the one validator (types, ranges, cross rules)
        checked = validate_settings(self._settings(serializable=False))
        for name in ("dt_s", "duration_s", "seed", "plant", "gear_ratio", "integrator",
                     "substeps", "smc_substeps"):
            object.__setattr__(self, name, checked[name])
        object.__setattr__(self, "initial_pose", tuple(checked["initial_pose"]))

    # -- conversions -----------------------------------------------------------------------

    def _settings(self, serializable=True) -> dict:
        """The settings in the form of :data:`rrr_analysis.settings.SETTINGS`."""
        dist = _disturbance_table(self.disturbance)
        if dist is _NO_TABLE:
            if serializable:
                raise ConfigError(f"disturbance {self.disturbance!r}: a "
                                  f"{type(self.disturbance).__name__} has no dict form; pass "
                                  "the object to replace()")
            dist = None  # an object, kept as it is by replace()
        return {
            "dt_s": self.dt_s, "duration_s": self.duration_s, "plant": self.plant,
            "gear_ratio": self.gear_ratio, "initial_pose": list(self.initial_pose),
            "seed": self.seed, "disturbance": dist,
            "mismatch": None if self.mismatch is None else dataclasses.asdict(self.mismatch),
            "integrator": self.integrator, "substeps": self.substeps,
            "smc_substeps": self.smc_substeps, "control": self.control.to_dict(),
        }

    def settings(self) -> dict:
        """The checked settings as a plain dict, the form of :meth:`Case.resolved`.

        Without the metadata and the trajectory (see :meth:`to_dict` for everything).

        Returns
        -------
        dict
            The settings of :data:`rrr_analysis.settings.SETTINGS` (SI units), with the
            disturbance as its table (None for none; a user's disturbance object has no
            table and gives None too) and ``mismatch`` as a dict of factors or None.
        """
        return self._settings(serializable=False)

    def to_dict(self) -> dict:
        """Everything as plain data (numbers, strings, lists, dicts, None), JSON-ready.

        Exactly what :meth:`from_dict` takes back.

        Returns
        -------
        dict
            ``key``, ``title``, ``description``, every setting (SI units), and the
            trajectory as a table with its ``kind`` (``"circle"``, ``"sampled"``,
            ``"quintic"``).

        Raises
        ------
        ConfigError
            When the trajectory or the disturbance is a user's object without a dict form.
        """
        return {"key": self.key, "title": self.title, "description": self.description,
                **self._settings(), "trajectory": _trajectory_to_dict(self.trajectory)}

    @classmethod
    def from_dict(cls, data: dict) -> Scenario:
        """The scenario of :meth:`to_dict` (missing settings take their defaults).

        Parameters
        ----------
        data : dict
            Settings as :meth:`to_dict` writes them; ``trajectory`` and ``disturbance`` may
            also be objects.

        Returns
        -------
        Scenario
            The checked scenario.

        Raises
        ------
        ConfigError
            Naming the first unknown key or bad value.
        """
        if not isinstance(data, dict):
            raise ConfigError(f"scenario = {data!r}: expected a table of settings")
        data = dict(data)
        meta = {k: str(data.pop(k)) for k in ("key", "title", "description") if k in data}
        traj = data.pop("trajectory", None)
        trajectory = traj if _is_trajectory(traj) else (
            CircleTrajectory() if traj is None else _trajectory_from_dict(traj))
        dist = data.get("disturbance")
        if _is_disturbance(dist):
            data["disturbance"] = None
        s = validate_settings({**COMMON, **data})
        disturbance = dist if _is_disturbance(dist) else (
            NoDisturbance() if s["disturbance"] is None
            else SinusoidDisturbance(**s["disturbance"]))
        mismatch = None if s["mismatch"] is None else Mismatch(**s["mismatch"])
        try:
            control = ControlSettings.from_dict(s["control"])
        except ValueError as exc:
            raise ConfigError(f"control: {exc}") from None
        return cls(dt_s=s["dt_s"], duration_s=s["duration_s"], trajectory=trajectory,
                   disturbance=disturbance, initial_pose=tuple(s["initial_pose"]),
                   plant=s["plant"], gear_ratio=s["gear_ratio"], integrator=s["integrator"],
                   substeps=s["substeps"], smc_substeps=s["smc_substeps"], mismatch=mismatch,
                   seed=s["seed"], control=control, **meta)

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text (floats written exactly: they read back equal).

        Returns
        -------
        str
            Indented JSON.

        Raises
        ------
        ConfigError
            When the trajectory or the disturbance is a user's object without a dict form.
        """
        return json.dumps(self.to_dict(), indent=2, allow_nan=False)

    @classmethod
    def from_json(cls, text: str) -> Scenario:
        """The scenario of :meth:`to_json` text.

        Parameters
        ----------
        text : str
            JSON of a table of settings.

        Returns
        -------
        Scenario
            The checked scenario.

        Raises
        ------
        ConfigError
            For JSON that does not parse, or a bad setting.
        """
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"scenario JSON: {exc}") from None
        return cls.from_dict(data)

    def to_toml(self) -> str:
        """:meth:`to_dict` as TOML text.

        TOML has no null: a setting that is None is left out, and reads back as its default
        (None for every optional setting).

        Returns
        -------
        str
            TOML text.

        Raises
        ------
        ConfigError
            When the trajectory or the disturbance is a user's object without a dict form.
        """
        import tomli_w

        return tomli_w.dumps(_without_none(self.to_dict()))

    @classmethod
    def from_toml(cls, text: str) -> Scenario:
        """The scenario of :meth:`to_toml` text.

        Parameters
        ----------
        text : str
            TOML of a table of settings.

        Returns
        -------
        Scenario
            The checked scenario.

        Raises
        ------
        ConfigError
            For TOML that does not parse, or a bad setting.
        """
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            import tomli as tomllib
        try:
            return cls.from_dict(tomllib.loads(text))
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"scenario TOML: {exc}") from None

    def reference(self):
        """The sample times t = k dt_s of the run and the reference poses there.

        Returns
        -------
        t : numpy.ndarray
            Sample times, shape (n + 1,) [s], n = round(duration_s / dt_s).
        poses : numpy.ndarray
            Reference poses (x [m], y [m], phi [rad]), shape (n + 1, 3).

        Raises
        ------
        RunTooLargeError
            When the arrays of the run would not fit in memory.
        """
        from .simulation import check_run_size

        n = check_run_size(self.dt_s, self.duration_s)  # refused before any allocation
        t = np.arange(n + 1) * self.dt_s
        return t, self.trajectory.sample(t)[0]

    def check_workspace(self, params=None, **options):
        """Whether this scenario's reference stays inside the workspace, clear of singularities.

        :func:`rrr_analysis.check_trajectory` of :meth:`reference` (the run's samples).

        Parameters
        ----------
        params : RobotParams, optional
            The robot; default :meth:`rrr_analysis.RobotParams.paper`.
        **options
            Passed on to :func:`rrr_analysis.check_trajectory` (``tol``, ``mode``,
            ``distance_samples``, ``progress``).

        Returns
        -------
        TrajectoryCheck
            Inside the workspace or not, singularity crossings and the distances to them.

        Raises
        ------
        RunTooLargeError
            When the run's arrays would not fit in memory.
        """
        from .workspace import check_trajectory

        return check_trajectory(*self.reference(), params=params, **options)

    # -- changing it -------------------------------------------------------------------------

    def replace(self, **overrides) -> Scenario:
        """A new scenario with ``overrides`` applied (the scenario itself is frozen).

        Parameters
        ----------
        **overrides
            Setting names (``dt_s=1e-3``), dotted paths
            (``**{"control.smc.K": 20.0, "trajectory.radius_m": 0.02}``), tables that
            merge into a group (``disturbance={"amplitudes_Nm": [...]}``), or objects
            (``trajectory=QuinticTrajectory(...)``, ``disturbance=MyDisturbance()``,
            ``control=ControlSettings(...)``, ``mismatch=Mismatch(J=1.1)``).  Values in
            the settings' SI units.

        Returns
        -------
        Scenario
            The new, checked scenario.

        Raises
        ------
        ConfigError
            Naming the first unknown key or bad value (the same rules and ranges that
            ``rrr-report --list-settings`` prints).
        """
        trajectory, disturbance = self.trajectory, self.disturbance
        plain = {}
        for key, value in overrides.items():
            if key == "trajectory":
                trajectory = value if _is_trajectory(value) else _trajectory_from_dict(value)
            elif key.startswith("trajectory."):
                trajectory = _replace_field(trajectory, key, value)
            elif key == "disturbance" and _is_disturbance(value):
                disturbance = value
            else:
                if dataclasses.is_dataclass(value) and not isinstance(value, type):
                    value = value.to_dict() if hasattr(value, "to_dict") else \
                        dataclasses.asdict(value)
                plain[key] = value
        meta = {k: plain.pop(k) for k in ("key", "title", "description") if k in plain}
        table = _disturbance_table(disturbance)
        # a user's object without settings stays, unless a table (or None) replaces it
        custom = disturbance if table is _NO_TABLE and "disturbance" not in plain else None
        if custom is not None and any(k.startswith("disturbance.") for k in plain):
            raise ConfigError("disturbance: the scenario's disturbance is an object without "
                              "settings; replace it with an object or a table")
        base = self._settings(serializable=False)
        if disturbance is not self.disturbance:  # replaced by an object
            base["disturbance"] = None if table is _NO_TABLE else table
        settings = apply_overrides(base, plain, also_known=("trajectory",))
        if custom is not None:
            settings["disturbance"] = custom
        data = {"key": self.key, "title": self.title, "description": self.description,
                **meta, **settings, "trajectory": trajectory}
        return Scenario.from_dict(data)


def _replace_field(obj, key, value):
    name = key.split(".", 1)[1]
    if not dataclasses.is_dataclass(obj):
        raise ConfigError(f"{key}: the trajectory {obj!r} has no settings")
    if name == "kind":
        kind = next((k for k, c in TRAJECTORY_KINDS.items() if type(obj) is c), None)
        if value == kind:
            return obj
        if value not in TRAJECTORY_KINDS:
            raise ConfigError(f"trajectory.kind = {value!r}: unknown (choose from "
                              f"{', '.join(TRAJECTORY_KINDS)})")
        raise ConfigError(f"trajectory.kind = {value!r}: another kind of trajectory needs "
                          "its own fields: give the whole table, e.g. --set "
                          f"'trajectory={{\"kind\": \"{value}\", ...}}'")
    known = [f.name for f in dataclasses.fields(obj) if not f.name.startswith("_")]
    if name not in known:
        raise ConfigError(f"unknown setting {key!r} = {value!r} for {type(obj).__name__} "
                          f"(known: {', '.join('trajectory.' + k for k in known)})")
    fields = {f: getattr(obj, f) for f in known}
    fields[name] = tuple(value) if isinstance(value, list) else value
    return _build(type(obj), fields)


def get_scenario(key) -> Scenario:
    """The paper's case ``key`` as a :class:`Scenario`.

    Built once per registered case: a scenario is frozen, so the same object is returned
    each time (change it with :meth:`Scenario.replace`); ``get_scenario.cache_clear()``
    forgets the built ones, as for a ``functools.lru_cache``.

    Parameters
    ----------
    key : str or int
        The case's key in :data:`rrr_analysis.scenarios.CASES`, ``"1"`` .. ``"4"`` (an int
        works too).

    Returns
    -------
    Scenario
        The case's scenario, with ``key``, ``title`` and ``description`` from the case.

    Raises
    ------
    ConfigError
        For an unknown key.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> sc = rrr.get_scenario(3)
    >>> sc.title, sc.plant, sc.duration_s
    ('Disturbed, multibody plant', 'multibody', 6.0)
    >>> type(sc.disturbance).__name__, sc.disturbance.amplitudes_Nm
    ('SinusoidDisturbance', (1e-05, 7.5e-06, 5e-06))
    >>> rrr.get_scenario("3") is sc
    True
    """
    case = get_case(key)
    cached = _SCENARIOS.get(case.key)
    if cached is None or cached[0] is not case:  # built once per registered case
        scenario = Scenario.from_dict({"key": case.key, "title": case.title,
                                       "description": case.description, **case.settings})
        cached = _SCENARIOS[case.key] = (case, scenario)
    return cached[1]


#: case key -> (the Case, its Scenario): a Scenario is frozen, so one object serves all
_SCENARIOS: dict = {}
get_scenario.cache_clear = _SCENARIOS.clear


def _without_none(data):
    """``data`` with every None value left out (TOML has no null)."""
    if isinstance(data, dict):
        return {k: _without_none(v) for k, v in data.items() if v is not None}
    return data
