"""Named exceptions of rrr_analysis.

Every error carries the offending value in its message, so a user can see at once which
input was wrong and why.
"""

__all__ = [
    "SimulationDivergedError",
    "ConfigError",
    "EmptyWorkspaceError",
    "UnreachablePoseError",
    "ForwardKinematicsError",
    "SingularPoseError",
    "TrajectoryError",
    "OutputError",
    "RunTooLargeError",
]


class ConfigError(ValueError):
    """A parameter set or configuration file is invalid (names the key and the value)."""


class UnreachablePoseError(ValueError):
    """A platform pose cannot be assembled: one chain cannot reach its platform joint.

    Attributes
    ----------
    chain : int
        Index of the first offending chain (1-based, as in the paper).
    distance_m : float
        The distance |C_i - A_i| of that chain.
    reach_m : tuple of float
        The reachable range [|l1 - l2|, l1 + l2] of that chain.
    index : int or None
        Row of the offending pose in a batch, ``None`` for a single pose.
    """

    def __init__(self, chain, distance_m, reach_m, index=None):
        self.chain = chain
        self.distance_m = float(distance_m)
        self.reach_m = (float(reach_m[0]), float(reach_m[1]))
        self.index = index
        where = "" if index is None else f"pose #{index}: "
        super().__init__(
            f"{where}chain {chain} cannot reach its platform joint: |C{chain} - A{chain}| = "
            f"{self.distance_m:.6g} m is outside the reachable range "
            f"[{self.reach_m[0]:.6g}, {self.reach_m[1]:.6g}] m"
        )


class ForwardKinematicsError(RuntimeError):
    """Newton's method for the forward kinematics did not converge to an assembly.

    ``index`` is the first failing row of a batch (None for a single call).
    """

    def __init__(self, message, index=None):
        self.index = index
        super().__init__(message)


class SingularPoseError(ValueError):
    """A quantity is undefined because the pose is (numerically) singular."""


class TrajectoryError(ValueError):
    """A trajectory (array or CSV file) is malformed."""


class OutputError(ValueError):
    """An output folder cannot be used (it is a file, or not writable)."""


class RunTooLargeError(ValueError):
    """A run would need more memory than the machine can give it (names the settings)."""


class EmptyWorkspaceError(ValueError):
    """No pose reaches all three chains: the workspace (at an orientation, or at every
    sampled orientation) is empty.

    Attributes
    ----------
    phi_rad : float or None
        The orientation at which the workspace is empty, rad; None for the orientation
        workspace as a whole.
    """

    def __init__(self, message, phi_rad=None):
        self.phi_rad = phi_rad
        super().__init__(message)


class SimulationDivergedError(RuntimeError):
    """The closed loop diverged: a state became non-finite or the pose left the workspace.

    Attributes: ``time_s``, ``where`` (which quantity, with its value) and ``partial``
    (the run up to the divergence, for plotting; None when nothing was recorded).
    """

    def __init__(self, time_s, where, partial=None):
        self.time_s, self.where = float(time_s), where
        #: the run up to the last sample before the divergence (a SimulationResult), or
        #: None when it diverged at the first sample
        self.partial = partial
        super().__init__(f"simulation diverged at t = {self.time_s:.4g} s: {where}")
