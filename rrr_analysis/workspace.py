"""Workspace and singularity maps, and the trajectory check.

All maps are for one working mode.  In a fixed mode the elbow of each chain keeps its side,
so det B vanishes only where a chain is stretched or folded: the type I locus *is* the
boundary of the reachable region.  Type II singularities (det A = 0) are curves inside it.
"""

from __future__ import annotations

import csv
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import kinematics as kin
from .errors import TrajectoryError
from .params import RobotParams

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
]


def _params(params):
    return params if params is not None else RobotParams.paper()


def default_bounds(params=None, phi_rad=0.0, margin_m=0.01):
    """A box (x_min, x_max, y_min, y_max) in m that holds the workspace at ``phi_rad``.

    P must lie within l1 + l2 of A_i - R(phi) c_i for every chain: the intersection of the
    three bounding squares, widened by ``margin_m``.
    """
    g = _params(params).geometry
    c, s = np.cos(phi_rad), np.sin(phi_rad)
    centres = g.base_array - g.platform_array @ np.array([[c, s], [-s, c]])
    reach = np.array(g.link1) + np.array(g.link2)
    lo = np.max(centres - reach[:, None], axis=0) - margin_m
    hi = np.min(centres + reach[:, None], axis=0) + margin_m
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def _evaluate(params, poses, mode, progress, desc):
    """Singularity measures of many poses in chunks, with a progress bar after 1 s."""
    km = kin.model(params)
    n = len(poses)
    parts = []
    bar = tqdm(total=n, desc=desc, unit="pose", unit_scale=True, delay=1.0,
               disable=not progress, leave=False)
    with bar:
        for start in range(0, n, kin.CHUNK * 4):
            parts.append(kin._measures_raw(km, poses[start:start + kin.CHUNK * 4], mode))
            bar.update(min(kin.CHUNK * 4, n - start))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


