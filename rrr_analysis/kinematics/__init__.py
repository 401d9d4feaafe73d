"""Kinematics of the planar 3-RRR: the symbolic model, inverse and forward kinematics.

The public functions are re-exported by :mod:`rrr_analysis` (``rrr.inverse_kinematics``,
...).  Submodules:

symbolic
    The CasADi SX model and its named Functions (:class:`KinematicModel`, :func:`model`).
inverse
    Inverse kinematics, actuator rates, Jacobians and singularity measures of given poses.
forward
    Forward kinematics near a guess and of every assembly; working mode; classify_pose.
batch
    Chunked, mapped evaluation of the Functions by output name; compilation to native code.

Notes
-----
- ``pose = (x, y, phi)``: position of the platform centre P in the base frame [m] and
  orientation of the platform frame [rad], counter-clockwise from the base x axis.
- ``theta = (theta_1, theta_2, theta_3)``: actuated joint angles at A_i [rad], from the
  base x axis.
- ``C_i = P + R(phi) c_i`` (platform joint, c_i in the platform frame) and
  ``B_i = A_i + l_i1 (cos theta_i, sin theta_i)`` (elbow).

The loop-closure residual of chain i is ``|C_i - B_i|^2 - l_i2^2``; its derivatives give the
Jacobians ``A d(pose)/dt + B d(theta)/dt = 0`` (``A`` direct/type II, ``B`` inverse/type I).
``B`` is diagonal because chain i involves theta_i alone.  ``J = -B^-1 A`` maps the platform
twist to the actuator rates.

Working mode (the +/- of eq. (1)): mode_i = +1 when
theta_i = atan2(C_iy - A_iy, C_ix - A_ix) + acos((l1^2 - l2^2 + d^2) / (2 l1 d)), that is,
when B_i lies to the left of the directed line A_i -> C_i; -1 otherwise.

Every public function takes one pose (shape (3,)) or a batch (shape (N, 3)); batches are
evaluated through ``casadi.Function.map`` in chunks of :data:`CHUNK`.
"""

from .batch import THREADS as THREADS
from .forward import FK_RESIDUAL_TOL as FK_RESIDUAL_TOL
from .forward import _platform_angle_polynomial as _platform_angle_polynomial
from .forward import (
    classify_pose,
    forward_kinematics,
    forward_kinematics_all,
    forward_kinematics_rows,
    working_mode,
)
from .inverse import (
    IKSolution,
    SingularityMeasures,
    actuator_trajectory,
    inverse_jacobian,
    inverse_kinematics,
    inverse_kinematics_full,
    jacobians,
    loop_closure,
    singularity_measures,
)
from .inverse import _measures_raw as _measures_raw
from .symbolic import FK_UNROLLED_ITERATIONS as FK_UNROLLED_ITERATIONS
from .symbolic import KinematicModel, model
from .symbolic import _mode as _mode

# The ``from .m import X as X`` lines above re-export names outside __all__ that other
# modules and the tests use as kinematics.X.  Those constants are copies, read-only here
# (patch them in their own modules); CHUNK below is the exception.
__all__ = [
    "CHUNK",
    "IKSolution",
    "SingularityMeasures",
    "KinematicModel",
    "model",
    "inverse_kinematics",
    "inverse_kinematics_full",
    "forward_kinematics",
    "forward_kinematics_all",
    "forward_kinematics_rows",
    "loop_closure",
    "actuator_trajectory",
    "jacobians",
    "inverse_jacobian",
    "working_mode",
    "singularity_measures",
    "classify_pose",
]

#: batch size of one mapped CasADi call; larger batches are cut into chunks of this size.
#: This is the only copy: :mod:`.batch` reads it from here at every call, so that setting
#: ``kinematics.CHUNK`` (or monkeypatching it) changes the chunking.
CHUNK = 8192
