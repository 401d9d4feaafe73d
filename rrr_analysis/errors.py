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
    """A parameter set or configuration file is invalid (names the key and the value).

    Raised by :class:`rrr_analysis.RobotParams` and its parts for a bad robot
    parameter, by :meth:`rrr_analysis.RobotParams.from_toml`
    for an unreadable file, and by :func:`rrr_analysis.validate_settings` for an
    unknown run setting or a value out of its range.  A subclass of ``ValueError``.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> try:
    ...     rrr.RobotParams.from_dict({"motor": {"Kt": -1}})
    ... except rrr.ConfigError as exc:
    ...     print(exc)
    motor.Kt = -1.0: must be positive
    """


class UnreachablePoseError(ValueError):
    """A platform pose cannot be assembled: one chain cannot reach its platform joint.

    Raised by the inverse kinematics (:func:`rrr_analysis.inverse_kinematics`,
    :func:`rrr_analysis.singularity_measures`, ...) when the distance
    ``|C_i - A_i|`` of a chain lies outside ``[|l_i1 - l_i2|, l_i1 + l_i2]``, so that
    eq. (1) of the paper has no real solution.  A subclass of ``ValueError``.

    Parameters
    ----------
    chain : int
        Index of the first offending chain (1-based, as in the paper).
    distance_m : float
        The distance ``|C_i - A_i|`` of that chain [m].
    reach_m : tuple of float
        The reachable range ``(|l_i1 - l_i2|, l_i1 + l_i2)`` of that chain [m].
    index : int or None, optional
        Row of the offending pose in a batch; ``None`` (default) for a single pose.

    Attributes
    ----------
    chain : int
        As given.
    distance_m : float
        As given, as a float [m].
    reach_m : tuple of float
        As given, as two floats [m].
    index : int or None
        As given.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> try:
    ...     rrr.inverse_kinematics([[0.5, 0.35, 0.0], [1.5, 0.35, 0.0]])
    ... except rrr.UnreachablePoseError as exc:
    ...     print(exc.index, exc.chain, round(exc.distance_m, 4), np.round(exc.reach_m, 4))
    1 1 1.3501 [0.2 1. ]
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

    Raised by :func:`rrr_analysis.forward_kinematics` when the loop-closure
    residual stays above ``FK_RESIDUAL_TOL`` (1e-10 m^2): near a
    type II singularity, or when the actuated angles assemble no pose near the guess.  A
    subclass of ``RuntimeError``.

    Parameters
    ----------
    message : str
        What failed, with the angles, the guess and the residual.
    index : int or None, optional
        The first failing row of a batch; ``None`` (default) for a single call.

    Attributes
    ----------
    index : int or None
        As given.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> try:
    ...     rrr.forward_kinematics([0.0, 0.0, 0.0], guess=[0.5, 0.35, 0.0])
    ... except rrr.ForwardKinematicsError as exc:
    ...     print(exc.index, exc)
    None forward kinematics did not converge for theta = [0.0, 0.0, 0.0] from guess
    [0.5, 0.35, 0.0]: loop-closure residual 0.281 m^2 > 1e-10
    """

    def __init__(self, message, index=None):
        self.index = index
        super().__init__(message)


class SingularPoseError(ValueError):
    """A quantity is undefined because the pose is (numerically) singular.

    Raised by :func:`rrr_analysis.inverse_jacobian` at a type I singularity
    (a stretched or folded chain), where ``J = -B^-1 A`` is unbounded.  A subclass of
    ``ValueError``.

    Examples
    --------
    Chain 1 fully stretched (``|C_1 - A_1| = l_11 + l_12 = 1 m``):

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> pose = [np.sqrt(3) / 2 + 0.2 * np.cos(np.pi / 6), 0.6, 0.0]
    >>> try:
    ...     rrr.inverse_jacobian(pose)
    ... except rrr.SingularPoseError as exc:
    ...     print(exc)
    pose [1.0392304845413263, 0.6, 0.0]: chain 1 is stretched or folded (type I
    singularity), J = -B^-1 A is unbounded
    """


class TrajectoryError(ValueError):
    """A trajectory (array or CSV file) is malformed.

    Raised by :func:`rrr_analysis.check_trajectory` and
    :func:`rrr_analysis.load_trajectory_csv` for mismatched shapes, non-finite
    values, times that do not increase, or an unreadable file; the message names the
    sample (or the file, line and column).  A subclass of ``ValueError``.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> try:
    ...     rrr.check_trajectory([0.0, 0.1, 0.1], [[0.5, 0.35, 0.0]] * 3)
    ... except rrr.TrajectoryError as exc:
    ...     print(exc)
    trajectory: t does not increase at sample 2 (t[1] = ...0.1..., t[2] = ...0.1...)
    """


