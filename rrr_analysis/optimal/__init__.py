"""Optimal control on the toolkit's own CasADi plants.

- :func:`best_tracking`: the best tracking any controller could achieve on a scenario (the
  open-loop optimum with the disturbance known and the model exact): the bound every
  controller is measured against.
- :class:`ShootingProblem`: the multiple-shooting transcription on a plant's own step
  function, for problems of your own.

Results are :class:`OCPResult` objects; a failed solve raises :class:`OCPSolveError` (or
:class:`OCPInfeasibleError`), never an unconverged result.
"""

from .ocp import (
    LIMIT_KEYS,
    SOLVERS,
    OCPInfeasibleError,
    OCPResult,
    OCPSolveError,
    ShootingProblem,
    resolve_limits,
)
from .problems import best_tracking

__all__ = ["best_tracking", "OCPResult", "OCPSolveError", "OCPInfeasibleError",
           "ShootingProblem", "resolve_limits", "LIMIT_KEYS", "SOLVERS"]
