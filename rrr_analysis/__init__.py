"""rrr_analysis: modelling, analysis and control of a planar 3-RRR parallel manipulator.

The public API is re-exported here; see the README for a tour.  Names are imported on first
use (PEP 562), so ``import rrr_analysis`` and the command-line entry points start at once
and CasADi, python-control and matplotlib load only when something needs them.
"""

import importlib as _importlib

__version__ = "0.1.0"

#: public name -> submodule that defines it
_EXPORTS = {
    ".analysis": ("full_analysis", "lyapunov_check", "lyapunov_report"),
    ".controllers": ("CONTROLLERS", "default_settings", "make_controller", "ControlLaw",
                     "LawContext", "Reference", "Measurement", "ControlSettings", "PaperLaw",
                     "LAWS", "make_law", "register_law", "OpenLoopLaw", "LQRSettings",
                     "MPCSettings", "NMPCSettings"),
    ".dynamics": ("DEFAULT_GEAR_RATIO", "PLANTS", "Plant", "DecoupledPlant", "MultibodyPlant",
                  "linearize", "make_plant",
                  "mass_matrix", "motor_matrices", "motor_zoh", "trajectory_operating_point"),
    ".errors": ("ConfigError", "ForwardKinematicsError", "SingularPoseError",
                "TrajectoryError", "UnreachablePoseError", "OutputError", "RunTooLargeError",
                "EmptyWorkspaceError"),
    ".optimal.tuning": ("tune", "TuningResult"),
    ".kinematics": ("IKSolution", "SingularityMeasures", "classify_pose", "forward_kinematics",
                    "forward_kinematics_all", "inverse_jacobian", "inverse_kinematics",
                    "inverse_kinematics_full", "jacobians", "loop_closure",
                    "singularity_measures", "working_mode"),
    ".params": ("Geometry", "Masses", "Motor", "RobotParams"),
    ".scenarios": ("CASES", "Case", "get_case", "paper_trajectory", "reference_circle",
                   "Scenario", "Mismatch", "get_scenario"),
    ".settings": ("SETTINGS", "Setting", "describe_settings", "validate_settings"),
    ".simulation": ("SimulationDivergedError", "SimulationResult", "simulate"),
    ".batch": ("simulate_batch",),
    ".study": ("Study", "Vary", "run_study", "StudyResult"),
    ".trajectories": ("CircleTrajectory", "SampledTrajectory", "QuinticTrajectory",
                      "SinusoidDisturbance", "NoDisturbance"),
    ".workspace": ("OrientationWorkspace", "TrajectoryCheck", "WorkspaceMap",
                   "check_trajectory", "distance_to_singularity", "fixed_orientation_map",
                   "load_trajectory_csv", "orientation_workspace"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [name for names in _EXPORTS.values() for name in names]


def __getattr__(name):
    if name == "optimal":  # the optimal-control subpackage, loaded on first use
        value = _importlib.import_module(".optimal", __name__)
        globals()[name] = value
        return value
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'rrr_analysis' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module, __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
