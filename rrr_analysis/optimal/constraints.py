"""Constraints on the platform pose that any optimal-control problem may add.

Each function takes a ``casadi.Opti``, the poses of the problem's nodes as an expression
(3, N) (decision variables, or the plant's measured pose), the robot's parameters and the
working mode, and adds its constraints at every node through the kinematics model's
symbolic Functions (:func:`rrr_analysis.kinematics.model`), mapped over the nodes:

- :func:`add_singularity_margin`: the normalized determinants of the kinematics model
  (``det_A_n``, type II, and ``det_B_n``, type I) stay at least ``delta_II`` and
  ``delta_I`` away from zero, on the side of the pose ``at`` (the start);
- :func:`keep_in_workspace`: every chain reaches its platform joint (the reach margin of
  each chain is >= 0, m); :func:`workspace_guard` keeps the solver's iterates there too.

Both return their constraints as *floors*: ``{name: (expression, lower bound)}``, which
:func:`floor_activity` turns into the fraction of each at its bound after a solve (what
an :class:`~.ocp.OCPResult` reports in ``active``).

Why a side and not ``|det| >= delta``: a continuous motion that starts at
``|det| >= delta`` and keeps ``|det| >= delta`` never changes the sign of the determinant,
so the two are the same constraint along a motion, and ``sign * det >= delta`` is smooth
with a gradient that does not vanish at ``det = 0`` (where a straight-line initial guess
through the singularity starts the solver).  In a fixed working mode ``det_B_n`` never
changes sign inside the workspace (the type I locus is its boundary), so ``delta_I`` is a
margin from that boundary in terms of the chains' elbow angles.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import ConfigError

__all__ = ["add_singularity_margin", "keep_in_workspace", "workspace_guard",
           "floor_activity", "pose_measures"]


def _mode(params, mode):
    from .. import kinematics as kin

    return kin._mode(mode, params)


def pose_measures(pose, params, mode=None) -> dict:
    """The singularity measures of the poses ``pose`` (3, N), a CasADi expression.

    Returns
    -------
    dict
        ``det_A_n``, ``det_B_n`` (1, N): the kinematics model's normalized determinants
        (``singularity_measures``); ``margin`` (3, N): each chain's reach margin, m.
    """
    from .. import kinematics as kin

    km = kin.model(params)
    n = pose.shape[1]
    out = km.measures.map(n)(pose=pose, mode=ca.DM(_mode(params, mode)))
    return {k: out[k] for k in ("det_A_n", "det_B_n", "margin")}


def _reach(pose, params):
    """Each chain's reach margin at the poses (3, N), m: the model's cheap ``reach``."""
    from .. import kinematics as kin

    return kin.model(params).reach.map(pose.shape[1])(pose)


def _check_delta(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                           np.floating)) \
            or not np.isfinite(value) or value < 0:
        raise ConfigError(f"{name} = {value!r}: must be a number >= 0")
    return float(value)


def add_singularity_margin(opti, pose, params, mode=None, delta_I=None, delta_II=None,
                           at=None) -> dict:
    """Keep the poses ``pose`` (3, N) at least ``delta_II`` from a type II singularity
    and ``delta_I`` from a type I one: ``s_II det_A_n >= delta_II`` and
    ``s_I det_B_n >= delta_I`` at every node, with ``s`` the signs of the determinants at
    the pose ``at``.

    Parameters
    ----------
    opti : casadi.Opti
    pose : casadi.MX (3, N)
        The poses of the nodes (m, m, rad).
    params : RobotParams
    mode : sequence of 3 int, optional
        The working mode (default ``params.geometry.mode``).
    delta_I, delta_II : float, optional
        The margins on the normalized ``|det B|`` and ``|det A|`` (dimensionless); None leaves
        that margin out.
    at : array_like (3,), optional
        A pose on the side of both loci that the motion keeps (its start).  Default: the
        first node at the current initial guess of ``opti`` (set it first).

    Returns
    -------
    dict
        The floors added: ``{'delta_II': (s_II det_A_n, delta_II), 'delta_I': (...)}``.

    Raises
    ------
    ConfigError
        For a negative margin, or an ``at`` pose on a locus (no side to keep).
    """
    from .. import kinematics as kin

    margins = {k: _check_delta(k, v) for k, v in (("delta_I", delta_I),
                                                  ("delta_II", delta_II)) if v is not None}
    if not margins:
        return {}
    m = _mode(params, mode)
    if at is None:
        at = opti.value(pose[:, 0], opti.initial())
    at = np.asarray(at, dtype=float).ravel()
    km = kin.model(params)
    here = km.measures(pose=ca.DM(at), mode=ca.DM(m))
    expr = pose_measures(pose, params, m)
    floors = {}
    for key, name in (("delta_II", "det_A_n"), ("delta_I", "det_B_n")):
        if key not in margins:
            continue
        sign = float(np.sign(float(here[name])))
        if sign == 0:
            raise ConfigError(f"at = {at.tolist()}: {name} = 0 there (a singular pose): no "
                              "side of the singularity to keep")
        e = sign * expr[name]
        opti.subject_to(e >= margins[key])
        floors[key] = (e, margins[key])
    return floors


def keep_in_workspace(opti, pose, params, mode=None) -> dict:  # noqa: ARG001 (uniform)
    """Keep the poses ``pose`` (3, N) inside the workspace: every chain's reach margin
    >= 0 at every node (the pose assembles in the working mode).

    Returns
    -------
    dict
        The floor added: ``{'workspace': (margin (3, N), 0.0)}``.
    """
    margin = _reach(pose, params)
    opti.subject_to(ca.vec(margin) >= 0)
    return {"workspace": (margin, 0.0)}


def workspace_guard(pose, params, mode=None):  # noqa: ARG001 (uniform)
    """An expression to add to a problem's objective: 0 while every pose (3, N) is inside
    the workspace, NaN (undefined) when one is outside, with zero derivatives.

    Why: the inequality :func:`keep_in_workspace` holds at the solution, not at the
    solver's iterates, and outside the workspace the inverse kinematics (acos of a
    clamped argument) has NaN derivatives, on which IPOPT stops
    (``Invalid_Number_Detected``).  An objective undefined there makes IPOPT's line search
    cut back any step that would leave the workspace instead.  The initial guess must then
    be inside.
    """
    margin = _reach(pose, params)
    return ca.sum2(ca.sum1(ca.if_else(margin < 0, np.nan, 0)))


def floor_activity(values, floors, tol=1e-6) -> dict:
    """Per floor, the fraction of its constraints at their bound (within ``tol`` of it,
    relative to max(1, ``|bound|``)) at a solution; ``values`` evaluates an expression there
    (``sol.value`` or ``opti.debug.value``)."""
    out = {}
    for key, (expr, bound) in floors.items():
        a = np.asarray(values(expr), dtype=float)
        out[key] = float(np.mean(a <= bound + tol * max(1.0, abs(bound))))
    return out
