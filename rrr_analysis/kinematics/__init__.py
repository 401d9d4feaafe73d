"""Kinematics of the planar 3-RRR (a package; see :mod:`.symbolic`)."""

from .symbolic import *  # noqa: F403
from .symbolic import (  # noqa: F401  (used by other modules and the tests)
    CHUNK,
    FK_RESIDUAL_TOL,
    FK_UNROLLED_ITERATIONS,
    THREADS,
    _measures_raw,
    _mode,
    _platform_angle_polynomial,
)
