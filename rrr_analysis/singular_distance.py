"""Distance from a pose to the nearest singular pose of the same orientation.

Type I: in a fixed working mode the type I locus is the boundary of the reachable set, the
intersection of the three reach annuli, so the distance of a reachable pose to it is its
reach margin, exactly.

Type II: the locus Z = {P reachable : det A changes sign} at the pose's orientation is
bracketed on the edges of a grid, each edge clipped to the reachable set, and on the
boundary of the reachable set; the cells that could hold a point nearer than the nearest
bracket are then searched again on finer grids.  :func:`distance_to_singularity` says what
that guarantees.
"""

from __future__ import annotations

import operator

import numpy as np

from . import kinematics as kin
from .params import RobotParams

__all__ = ["distance_to_singularity", "reach_centres", "reach_box"]

#: bisection tolerance of the type II points found on the boundary of the reachable set, m
ROOT_TOL_M = 1e-9


def _params(params):
    return params if params is not None else RobotParams.paper()


def count_arg(name, value, minimum):
    """``value`` as an int >= ``minimum``, or a ValueError naming ``name``."""
    try:
        n = operator.index(value)
    except TypeError:
        if not (isinstance(value, float) and value.is_integer()):
            raise ValueError(f"{name} = {value!r}: must be an integer >= {minimum}") from None
        n = int(value)
    if n < minimum:
        raise ValueError(f"{name} = {value!r}: must be an integer >= {minimum}")
    return n


def reach_centres(g, phi_rad):
    """Centres ``A_i - R(phi) c_i`` (3, 2) of the annuli that P must lie in, m."""
    c, s = np.cos(phi_rad), np.sin(phi_rad)
    return g.base_array - g.platform_array @ np.array([[c, s], [-s, c]])


def reach_box(g, phi_rad, margin_m):
    """(x_min, x_max, y_min, y_max): the intersection of the squares of side 2 (l1 + l2)
    about the annuli's centres, widened by ``margin_m``; empty (min > max) when they miss."""
    centres = reach_centres(g, phi_rad)
    reach = np.array(g.link1) + np.array(g.link2)
    lo = np.max(centres - reach[:, None], axis=0) - margin_m
    hi = np.min(centres + reach[:, None], axis=0) + margin_m
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


