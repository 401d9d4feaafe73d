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
    ValueError
        For an unknown top-level or nested key.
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
    """The true plant's motor parameters and masses as factors of the controller's nominal
    ones."""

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
        """``params`` with the motor and the masses scaled by these factors (a given inertia
        scales with its body's mass; a default one follows the mass by its formula)."""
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
    """Everything one run needs, typed and frozen (build one with :func:`get_scenario` and
    :meth:`replace`).

    Attributes
    ----------
    dt_s, duration_s : float
        Control period and length of the run, s.
    trajectory : object
        The reference, ``sample(t) -> (pose, pose_dot, pose_ddot)``.
    disturbance : object
        Load torques at the motor shafts, ``torques(t, rng) -> (len(t), 3)`` N m.
    initial_pose : tuple
        Platform pose at rest at t = 0 (m, m, rad).
    plant : str
        ``'decoupled'`` or ``'multibody'``.
    gear_ratio : float or None
        Motor shaft angle per joint angle (None: the plant's default).
    integrator, substeps, smc_substeps
        How the plant is stepped and how often the tracking law runs (see
        ``--list-settings``).
    mismatch : Mismatch or None
        The true plant's motor parameters as factors of the nominal ones.
    seed : int
        Seed of the disturbance noise.
    control : ControlSettings
        Every controller setting.
    key, title, description : str
        Where the scenario came from (a case key, or ``'custom'``).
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
        """The checked settings as a plain dict (what ``Case.resolved`` returns), with the
        disturbance as its table (None for none)."""
        return self._settings(serializable=False)

    def to_dict(self) -> dict:
        """Everything as plain data (numbers, strings, lists, dicts, None): JSON-ready, and
        exactly what :meth:`from_dict` takes back.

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
        """:meth:`to_dict` as JSON text (floats written exactly: they read back equal)."""
        return json.dumps(self.to_dict(), indent=2, allow_nan=False)

    @classmethod
    def from_json(cls, text: str) -> Scenario:
        """The scenario of :meth:`to_json` text.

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
        """:meth:`to_dict` as TOML text.  TOML has no null: a setting that is None is left
        out, and reads back as its default (None for every optional setting)."""
        import tomli_w

        return tomli_w.dumps(_without_none(self.to_dict()))

    @classmethod
    def from_toml(cls, text: str) -> Scenario:
        """The scenario of :meth:`to_toml` text.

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
        """The sample times t = k dt_s of the run and the reference poses there:
        ``(t (n + 1,), poses (n + 1, 3))``.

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
        """:func:`rrr_analysis.workspace.check_trajectory` of this scenario's reference at
        the run's sample times (``options`` go to it: ``tol``, ``mode``, ...)."""
        from .workspace import check_trajectory

        return check_trajectory(*self.reference(), params=params, **options)

    # -- changing it -------------------------------------------------------------------------

    def replace(self, **overrides) -> Scenario:
        """A new scenario with ``overrides`` applied: setting names (``dt_s=1e-3``), dotted
        paths (``**{"control.smc.K": 20.0, "trajectory.radius_m": 0.02}``), tables that
        merge into a group (``disturbance={"amplitudes_Nm": [...]}``), or objects
        (``trajectory=QuinticTrajectory(...)``, ``disturbance=MyDisturbance()``,
        ``control=ControlSettings(...)``, ``mismatch=Mismatch(J=1.1)``).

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
    """The paper's case ``key`` ('1'..'4'; an int works too) as a :class:`Scenario`.

    Raises
    ------
    ConfigError
        For an unknown key.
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


def _without_none(data):
    """``data`` with every None value left out (TOML has no null)."""
    if isinstance(data, dict):
        return {k: _without_none(v) for k, v in data.items() if v is not None}
    return data
