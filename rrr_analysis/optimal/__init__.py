"""Optimal control on the toolkit's own CasADi plants.

- :func:`best_tracking`: the best tracking any controller could achieve on a scenario (the
  open-loop optimum with the disturbance known and the model exact): the bound every
  controller is measured against.
- :func:`point_to_point`: rest-to-rest motion between two poses, minimum energy or minimum
  time, keeping the singularity margins (:data:`DEMO_START`, :data:`DEMO_GOAL`: a pair
  whose straight line crosses a type II singularity); :func:`plot_path` draws it over the
  workspace map, :func:`plot_margins` its distance to the singularities.
- :class:`ShootingProblem`: the multiple-shooting transcription on a plant's own step
  function, for problems of your own; :mod:`.constraints` adds the singularity margins
  and the workspace to any ``casadi.Opti``.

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
from .plots import plot_margins, plot_path
from .point_to_point import DEMO_GOAL, DEMO_START, point_to_point
from .problems import best_tracking

__all__ = ["best_tracking", "point_to_point", "plot_path", "plot_margins", "DEMO_START",
           "DEMO_GOAL", "OCPResult", "OCPSolveError", "OCPInfeasibleError",
           "ShootingProblem", "resolve_limits", "LIMIT_KEYS", "SOLVERS"]