class _Locus:
    """det A and the reach annuli at one orientation, for points of the (x, y) plane."""

    def __init__(self, km, mode, params, phi_rad):
        g = params.geometry
        self.km, self.mode, self.phi = km, mode, float(phi_rad)
        self.centres = reach_centres(g, phi_rad)
        self.r_in = np.abs(np.array(g.link1) - np.array(g.link2))
        self.r_out = np.array(g.link1) + np.array(g.link2)

    def measure(self, xy, skip_chain=None):
        """Reach margin (min over chains, ``skip_chain`` left out) and det_A_normalized."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if len(xy) == 0:
            return np.empty(0), np.empty(0)
        poses = np.column_stack([xy, np.full(len(xy), self.phi)])
        r = self.km.evaluate(self.km.det_A_margin, pose=poses, mode=self.mode)
        margin = r["margin"]
        if skip_chain is not None:
            margin = np.where(np.arange(3)[None, :] == skip_chain[:, None], np.inf, margin)
        return margin.min(axis=1), r["det_A_n"][:, 0]

    def exit_along(self, a, b):
        """Parameter s in [0, 1] where the segment a -> b (``a`` reachable) first leaves the
        reachable set: the first crossing of a reach circle, in closed form."""
        v = b - a
        s_exit = np.ones(len(a))
        qa = np.einsum("kd,kd->k", v, v)
        for i in range(3):
            w = a - self.centres[i]
            qb, qc = 2 * np.einsum("kd,kd->k", w, v), np.einsum("kd,kd->k", w, w)
            # leaving the outer disc: the larger root of |w + s v| = r_out
            disc = np.maximum(qb * qb - 4 * qa * (qc - self.r_out[i] ** 2), 0.0)
            s_exit = np.minimum(s_exit, (-qb + np.sqrt(disc)) / (2 * qa))
            if self.r_in[i] > 0:
                # entering the inner disc: the smaller root, when the line meets it ahead
                disc = qb * qb - 4 * qa * (qc - self.r_in[i] ** 2)
                s_in = (-qb - np.sqrt(np.maximum(disc, 0.0))) / (2 * qa)
                s_exit = np.where((disc > 0) & (s_in >= 0), np.minimum(s_exit, s_in), s_exit)
        return np.clip(s_exit, 0.0, 1.0)

    def line_brackets(self, a, b, ends):
        """Segments a -> b (K, 2) whose reachable part holds a sign change of det A.

        ``ends`` = (margin, det A) at ``a`` and at ``b``.  A segment with one end outside is
        clipped where it leaves the reachable set (det A is continuous up to the boundary).
        Returns the rows and the ends (p_in, p_out) of the clipped segments: each holds a
        point of the type II locus.
        """
        (ma, da), (mb, db) = ends
        ra, rb = ma >= 0, mb >= 0
        p_in, p_out = np.where(ra[:, None], a, b), np.where(ra[:, None], b, a)
        d_in, d_out = np.where(ra, da, db), np.where(ra, db, da)
        clip = np.nonzero(ra ^ rb)[0]
        if len(clip):
            s = self.exit_along(p_in[clip], p_out[clip])
            p_out[clip] = p_in[clip] + s[:, None] * (p_out[clip] - p_in[clip])
            d_out[clip] = self.measure(p_out[clip])[1]
        rows = np.nonzero((ra | rb) & (np.sign(d_in) != np.sign(d_out)))[0]
        return rows, p_in[rows], p_out[rows]

    def boundary_points(self, step_m, window):
        """Points of the type II locus on the boundary of the reachable set, in ``window``.

        Each circle that bounds the reachable set is sampled at arc spacing at most
        ``step_m``; where consecutive samples on the boundary differ in the sign of det A,
        or one of them has left the boundary (another chain's annulus ends there: a corner,
        found by bisection) and the corner differs in sign, the sign change is bisected to
        :data:`ROOT_TOL_M`.
        """
        x0, x1, y0, y1 = window
        chain, centre, radius, a0, da = [], [], [], [], []
        for i in range(3):
            for r in (self.r_in[i], self.r_out[i]):
                if r <= 0:
                    continue
                n = max(8, int(np.ceil(2 * np.pi * r / step_m)))
                ang = 2 * np.pi * np.arange(n) / n
                pts = self.centres[i] + r * np.column_stack([np.cos(ang), np.sin(ang)])
                near = ((pts[:, 0] >= x0 - step_m) & (pts[:, 0] <= x1 + step_m)
                        & (pts[:, 1] >= y0 - step_m) & (pts[:, 1] <= y1 + step_m))
                near |= np.roll(near, -1)
                k = np.nonzero(near)[0]
                chain.append(np.full(len(k), i))
                centre.append(np.tile(self.centres[i], (len(k), 1)))
                radius.append(np.full(len(k), r))
                a0.append(ang[k])
                da.append(np.full(len(k), 2 * np.pi / n))
        if not chain:
            return np.empty((0, 2))
        chain, centre, radius, a0, da = (np.concatenate(v) for v in
                                         (chain, centre, radius, a0, da))

        def point(rows, s):
            a = a0[rows] + s * da[rows]
            return centre[rows] + radius[rows, None] * np.column_stack([np.cos(a), np.sin(a)])

        def measure(rows, s):
            return self.measure(point(rows, s), chain[rows])

        all_rows = np.arange(len(a0))
        m0, d0 = measure(all_rows, np.zeros(len(a0)))
        m1, d1 = measure(all_rows, np.ones(len(a0)))
        iters = int(np.ceil(np.log2(max(float(np.max(radius * da)), ROOT_TOL_M) / ROOT_TOL_M)))
        r0, r1 = m0 >= 0, m1 >= 0
        s_in = np.where(r0, 0.0, 1.0)
        s_out = 1.0 - s_in
        d_in, d_out = np.where(r0, d0, d1), np.where(r0, d1, d0)
        clip = np.nonzero(r0 ^ r1)[0]
        if len(clip):
            lo, hi = s_in[clip], s_out[clip]
            for _ in range(iters):
                mid = 0.5 * (lo + hi)
                on = measure(clip, mid)[0] >= 0
                lo, hi = np.where(on, mid, lo), np.where(on, hi, mid)
            s_out[clip] = lo
            d_out[clip] = measure(clip, lo)[1]
        rows = np.nonzero((r0 | r1) & (np.sign(d_in) != np.sign(d_out)))[0]
        lo, hi, sign_lo = s_in[rows], s_out[rows], np.sign(d_in[rows])
        for _ in range(iters):
            mid = 0.5 * (lo + hi)
            same = np.sign(measure(rows, mid)[1]) == sign_lo
            lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
        return point(rows, 0.5 * (lo + hi))

    def grid_brackets(self, origins, size, counts):
        """Type II brackets on the edges of grids: each rectangle ``origins[k] + [0, size]``
        is cut into ``counts`` = (nx, ny) cells.

        Returns the bracket ends (p_in, p_out), the lower-left corners of the cells that
        border a bracketing edge, and the cell size.
        """
        nx, ny = counts
        origins = np.asarray(origins, dtype=float).reshape(-1, 2)
        cell = np.asarray(size, dtype=float) / (nx, ny)
        gx, gy = np.arange(nx + 1) * cell[0], np.arange(ny + 1) * cell[1]
        nodes = origins[:, None, None, :] + np.stack(np.meshgrid(gx, gy), -1)[None]
        margin, det_a = (v.reshape(nodes.shape[:-1]) for v in self.measure(nodes))
        starts, ends, ma, da, mb, db, owners = [], [], [], [], [], [], []
        # horizontal edges (k, j, i)-(k, j, i+1) border cells (j-1, i) and (j, i); vertical
        # edges (k, j, i)-(k, j+1, i) border cells (j, i-1) and (j, i)
        for axis, other in ((2, (-1, 0)), (1, (0, -1))):
            a_sl = (slice(None),) * axis + (slice(None, -1),)
            b_sl = (slice(None),) * axis + (slice(1, None),)
            starts.append(nodes[a_sl].reshape(-1, 2))
            ends.append(nodes[b_sl].reshape(-1, 2))
            ma.append(margin[a_sl].ravel())
            da.append(det_a[a_sl].ravel())
            mb.append(margin[b_sl].ravel())
            db.append(det_a[b_sl].ravel())
            k, j, i = np.unravel_index(np.arange(margin[a_sl].size), margin[a_sl].shape)
            owners.append((k, j, i, other))
        sizes = [len(s) for s in starts]
        rows, p_in, p_out = self.line_brackets(
            np.vstack(starts), np.vstack(ends),
            ((np.concatenate(ma), np.concatenate(da)), (np.concatenate(mb), np.concatenate(db))))
        cells = [np.empty((0, 2))]
        offset = 0
        for size_, (k, j, i, other) in zip(sizes, owners, strict=True):
            r = rows[(rows >= offset) & (rows < offset + size_)] - offset
            for dj, di in ((0, 0), other):
                jj, ii = j[r] + dj, i[r] + di
                ok = (jj >= 0) & (jj < ny) & (ii >= 0) & (ii < nx)
                cells.append(origins[k[r][ok]] + np.column_stack([ii[ok], jj[ok]]) * cell)
            offset += size_
        return p_in, p_out, np.vstack(cells), cell


def _cells_holding(points, origins, size, counts):
    """Lower-left corners of the cells (of the rectangles' grids) whose closure holds a point."""
    origins = np.asarray(origins, dtype=float).reshape(-1, 2)
    cell = np.asarray(size, dtype=float) / counts
    rel = (points[None, :, :] - origins[:, None, :]) / cell  # (M, K, 2)
    out = [np.empty((0, 2))]
    for fx in (np.floor(rel[..., 0] - 1e-6), np.floor(rel[..., 0] + 1e-6)):
        for fy in (np.floor(rel[..., 1] - 1e-6), np.floor(rel[..., 1] + 1e-6)):
            ok = (fx >= 0) & (fx < counts[0]) & (fy >= 0) & (fy < counts[1])
            k = np.nonzero(ok)[0]
            out.append(origins[k] + np.column_stack([fx[ok], fy[ok]]) * cell)
    return np.vstack(out)


def _farthest_end(xy, p_in, p_out, chunk=128):
    """Min over brackets of the distance to its farther end: an upper bound, for each point,
    of the distance to the locus point that each bracket holds (inf when none)."""
    out = np.full(len(xy), np.inf)
    if len(p_in):
        for s in range(0, len(xy), chunk):
            q = xy[s:s + chunk, None, :]
            d = np.maximum(np.sum((q - p_in[None]) ** 2, axis=2),
                           np.sum((q - p_out[None]) ** 2, axis=2))
            out[s:s + chunk] = np.sqrt(d.min(axis=1))
    return out


def _cell_distance(xy, corners, cell):
    """Distance (N, K) from points to the closed cells ``corners + [0, cell]``."""
    gap = np.maximum(0.0, np.maximum(corners[None] - xy[:, None],
                                     xy[:, None] - (corners[None] + cell)))
    return np.hypot(gap[..., 0], gap[..., 1])


def _search(locus, xy, boundary, origins, size, counts, bound_m, levels, subdivision):
    """Brackets on the grids of the rectangles, then ``levels`` times in the cells that may
    hold a locus point nearer than the nearest bracket (and than ``bound_m``)."""
    p_in, p_out = [boundary], [boundary]
    lattice = np.asarray(origins, dtype=float).reshape(-1, 2)[0]
    for level in range(levels + 1):
        a, b, cells, cell = locus.grid_brackets(origins, size, counts)
        p_in.append(a)
        p_out.append(b)
        if level == levels:
            break
        # The nearest locus point Q lies in a cell with a bracket on its closure (the
        # branch through Q leaves the cell across an edge, or ends on the boundary), no
        # farther from the pose than the best bound so far: search those cells again.
        bound = np.minimum(_farthest_end(xy, np.vstack(p_in), np.vstack(p_out)), bound_m)
        cells = np.vstack([cells, _cells_holding(boundary, origins, size, counts)])
        _, first = np.unique(np.round((cells - lattice) / cell).astype(np.int64), axis=0,
                             return_index=True)
        cells = cells[first]
        keep = np.zeros(len(cells), dtype=bool)
        for s in range(0, len(xy), 64):
            keep |= np.any(_cell_distance(xy[s:s + 64], cells, cell)
                           <= bound[s:s + 64, None] + ROOT_TOL_M, axis=0)
        origins, size, counts = cells[keep], cell, (subdivision, subdivision)
        if len(origins) == 0:
            break
    return np.vstack(p_in), np.vstack(p_out)


def _type_II_distance(locus, params, xy, grid_step_m, boundary_step_m, max_radius_m,
                      refinements, subdivision):
    """Type II distance of reachable points ``xy`` (N, 2) at the locus's orientation."""
    bx0, bx1, by0, by1 = reach_box(params.geometry, locus.phi, grid_step_m)

    def window(reach):
        x0, x1 = max(bx0, np.min(xy[:, 0] - reach)), min(bx1, np.max(xy[:, 0] + reach))
        y0, y1 = max(by0, np.min(xy[:, 1] - reach)), min(by1, np.max(xy[:, 1] + reach))
        return np.array([[x0, y0]]), np.array([x1 - x0, y1 - y0])

    def counts(size, step):
        return tuple(int(max(1, np.ceil(v / step))) for v in size)

    origin, size = window(max_radius_m)
    boundary = locus.boundary_points(boundary_step_m, (origin[0, 0], origin[0, 0] + size[0],
                                                       origin[0, 1], origin[0, 1] + size[1]))
    # A first pass on a grid 4 times coarser gives upper bounds (every bracket holds a locus
    # point); only the box within those bounds of the poses needs the fine search.
    coarse = _search(locus, xy, boundary, origin, size, counts(size, 4 * grid_step_m),
                     max_radius_m, 0, subdivision)
    bound = np.minimum(_farthest_end(xy, *coarse), max_radius_m)
    origin, size = window(np.maximum(bound, grid_step_m))
    fine = _search(locus, xy, boundary, origin, size, counts(size, grid_step_m),
                   max_radius_m, refinements, subdivision)
    d = np.minimum(_farthest_end(xy, *coarse), _farthest_end(xy, *fine))
    return np.where(d <= max_radius_m, d, np.inf)


def distance_to_singularity(poses, params=None, mode=None, grid_step_m=0.0025,
                            boundary_step_m=0.0005, max_radius_m=0.6, refinements=2,
                            subdivision=8):
    """Distance from each pose to the nearest singular pose of the same orientation.

    Distances are Euclidean, in the (x, y) plane, with the orientation held, to the nearest
    singular pose of the reachable set (which may lie across a hole of it).

    *Type I* (det B = 0): in a fixed working mode det B vanishes only where a chain is
    stretched or folded, on the boundary of the reachable set (the intersection of the
    three annuli of radii ``|l1 - l2|`` to ``l1 + l2`` about ``A_i - R(phi) c_i``).  The
    distance of a reachable pose to that boundary is its reach margin: exact.

    *Type II* (det A changes sign in the reachable set), per orientation:

    1. Brackets.  A grid edge is clipped to its reachable part (the boundary crossing in
       closed form, det A being continuous up to the boundary); when det A differs in sign
       at its ends, the edge holds a locus point, so the distance to its farther end
       bounds the distance to the locus from above.  The boundary of the reachable set is
       sampled at arc spacing ``boundary_step_m`` and its sign changes of det A bisected to
       1e-9 m: these are the ends of locus branches, including the slivers between the
       locus and the boundary, narrower than any grid, where the locus meets the boundary
       at a small angle (the nearest type II pose of the paper's circle is one).
    2. Grids.  A grid 4 times coarser than ``grid_step_m`` over the box of the poses
       widened by ``max_radius_m`` gives an upper bound per pose; a grid of spacing at
       most ``grid_step_m`` then covers the box within that bound of the poses.
    3. Refinement.  A branch of the locus through a cell leaves it across an edge or ends
       on the boundary, so the nearest locus point ``Q`` lies in a cell with a bracket on
       its closure, at most the current bound from the pose; and the bracket's ends lie in
       that cell, within ``h sqrt(2)`` of ``Q`` for cells of side ``h``.  Those cells are
       cut into ``subdivision`` x ``subdivision`` cells and searched again, ``refinements``
       times.

    So the result is never below the true distance (less 1e-9 m) and exceeds it by at most
    ``sqrt(2) * grid_step_m / subdivision**refinements`` (0.055 mm with the defaults),
    provided that, on the grid of ``grid_step_m``: the locus crosses an edge at most once
    and has no closed loop inside one cell; every edge that meets the reachable set has an
    end in it (true except within a step of the corners of the reachable set, and where an
    edge grazes a reach circle within its sagitta, h^2 / (8 r) = 4 nm for the paper's
    robot); and det A changes sign at most once per ``boundary_step_m`` along the boundary.
    ``tests/test_workspace.py`` compares the result with an independent dense computation
    on the paper's circle.

    Parameters
    ----------
    poses : array_like
        Poses ``(x, y, phi)``, shape (N, 3) or (3,) [m, m, rad].
    params : RobotParams, optional
        The robot; default ``RobotParams.paper()``.
    mode : sequence of 3 int, optional
        Working mode, +1 or -1 per chain; default ``params.geometry.mode``.
    grid_step_m : float, optional
        Spacing of the fine grid (default 0.0025) [m].
    boundary_step_m : float, optional
        Arc spacing of the samples on the boundary of the reachable set (default 0.0005)
        [m].
    max_radius_m : float, optional
        Singular poses farther than this are not looked for (default 0.6) [m].
    refinements : int, optional
        Number of finer searches, at least 0 (default 2).
    subdivision : int, optional
        Cells per side each cell is cut into at each refinement, at least 2 (default 8).

    Returns
    -------
    type_I_m : numpy.ndarray
        Distance to the nearest type I pose (the reach margin), shape (N,) [m].
    type_II_m : numpy.ndarray
        Distance to the nearest type II pose of the same orientation, shape (N,) [m].

    Raises
    ------
    ValueError
        If a pose is not finite, or a step, radius or count is not positive.

    Notes
    -----
    Both distances are 0 at a pose exactly singular, ``inf`` where no singular pose lies
    within ``max_radius_m``, and NaN for a pose outside the workspace, where the distance
    is undefined.  Even a single pose gives arrays of shape (1,).  The cost is per
    distinct orientation (about 0.1 to 0.5 s each), not per pose.

    Examples
    --------
    Two poses of the paper's circle and one out of reach, at phi = 0:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> type_I, type_II = rrr.distance_to_singularity(
    ...     [[0.5, 0.35, 0.0], [0.53, 0.35, 0.0], [1.5, 0.35, 0.0]])
    >>> np.round(type_I, 4), np.round(type_II, 4)
    (array([0.116 , 0.1174,    nan]), array([0.1817, 0.1659,    nan]))
    """
    params = _params(params)
    m = kin._mode(mode, params)
    km = kin.model(params)
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise ValueError(f"poses: need shape (N, 3), got {poses.shape}")
    if not np.all(np.isfinite(poses)):
        k = int(np.argmax(~np.all(np.isfinite(poses), axis=1)))
        raise ValueError(f"poses[{k}] = {poses[k]!r}: not finite")
    for name, value in (("grid_step_m", grid_step_m), ("boundary_step_m", boundary_step_m),
                        ("max_radius_m", max_radius_m)):
        if not (isinstance(value, (int, float, np.number)) and np.isfinite(value)
                and value > 0):
            raise ValueError(f"{name} = {value!r}: must be a positive number")
    refinements = count_arg("refinements", refinements, 0)
    subdivision = count_arg("subdivision", subdivision, 2)
    n = len(poses)
    type_I, type_II = np.full(n, np.nan), np.full(n, np.nan)
    if n == 0:
        return type_I, type_II
    at_poses = km.evaluate(km.det_A_margin, pose=poses, mode=m)
    margin, det0 = at_poses["margin"].min(axis=1), at_poses["det_A_n"]
    inside = margin >= 0
    type_I[inside] = np.where(margin[inside] <= max_radius_m, margin[inside], np.inf)
    for phi in np.unique(poses[inside, 2]):
        rows = np.nonzero(inside & (poses[:, 2] == phi))[0]
        type_II[rows] = _type_II_distance(_Locus(km, m, params, phi), params, poses[rows, :2],
                                          grid_step_m, boundary_step_m, max_radius_m,
                                          refinements, subdivision)
    type_II[inside & (det0[:, 0] == 0)] = 0.0
    return type_I, type_II
