"""Optimal control on the toolkit's own CasADi plants.

- :func:`best_tracking`: the best tracking any controller could achieve on a scenario (the
  open-loop optimum with the disturbance known and the model exact): the bound every
  controller is measured against.
- :func:`time_optimal`: the minimum time to traverse a geometric path (the paper's circle,
  any trajectory taken as a path) with the motors' electrics and limits.
- :func:`point_to_point`: rest-to-rest motion between two poses, minimum energy or minimum
  time, keeping the singularity margins (:data:`DEMO_START`, :data:`DEMO_GOAL`: a pair
  whose straight line crosses a type II singularity); :func:`plot_path` draws it over the
  workspace map, :func:`plot_margins` its distance to the singularities.
- :func:`tune`: a control law's settings tuned for a cost of its closed-loop metrics over
  scenarios (a :class:`TuningResult`), by IPOPT through the differentiable closed loop
  where there is one, else derivative-free; verified by :func:`~rrr_analysis.simulate`.
- :class:`ShootingProblem`: the multiple-shooting transcription on a plant's own step
  function, for problems of your own; :class:`FreeTimeProblem` the same with a free final
  time (shooting or collocation), from a start to a goal state or along a path;
  :mod:`.constraints` adds the singularity margins and the workspace to any
  ``casadi.Opti``.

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
from .plots import plot_margins, plot_path
from .point_to_point import DEMO_GOAL, DEMO_START, point_to_point
from .problems import best_tracking
from .time_optimal import TimeOptimalResult, time_optimal
from .tuning import TuningResult, tune

__all__ = ["best_tracking", "time_optimal", "TimeOptimalResult", "point_to_point",
           "plot_path", "plot_margins", "DEMO_START", "DEMO_GOAL", "FreeTimeProblem",
           "OCPResult", "OCPSolveError", "OCPInfeasibleError", "ShootingProblem",
           "resolve_limits", "LIMIT_KEYS", "SOLVERS", "tune", "TuningResult"]