@dataclass(frozen=True)
class WorkspaceMap:
    """Reachable region and singularity measures on an (x, y) grid at a fixed orientation.

    Arrays are indexed ``[iy, ix]``; the measures are NaN where the pose is unreachable
    (see ``reachable``).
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
        return self.reach_margin_m >= 0

    @property
    def cell_area_m2(self) -> float:
        return float((self.x_m[1] - self.x_m[0]) * (self.y_m[1] - self.y_m[0]))

    @property
    def reachable_area_m2(self) -> float:
        """Area of the reachable region: reachable cells times the cell area."""
        return float(np.count_nonzero(self.reachable) * self.cell_area_m2)

    @property
    def dexterity(self) -> np.ndarray:
        """Inverse condition number in [0, 1] (NaN where unreachable)."""
        return 1.0 / self.condition_number

    def type_II_fraction(self, tol=1e-2) -> float:
        """Fraction of the reachable area within ``|det_A_normalized| < tol``."""
        r = self.reachable
        return float(np.count_nonzero(np.abs(self.det_A_normalized[r]) < tol) / max(r.sum(), 1))

    def summary(self) -> dict:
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
        np.savez_compressed(path, x_m=self.x_m, y_m=self.y_m, phi_rad=self.phi_rad,
                            mode=np.array(self.mode), reach_margin_m=self.reach_margin_m,
                            det_A_normalized=self.det_A_normalized,
                            det_B_normalized=self.det_B_normalized,
                            condition_number=self.condition_number)

    @classmethod
    def from_npz(cls, path) -> WorkspaceMap:
        with np.load(path) as d:
            return cls(d["x_m"], d["y_m"], float(d["phi_rad"]), tuple(int(m) for m in d["mode"]),
                       d["reach_margin_m"], d["det_A_normalized"], d["det_B_normalized"],
                       d["condition_number"])


def _grid(params, phi_rad, resolution, bounds):
    if int(resolution) < 2:
        raise ValueError(f"resolution = {resolution!r}: need at least 2 points per axis")
    x0, x1, y0, y1 = bounds if bounds is not None else default_bounds(params, phi_rad)
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"bounds = {bounds!r}: need x_min < x_max and y_min < y_max")
    return np.linspace(x0, x1, int(resolution)), np.linspace(y0, y1, int(resolution))


def fixed_orientation_map(params=None, phi_rad=0.0, mode=None, resolution=400, bounds=None,
                          progress=False) -> WorkspaceMap:
    """Reachable region, singularity measures and dexterity at a fixed orientation.

    Parameters
    ----------
    params : RobotParams, optional
    phi_rad : float
        Platform orientation, rad.
    mode : sequence of 3 int, optional
        Working mode; defaults to ``params.geometry.mode``.
    resolution : int
        Grid points per axis.
    bounds : (x_min, x_max, y_min, y_max), optional
        In m; defaults to :func:`default_bounds`.
    progress : bool
        Show a progress bar on the terminal when the map takes longer than a second.
    """
    params = _params(params)
    m = kin._mode(mode, params)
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
    """Orientations reachable at each (x, y): ``reachable[iy, ix, k]`` for ``phi_rad[k]``."""

    x_m: np.ndarray
    y_m: np.ndarray
    phi_rad: np.ndarray
    mode: tuple
    reachable: np.ndarray

    @property
    def range_rad(self) -> np.ndarray:
        """Measure of the reachable orientation set at each (x, y), rad (0 to 2 pi)."""
        return self.reachable.sum(axis=2) * (2 * np.pi / len(self.phi_rad))

    @property
    def phi_min_rad(self):
        """Smallest reachable orientation (NaN where none)."""
        phi = np.where(self.reachable, self.phi_rad, np.inf).min(axis=2)
        return np.where(np.isfinite(phi), phi, np.nan)

    @property
    def phi_max_rad(self):
        """Largest reachable orientation (NaN where none)."""
        phi = np.where(self.reachable, self.phi_rad, -np.inf).max(axis=2)
        return np.where(np.isfinite(phi), phi, np.nan)

    def summary(self) -> dict:
        cell = (self.x_m[1] - self.x_m[0]) * (self.y_m[1] - self.y_m[0])
        full = self.reachable.all(axis=2)
        return {
            "grid": [len(self.x_m), len(self.y_m), len(self.phi_rad)],
            "any_orientation_area_m2": float(self.reachable.any(axis=2).sum() * cell),
            "all_orientations_area_m2": float(full.sum() * cell),
            "max_orientation_range_deg": float(np.degrees(self.range_rad.max())),
        }

    def to_npz(self, path):
        np.savez_compressed(path, x_m=self.x_m, y_m=self.y_m, phi_rad=self.phi_rad,
                            mode=np.array(self.mode), reachable=self.reachable)


def orientation_workspace(params=None, mode=None, resolution=100, n_phi=180, bounds=None,
                          progress=False) -> OrientationWorkspace:
    """The set of reachable orientations at each (x, y) of a grid.

    ``n_phi`` orientations are sampled uniformly on [-pi, pi); the default bounds hold every
    orientation's workspace (the box of a chain's reach about A_i, widened by max |c_i|).
    """
    params = _params(params)
    m = kin._mode(mode, params)
    if int(n_phi) < 1:
        raise ValueError(f"n_phi = {n_phi!r}: need at least one orientation")
    if bounds is None:
        g = params.geometry
        r = float(np.max(np.array(g.link1) + np.array(g.link2))
                  + np.max(np.linalg.norm(g.platform_array, axis=1)))
        A = g.base_array
        bounds = (A[:, 0].max() - r, A[:, 0].min() + r, A[:, 1].max() - r, A[:, 1].min() + r)
    x, y = _grid(params, 0.0, resolution, bounds)
    phi = -np.pi + 2 * np.pi * np.arange(int(n_phi)) / int(n_phi)
    X, Y, PHI = np.meshgrid(x, y, phi, indexing="ij")
    poses = np.stack([X.ravel(), Y.ravel(), PHI.ravel()], 1)
    km = kin.model(params)
    reach = np.empty(len(poses), dtype=bool)
    step = kin.CHUNK * 4
    with tqdm(total=len(poses), desc="orientation workspace", unit="pose", unit_scale=True,
              delay=1.0, disable=not progress, leave=False) as bar:
        for start in range(0, len(poses), step):
            (margin,) = km.evaluate(km.reach, poses[start:start + step])
            reach[start:start + step] = margin.min(axis=1) >= 0
            bar.update(min(step, len(poses) - start))
    cube = reach.reshape(X.shape).transpose(1, 0, 2)  # -> [iy, ix, k]
    return OrientationWorkspace(x, y, phi, tuple(int(v) for v in m), cube)


def _ray_hits(km, m, poses, angles, kind, step_m, max_radius_m):
    """Distance along each ray (N, K angles) to the first singular point of ``kind``.

    Bracketed at ``step_m`` and refined by bisection to 1e-7 m; ``inf`` where none lies
    within ``max_radius_m``.  Type II rays end at the workspace boundary.
    """
    n, k = angles.shape
    dirs = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], -1)  # (N, K, 3)
    radii = np.arange(1, int(np.ceil(max_radius_m / step_m)) + 1) * step_m

    def measure(pts):
        margin, det_a = km.evaluate(km.det_A_margin, pts.reshape(-1, 3), m)
        return margin.min(axis=1).reshape(pts.shape[:-1]), det_a[:, 0].reshape(pts.shape[:-1])

    _, det0 = measure(poses)
    ref = np.sign(det0)

    def is_hit(margin, det_a, ref_sign):
        if kind == "I":
            return margin < 0
        # a sign change of det A, or the boundary, which ends the ray
        return (margin < 0) | (np.sign(det_a) != ref_sign)

    margin, det_a = measure(poses[:, None, None, :] + radii[None, None, :, None]
                            * dirs[:, :, None, :])
    hit = is_hit(margin, det_a, ref[:, None, None])
    any_hit = hit.any(axis=2)
    first = np.argmax(hit, axis=2)
    if kind == "II":
        # rays that left the workspace before det A changed sign found no type II point
        any_hit &= margin[np.arange(n)[:, None], np.arange(k)[None, :], first] >= 0
    rows, rays = np.nonzero(any_hit)
    hi = radii[first[rows, rays]]
    lo = np.where(first[rows, rays] > 0, radii[np.maximum(first[rows, rays] - 1, 0)], 0.0)
    d = dirs[rows, rays]
    while len(hi) and np.max(hi - lo) > 1e-7:
        mid = 0.5 * (lo + hi)
        mg, da = measure(poses[rows] + mid[:, None] * d)
        h = is_hit(mg, da, ref[rows])
        hi, lo = np.where(h, mid, hi), np.where(h, lo, mid)
    out = np.full((n, k), np.inf)
    out[rows, rays] = hi
    return out


def distance_to_singularity(poses, params=None, mode=None, n_rays=90, step_m=0.005,
                            max_radius_m=0.6, refinements=3):
    """Distance from each pose to the nearest singular pose of the same orientation.

    Rays leave each pose in ``n_rays`` directions of the (x, y) plane, with the orientation
    held; along each, the first unreachable point (the workspace boundary, where det B = 0:
    type I) and the first sign change of det A inside the workspace (type II) are bracketed
    at ``step_m`` and refined by bisection to 1e-7 m.  Then, ``refinements`` times, rays
    are cast again about the best direction at a quarter of the previous spacing, which
    shrinks the angular error of the distance by about 16 each time.  A singular set
    narrower than ``step_m`` across a ray can be missed.

    Returns
    -------
    type_I_m, type_II_m : ndarray, shape (N,)
        Distances in m (0 for a pose outside the workspace or exactly singular); ``inf``
        where no singular pose lies within ``max_radius_m``.
    """
    params = _params(params)
    m = kin._mode(mode, params)
    km = kin.model(params)
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    n = len(poses)
    margin0, det0 = (a[:, 0] if a.shape[1] == 1 else a.min(axis=1)
                     for a in km.evaluate(km.det_A_margin, poses, m))
    out = []
    for kind in ("I", "II"):
        spacing = 2 * np.pi / n_rays
        angles = np.tile(np.arange(n_rays) * spacing, (n, 1))
        dist = _ray_hits(km, m, poses, angles, kind, step_m, max_radius_m)
        best_d, best_a = dist.min(axis=1), angles[np.arange(n), dist.argmin(axis=1)]
        for _ in range(refinements):
            spacing /= 4
            angles = best_a[:, None] + spacing * np.arange(-4, 5)[None, :]
            dist = _ray_hits(km, m, poses, angles, kind, step_m, max_radius_m)
            j = dist.argmin(axis=1)
            better = dist[np.arange(n), j] < best_d
            best_d = np.where(better, dist[np.arange(n), j], best_d)
            best_a = np.where(better, angles[np.arange(n), j], best_a)
        out.append(best_d)
    outside = margin0 < 0
    return np.where(outside, 0.0, out[0]), np.where(outside | (det0 == 0), 0.0, out[1])


@dataclass(frozen=True)
class TrajectoryCheck:
    """Result of :func:`check_trajectory` (lengths in m, times in s)."""

    samples: int
    inside_workspace: bool
    crosses_singularity: bool
    first_outside_time_s: float | None
    first_singular_time_s: float | None
    min_abs_det_A_normalized: float
    min_abs_det_B_normalized: float
    max_condition_number: float
    min_distance_type_I_m: float
    min_distance_type_II_m: float
    min_distance_m: float
    min_distance_time_s: float
    tolerance: float
    mode: tuple

    @property
    def ok(self) -> bool:
        """True when the trajectory stays inside the workspace and away from singularities."""
        return self.inside_workspace and not self.crosses_singularity

    def to_dict(self) -> dict:
        d = asdict(self)
        d["mode"] = list(self.mode)
        d["ok"] = self.ok
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in d.items()}

    def to_json(self, path=None) -> str:
        text = json.dumps(self.to_dict(), indent=2)
        if path is not None:
            Path(path).write_text(text + "\n", encoding="utf-8")
        return text


def check_trajectory(t, poses, params=None, mode=None, tol=1e-3, distance_samples=60,
                     progress=False) -> TrajectoryCheck:
    """Is the trajectory inside the workspace and clear of singularities?

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, s.
    poses : array_like, shape (N, 3)
        Platform poses (x m, y m, phi rad).
    tol : float
        A sample is singular when ``|det_A_normalized|`` or ``|det_B_normalized|`` is below
        ``tol``; a sign change of det A between samples is a crossing whatever its size.
    distance_samples : int
        The distance to the nearest singular pose is computed at this many evenly spaced
        samples, then at every sample around the closest of them (distance is 1-Lipschitz
        along the path, so the minimum is found exactly when the path is finely sampled).
    """
    params = _params(params)
    t = np.asarray(t, dtype=float).ravel()
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    if poses.shape[1:] != (3,) or len(t) != len(poses) or len(t) == 0:
        raise TrajectoryError(
            f"trajectory: need N times and an (N, 3) array of poses, got {t.shape} and "
            f"{poses.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(poses))):
        raise TrajectoryError("trajectory: contains non-finite values")
    m = kin._mode(mode, params)
    raw = _evaluate(params, poses, m, progress, "trajectory")
    inside = raw["margin"].min(axis=1) >= 0
    dA, dB = raw["det_A_n"], raw["det_B_n"]
    singular = inside & ((np.abs(dA) < tol) | (np.abs(dB) < tol))
    flips = np.zeros(len(t), dtype=bool)
    flips[1:] = inside[1:] & inside[:-1] & (np.sign(dA[1:]) != np.sign(dA[:-1]))
    singular |= flips

    def first_time(mask):
        return float(t[np.argmax(mask)]) if mask.any() else None

    # distance on a subsample, then exactly around its minimum
    idx = np.unique(np.linspace(0, len(t) - 1, min(distance_samples, len(t))).astype(int))
    d1, d2 = distance_to_singularity(poses[idx], params, m)
    k = int(np.argmin(np.minimum(d1, d2)))
    lo = idx[max(k - 1, 0)]
    hi = idx[min(k + 1, len(idx) - 1)]
    e1, e2 = distance_to_singularity(poses[lo:hi + 1], params, m)
    d1 = np.concatenate([d1, e1])
    d2 = np.concatenate([d2, e2])
    where = np.concatenate([idx, np.arange(lo, hi + 1)])
    dmin = np.minimum(d1, d2)
    best = int(np.argmin(dmin))
    r = inside
    return TrajectoryCheck(
        samples=len(t),
        inside_workspace=bool(inside.all()),
        crosses_singularity=bool(singular.any()),
        first_outside_time_s=first_time(~inside),
        first_singular_time_s=first_time(singular),
        min_abs_det_A_normalized=float(np.min(np.abs(dA[r]))) if r.any() else 0.0,
        min_abs_det_B_normalized=float(np.min(np.abs(dB[r]))) if r.any() else 0.0,
        max_condition_number=float(np.max(raw["cond"][r])) if r.any() else float("inf"),
        min_distance_type_I_m=float(d1.min()),
        min_distance_type_II_m=float(d2.min()),
        min_distance_m=float(dmin[best]),
        min_distance_time_s=float(t[where[best]]),
        tolerance=float(tol),
        mode=tuple(int(v) for v in m),
    )


def load_trajectory_csv(path):
    """Read a trajectory CSV with columns t, x, y, phi (s, m, m, rad); a header is optional.

    Raises
    ------
    TrajectoryError
        If the file cannot be read, a row does not hold four numbers, or times decrease.
    """
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = [r for r in csv.reader(f) if r and any(c.strip() for c in r)]
    except OSError as exc:
        raise TrajectoryError(f"{path}: cannot read the trajectory ({exc.strerror})") from exc
    if rows and rows[0] and not _is_float(rows[0][0]):
        header = [c.strip().lower() for c in rows[0]]
        if header != ["t", "x", "y", "phi"]:
            raise TrajectoryError(f"{path}: header {rows[0]!r} must be t, x, y, phi")
        rows = rows[1:]
    data = []
    for k, row in enumerate(rows, start=1):
        if len(row) != 4 or not all(_is_float(c) for c in row):
            raise TrajectoryError(f"{path}: data row {k} = {row!r}: expected 4 numbers t,x,y,phi")
        data.append([float(c) for c in row])
    if not data:
        raise TrajectoryError(f"{path}: no trajectory samples")
    data = np.array(data)
    if np.any(np.diff(data[:, 0]) < 0):
        k = int(np.argmax(np.diff(data[:, 0]) < 0)) + 2
        raise TrajectoryError(f"{path}: time decreases at data row {k}")
    return data[:, 0], data[:, 1:]


def _is_float(text) -> bool:
    try:
        return np.isfinite(float(text))
    except ValueError:
        return False
