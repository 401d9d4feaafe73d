"""rrr_analysis: modelling, analysis and control of a planar 3-RRR parallel manipulator.

The public API is re-exported here; see the README for a tour.
"""

from .analysis import full_analysis, lyapunov_check, lyapunov_report
from .controllers import CONTROLLERS, default_settings, make_controller
from .dynamics import (
    DEFAULT_GEAR_RATIO,
    PLANTS,
    Plant,
    linearize,
    make_plant,
    mass_matrix,
    motor_matrices,
    motor_zoh,
    trajectory_operating_point,
)
from .errors import (
    ConfigError,
    EmptyWorkspaceError,
    ForwardKinematicsError,
    SingularPoseError,
    TrajectoryError,
    UnreachablePoseError,
)
from .kinematics import (
    IKSolution,
    SingularityMeasures,
    classify_pose,
    forward_kinematics,
    forward_kinematics_all,
    inverse_jacobian,
    inverse_kinematics,
    inverse_kinematics_full,
    jacobians,
    loop_closure,
    singularity_measures,
    working_mode,
)
from .params import Geometry, Masses, Motor, RobotParams
from .scenarios import CASES, Case, get_case, paper_trajectory, reference_circle
from .simulation import SimulationDivergedError, SimulationResult, simulate
from .workspace import (
    OrientationWorkspace,
    TrajectoryCheck,
    WorkspaceMap,
    check_trajectory,
    distance_to_singularity,
    fixed_orientation_map,
    load_trajectory_csv,
    orientation_workspace,
)

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_GEAR_RATIO", "PLANTS", "Plant", "linearize", "make_plant", "mass_matrix",
    "motor_matrices", "motor_zoh", "trajectory_operating_point",
    "ConfigError", "EmptyWorkspaceError", "ForwardKinematicsError", "SingularPoseError",
    "TrajectoryError", "UnreachablePoseError",
    "IKSolution", "SingularityMeasures", "classify_pose", "forward_kinematics",
    "forward_kinematics_all", "inverse_jacobian", "inverse_kinematics",
    "inverse_kinematics_full", "jacobians", "loop_closure", "singularity_measures",
    "working_mode",
    "Geometry", "Masses", "Motor", "RobotParams",
    "paper_trajectory", "reference_circle", "CASES", "Case", "get_case",
    "CONTROLLERS", "default_settings", "make_controller",
    "SimulationDivergedError", "SimulationResult", "simulate",
    "full_analysis", "lyapunov_check", "lyapunov_report",
    "OrientationWorkspace", "TrajectoryCheck", "WorkspaceMap", "check_trajectory",
    "distance_to_singularity", "fixed_orientation_map", "load_trajectory_csv",
    "orientation_workspace",
]
