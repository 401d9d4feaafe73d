"""Workspace and singularity maps, and the trajectory check.

All maps are for one working mode.  In a fixed mode the elbow of each chain keeps its side,
so det B vanishes only where a chain is stretched or folded: the type I locus *is* the
boundary of the reachable region.  Type II singularities (det A = 0) are curves inside it.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import kinematics as kin
from ._memory import check_memory
from .errors import EmptyWorkspaceError, TrajectoryError
from .params import RobotParams
from .singular_distance import count_arg as _count
from .singular_distance import distance_to_singularity, reach_box
from .singular_distance import reach_centres as _reach_centres

__all__ = [
    "WorkspaceMap",
    "OrientationWorkspace",
    "TrajectoryCheck",
    "default_bounds",
    "fixed_orientation_map",
    "orientation_workspace",
    "check_trajectory",
    "distance_to_singularity",
    "load_trajectory_csv",
    "check_map_size",
]


def _params(params):
    return params if params is not None else RobotParams.paper()


def _check_phi(phi_rad):
    try:
        phi = float(phi_rad)
    except (TypeError, ValueError):
        raise ValueError(f"phi_rad = {phi_rad!r}: must be a number (rad)") from None
    if not np.isfinite(phi):
        raise EmptyWorkspaceError(f"phi_rad = {phi_rad!r} is not finite: no pose has that "
                                  "orientation, so the workspace is empty", phi_rad=phi)
    return phi


def _check_bounds(bounds):
    """User bounds as four finite floats with x_min < x_max and y_min < y_max."""
    try:
        b = tuple(float(v) for v in bounds)
    except (TypeError, ValueError):
        raise ValueError(f"bounds = {bounds!r}: must be four numbers "
                         "(x_min, x_max, y_min, y_max) in m") from None
    if len(b) != 4:
        raise ValueError(f"bounds = {bounds!r}: must be four numbers "
                         "(x_min, x_max, y_min, y_max) in m")
    if not all(np.isfinite(b)):
        raise ValueError(f"bounds = {bounds!r}: must be finite")
    for axis, lo, hi in (("x", b[0], b[1]), ("y", b[2], b[3])):
        if not lo < hi:
            raise ValueError(f"bounds = {bounds!r}: need {axis}_min < {axis}_max, got "
                             f"{axis}_min = {lo!r}, {axis}_max = {hi!r}")
    return b


def _common_point(g, phi_rad, tol_m=1e-12):
    """A point of the three reach annuli at ``phi_rad``, or None when they have none.

    The intersection is compact, so when it is not empty its boundary holds a point, on one
    of the six bounding circles: either a whole circle lies in the other annuli, or an arc
    does, and ends where the circle meets another.  So testing one point per circle and
    every pairwise intersection of the circles decides it exactly.
    """
    centres = _reach_centres(g, phi_rad)
    r_in = np.abs(np.array(g.link1) - np.array(g.link2))
    r_out = np.array(g.link1) + np.array(g.link2)
    circles = [(centres[i], r) for i in range(3) for r in (r_in[i], r_out[i])]
    cand = [c + (r, 0.0) for c, r in circles]
    for a in range(len(circles)):
        for b in range(a + 1, len(circles)):
            (ca_, ra), (cb, rb) = circles[a], circles[b]
            d = float(np.linalg.norm(cb - ca_))
            if d == 0 or d > ra + rb or d < abs(ra - rb):
                continue
            along = (d * d + ra * ra - rb * rb) / (2 * d)
            h = np.sqrt(max(ra * ra - along * along, 0.0))
            u = (cb - ca_) / d
            mid = ca_ + along * u
            cand += [mid + h * np.array([-u[1], u[0]]), mid - h * np.array([-u[1], u[0]])]
    cand = np.array(cand)
    r = np.linalg.norm(cand[:, None, :] - centres[None], axis=2)
    ok = np.all((r >= r_in - tol_m) & (r <= r_out + tol_m), axis=1)
    return cand[np.argmax(ok)] if ok.any() else None


def _require_workspace(params, phi_rad):
    """Raise EmptyWorkspaceError when no pose at ``phi_rad`` reaches all three chains."""
    g = params.geometry
    if _common_point(g, phi_rad) is None:
        raise EmptyWorkspaceError(
            f"the workspace is empty at phi = {np.degrees(phi_rad):.6g} deg: no pose reaches "
            f"all three chains (the annuli of radii |l1 - l2| to l1 + l2 = "
            f"{_fmt(np.abs(np.array(g.link1) - np.array(g.link2)))} to "
            f"{_fmt(np.array(g.link1) + np.array(g.link2))} m about A_i - R(phi) c_i = "
            f"{_fmt(_reach_centres(g, phi_rad))} m have no common point)", phi_rad=phi_rad)


def _fmt(a):
    """An array on one line (error messages are one line)."""
    return str(np.round(np.asarray(a, dtype=float), 4).tolist())


#: peak memory per pose of the maps, bytes: measured (tracemalloc) 216 for the fixed-
#: orientation map and 62 for the orientation workspace, with margin
_MAP_BYTES_PER_POSE, _ORIENTATION_BYTES_PER_POSE = 400, 150


def check_map_size(resolution, orientation_resolution=0, n_phi=0, available_bytes=None):
    """Refuse, before allocating, maps that would not fit in memory.

    Raises
    ------
    RunTooLargeError
        Naming the resolution and the memory the map would need.
    """
    if resolution:
        check_memory(resolution**2 * _MAP_BYTES_PER_POSE,
                     f"--resolution {resolution} ({resolution**2:.3g} poses): the map",
                     available=available_bytes)
    if orientation_resolution and n_phi:
        n = orientation_resolution**2 * n_phi
        check_memory(n * _ORIENTATION_BYTES_PER_POSE,
                     f"--orientation-resolution {orientation_resolution} with --n-phi {n_phi} "
                     f"({n:.3g} poses): the orientation workspace", available=available_bytes)


def default_bounds(params=None, phi_rad=0.0, margin_m=0.01):
    """Give a box (x_min, x_max, y_min, y_max) in m that holds the workspace at ``phi_rad``.

    P must lie within l1 + l2 of A_i - R(phi) c_i for every chain: the intersection of the
    three bounding squares, widened by ``margin_m``.  The box is empty (x_min > x_max or
    y_min > y_max) when the squares do not meet.

    Parameters
    ----------
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.
    phi_rad : float, optional
        Platform orientation (default 0) [rad].
    margin_m : float, optional
        Widening on every side (default 0.01) [m].

    Returns
    -------
    tuple of 4 float
        ``(x_min, x_max, y_min, y_max)`` [m].

    Examples
    --------
    >>> import numpy as np
    >>> from rrr_analysis.workspace import default_bounds
    >>> np.round(default_bounds(), 4)
    array([-0.1832,  1.1832, -0.344 ,  1.11  ])
    """
    return reach_box(_params(params).geometry, phi_rad, margin_m)


def _evaluate(params, poses, mode, progress, desc):
    """Singularity measures of many poses in chunks, with a progress bar after 1 s."""
    km = kin.model(params)
    n = len(poses)
    parts = []
    bar = tqdm(total=n, desc=desc, unit="pose", unit_scale=True, delay=1.0,
               disable=None if progress else True, leave=False)
    with bar:
        for start in range(0, n, kin.CHUNK * 4):
            parts.append(kin._measures_raw(km, poses[start:start + kin.CHUNK * 4], mode))
            bar.update(min(kin.CHUNK * 4, n - start))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


@dataclass(frozen=True)
class WorkspaceMap:
    """Reachable region and singularity measures on an (x, y) grid at a fixed orientation.

    Made by :func:`rrr_analysis.fixed_orientation_map`.  The 2-D arrays have shape
    (len(y_m), len(x_m)) and are indexed ``[iy, ix]`` (rows are y, as ``numpy.meshgrid``
    and ``matplotlib.pyplot.pcolormesh(x_m, y_m, a)`` expect); the measures are NaN where
    the pose is unreachable (see ``reachable``).

    Parameters
    ----------
    x_m : numpy.ndarray
        Grid abscissae of the platform centre P, increasing, shape (nx,) [m].
    y_m : numpy.ndarray
        Grid ordinates of P, increasing, shape (ny,) [m].
    phi_rad : float
        The platform orientation of every pose of the map [rad].
    mode : tuple of int
        The working mode, +1 or -1 per chain.
    reach_margin_m : numpy.ndarray
        Smallest reach margin over the chains, shape (ny, nx): the distance to the type I
        locus (the boundary of the reachable set), negative outside it [m].
    det_A_normalized : numpy.ndarray
        Normalized det A (type II when 0, :class:`rrr_analysis.SingularityMeasures`),
        shape (ny, nx) [-].
    det_B_normalized : numpy.ndarray
        Normalized det B (type I when 0), shape (ny, nx) [-].
    condition_number : numpy.ndarray
        Condition number of the normalized inverse Jacobian, shape (ny, nx) [-].

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> wm = rrr.fixed_orientation_map(phi_rad=0.0, resolution=21)
    >>> wm.reachable.shape, int(wm.reachable.sum())
    ((21, 21), 208)
    >>> print(f"{wm.reachable_area_m2:.3f} m^2, max dexterity {np.nanmax(wm.dexterity):.3f}")
    1.033 m^2, max dexterity 0.849
    """

    x_m: np.ndarray
    y_m: np.ndarray
    phi_rad: float
    mode: tuple
    reach_margin_m: np.ndarray
    det_A_normalized: np.ndarray
    det_B_normalized: np.ndarray
    condition_number: np.ndarray

    @property
    def reachable(self) -> np.ndarray:
        """Boolean mask of the reachable grid points (reach margin >= 0), shape (ny, nx)."""
        return self.reach_margin_m >= 0

    @property
    def cell_area_m2(self) -> float:
        """Area of one grid cell, ``dx * dy`` [m^2]."""
        return float((self.x_m[1] - self.x_m[0]) * (self.y_m[1] - self.y_m[0]))

    @property
    def reachable_area_m2(self) -> float:
        """Area of the reachable region: reachable cells times the cell area [m^2]."""
        return float(np.count_nonzero(self.reachable) * self.cell_area_m2)

    @property
    def dexterity(self) -> np.ndarray:
        """Inverse condition number in [0, 1] [-], shape (ny, nx) (NaN where unreachable)."""
        return 1.0 / self.condition_number

    def type_II_fraction(self, tol=1e-2) -> float:
        """Fraction of the reachable area within ``|det_A_normalized| < tol``.

        A measure of how much of the workspace lies close to a type II singularity.

        Parameters
        ----------
        tol : float, optional
            Threshold on the normalized det A [-] (default 1e-2).

        Returns
        -------
        float
            Reachable grid points with ``|det_A_normalized| < tol`` over all reachable
            grid points, in [0, 1] (0 when none is reachable) [-].
        """
        r = self.reachable
        return float(np.count_nonzero(np.abs(self.det_A_normalized[r]) < tol) / max(r.sum(), 1))

    def summary(self) -> dict:
        """Summarize the map in a few numbers, as plain JSON types.

        Returns
        -------
        dict
            ``phi_rad`` [rad], ``mode``, ``grid`` ([nx, ny]), ``bounds_m`` ([x_min, x_max,
            y_min, y_max], m), ``reachable_area_m2`` [m^2], ``type_II_fraction_1e-2``
            (:meth:`type_II_fraction` at its default tolerance) and ``max_dexterity``
            (0 when nothing is reachable).
        """
        r = self.reachable
        return {
            "phi_rad": self.phi_rad,
            "mode": list(self.mode),
            "grid": [len(self.x_m), len(self.y_m)],
            "bounds_m": [float(self.x_m[0]), float(self.x_m[-1]), float(self.y_m[0]),
                         float(self.y_m[-1])],
            "reachable_area_m2": self.reachable_area_m2,
            "type_II_fraction_1e-2": self.type_II_fraction(),
            "max_dexterity": float(np.nanmax(self.dexterity)) if r.any() else 0.0,
        }

    def to_npz(self, path):
        """Save the map's fields to a compressed ``.npz`` file (read back by :meth:`from_npz`).

        Parameters
        ----------
        path : str or os.PathLike or file-like
            Where to write; ``numpy.savez_compressed`` appends ``.npz`` to a name without it.
        """
        np.savez_compressed(path, x_m=self.x_m, y_m=self.y_m, phi_rad=self.phi_rad,
                            mode=np.array(self.mode), reach_margin_m=self.reach_margin_m,
                            det_A_normalized=self.det_A_normalized,
                            det_B_normalized=self.det_B_normalized,
                            condition_number=self.condition_number)

    @classmethod
    def from_npz(cls, path) -> WorkspaceMap:
        """Read a map written by :meth:`to_npz`.

        Parameters
        ----------
        path : str or os.PathLike or file-like
            The ``.npz`` file.

        Returns
        -------
        WorkspaceMap
            The map, its arrays equal to those saved.
        """
        with np.load(path) as d:
            return cls(d["x_m"], d["y_m"], float(d["phi_rad"]), tuple(int(m) for m in d["mode"]),
                       d["reach_margin_m"], d["det_A_normalized"], d["det_B_normalized"],
                       d["condition_number"])


def _grid(params, phi_rad, resolution, bounds):
    n = _count("resolution", resolution, 2)
    x0, x1, y0, y1 = _check_bounds(bounds) if bounds is not None else default_bounds(params,
                                                                                   phi_rad)
    return np.linspace(x0, x1, n), np.linspace(y0, y1, n)


def fixed_orientation_map(params=None, phi_rad=0.0, mode=None, resolution=400, bounds=None,
                          progress=False) -> WorkspaceMap:
    """Map the reachable region, singularity measures and dexterity at a fixed orientation.

    Every point of a ``resolution`` x ``resolution`` grid of the platform centre P is
    evaluated at orientation ``phi_rad`` (batched through ``casadi.Function.map``); the
    memory the map needs is checked first.  In a fixed working mode the type I locus is
    the boundary of the reachable region; type II singularities are the curves where
    ``det_A_normalized`` changes sign inside it.

    Parameters
    ----------
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.
    phi_rad : float, optional
        Platform orientation (default 0) [rad].
    mode : sequence of 3 int, optional
        Working mode, +1 or -1 per chain; default ``params.geometry.mode``.
    resolution : int, optional
        Grid points per axis, at least 2 (default 400: 160,000 poses, about a second).
    bounds : tuple of 4 float, optional
        ``(x_min, x_max, y_min, y_max)`` of the grid [m]; default the box that holds the
        workspace at ``phi_rad`` (``default_bounds``: the reach of every chain, widened
        by 1 cm).
    progress : bool, optional
        Show a progress bar on the terminal when the map takes longer than a second
        (default False).

    Returns
    -------
    WorkspaceMap
        The grid, the reach margin and the singularity measures (NaN where unreachable).

    Raises
    ------
    EmptyWorkspaceError
        If no pose at ``phi_rad`` reaches all three chains (links too short for the base,
        say), or ``phi_rad`` is not finite.
    RunTooLargeError
        If the map would need more memory than is available.
    ValueError
        If ``resolution`` is not an integer >= 2, or ``bounds`` are not four finite numbers
        with x_min < x_max and y_min < y_max.

    Examples
    --------
    A coarse map of the paper's robot at phi = 0.2 rad, on a box around the centre:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> wm = rrr.fixed_orientation_map(phi_rad=0.2, resolution=11, bounds=(0.3, 0.7, 0.2, 0.5))
    >>> wm.x_m[:3]
    array([0.3 , 0.34, 0.38])
    >>> int(wm.reachable.sum()), round(wm.reachable_area_m2, 3)
    (111, 0.133)
    >>> print(f"{np.nanmin(np.abs(wm.det_A_normalized)):.3f}, {wm.type_II_fraction():.3f}")
    0.249, 0.000
    """
    params = _params(params)
    m = kin._mode(mode, params)
    phi_rad = _check_phi(phi_rad)
    _require_workspace(params, phi_rad)
    check_map_size(_count("resolution", resolution, 2))
    x, y = _grid(params, phi_rad, resolution, bounds)
    X, Y = np.meshgrid(x, y)
    poses = np.stack([X.ravel(), Y.ravel(), np.full(X.size, float(phi_rad))], 1)
    raw = _evaluate(params, poses, m, progress, "workspace map")
    margin = raw["margin"].min(axis=1).reshape(X.shape)
    mask = margin < 0

    def field(name):
        a = raw[name].reshape(X.shape).copy()
        a[mask] = np.nan
        return a

    return WorkspaceMap(x, y, float(phi_rad), tuple(int(v) for v in m), margin,
                        field("det_A_n"), field("det_B_n"), field("cond"))


@dataclass(frozen=True)
class OrientationWorkspace:
    """Orientations reachable at each (x, y): ``reachable[iy, ix, k]`` for ``phi_rad[k]``.

    Made by :func:`rrr_analysis.orientation_workspace`.  Reachability is that of the
    three chains (the reach annuli), the same in every working mode.

    Parameters
    ----------
    x_m : numpy.ndarray
        Grid abscissae of the platform centre P, shape (nx,) [m].
    y_m : numpy.ndarray
        Grid ordinates of P, shape (ny,) [m].
    phi_rad : numpy.ndarray
        The sampled orientations, uniform on [-pi, pi), shape (n_phi,) [rad].
    mode : tuple of int
        The working mode, +1 or -1 per chain.
    reachable : numpy.ndarray
        Boolean, shape (ny, nx, n_phi): True where the pose (x_m[ix], y_m[iy],
        phi_rad[k]) can be assembled.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> ow = rrr.orientation_workspace(resolution=21, n_phi=36)
    >>> ow.reachable.shape
    (21, 21, 36)
    >>> s = ow.summary()
    >>> print(f"{s['any_orientation_area_m2']:.3f} {s['all_orientations_area_m2']:.3f}")
    1.423 0.145
    """

    x_m: np.ndarray
    y_m: np.ndarray
    phi_rad: np.ndarray
    mode: tuple
    reachable: np.ndarray

    @property
    def range_rad(self) -> np.ndarray:
        """Measure of the reachable orientation set at each (x, y), 0 to 2 pi [rad].

        An array of shape (ny, nx): the number of reachable sampled orientations times
        ``2 pi / n_phi``.
        """
        return self.reachable.sum(axis=2) * (2 * np.pi / len(self.phi_rad))

    @property
    def phi_min_rad(self):
        """Smallest reachable orientation at each (x, y) [rad] (NaN where none)."""
        phi = np.where(self.reachable, self.phi_rad, np.inf).min(axis=2)
        return np.where(np.isfinite(phi), phi, np.nan)

    @property
    def phi_max_rad(self):
        """Largest reachable orientation at each (x, y) [rad] (NaN where none)."""
        phi = np.where(self.reachable, self.phi_rad, -np.inf).max(axis=2)
        return np.where(np.isfinite(phi), phi, np.nan)

    def summary(self) -> dict:
        """Summarize the orientation workspace in a few numbers, as plain JSON types.

        Returns
        -------
        dict
            ``grid`` ([nx, ny, n_phi]), ``any_orientation_area_m2`` (area where some
            sampled orientation is reachable) [m^2], ``all_orientations_area_m2`` (where
            every one is: the dexterous workspace) [m^2] and ``max_orientation_range_deg``
            [deg].
        """
        cell = (self.x_m[1] - self.x_m[0]) * (self.y_m[1] - self.y_m[0])
        full = self.reachable.all(axis=2)
        return {
            "grid": [len(self.x_m), len(self.y_m), len(self.phi_rad)],
            "any_orientation_area_m2": float(self.reachable.any(axis=2).sum() * cell),
            "all_orientations_area_m2": float(full.sum() * cell),
            "max_orientation_range_deg": float(np.degrees(self.range_rad.max())),
        }

    def to_npz(self, path):
        """Save the fields to a compressed ``.npz`` file (keys as the field names).

        Parameters
        ----------
        path : str or os.PathLike or file-like
            Where to write; ``numpy.savez_compressed`` appends ``.npz`` to a name without it.
        """
        np.savez_compressed(path, x_m=self.x_m, y_m=self.y_m, phi_rad=self.phi_rad,
                            mode=np.array(self.mode), reachable=self.reachable)


def orientation_workspace(params=None, mode=None, resolution=100, n_phi=180, bounds=None,
                          progress=False) -> OrientationWorkspace:
    """Compute the set of reachable orientations at each (x, y) of a grid.

    ``n_phi`` orientations are sampled uniformly on [-pi, pi); the default bounds hold every
    orientation's workspace (the box of a chain's reach about A_i, widened by max ``|c_i|``).
    Only the reach of the chains is evaluated (no Jacobians), so it is cheap:
    ``resolution**2 * n_phi`` poses.

    Parameters
    ----------
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.
    mode : sequence of 3 int, optional
        Working mode recorded in the result; default ``params.geometry.mode``.
    resolution : int, optional
        Grid points per axis, at least 2 (default 100).
    n_phi : int, optional
        Number of sampled orientations, at least 1 (default 180: every 2 degrees).
    bounds : tuple of 4 float, optional
        ``(x_min, x_max, y_min, y_max)`` of the grid [m]; default the box described
        above.
    progress : bool, optional
        Show a progress bar on the terminal when it takes longer than a second (default
        False).

    Returns
    -------
    OrientationWorkspace
        The grid, the sampled orientations and the reachability cube.

    Raises
    ------
    EmptyWorkspaceError
        If no sampled orientation has a pose that reaches all three chains.
    RunTooLargeError
        If the cube would need more memory than is available.
    ValueError
        If ``resolution`` is not an integer >= 2, ``n_phi`` not an integer >= 1, or
        ``bounds`` are not four finite numbers with x_min < x_max and y_min < y_max.

    Examples
    --------
    Around the paper's initial pose every orientation is reachable:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> ow = rrr.orientation_workspace(resolution=11, n_phi=12, bounds=(0.4, 0.6, 0.25, 0.45))
    >>> print(ow.x_m[5], ow.y_m[5], np.degrees(ow.range_rad[5, 5]))
    0.5 0.35 360.0
    """
    params = _params(params)
    m = kin._mode(mode, params)
    n_phi = _count("n_phi", n_phi, 1)
    check_map_size(0, _count("resolution", resolution, 2), n_phi)
    phi = -np.pi + 2 * np.pi * np.arange(n_phi) / n_phi
    if all(_common_point(params.geometry, p) is None for p in phi):
        g = params.geometry
        raise EmptyWorkspaceError(
            f"the orientation workspace is empty: at none of the {n_phi} sampled orientations "
            "does a pose reach all three chains (links l1 = "
            f"{_fmt(g.link1)} m, l2 = {_fmt(g.link2)} m are too short for the base and "
            "platform)")
    if bounds is None:
        g = params.geometry
        r = float(np.max(np.array(g.link1) + np.array(g.link2))
                  + np.max(np.linalg.norm(g.platform_array, axis=1)))
        A = g.base_array
        bounds = (A[:, 0].max() - r, A[:, 0].min() + r, A[:, 1].max() - r, A[:, 1].min() + r)
    x, y = _grid(params, 0.0, resolution, bounds)
    X, Y, PHI = np.meshgrid(x, y, phi, indexing="ij")
    poses = np.stack([X.ravel(), Y.ravel(), PHI.ravel()], 1)
    km = kin.model(params)
    reach = np.empty(len(poses), dtype=bool)
    step = kin.CHUNK * 4
    with tqdm(total=len(poses), desc="orientation workspace", unit="pose", unit_scale=True,
              delay=1.0, disable=None if progress else True, leave=False) as bar:
        for start in range(0, len(poses), step):
            margin = km.evaluate(km.reach, pose=poses[start:start + step])["margin"]
            reach[start:start + step] = margin.min(axis=1) >= 0
            bar.update(min(step, len(poses) - start))
    cube = reach.reshape(X.shape).transpose(1, 0, 2)  # -> [iy, ix, k]
    return OrientationWorkspace(x, y, phi, tuple(int(v) for v in m), cube)


@dataclass(frozen=True)
class TrajectoryCheck:
    """Result of :func:`check_trajectory` (lengths in m, times in s).

    The determinants, the condition number and the distances are taken over the samples
    inside the workspace only (outside it they are undefined); they are None when no
    sample is inside.  ``min_distance_type_II_m`` is ``inf`` (``null`` in JSON) when no
    type II pose lies within the search radius of :func:`distance_to_singularity`.

    Parameters
    ----------
    samples : int
        Number of samples checked.
    inside_workspace : bool
        Every sample can be assembled in the working mode.
    crosses_singularity : bool
        Some sample inside the workspace is singular (a normalized determinant below
        ``tolerance``), or det A changes sign between two consecutive samples inside it.
    first_outside_time_s : float or None
        Time of the first sample outside the workspace; None if none [s].
    first_singular_time_s : float or None
        Time of the first singular sample (or of the sample after a sign change of det A);
        None if none [s].
    min_abs_det_A_normalized : float or None
        Smallest ``|det_A_normalized|`` (type II measure) over the samples inside [-].
    min_abs_det_B_normalized : float or None
        Smallest ``|det_B_normalized|`` (type I measure) over the samples inside [-].
    max_condition_number : float or None
        Largest condition number of the normalized inverse Jacobian [-].
    min_distance_type_I_m : float or None
        Smallest distance to a type I pose (the reach margin) [m].
    min_distance_type_II_m : float or None
        Smallest distance to a type II pose of the same orientation [m].
    min_distance_m : float or None
        Smallest distance to any singular pose [m].
    min_distance_time_s : float or None
        Time of the sample where ``min_distance_m`` is reached [s].
    tolerance : float
        The ``tol`` of :func:`check_trajectory` [-].
    mode : tuple of int
        The working mode, +1 or -1 per chain.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> line = np.column_stack([np.linspace(0.5, 1.5, 11), np.full(11, 0.35), np.zeros(11)])
    >>> check = rrr.check_trajectory(t, line)
    >>> check.ok, check.first_singular_time_s, round(check.first_outside_time_s, 3)
    (False, 0.5, 0.7)
    """

    samples: int
    inside_workspace: bool
    crosses_singularity: bool
    first_outside_time_s: float | None
    first_singular_time_s: float | None
    min_abs_det_A_normalized: float | None
    min_abs_det_B_normalized: float | None
    max_condition_number: float | None
    min_distance_type_I_m: float | None
    min_distance_type_II_m: float | None
    min_distance_m: float | None
    min_distance_time_s: float | None
    tolerance: float
    mode: tuple

    @property
    def ok(self) -> bool:
        """Whether the trajectory stays inside the workspace and away from singularities."""
        return self.inside_workspace and not self.crosses_singularity

    def distances_text(self) -> str:
        """Format the distances for printing, in mm.

        Returns
        -------
        str
            ``"86.03 mm (type I 86.03 mm, type II 151.75 mm)"``; ``none near`` for a
            distance beyond the search radius, and a sentence saying the distance is
            undefined when no sample is inside the workspace.
        """
        if self.min_distance_m is None:
            return "undefined (no sample inside the workspace)"

        def mm(v):
            return f"{v * 1e3:.2f} mm" if v is not None and np.isfinite(v) else "none near"

        return (f"{mm(self.min_distance_m)} (type I {mm(self.min_distance_type_I_m)}, "
                f"type II {mm(self.min_distance_type_II_m)})")

    def to_dict(self) -> dict:
        """Convert to plain JSON types; non-finite numbers become None.

        Returns
        -------
        dict
            Every field (``mode`` as a list) and ``ok``; lengths in m, times in s.
        """
        d = asdict(self)
        d["mode"] = list(self.mode)
        d["ok"] = self.ok
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in d.items()}

    def to_json(self, path=None) -> str:
        """Write strict JSON (no NaN or Infinity) of :meth:`to_dict`, to ``path`` when given.

        Parameters
        ----------
        path : str or os.PathLike or None, optional
            File to write (UTF-8, with a final newline); None (default) writes nothing.

        Returns
        -------
        str
            The JSON text, indented by 2.
        """
        text = json.dumps(self.to_dict(), indent=2, allow_nan=False)
        if path is not None:
            Path(path).write_text(text + "\n", encoding="utf-8")
        return text


def check_trajectory(t, poses, params=None, mode=None, tol=1e-3, distance_samples=60,
                     progress=False) -> TrajectoryCheck:
    """Check whether a trajectory stays inside the workspace and clear of singularities.

    Every sample is assembled in the working mode and its singularity measures evaluated
    (:func:`rrr_analysis.singularity_measures`); the distances to the nearest singular
    poses come from :func:`rrr_analysis.distance_to_singularity`.

    Parameters
    ----------
    t : array_like
        Sample times, strictly increasing, shape (N,) [s].
    poses : array_like
        Platform poses ``(x, y, phi)``, shape (N, 3) [m, m, rad].
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.
    mode : sequence of 3 int, optional
        Working mode, +1 or -1 per chain; default ``params.geometry.mode``.
    tol : float, optional
        Threshold on the normalized determinants (default 1e-3) [-]: a sample is
        singular when ``|det_A_normalized|`` or ``|det_B_normalized|`` is below ``tol``;
        a sign change of det A between samples is a crossing whatever its size.
    distance_samples : int, optional
        (Default 60.)  The distance to the nearest singular pose
        (:func:`distance_to_singularity`) is computed at every sample inside the
        workspace when they have at most this many distinct orientations (its cost is per
        orientation).  Otherwise it is computed at
        this many evenly spaced samples, then at every sample around the closest of them
        (distance is 1-Lipschitz along the path, so the minimum is found when the path
        is finely sampled).  The type I distance is exact at every sample.
    progress : bool, optional
        Show a progress bar on the terminal when it takes longer than a second (default
        False).

    Returns
    -------
    TrajectoryCheck
        Whether the trajectory is inside and clear (``ok``), when it first leaves or
        meets a singularity, and the worst measures and distances along it.

    Raises
    ------
    TrajectoryError
        If the arrays do not have matching shapes, hold non-finite values, or ``t`` does
        not increase.
    ValueError
        If ``distance_samples`` is not an integer >= 1 or ``mode`` is not three values
        +1 or -1.

    Examples
    --------
    The paper's reference circle (radius 30 mm about (0.5, 0.35) m, pi/3 rad/s), sampled
    every 0.1 s:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> t = np.linspace(0.0, 6.0, 61)
    >>> circle = np.column_stack([0.5 + 0.03 * np.cos(np.pi / 3 * t),
    ...                           0.35 + 0.03 * np.sin(np.pi / 3 * t), np.zeros_like(t)])
    >>> check = rrr.check_trajectory(t, circle)
    >>> check.ok, check.distances_text(), check.min_distance_time_s
    (True, '86.03 mm (type I 86.03 mm, type II 151.75 mm)', 1.5)
    """
    params = _params(params)
    t = np.asarray(t, dtype=float).ravel()
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    if poses.shape[1:] != (3,) or len(t) != len(poses) or len(t) == 0:
        raise TrajectoryError(
            f"trajectory: need N times and an (N, 3) array of poses, got {t.shape} and "
            f"{poses.shape}")
    for name, a in (("t", t), ("poses", poses)):
        if not np.all(np.isfinite(a)):
            k = int(np.argmax(~np.isfinite(a.reshape(len(t), -1)).any(axis=1)))
            raise TrajectoryError(f"trajectory: {name}[{k}] = {a[k]!r} is not finite")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0)) + 1
        raise TrajectoryError(f"trajectory: t does not increase at sample {k} "
                              f"(t[{k - 1}] = {t[k - 1]!r}, t[{k}] = {t[k]!r})")
    distance_samples = _count("distance_samples", distance_samples, 1)
    m = kin._mode(mode, params)
    raw = _evaluate(params, poses, m, progress, "trajectory")
    margin = raw["margin"].min(axis=1)
    inside = margin >= 0
    dA, dB = raw["det_A_n"], raw["det_B_n"]
    singular = inside & ((np.abs(dA) < tol) | (np.abs(dB) < tol))
    flips = np.zeros(len(t), dtype=bool)
    flips[1:] = inside[1:] & inside[:-1] & (np.sign(dA[1:]) != np.sign(dA[:-1]))
    singular |= flips

    def first_time(mask):
        return float(t[np.argmax(mask)]) if mask.any() else None

    where = np.nonzero(inside)[0]
    none = dict(min_abs_det_A_normalized=None, min_abs_det_B_normalized=None,
                max_condition_number=None, min_distance_type_I_m=None,
                min_distance_type_II_m=None, min_distance_m=None, min_distance_time_s=None)
    if len(where):
        d1 = margin.copy()  # the type I distance of a reachable pose is its reach margin
        d2 = np.full(len(t), np.nan)
        if len(np.unique(poses[where, 2])) <= distance_samples:
            d2[where] = distance_to_singularity(poses[where], params, m)[1]
        else:
            # on a subsample, then at every sample around its minimum
            idx = where[np.unique(np.linspace(0, len(where) - 1, distance_samples).astype(int))]
            d2[idx] = distance_to_singularity(poses[idx], params, m)[1]
            k = int(np.argmin(np.minimum(d1[idx], d2[idx])))
            lo, hi = idx[max(k - 1, 0)], idx[min(k + 1, len(idx) - 1)]
            near = where[(where > lo) & (where < hi) & np.isnan(d2[where])]
            d2[near] = distance_to_singularity(poses[near], params, m)[1]
        known = where[~np.isnan(d2[where])]
        dmin = np.minimum(d1[known], d2[known])
        best = int(np.argmin(dmin))
        none = dict(
            min_abs_det_A_normalized=float(np.min(np.abs(dA[where]))),
            min_abs_det_B_normalized=float(np.min(np.abs(dB[where]))),
            max_condition_number=float(np.max(raw["cond"][where])),
            min_distance_type_I_m=float(d1[where].min()),
            min_distance_type_II_m=float(d2[known].min()),
            min_distance_m=float(dmin[best]),
            min_distance_time_s=float(t[known[best]]))
    return TrajectoryCheck(
        samples=len(t),
        inside_workspace=bool(inside.all()),
        crosses_singularity=bool(singular.any()),
        first_outside_time_s=first_time(~inside),
        first_singular_time_s=first_time(singular),
        tolerance=float(tol),
        mode=tuple(int(v) for v in m),
        **none,
    )


_COLUMNS = ("t", "x", "y", "phi")


def load_trajectory_csv(path):
    """Read a trajectory CSV with columns t, x, y, phi (s, m, m, rad); a header is optional.

    The file must be UTF-8 text (a byte-order mark is allowed) with at least two rows of
    four finite numbers and strictly increasing times.  The result goes straight into
    :func:`rrr_analysis.check_trajectory`.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file; an optional header must read ``t, x, y, phi`` (any case).

    Returns
    -------
    t : numpy.ndarray
        Sample times, strictly increasing, shape (N,) with N >= 2 [s].
    poses : numpy.ndarray
        Platform poses ``(x, y, phi)``, shape (N, 3) [m, m, rad].

    Raises
    ------
    TrajectoryError
        Naming the file, and the line, row and column at fault: if the file cannot be read
        or is not UTF-8 text, the header is not t, x, y, phi, a row does not hold four
        numbers, a value is NaN or infinite, times do not increase, or there are fewer
        than two rows.

    Examples
    --------
    >>> import os
    >>> import tempfile
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> data = np.array([[0.0, 0.5, 0.35, 0.0], [0.1, 0.51, 0.35, 0.0], [0.2, 0.52, 0.36, 0.05]])
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = os.path.join(folder, "moves.csv")
    ...     np.savetxt(path, data, delimiter=",", header="t,x,y,phi", comments="")
    ...     t, poses = rrr.load_trajectory_csv(path)
    >>> t, poses.shape
    (array([0. , 0.1, 0.2]), (3, 3))
    >>> rrr.check_trajectory(t, poses).ok
    True
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise TrajectoryError(f"{path}: cannot read the trajectory ({exc.strerror})") from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise TrajectoryError(
            f"{path}: not UTF-8 text: byte {raw[exc.start:exc.start + 1]!r} at byte offset "
            f"{exc.start} (line {line}) {exc.reason}; save the file as UTF-8") from None
    reader = csv.reader(io.StringIO(text.removeprefix("\ufeff"), newline=""))
    rows = [(reader.line_num, r) for r in reader if r and any(c.strip() for c in r)]
    if rows and not _parses(rows[0][1][0]):
        line, row = rows[0]
        if [c.strip().lower() for c in row] != list(_COLUMNS):
            raise TrajectoryError(f"{path}: line {line}: header {row!r} must be t, x, y, phi")
        rows = rows[1:]
    data = []
    for k, (line, row) in enumerate(rows, start=1):
        where = f"{path}: line {line} (data row {k})"
        if len(row) != 4:
            raise TrajectoryError(f"{where} = {row!r}: expected 4 numbers t,x,y,phi, "
                                  f"got {len(row)} fields")
        values = []
        for name, cell in zip(_COLUMNS, row, strict=True):
            if not _parses(cell):
                raise TrajectoryError(f"{where}, column {name} = {cell!r}: not a number")
            v = float(cell)
            if not np.isfinite(v):
                raise TrajectoryError(f"{where}, column {name} = {cell.strip()!r}: not a "
                                      "finite number")
            values.append(v)
        if data and not values[0] > data[-1][0]:
            raise TrajectoryError(f"{where}, column t = {row[0].strip()!r}: time does not "
                                  f"increase (previous row t = {data[-1][0]!r})")
        data.append(values)
    if len(data) < 2:
        raise TrajectoryError(f"{path}: {len(data)} trajectory samples: need at least 2 rows "
                              "of t, x, y, phi")
    data = np.array(data)
    return data[:, 0], data[:, 1:]


def _parses(text) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
