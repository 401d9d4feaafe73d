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

    The defaults are the paper's robot (Table 1: l_i1 = 400 mm, l_i2 = 600 mm) with the
    geometry the paper leaves out: an equilateral base of 1 m side, and platform joints on
    a circle of radius 0.2 m about P at 210, 330 and 90 degrees (a triangle of side
    0.346 m, Table 1's 350 mm platform).  Values are checked and converted to tuples of
    floats on construction; frozen and hashable.

    Parameters
    ----------
    base : tuple of 3 (x, y), optional
        Actuated joints A_i in the base frame [m]; not collinear.
    link1 : tuple of 3 float, optional
        Lengths l_i1 of the actuated links A_i B_i, positive [m].
    link2 : tuple of 3 float, optional
        Lengths l_i2 of the passive links B_i C_i, positive [m].
    platform : tuple of 3 (x, y), optional
        Platform joints c_i in the platform frame (origin P, x axis at phi = 0) [m]; not
        collinear.
    mode : tuple of 3 int, optional
        Working mode per chain, +1 or -1 (default all +1): mode_i = +1 when
        theta_i = atan2(C_iy - A_iy, C_ix - A_ix) + acos((l1^2 - l2^2 + d^2) / (2 l1 d)),
        the elbow B_i to the left of the line A_i -> C_i.

    Raises
    ------
    ConfigError
        For a value that is not a number, not finite, not positive (lengths), a mode other
        than +1 or -1, or collinear base or platform joints; the message names the key.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> g = rrr.Geometry(link1=(0.45, 0.45, 0.45))
    >>> g.link1, g.link2
    ((0.45, 0.45, 0.45), (0.6, 0.6, 0.6))
    >>> print(f"{g.characteristic_length_m:.3f}")
    0.200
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
        """Actuated joints A_i in the base frame, shape (3, 2) [m]."""
        return np.array(self.base, dtype=float)

    @property
    def platform_array(self) -> np.ndarray:
        """Platform joints c_i in the platform frame, shape (3, 2) [m]."""
        return np.array(self.platform, dtype=float)

    @property
    def characteristic_length_m(self) -> float:
        """Mean distance ``|P C_i|`` [m]: the length that makes rotations compare to translations.

        It scales the rotational column of the Jacobian in the condition number, and the
        orientation component of pose distances (a rotation of 1 rad moves the platform
        joints by about this many metres).
        """
        return float(np.mean(np.linalg.norm(self.platform_array, axis=1)))


@dataclass(frozen=True)
class Motor:
    """DC motor of eqs. (5)-(6), Table 1.  The same motor drives each of the three chains.

    ``J theta'' = Kt i_a - b theta'`` (eq. (5)) and ``La i_a' = -Ra i_a - Kb theta' + V_a``
    (eq. (6)), at the motor shaft.  Defaults are Table 1's; frozen and hashable.

    Parameters
    ----------
    Kt : float, optional
        Torque constant, positive [N m/A].
    Kb : float, optional
        Back-EMF constant, positive [V s/rad].
    b : float, optional
        Viscous friction at the shaft, non-negative [N m s/rad].
    J : float, optional
        Rotor inertia, positive [kg m^2].
    Ra : float, optional
        Armature resistance, non-negative [ohm].
    La : float, optional
        Armature inductance, positive [H].
    i_max_A : float, optional
        Current limit that optimal control respects (default 6 A, the continuous current
        of such a motor: the paper gives none) [A].
    omega_max_rad_s : float, optional
        Shaft speed limit that optimal control respects (default 10,000 rpm) [rad/s].

    Raises
    ------
    ConfigError
        For a value that is not a finite number, or not positive (non-negative for ``b``
        and ``Ra``), naming the key.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> m = rrr.Motor()
    >>> m.Kt, m.Kb, m.Ra
    (0.0302, 0.0946, 0.316)
    >>> print(f"{m.omega_max_rad_s:.1f}")
    1047.2
    """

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
    its centroid, a, b, c its sides); :meth:`RobotParams.inertias` fills them in.

    Parameters
    ----------
    link1 : float, optional
        Mass of each actuated link A_i B_i (default 0.8) [kg].
    link2 : float, optional
        Mass of each passive link B_i C_i (default 1.2) [kg].
    platform : float, optional
        Mass of the moving platform (default 1.5) [kg].
    link1_inertia : float or None, optional
        Centroidal inertia of an actuated link; None (default) for a uniform bar [kg m^2].
    link2_inertia : float or None, optional
        Centroidal inertia of a passive link; None (default) for a uniform bar [kg m^2].
    platform_inertia : float or None, optional
        Centroidal inertia of the platform; None (default) for a uniform triangular plate
        [kg m^2].

    Raises
    ------
    ConfigError
        For a value that is not a finite positive number, naming the key.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> rrr.Masses(link2_inertia=0.04)
    Masses(link1=0.8, link2=1.2, platform=1.5, link1_inertia=None, link2_inertia=0.04,
           platform_inertia=None)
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
    """All parameters of the robot.  Frozen and hashable, so models can be cached on it.

    Every function of the package that takes ``params`` defaults to
    :meth:`RobotParams.paper`.  Build variants with ``dataclasses.replace``, from a
    nested mapping (:meth:`from_dict`) or from a TOML file (:meth:`from_toml`; the schema
    is in the docstring of :mod:`rrr_analysis.params`).

    Parameters
    ----------
    geometry : Geometry, optional
        Joints, link lengths and working mode (default: the paper's).
    motor : Motor, optional
        The DC motor of each chain (default: Table 1's).
    masses : Masses, optional
        Masses and inertias of the moving bodies (default: Table 1's).

    Examples
    --------
    >>> import dataclasses
    >>> import rrr_analysis as rrr
    >>> paper = rrr.RobotParams.paper()
    >>> paper.geometry.link1, paper.motor.Kt, paper.masses.platform
    ((0.4, 0.4, 0.4), 0.0302, 1.5)
    >>> stronger = dataclasses.replace(paper, motor=rrr.Motor(Kt=0.035))
    >>> stronger == paper, stronger.geometry == paper.geometry
    (False, True)
    """

    geometry: Geometry = field(default_factory=Geometry)
    motor: Motor = field(default_factory=Motor)
    masses: Masses = field(default_factory=Masses)

    @classmethod
    def paper(cls) -> RobotParams:
        """Table 1 of the paper plus the base and platform geometry of the project notes.

        Returns
        -------
        RobotParams
            The defaults of :class:`Geometry`, :class:`Motor` and :class:`Masses`.

        Examples
        --------
        >>> import rrr_analysis as rrr
        >>> rrr.RobotParams.paper() == rrr.RobotParams()
        True
        """
        return cls()

    @classmethod
    def from_dict(cls, data: dict, *, source: str = "config") -> RobotParams:
        """Build parameters from a nested mapping; absent keys keep the paper's values.

        Parameters
        ----------
        data : dict
            Sections ``"geometry"``, ``"motor"``, ``"masses"`` (any subset), each a
            mapping of field names to values in SI units, as in the TOML schema of
            :mod:`rrr_analysis.params`.
        source : str, optional
            Where ``data`` comes from, for the error messages (default ``"config"``).

        Returns
        -------
        RobotParams
            The paper's parameters with the given values replaced.

        Raises
        ------
        ConfigError
            For an unknown section or key, or any invalid value.

        Examples
        --------
        >>> import rrr_analysis as rrr
        >>> p = rrr.RobotParams.from_dict({"geometry": {"link1": [0.45, 0.45, 0.45]},
        ...                                "motor": {"Kt": 0.035}})
        >>> p.geometry.link1, p.motor.Kt, p.motor.Kb
        ((0.45, 0.45, 0.45), 0.035, 0.0946)
        >>> rrr.RobotParams.from_dict({"motor": {"kt": 0.035}})
        Traceback (most recent call last):
        ...
        rrr_analysis.errors.ConfigError: config: unknown key motor.kt = 0.035 (known: Kt, ...)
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
        """Read a TOML file in the schema of :mod:`rrr_analysis.params`.

        Parameters
        ----------
        path : str or os.PathLike
            The TOML file (UTF-8); any subset of the sections and keys of
            :meth:`from_dict`.

        Returns
        -------
        RobotParams
            The paper's parameters with the file's values replaced.

        Raises
        ------
        ConfigError
            If the file cannot be read or parsed, or any value is invalid.

        Examples
        --------
        >>> import tempfile
        >>> from pathlib import Path
        >>> import rrr_analysis as rrr
        >>> with tempfile.TemporaryDirectory() as folder:
        ...     path = Path(folder) / "robot.toml"
        ...     heavy = rrr.RobotParams.from_dict({"masses": {"platform": 2.0}})
        ...     _ = heavy.to_toml(path)
        ...     back = rrr.RobotParams.from_toml(path)
        >>> back == heavy, back.masses.platform
        (True, 2.0)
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
        """Convert to the nested mapping of the TOML schema (lists, not tuples).

        Returns
        -------
        dict
            ``{"geometry": {...}, "motor": {...}, "masses": {...}}`` in SI units; inertias
            left as None are omitted.  :meth:`from_dict` of it gives back an equal object.

        Examples
        --------
        >>> import rrr_analysis as rrr
        >>> d = rrr.RobotParams.paper().to_dict()
        >>> d["geometry"]["link2"], sorted(d["masses"])
        ([0.6, 0.6, 0.6], ['link1', 'link2', 'platform'])
        >>> rrr.RobotParams.from_dict(d) == rrr.RobotParams.paper()
        True
        """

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
        link1 : tuple of 3 float
            Inertia of each chain's actuated link about its centre (a uniform bar's
            depends on that chain's length) [kg m^2].
        link2 : tuple of 3 float
            Inertia of each chain's passive link about its centre [kg m^2].
        platform : float
            Inertia of the platform about its centroid [kg m^2].

        Examples
        --------
        >>> import rrr_analysis as rrr
        >>> link1, link2, platform = rrr.RobotParams.paper().inertias()
        >>> round(link1[0], 6), round(link2[0], 6), round(platform, 6)
        (0.010667, 0.036, 0.015)
        """
        g, m = self.geometry, self.masses

        def bars(value, mass, lengths):
            return tuple(value if value is not None else mass * li**2 / 12 for li in lengths)

        c = g.platform
        sides2 = sum(math.dist(c[i], c[(i + 1) % 3]) ** 2 for i in range(3))
        return (bars(m.link1_inertia, m.link1, g.link1), bars(m.link2_inertia, m.link2, g.link2),
                m.platform_inertia if m.platform_inertia is not None else m.platform * sides2 / 36)

    def to_toml(self, path=None) -> str:
        """Return the parameters as TOML text, and write it to ``path`` when given.

        Parameters
        ----------
        path : str or os.PathLike or None, optional
            File to write (UTF-8, overwritten); None (default) writes nothing.

        Returns
        -------
        str
            The TOML text of :meth:`to_dict`; :meth:`from_toml` reads it back exactly.

        Examples
        --------
        >>> import rrr_analysis as rrr
        >>> text = rrr.RobotParams.paper().to_toml()
        >>> text.splitlines()[0]
        '[geometry]'
        """
        text = tomli_w.dumps(self.to_dict())
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text
