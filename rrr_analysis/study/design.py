"""The varied settings of a study (:class:`Vary`: a distribution or a grid axis), the
designs that sample them, and their draws.

Every design but the grid samples the unit cube [0, 1)^d and maps each column through its
key's inverse CDF (:meth:`Vary.ppf`): the cube's uniform measure
becomes the declared distributions, so Sobol' indices computed on the cube are the indices
of the declared distributions.  The samples are a function of (design, d, n, seed) alone:
the runner cuts the rows into chunks afterwards, so the number of workers changes nothing.

- ``random``: independent uniform samples, ``numpy.random.default_rng(seed).random``;
- ``lhs``: a Latin hypercube, one sample in each of the n strata of every column
  (:class:`scipy.stats.qmc.LatinHypercube`);
- ``saltelli``: Saltelli's extension of a scrambled Sobol' sequence,
  :func:`SALib.sample.sobol.sample` without second-order indices, n (d + 2) rows in SALib's
  order so that :func:`SALib.analyze.sobol.analyze` can read the outputs;
- ``grid``: the Cartesian product of the axes' values, the first axis slowest.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..settings import SETTINGS, TRAJECTORY_SETTINGS

__all__ = ["DISTRIBUTIONS", "DESIGNS", "Vary", "unit_samples", "draws", "n_rows",
           "unit_problem"]

#: the designs of a study
DESIGNS = ("random", "lhs", "grid", "saltelli")
#: the distributions of a varied key and their parameters, in the order a file gives them
DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "lognormal": ("median", "sigma"),
    "truncnormal": ("mean", "std", "low", "high"),
    "integers": ("low", "high"),
}

#: kinds of setting that can take a drawn number (see rrr_analysis.settings.Setting.kind)
_LIST_LENGTH = {"vector2": 2, "vector3": 3}
_NUMERIC_KINDS = ("float", "int", *_LIST_LENGTH)
_INDEXED = re.compile(r"^(?P<base>[^\[\]]+)\[(?P<index>[0-9]+)\]$")
#: the unbounded inverse CDFs are infinite at 0 and 1; a unit sample there (probability
#: 2^-53 a draw) is moved to the nearest interior double instead of becoming an infinite draw
_U_LOW, _U_HIGH = float(np.nextafter(0.0, 1.0)), float(np.nextafter(1.0, 0.0))


# -- the varied keys --------------------------------------------------------------------------

def _vary_label(key) -> str:
    """How a message names a varied key: as the file writes it, ``vary."mismatch.Kb"``."""
    return f"vary.{json.dumps(str(key))}"


def _one_line(text) -> str:
    # the CLI prints the message as one line and exits; a multi-line cause would break it up
    return " ".join(str(text).split())


class _Frozen(Mapping):
    """A read-only mapping that pickles (a ``MappingProxyType`` does not, and a study is
    sent to workers) and hashes by its content, so a frozen study is hashable."""

    __slots__ = ("_data",)

    def __init__(self, data=()):
        self._data = dict(data)

    def __getitem__(self, key):
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self):
        return len(self._data)

    def __eq__(self, other):
        return isinstance(other, Mapping) and self._data == dict(other.items())

    def __hash__(self):
        return hash(json.dumps(_thaw(self), sort_keys=True, default=repr))

    def __repr__(self):
        return repr(self._data)

    def __reduce__(self):
        return (_Frozen, (self._data,))


def _freeze(value):
    """``value`` with its tables as :class:`_Frozen` and its lists as tuples."""
    if isinstance(value, Mapping):
        return _Frozen({k: _freeze(v) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def _thaw(value):
    """Plain data again (dicts and lists): what JSON, TOML and ``Scenario.replace`` take."""
    if isinstance(value, Mapping):
        return {k: _thaw(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_thaw(v) for v in value]
    return value


def _number(value, label, *, whole=False) -> float | int:
    """A finite number (an int when ``whole``); ConfigError naming ``label`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{label} = {value!r}: expected a {'whole ' if whole else ''}number")
    value = value.item() if isinstance(value, np.generic) else value
    if not math.isfinite(value):
        raise ConfigError(f"{label} = {value!r}: must be finite")
    if whole:
        if isinstance(value, float) and not value.is_integer():
            raise ConfigError(f"{label} = {value!r}: expected a whole number")
        return int(value)
    return float(value)


@dataclass(frozen=True)
class _Target:
    """Where a varied key lands in a scenario: the setting, and the entry of a list one."""

    setting: str        # the setting's dotted key, without an index
    index: int | None   # the entry of a list setting, or None for the whole setting
    kind: str           # the setting's kind: float, int, vector2 or vector3
    length: int         # entries of a list setting, 0 for a number


def _target(key) -> _Target:
    """The setting a varied key names.

    Raises
    ------
    ConfigError
        For a key that names no setting, a setting that is not a number (text, a switch, a
        table), or an index on a number or past the end of a list.
    """
    label = _vary_label(key)
    if not isinstance(key, str) or not key:
        raise ConfigError(f"{label}: a varied key is a non-empty dotted setting name")
    match = _INDEXED.match(key)
    name, index = (match["base"], int(match["index"])) if match else (key, None)
    setting = SETTINGS.get(name) or next(
        (s for s in TRAJECTORY_SETTINGS if s.key == name), None)
    if setting is None:
        raise ConfigError(f"{label}: unknown setting {name!r} (rrr-report --list-settings "
                          "prints them)")
    if setting.kind not in _NUMERIC_KINDS:
        what = "a table of settings" if setting.kind == "group" else f"a {setting.kind}"
        raise ConfigError(f"{label}: {name} is {what}; only numbers and lists of numbers "
                          "can be varied")
    length = _LIST_LENGTH.get(setting.kind, 0)
    if index is not None:
        if not length:
            raise ConfigError(f"{label}: {name} is a number, not a list: it takes no index")
        if index >= length:
            raise ConfigError(f"{label}: index {index} is past the end of {name} (a list of "
                              f"{length}: indices 0 to {length - 1})")
    return _Target(name, index, setting.kind, length)


@dataclass(frozen=True)
class Vary:
    """One varied setting of a study: a distribution of its values, or a grid axis.

    The ``[vary."key"]`` table of a study file (:meth:`from_table` reads one).  Every
    design but the grid maps its unit samples through :meth:`ppf`, the distribution's
    inverse CDF; a grid takes the axis' values as they are.  Checked when built.

    Parameters
    ----------
    key : str
        The setting as written in the file: a dotted key of ``Scenario.replace``
        (``"mismatch.Kb"``, ``"control.smc.K"``, ``"seed"``), or one entry of a list setting
        (``"disturbance.amplitudes_Nm[1]"``).  A list setting without an index takes the
        drawn value in every entry.
    distribution : {"uniform", "normal", "lognormal", "truncnormal", "integers"} or None
        One of :data:`DISTRIBUTIONS`; None on a grid axis.
    params : mapping of str to float, optional
        The distribution's parameters by name, in the setting's own unit [unit of the
        setting] (a mismatch factor [-], ``dt_s`` [s], ...): ``uniform`` (low, high),
        ``normal`` (mean, std), ``lognormal`` (median, sigma: the standard deviation of
        the log [-]), ``truncnormal`` (mean, std, low, high: the normal cut to the
        interval from low to high), ``integers`` (low, high, both inclusive).  Empty
        (default) on a grid axis.
    grid : tuple of float or None, optional
        A grid axis: its values, in the setting's unit [unit of the setting] (a linspace
        already expanded; :meth:`from_table` expands ``grid = [start, stop, count]``).
        None (default) for a distribution.

    Raises
    ------
    ConfigError
        For an unknown key, distribution or parameter, a missing parameter, or parameters
        that define no distribution (low >= high, std <= 0, ...); a whole-number setting
        (``seed``, ``smc_substeps``) takes ``integers`` or a grid of whole numbers.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> kb = rrr.Vary("mismatch.Kb", "normal", {"mean": 1.0, "std": 0.02})
    >>> kb.centre
    1.0
    >>> np.round(kb.ppf([0.025, 0.5, 0.975]), 4)  # the central 95 % of the true Kb factors
    array([0.9608, 1.    , 1.0392])

    A grid axis of a file's table, ``grid = [start, stop, count]``:

    >>> rrr.Vary.from_table("mismatch.J", {"grid": [0.5, 2.0, 4]}).grid
    (0.5, 1.0, 1.5, 2.0)
    """

    key: str
    distribution: str | None
    params: Mapping[str, float] = field(default_factory=dict)
    grid: tuple[float, ...] | None = None

    def __post_init__(self):
        label = _vary_label(self.key)
        target = _target(self.key)
        if (self.distribution is None) == (self.grid is None):
            raise ConfigError(f"{label}: give either a distribution or a grid axis, not "
                              f"{'both' if self.grid is not None else 'neither'}")
        if self.grid is not None:
            self._check_grid(label, target)
        else:
            self._check_distribution(label, target)

    def _check_grid(self, label, target):
        if self.params:
            raise ConfigError(f"{label}: a grid axis takes no distribution parameters "
                              f"(got {', '.join(self.params)})")
        object.__setattr__(self, "params", _Frozen())
        if isinstance(self.grid, (str, bytes, Mapping)) or not hasattr(self.grid, "__len__"):
            raise ConfigError(f"{label}.values = {self.grid!r}: expected a list of numbers")
        if len(self.grid) < 1:
            raise ConfigError(f"{label}.values = []: a grid axis needs at least one value")
        whole = target.kind == "int"
        values = tuple(float(_number(v, f"{label}.values[{i}]", whole=whole))
                       for i, v in enumerate(self.grid))
        object.__setattr__(self, "grid", values)

    def _check_distribution(self, label, target):
        if not isinstance(self.distribution, str) or self.distribution not in DISTRIBUTIONS:
            raise ConfigError(f"{label}.distribution = {self.distribution!r}: unknown (choose "
                              f"from {', '.join(DISTRIBUTIONS)})")
        if target.kind == "int" and self.distribution != "integers":
            # a continuous draw would be refused by every run of a whole-number setting
            raise ConfigError(f"{label}.distribution = {self.distribution!r}: "
                              f"{target.setting} is a whole-number setting; use "
                              "distribution = \"integers\" (or a grid of whole numbers)")
        names = DISTRIBUTIONS[self.distribution]
        if not isinstance(self.params, Mapping):
            raise ConfigError(f"{label}: parameters {self.params!r}: expected a table")
        unknown = [k for k in self.params if k not in names]
        if unknown:
            raise ConfigError(f"{label}.{unknown[0]} = {self.params[unknown[0]]!r}: not a "
                              f"parameter of {self.distribution} (it takes "
                              f"{', '.join(names)})")
        missing = [k for k in names if k not in self.params]
        if missing:
            raise ConfigError(f"{label}: distribution {self.distribution!r} needs "
                              f"{', '.join(missing)}")
        whole = self.distribution == "integers"
        p = {k: _number(self.params[k], f"{label}.{k}", whole=whole) for k in names}
        for name in ("std", "sigma"):
            if name in p and not p[name] > 0:
                raise ConfigError(f"{label}.{name} = {p[name]!r}: must be > 0")
        if "low" in p:
            if whole and not p["low"] <= p["high"]:
                raise ConfigError(f"{label}.low = {p['low']!r}: must be <= high = "
                                  f"{p['high']!r}")
            if not whole and not p["low"] < p["high"]:
                raise ConfigError(f"{label}.low = {p['low']!r}: must be < high = "
                                  f"{p['high']!r}")
        object.__setattr__(self, "params", _Frozen(p))

    @property
    def integer(self) -> bool:
        """Whether the values are whole numbers.

        True for an ``integers`` distribution, or any axis of a whole-number setting
        (which takes nothing else); the runs table then holds the values as integers.
        """
        return self.distribution == "integers" or _target(self.key).kind == "int"

    @property
    def centre(self) -> float:
        """A typical value, in the setting's unit: the median, or the grid's middle value.

        The median of the distribution, or the middle entry of the grid axis (the upper
        middle of an even count): the value the study's check applies to the base
        scenario.
        """
        if self.grid is not None:
            return self.grid[len(self.grid) // 2]
        return float(self.ppf(np.array([0.5]))[0])

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The inverse CDF: unit-interval samples to values of the distribution.

        Parameters
        ----------
        u : array_like
            Samples in the unit interval, from 0 to 1 inclusive [-].

        Returns
        -------
        numpy.ndarray
            Values in the setting's unit, float64 of the shape of ``u`` (whole numbers
            for ``integers``).

        Raises
        ------
        ValueError
            On a grid axis, or for samples outside [0, 1].
        """
        if self.distribution is None:
            raise ValueError(f"{_vary_label(self.key)}: a grid axis has no distribution")
        u = np.asarray(u, dtype=np.float64)
        if not np.all((u >= 0.0) & (u <= 1.0)):  # NaN fails too
            bad = u[~((u >= 0.0) & (u <= 1.0))]
            raise ValueError(f"{_vary_label(self.key)}: unit samples must be in [0, 1] "
                             f"({bad.size} are not, e.g. {bad.flat[0]!r})")
        p, dist = self.params, self.distribution
        if dist == "uniform":
            return p["low"] + u * (p["high"] - p["low"])
        if dist == "integers":
            # equal strata of the unit interval, one per integer; u = 1 joins the top one
            count = p["high"] - p["low"] + 1
            return np.minimum(p["low"] + np.floor(u * count), float(p["high"]))
        from scipy.special import ndtri

        if dist == "normal":
            return p["mean"] + p["std"] * ndtri(np.clip(u, _U_LOW, _U_HIGH))
        if dist == "lognormal":
            return p["median"] * np.exp(p["sigma"] * ndtri(np.clip(u, _U_LOW, _U_HIGH)))
        from scipy.stats import truncnorm

        a, b = (p["low"] - p["mean"]) / p["std"], (p["high"] - p["mean"]) / p["std"]
        x = truncnorm.ppf(u, a, b, loc=p["mean"], scale=p["std"])
        return np.clip(x, p["low"], p["high"])  # rounding in the far tails

    def to_table(self) -> dict:
        """Return the ``[vary."key"]`` table of a study file for this key.

        Returns
        -------
        dict
            ``{"distribution": name, **params}``, or ``{"values": [...]}`` for a grid axis
            (expanded): what :meth:`from_table` takes back.
        """
        if self.grid is not None:
            return {"values": list(self.grid)}
        return {"distribution": self.distribution, **self.params}

    @classmethod
    def from_table(cls, key, table) -> Vary:
        """Build the varied key of a study file's ``[vary."key"]`` table.

        Parameters
        ----------
        key : str
            The varied key, as the table names it (``"mismatch.Kb"``,
            ``"disturbance.amplitudes_Nm[1]"``).
        table : mapping
            ``distribution`` and its parameters (see :class:`Vary`), or a grid axis:
            ``grid = [start, stop, count]`` (``numpy.linspace``, each value rounded to 12
            significant digits) or ``values = [...]``.

        Returns
        -------
        Vary
            The varied key, checked.

        Raises
        ------
        ConfigError
            Naming the key and what is wrong with its table.
        """
        label = _vary_label(key)
        if not isinstance(table, Mapping):
            raise ConfigError(f"{label} = {table!r}: expected a table (distribution and its "
                              "parameters, or grid/values)")
        table = dict(table)
        if not ({"distribution", "grid", "values"} & set(table)):
            nested = [k for k, v in table.items() if isinstance(v, Mapping)]
            hint = (f" (a dotted key is quoted: [vary.\"{key}.{nested[0]}\"], not "
                    f"[vary.{key}.{nested[0]}])" if nested else "")
            raise ConfigError(f"{label}: no distribution, grid or values{hint}")
        if "grid" in table or "values" in table:
            if "grid" in table and "values" in table:
                raise ConfigError(f"{label}: give grid = [start, stop, count] or values, "
                                  "not both")
            if "distribution" in table:
                raise ConfigError(f"{label}: give a distribution or a grid axis, not both")
            extra = [k for k in table if k not in ("grid", "values")]
            if extra:
                raise ConfigError(f"{label}.{extra[0]} = {table[extra[0]]!r}: a grid axis "
                                  "takes only grid or values")
            if "values" in table:
                values = table["values"]
                if isinstance(values, (str, bytes, Mapping)) or not isinstance(
                        values, (list, tuple)):
                    raise ConfigError(f"{label}.values = {values!r}: expected a list of "
                                      "numbers")
                return cls(key, None, {}, tuple(values))
            spec = table["grid"]
            if not isinstance(spec, (list, tuple)) or len(spec) != 3:
                raise ConfigError(f"{label}.grid = {spec!r}: expected [start, stop, count]")
            start = _number(spec[0], f"{label}.grid[0] (start)")
            stop = _number(spec[1], f"{label}.grid[1] (stop)")
            count = _number(spec[2], f"{label}.grid[2] (count)", whole=True)
            if count < 1:
                raise ConfigError(f"{label}.grid[2] (count) = {count!r}: must be >= 1")
            # rounded to 12 significant digits: [0.95, 1.05, 41] is 0.9525, not
            # 0.9524999999999999, in every table and file
            values = (float(f"{v:.12g}") for v in np.linspace(start, stop, count))
            return cls(key, None, {}, tuple(values))
        params = {k: v for k, v in table.items() if k != "distribution"}
        return cls(key, table["distribution"], params, None)



# -- the designs -----------------------------------------------------------------------------


def n_rows(design: str, d: int, n: int) -> int:
    """Rows of a design of ``n`` over ``d`` keys: n, or n (d + 2) for saltelli."""
    return n * (d + 2) if design == "saltelli" else n


def unit_problem(d: int) -> dict:
    """SALib's problem of ``d`` inputs on the unit interval (the inputs are mapped to their
    distributions afterwards, by the inverse CDFs)."""
    return {"num_vars": d, "names": [f"u{j}" for j in range(d)], "bounds": [[0.0, 1.0]] * d}


def _check(design, d, n, seed):
    if design not in DESIGNS:
        raise ConfigError(f"design = {design!r}: unknown (choose from {', '.join(DESIGNS)})")
    for name, value, low in (("d", d, 1), ("n", n, 1), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ConfigError(f"{name} = {value!r}: expected a whole number >= {low}")
    if design == "saltelli" and n & (n - 1):
        raise ConfigError(f"n = {n!r}: a saltelli design needs a power of 2 (SALib's "
                          "Sobol' sequence)")


def unit_samples(design: str, d: int, n: int, seed: int) -> np.ndarray:
    """Samples of the unit cube of a design.

    Parameters
    ----------
    design : {"random", "lhs", "saltelli"}
    d : int
        Dimension (varied keys), >= 1.
    n : int
        Samples (random, lhs), or base samples (saltelli, a power of 2).
    seed : int
        Seed (>= 0): the samples are a function of (design, d, n, seed) alone.

    Returns
    -------
    ndarray, shape (n, d), or (n (d + 2), d) for saltelli
        Samples in [0, 1).

    Raises
    ------
    ConfigError
        For an unknown design, the grid (which has values, not unit samples), or a bad
        d, n or seed.
    """
    _check(design, d, n, seed)
    if design == "random":
        return np.random.default_rng(seed).random((n, d))
    if design == "lhs":
        from scipy.stats import qmc

        return qmc.LatinHypercube(d, seed=seed).random(n)
    if design == "saltelli":
        from SALib.sample import sobol

        return sobol.sample(unit_problem(d), n, calc_second_order=False, scramble=True,
                            seed=seed)
    raise ConfigError("design = 'grid': a grid has axes of values, not unit samples")


def draws(vary: Sequence, design: str, n: int, seed: int) -> np.ndarray:
    """The draws of a design: one row per run, one column per varied key.

    Parameters
    ----------
    vary : sequence of Vary
        The varied keys: grid axes for ``design = "grid"``, distributions otherwise.
    design : str
        One of :data:`DESIGNS`.
    n : int
        As in :func:`unit_samples`; for a grid, the product of the axes' counts.
    seed : int
        The study seed (a grid does not use it).

    Returns
    -------
    ndarray of float64, shape (rows, len(vary))
        Column j is ``vary[j].ppf`` of the design's unit samples, or, for a grid, the
        Cartesian product of the axes with the first axis slowest
        (``numpy.meshgrid(..., indexing="ij")``).

    Raises
    ------
    ConfigError
        For a bad design, n or seed, or axes that do not fit the design.
    """
    vary = tuple(vary)
    if not vary:
        raise ConfigError("vary: a design needs at least one varied key")
    if design == "grid":
        if any(v.grid is None for v in vary):
            raise ConfigError("design = 'grid': every varied key needs a grid axis")
        product = math.prod(len(v.grid) for v in vary)
        if n != product:
            raise ConfigError(f"n = {n!r}: a grid of these axes has {product} points")
        mesh = np.meshgrid(*[np.asarray(v.grid, dtype=np.float64) for v in vary],
                           indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)
    if any(v.grid is not None for v in vary):
        raise ConfigError(f"design = {design!r}: grid axes need design = 'grid'")
    u = unit_samples(design, len(vary), n, seed)
    return np.stack([v.ppf(u[:, j]) for j, v in enumerate(vary)], axis=1).astype(np.float64)