class OutputError(ValueError):
    """An output folder cannot be used (it is a file, or not writable).

    Raised by the report writers (``rrr-report --out``,
    ``rrr_analysis.report.output.check_output_folder``) before any work is done, naming the
    folder and why.  A subclass of ``ValueError``.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> from rrr_analysis.report.output import check_output_folder
    >>> try:
    ...     check_output_folder("")
    ... except rrr.OutputError as exc:
    ...     print(exc)
    --out '': empty path (use . for the current folder)
    """


class RunTooLargeError(ValueError):
    """A run would need more memory than the machine can give it (names the settings).

    Checked before anything is allocated (a map of ``resolution**2`` poses, say), against
    the memory available now.  A subclass of ``ValueError``.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> try:
    ...     rrr.fixed_orientation_map(resolution=10**6)
    ... except rrr.RunTooLargeError as exc:
    ...     print(exc)
    --resolution 1000000 (1e+12 poses): the map: would need about 400 TB of memory, ...
    """


class EmptyWorkspaceError(ValueError):
    """No pose reaches all three chains: the workspace is empty.

    Raised by :func:`rrr_analysis.fixed_orientation_map` (at one orientation,
    or for a non-finite orientation) and :func:`rrr_analysis.orientation_workspace`
    (at every sampled orientation), before any grid is evaluated.  A subclass of
    ``ValueError``.

    Parameters
    ----------
    message : str
        Why the workspace is empty (the annuli of reach that have no common point).
    phi_rad : float or None, optional
        The orientation at which the workspace is empty [rad]; ``None`` (default) for the
        orientation workspace as a whole.

    Attributes
    ----------
    phi_rad : float or None
        As given [rad].

    Examples
    --------
    Links too short for the paper's base (reach ``l1 + l2 = 0.25 m``):

    >>> import rrr_analysis as rrr
    >>> short = rrr.RobotParams(geometry=rrr.Geometry(link1=(0.15,) * 3, link2=(0.1,) * 3))
    >>> try:
    ...     rrr.fixed_orientation_map(short, phi_rad=0.0, resolution=5)
    ... except rrr.EmptyWorkspaceError as exc:
    ...     print(exc.phi_rad, str(exc)[:34])
    0.0 the workspace is empty at phi = 0
    """

    def __init__(self, message, phi_rad=None):
        self.phi_rad = phi_rad
        super().__init__(message)


class SimulationDivergedError(RuntimeError):
    """The closed loop diverged: a state became non-finite or the pose left the workspace.

    Raised by :func:`rrr_analysis.simulate` (and, per run, by
    :func:`rrr_analysis.simulate_batch`) at the first sample where the measured
    joint angles assemble no platform pose near the reference, assemble only in another
    working mode, or a state is not finite.  A subclass of ``RuntimeError``.

    Parameters
    ----------
    time_s : float
        Time of the sample at which the divergence was found [s].
    where : str
        Which quantity diverged, with its value.
    partial : SimulationResult or None, optional
        The run up to the last sample before the divergence; ``None`` (default) when it
        diverged at the first sample.

    Attributes
    ----------
    time_s : float
        As given, as a float [s].
    where : str
        As given.
    partial : SimulationResult or None
        As given (set by the simulator after construction): plot it to see how the run
        went wrong.

    Examples
    --------
    A back-EMF constant 10 % below the controller's model makes case 1's NONSYNC run
    diverge at 0.58 s (the run compiles its loop, a few seconds, so it is not run here):

    >>> import rrr_analysis as rrr
    >>> try:  # doctest: +SKIP
    ...     rrr.simulate(1, "NONSYNC", mismatch={"Kb": 0.9})
    ... except rrr.SimulationDivergedError as exc:
    ...     print(exc.time_s, exc.partial.t[-1])
    0.58 0.57

    The error itself, as the simulator builds it:

    >>> exc = rrr.SimulationDivergedError(0.58, "theta[0] = nan rad")
    >>> print(exc)
    simulation diverged at t = 0.58 s: theta[0] = nan rad
    >>> exc.partial is None
    True
    """

    def __init__(self, time_s, where, partial=None):
        self.time_s, self.where = float(time_s), where
        #: the run up to the last sample before the divergence (a SimulationResult), or
        #: None when it diverged at the first sample
        self.partial = partial
        super().__init__(f"simulation diverged at t = {self.time_s:.4g} s: {where}")
