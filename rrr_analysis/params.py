"""Parameters of the 3-RRR robot: geometry, DC motors and masses.

All values are SI (m, kg, N m, V, A, ohm, H).  ``RobotParams.paper()`` gives Table 1 of the
paper together with the base and platform geometry that the paper leaves out (see the
project's notes: an equilateral base of 1 m side and platform joints on a 0.2 m circle).

A TOML file overrides any subset of the defaults::

    [geometry]
    base     = [[0.0, 0.0], [1.0, 0.0], [0.5, 0.8660254037844386]]  # A_i, base frame, m
    link1    = [0.4, 0.4, 0.4]                                       # l_i1, m
    link2    = [0.6, 0.6, 0.6]                                       # l_i2, m
    platform = [[-0.17320508, -0.1], [0.17320508, -0.1], [0.0, 0.2]]  # C_i, platform frame, m
    mode     = [1, 1, 1]                                             # working mode
    [motor]
    Kt = 0.0302   # N m/A
    ...
    i_max_A = 6.0            # A, current limit of optimal control (the paper gives none)
    omega_max_rad_s = 1047.2 # rad/s, shaft speed limit (10,000 rpm)
    [masses]
    link1 = 0.8   # kg
    ...
    link2_inertia = 0.036  # kg m^2 about the centre (optional: uniform bar by default)

Every invalid value raises :class:`~rrr_analysis.errors.ConfigError` naming the key.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomli_w

from .errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on Python 3.10
    import tomli as tomllib

__all__ = ["Geometry", "Motor", "Masses", "RobotParams"]

_SQRT3 = math.sqrt(3.0)


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(
        value, (bool, np.bool_)
    )


def _number(key, value, *, positive=False, nonnegative=False) -> float:
    if not _is_number(value):
        raise ConfigError(f"{key} = {value!r}: expected a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{key} = {value!r}: must be finite")
    if positive and value <= 0.0:
        raise ConfigError(f"{key} = {value!r}: must be positive")
    if nonnegative and value < 0.0:
        raise ConfigError(f"{key} = {value!r}: must be non-negative")
    return value


def _vector3(key, value, *, positive=False) -> tuple[float, float, float]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise ConfigError(f"{key} = {value!r}: expected a list of 3 numbers")
    return tuple(_number(f"{key}[{i}]", v, positive=positive) for i, v in enumerate(value))


def _points3(key, value) -> tuple[tuple[float, float], ...]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise ConfigError(f"{key} = {value!r}: expected 3 points [[x, y], [x, y], [x, y]]")
    points = []
    for i, p in enumerate(value):
        if isinstance(p, (str, bytes)) or not hasattr(p, "__len__") or len(p) != 2:
            raise ConfigError(f"{key}[{i}] = {p!r}: expected a point [x, y]")
        points.append((_number(f"{key}[{i}][0]", p[0]), _number(f"{key}[{i}][1]", p[1])))
    return tuple(points)


def _triangle_area(points) -> float:
    (x1, y1), (x2, y2), (x3, y3) = points
    return 0.5 * abs((x2 - x1) * (y3 - y1) - (x3 - x1) * (y2 - y1))


def _check_triangle(key, points):
    """Reject collinear (degenerate) triangles, relative to their size."""
    sides = [math.dist(points[i], points[(i + 1) % 3]) for i in range(3)]
    scale = max(sides)
    if scale == 0.0 or _triangle_area(points) < 1e-9 * scale**2:
        raise ConfigError(f"{key} = {points!r}: the three points are collinear (degenerate)")


@dataclass(frozen=True)
class Geometry:
    """Geometry of the 3-RRR: base joints A_i, link lengths, platform joints C_i, mode.

    Attributes
    ----------
    base : tuple of 3 (x, y)
        Actuated joints A_i in the base frame, m.
    link1, link2 : tuple of 3 float
        Lengths l_i1 (A_i B_i) and l_i2 (B_i C_i), m.
    platform : tuple of 3 (x, y)
        Platform joints C_i in the platform frame (origin P), m.
    mode : tuple of 3 int
        Working mode per chain, +1 or -1: mode_i = +1 when
        theta_i = atan2(C_iy - A_iy, C_ix - A_ix) + acos((l1^2 - l2^2 + d^2) / (2 l1 d)).
    """

    base: tuple = ((0.0, 0.0), (1.0, 0.0), (0.5, _SQRT3 / 2.0))
    link1: tuple = (0.4, 0.4, 0.4)
    link2: tuple = (0.6, 0.6, 0.6)
    platform: tuple = tuple(
        (0.2 * math.cos(math.radians(a)), 0.2 * math.sin(math.radians(a))) for a in (210, 330, 90)
    )
    mode: tuple = (1, 1, 1)

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "base", _points3("geometry.base", self.base))
        set_(self, "link1", _vector3("geometry.link1", self.link1, positive=True))
        set_(self, "link2", _vector3("geometry.link2", self.link2, positive=True))
        set_(self, "platform", _points3("geometry.platform", self.platform))
        mode = self.mode
        if isinstance(mode, (str, bytes)) or not hasattr(mode, "__len__") or len(mode) != 3:
            raise ConfigError(f"geometry.mode = {mode!r}: expected a list of 3 values +1 or -1")
        for i, m in enumerate(mode):
            if not _is_number(m) or m not in (1, -1):
                raise ConfigError(f"geometry.mode[{i}] = {m!r}: must be +1 or -1")
        set_(self, "mode", tuple(int(m) for m in mode))
        _check_triangle("geometry.base", self.base)
        _check_triangle("geometry.platform", self.platform)

    @property
    def base_array(self) -> np.ndarray:
        """A_i as a (3, 2) array, m."""
        return np.array(self.base, dtype=float)

    @property
    def platform_array(self) -> np.ndarray:
        """C_i in the platform frame as a (3, 2) array, m."""
        return np.array(self.platform, dtype=float)

    @property
    def characteristic_length_m(self) -> float:
        """Mean distance |P C_i|: the length that makes rotations comparable to translations.

        It scales the rotational column of the Jacobian in the condition number, and the
        orientation component of pose distances (a rotation of 1 rad moves the platform
        joints by about this many metres).
        """
        return float(np.mean(np.linalg.norm(self.platform_array, axis=1)))


@dataclass(frozen=True)
class Motor:
    """DC motor of eqs. (5)-(6), Table 1.  The same motor drives each of the three chains."""

    Kt: float = 0.0302  # N m/A, torque constant
    Kb: float = 0.0946  # V s/rad, back-EMF constant
    b: float = 1.34e-5  # N m s, viscous friction
    J: float = 1.34e-5  # kg m^2, rotor inertia
    Ra: float = 0.316  # ohm, armature resistance
    La: float = 8e-5  # H, armature inductance
    #: A, the current limit optimal control respects.  The paper gives none; Table 1 is a
    #: small ironless DC motor of about 150 W whose stall current at 24 V (76 A) it stands
    #: for milliseconds only, and whose continuous current is of the order of 5-6 A: 6 A.
    i_max_A: float = 6.0
    #: rad/s, the shaft speed limit optimal control respects: 10,000 rpm, the middle of the
    #: 8,000-12,000 rpm such motors are rated for.
    omega_max_rad_s: float = 10000 * 2 * math.pi / 60

    def __post_init__(self):
        for name in ("Kt", "Kb", "J", "La", "i_max_A", "omega_max_rad_s"):
            object.__setattr__(self, name, _number(f"motor.{name}", getattr(self, name),
                                                    positive=True))
        for name in ("b", "Ra"):
            object.__setattr__(self, name, _number(f"motor.{name}", getattr(self, name),
                                                    nonnegative=True))


@dataclass(frozen=True)
class Masses:
    """Masses (kg, Table 1) and centroidal inertias (kg m^2) of the moving bodies.

    The same links are used in each chain.  An inertia left as ``None`` takes the value of
    the paper's implied shapes: uniform slender bars (m l^2 / 12 about the centre) and a
    uniform triangular plate through the platform joints (m (a^2 + b^2 + c^2) / 36 about
    its centroid, a, b, c its sides).
    """

    link1: float = 0.8
    link2: float = 1.2
    platform: float = 1.5
    link1_inertia: float | None = None
    link2_inertia: float | None = None
    platform_inertia: float | None = None

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name.endswith("_inertia") and value is None:
                continue
            object.__setattr__(self, f.name, _number(f"masses.{f.name}", value, positive=True))


_SECTIONS = {"geometry": Geometry, "motor": Motor, "masses": Masses}


@dataclass(frozen=True)
class RobotParams:
    """All parameters of the robot.  Frozen and hashable, so models can be cached on it."""

    geometry: Geometry = field(default_factory=Geometry)
    motor: Motor = field(default_factory=Motor)
    masses: Masses = field(default_factory=Masses)

    @classmethod
    def paper(cls) -> RobotParams:
        """Table 1 of the paper plus the base and platform geometry of the project notes."""
        return cls()

    @classmethod
    def from_dict(cls, data: dict, *, source: str = "config") -> RobotParams:
        """Build parameters from a nested mapping; absent keys keep the paper's values.

        Raises
        ------
        ConfigError
            For an unknown section or key, or any invalid value.
        """
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: expected a table of sections, got {data!r}")
        parts = {}
        for section, values in data.items():
            if section not in _SECTIONS:
                raise ConfigError(
                    f"{source}: unknown section [{section}] (known: {', '.join(_SECTIONS)})"
                )
            if not isinstance(values, dict):
                raise ConfigError(f"{source}: {section} = {values!r}: expected a table")
            kind = _SECTIONS[section]
            known = [f.name for f in dataclasses.fields(kind)]
            for key in values:
                if key not in known:
                    raise ConfigError(
                        f"{source}: unknown key {section}.{key} = {values[key]!r} "
                        f"(known: {', '.join(known)})"
                    )
            parts[section] = kind(**values)
        return cls(**parts)

    @classmethod
    def from_toml(cls, path) -> RobotParams:
        """Read a TOML file in the schema of the module docstring.

        Raises
        ------
        ConfigError
            If the file cannot be read or parsed, or any value is invalid.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read the config file ({exc.strerror})") from None
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{path}: not a UTF-8 text file (byte {exc.start}: "
                              f"{exc.object[exc.start:exc.start + 1]!r}); TOML is UTF-8 "
                              "text") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML ({exc})") from exc
        return cls.from_dict(data, source=str(path))

    def to_dict(self) -> dict:
        """The nested mapping of the TOML schema (lists, not tuples)."""

        def plain(value):
            if isinstance(value, tuple):
                return [plain(v) for v in value]
            return value

        return {
            name: {f.name: plain(getattr(part, f.name)) for f in dataclasses.fields(part)
                   if getattr(part, f.name) is not None}
            for name, part in (("geometry", self.geometry), ("motor", self.motor),
                               ("masses", self.masses))
        }

    def inertias(self):
        """Centroidal inertias in kg m^2, defaults filled in.

        Returns
        -------
        link1, link2 : tuple of 3 float
            Per chain (a uniform bar's inertia depends on that chain's length).
        platform : float
        """
        g, m = self.geometry, self.masses

        def bars(value, mass, lengths):
            return tuple(value if value is not None else mass * li**2 / 12 for li in lengths)

        c = g.platform
        sides2 = sum(math.dist(c[i], c[(i + 1) % 3]) ** 2 for i in range(3))
        return (bars(m.link1_inertia, m.link1, g.link1), bars(m.link2_inertia, m.link2, g.link2),
                m.platform_inertia if m.platform_inertia is not None else m.platform * sides2 / 36)

    def to_toml(self, path=None) -> str:
        """Return the parameters as TOML text, and write it to ``path`` when given."""
        text = tomli_w.dumps(self.to_dict())
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text
