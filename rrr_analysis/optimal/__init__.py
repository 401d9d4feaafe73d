"""Optimal control on the toolkit's own CasADi plants.

- :func:`best_tracking`: the best tracking any controller could achieve on a scenario (the
  open-loop optimum with the disturbance known and the model exact): the bound every
  controller is measured against.
- :func:`time_optimal`: the minimum time to traverse a geometric path (the paper's circle,
  any trajectory taken as a path) with the motors' electrics and limits.
- :class:`ShootingProblem`: the multiple-shooting transcription on a plant's own step
  function, for problems of your own; :class:`FreeTimeProblem` the same with a free final
  time (shooting or collocation), from a start to a goal state or along a path.

Results are :class:`OCPResult` objects; a failed solve raises :class:`OCPSolveError` (or
:class:`OCPInfeasibleError`), never an unconverged result.
"""

from .continuous import FreeTimeProblem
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
from .time_optimal import TimeOptimalResult, time_optimal

__all__ = ["best_tracking", "time_optimal", "TimeOptimalResult", "FreeTimeProblem",
           "OCPResult", "OCPSolveError", "OCPInfeasibleError", "ShootingProblem",
           "resolve_limits", "LIMIT_KEYS", "SOLVERS"]
