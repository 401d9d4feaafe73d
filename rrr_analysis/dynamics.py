"""Dynamics: the DC motor of eqs. (5)-(6), the closed-chain multibody model, and plants.

Motor (per actuator, at the motor shaft; gear ratio N between shaft and actuated joint,
theta_m = N theta)::

    J dw/dt  = Kt i - b w - tau_L                                   eq. (5)
    La di/dt = V - Ra i - Kb w                                      eq. (6)

``tau_L`` is the external load torque at the motor shaft (the disturbance of case 2).

Multibody model (route and domain)
----------------------------------
The generalized coordinates are the platform pose X = (x, y, phi).  In one working mode and
away from singularities the closed-form inverse kinematics gives every joint angle as a
function of X, so the kinetic energy of all bodies is T = 1/2 X'^T M(X) X' with

    M(X) = sum_b m_b Jg_b^T Jg_b + I_b Jw_b^T Jw_b     (Jg: centre-of-mass Jacobian,
                                                        Jw: angular-rate Jacobian)

built with CasADi AD.  The rotors add N^2 J_rotor J^T J, J = d theta / d X.  Lagrange's
equations give M X'' + c(X, X') + dV/dX = J^T tau with the Coriolis/centrifugal vector
c = d(M X')/dX X' - 1/2 d(X'^T M X')/dX, and tau the torques at the actuated joints
(virtual work: tau . d theta = (J^T tau) . dX).  Each motor applies
tau_i = N (Kt i_i - tau_L,i) - b N^2 theta_i'.  Links are uniform slender bars and the
platform a uniform triangular plate unless the config gives inertias; gravity acts in the
plane only if a gravity vector is set (horizontal plane by default).

The model is singular where M or J is (type I/II singularities): keep trajectories inside
the workspace of :mod:`rrr_analysis.workspace`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import casadi as ca
import control
import numpy as np
import scipy.linalg

from . import kinematics as kin
from .errors import SingularPoseError
from .params import Motor, RobotParams

__all__ = [
    "PLANTS",
    "DEFAULT_GEAR_RATIO",
    "motor_matrices",
    "motor_function",
    "motor_zoh",
    "mass_matrix",
    "Plant",
    "DecoupledPlant",
    "MultibodyPlant",
    "Stepper",
    "SymbolicPlant",
    "make_plant",
    "RK4_SUBSTEP_S",
    "linearize",
    "trajectory_operating_point",
]

#: elbow sine below which :func:`mass_matrix` calls a pose type I singular
SINGULAR_ELBOW_SINE = 1e-6

#: RK4 substep of the multibody plant: 0.5 ms, against the fastest pole of about 3,700 1/s
#: (|lambda h| = 1.85, inside RK4's real stability interval of 2.78; the fast electrical
#: mode is damped by 0.29 per substep).  The simulator's agreement with a tight CVODES
#: integration of the same sampled loop is tested.
RK4_SUBSTEP_S = 5e-4

#: plant names accepted by :func:`rrr_analysis.make_plant`
PLANTS = ("decoupled", "multibody")

#: default gear ratios: the paper's motors drive the joints directly (its SMC is designed on
#: eqs. (5)-(6) with theta the joint angle); the multibody default is argued in the README
DEFAULT_GEAR_RATIO = {"decoupled": 1.0, "multibody": 130.0}


# -- the DC motor ------------------------------------------------------------------------

def motor_matrices(motor: Motor):
    """Continuous-time state-space matrices of one DC motor, eqs. (5)-(6) of the paper.

    ``dx/dt = A x + B u`` with the state x = (theta_m [rad], omega_m [rad/s], i_a [A]) at
    the motor shaft and the input u = (V_a [V], tau_L [N m]), tau_L the external load torque
    at the shaft (the disturbance of case 2).  The gear ratio does not enter: these are the
    shaft's own equations.

    Parameters
    ----------
    motor : Motor
        The motor's constants (:class:`rrr_analysis.Motor`: Kt [N m/A], Kb [V s/rad],
        b [N m s/rad], J [kg m^2], Ra [Ohm], La [H]).

    Returns
    -------
    A : numpy.ndarray
        State matrix, shape (3, 3), in SI units (rows give theta_m' [rad/s],
        omega_m' [rad/s^2], i_a' [A/s]).
    B : numpy.ndarray
        Input matrix, shape (3, 2): the columns of V_a [V] and tau_L [N m].

    See Also
    --------
    motor_zoh : The exact discretization of these matrices.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> A, B = rrr.motor_matrices(rrr.RobotParams.paper().motor)
    >>> A.shape, B.shape
    ((3, 3), (3, 2))
    >>> print(f"{A[1, 2]:.2f} {A[2, 2]:.1f}")  # Kt / J [rad/s^2 per A], -Ra / La [1/s]
    2253.73 -3950.0
    >>> bool(np.all(np.linalg.eigvals(A)[1:].real < 0))  # a free integrator, two stable poles
    True
    """
    A = np.array([[0.0, 1.0, 0.0],
                  [0.0, -motor.b / motor.J, motor.Kt / motor.J],
                  [0.0, -motor.Kb / motor.La, -motor.Ra / motor.La]])
    B = np.array([[0.0, 0.0], [0.0, -1.0 / motor.J], [1.0 / motor.La, 0.0]])
    return A, B


def motor_function(motor: Motor, gear_ratio: float = 1.0) -> ca.Function:
    """Eqs. (5)-(6) as a CasADi Function ``dc_motor(x, u) -> (xdot, theta_joint)``.

    States (theta_m, omega_m, i_a) at the motor shaft, inputs (V_a, tau_L at the shaft);
    ``theta_joint = theta_m / gear_ratio`` is the angle of the chain's first joint.
    """
    if not gear_ratio > 0:
        raise ValueError(f"gear_ratio = {gear_ratio!r}: must be positive")
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
    A, B = motor_matrices(motor)
    return ca.Function("dc_motor", [x, u], [ca.DM(A) @ x + ca.DM(B) @ u, x[0] / gear_ratio],
                       ["x", "u"], ["xdot", "theta_joint"])


def _zoh(A, B, dt):
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = A * dt, B * dt
    e = scipy.linalg.expm(big)
    return e[:n, :n], e[:n, n:]


def motor_zoh(motor: Motor, dt_s: float):
    """Exact zero-order-hold discretization of one motor for a sample period ``dt_s``.

    ``x[k+1] = Ad x[k] + Bd u[k]`` with the input u = (V_a, tau_L) held constant over each
    sample: the matrix exponential of :func:`motor_matrices`, exact for the linear motor
    of eqs. (5)-(6) (no integration error).

    Parameters
    ----------
    motor : Motor
        The motor's constants (:class:`rrr_analysis.Motor`).
    dt_s : float
        Sample period [s]; must be positive.

    Returns
    -------
    Ad : numpy.ndarray
        Discrete state matrix, shape (3, 3), on the state (theta_m [rad], omega_m [rad/s],
        i_a [A]).
    Bd : numpy.ndarray
        Discrete input matrix, shape (3, 2), on the input (V_a [V], tau_L [N m]).

    Raises
    ------
    ValueError
        If ``dt_s`` is not positive.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> Ad, Bd = rrr.motor_zoh(rrr.RobotParams.paper().motor, 0.01)
    >>> Ad.shape, Bd.shape
    ((3, 3), (3, 2))
    >>> print(f"{Bd[1, 0]:.3f}")  # shaft speed after 10 ms of 1 V from rest [rad/s]
    10.553
    """
    if not dt_s > 0:
        raise ValueError(f"dt_s = {dt_s!r}: must be positive")
    return _zoh(*motor_matrices(motor), dt_s)


# -- the multibody model -------------------------------------------------------------------

def _rot(phi):
    c, s = ca.cos(phi), ca.sin(phi)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


def _bodies(params: RobotParams, pose, mode):
    """Centres of mass, angles, masses and inertias of every moving body, as SX of pose."""
    g = params.geometry
    km = kin.model(params)
    ik = km.ik(pose=pose, mode=mode)
    theta, link2_abs = ik["theta"], ik["link2_absolute"]
    I1, I2, Ip = params.inertias()
    m = params.masses
    P, phi = pose[:2], pose[2]
    R = _rot(phi)
    bodies = []  # (centre of mass, angle, mass, centroidal inertia)
    for i in range(3):
        A = ca.DM(g.base_array[i])
        u1 = ca.vertcat(ca.cos(theta[i]), ca.sin(theta[i]))
        B = A + g.link1[i] * u1
        C = P + R @ ca.DM(g.platform_array[i])
        bodies.append((A + 0.5 * g.link1[i] * u1, theta[i], m.link1, I1[i]))
        bodies.append((0.5 * (B + C), link2_abs[i], m.link2, I2[i]))
    centroid = ca.DM(g.platform_array.mean(axis=0))
    bodies.append((P + R @ centroid, phi, m.platform, Ip))
    return theta, bodies


def _mass_matrix_sx(params, pose, mode):
    theta, bodies = _bodies(params, pose, mode)
    M = ca.SX.zeros(3, 3)
    for com, angle, mass, inertia in bodies:
        Jg = ca.jacobian(com, pose)
        Jw = ca.jacobian(angle, pose)
        M += mass * Jg.T @ Jg + inertia * Jw.T @ Jw
    return theta, bodies, M


@functools.lru_cache(maxsize=16)
def _mass_matrix_function(params: RobotParams) -> ca.Function:
    pose, mode = ca.SX.sym("pose", 3), ca.SX.sym("mode", 3)
    _, _, M = _mass_matrix_sx(params, pose, mode)
    return ca.Function("mass_matrix", [pose, mode], [ca.reshape(M, 9, 1)], ["pose", "mode"],
                       ["M"])


def mass_matrix(pose, params=None, mode=None) -> np.ndarray:
    """Task-space inertia matrix M(X) of the links and the platform at one or more poses.

    The kinetic energy of the mechanism is T = 1/2 X'^T M(X) X' in the platform pose
    X = (x, y, phi), M = sum over bodies of m Jg^T Jg + I Jw^T Jw (Jg the Jacobian of the
    body's centre of mass, Jw of its angle), built by CasADi AD through the closed-form
    inverse kinematics (see :mod:`rrr_analysis.dynamics`).  The motors' rotor inertia is
    excluded: the multibody plant of :func:`make_plant` adds N^2 J_rotor J^T J.

    Parameters
    ----------
    pose : array_like
        Platform pose (x [m], y [m], phi [rad]), shape (3,), or several, shape (n, 3).
    params : RobotParams, optional
        Geometry and masses; default :meth:`rrr_analysis.RobotParams.paper`.
    mode : sequence of int, optional
        Working mode, one sign (+1 or -1) per chain; default ``params.geometry.mode``.

    Returns
    -------
    numpy.ndarray
        Symmetric positive definite M, shape (3, 3) for one pose or (n, 3, 3) for n poses:
        the x-y block in [kg], the x-phi and y-phi entries in [kg m], the phi-phi entry in
        [kg m^2].

    Raises
    ------
    UnreachablePoseError
        If a pose cannot be assembled.
    SingularPoseError
        At a type I singularity (a chain stretched or folded: the elbow's sine below
        ``SINGULAR_ELBOW_SINE`` = 1e-6, i.e. within about 1e-13 m of the workspace
        boundary), where M is unbounded (it grows as 1 / sin^2 of the elbow angle) and
        what floating point gives is noise.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> M = rrr.mass_matrix((0.5, 0.35, 0.0))  # the paper's robot at its home pose
    >>> print(np.round(M, 4))
    [[ 5.5657  1.0204 -0.0811]
     [ 1.0204  6.7446 -0.0475]
     [-0.0811 -0.0475  0.1461]]
    >>> rrr.mass_matrix([[0.5, 0.35, 0.0], [0.52, 0.35, 0.1]]).shape
    (2, 3, 3)
    """
    params = params if params is not None else RobotParams.paper()
    theta = kin.inverse_kinematics(pose, params, mode)  # raises for unreachable poses
    _, B = kin.jacobians(pose, theta, params)
    g = params.geometry
    sine = np.abs(np.diagonal(np.atleast_3d(B) if B.ndim == 3 else B[None], axis1=-2,
                              axis2=-1)) / (2 * np.asarray(g.link1) * np.asarray(g.link2))
    bad = np.argwhere(~(sine >= SINGULAR_ELBOW_SINE))  # NaN counts as singular
    if bad.size:
        k, chain = int(bad[0, 0]), int(bad[0, 1])
        raise SingularPoseError(
            f"pose {np.atleast_2d(pose)[k].tolist()}: chain {chain + 1} is stretched or "
            f"folded (type I singularity; sine of its elbow angle {sine[k, chain]:.3g}): the "
            "mass matrix is unbounded there")
    m = kin._mode(mode, params)
    flat = kin.model(params).evaluate(_mass_matrix_function(params), pose=np.atleast_2d(pose),
                                      mode=m)["M"]
    M = flat.reshape(-1, 3, 3, order="F")
    if not np.all(np.isfinite(M)):
        k = int(np.argmax(~np.all(np.isfinite(M), axis=(1, 2))))
        raise SingularPoseError(f"pose {np.atleast_2d(pose)[k].tolist()}: the mass matrix "
                                "is not finite (a singular pose)")
    return M[0] if np.ndim(pose) == 1 else M


# -- plants ----------------------------------------------------------------------------------

# called at import only (for _INPUTS, _OUTPUTS), where mutmut cannot switch a mutant in
def _names(prefix, n=3):  # pragma: no mutate block
    return tuple(f"{prefix}{i + 1}" for i in range(n))


_INPUTS = _names("V") + _names("tau_L")
#: outputs of every plant: joint angles, motor shaft angles and speeds, currents
_OUTPUTS = _names("theta") + _names("theta_m") + _names("omega_m") + _names("i")


@dataclass(frozen=True, eq=False)
class Plant:
    """A plant a simulation can run and a control engineer can linearize.

    The base class of :class:`DecoupledPlant` and :class:`MultibodyPlant`; build one with
    :func:`make_plant` rather than by hand.  Every plant has the same 6 inputs,
    ``u = (V1, V2, V3 [V], tau_L1, tau_L2, tau_L3 [N m])`` (armature voltages and load
    torques at the motor shafts), 9 states (which ones depends on the plant:
    ``state_names``) and the outputs ``theta1..3`` (joint angles [rad]),
    ``theta_m1..3`` (motor shaft angles [rad]), ``omega_m1..3`` (shaft speeds [rad/s]) and
    ``i1..3`` (armature currents [A]), plus ``x, y, phi`` ([m], [m], [rad]) on the
    multibody plant.  The symbolic model (:attr:`rhs`, :attr:`output`, :attr:`energy`) is
    built on first use.

    Parameters
    ----------
    name : {"decoupled", "multibody"}
        Which model (one of :data:`rrr_analysis.dynamics.PLANTS`).
    params : RobotParams
        Geometry, masses and motor of the robot.
    settings : dict
        ``gear_ratio`` (motor shaft angle per joint angle [-]), ``gravity_m_s2`` (in-plane
        gravity vector (gx, gy) [m/s^2]; multibody only) and ``mode`` (working mode, one
        sign per chain).
    state_names : tuple of str
        Names of the 9 states, in order.
    input_names : tuple of str
        Names of the 6 inputs, in order.
    output_names : tuple of str
        Names of the outputs, in order.

    Attributes
    ----------
    measures_pose : bool
        Whether the state holds the platform pose (multibody), or the pose follows from
        the joint angles by forward kinematics (decoupled).
    expandable : bool
        Whether an optimal control problem may expand the symbolic step into scalar
        expressions.
    shooting_second_derivatives : bool
        Whether :meth:`shooting_step` has second derivatives (the multibody one has only a
        compiled Jacobian: a solver approximates the Hessian).

    See Also
    --------
    make_plant : Builds a plant by name.
    linearize : The plant's exact linearization as a python-control state space.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> plant = rrr.make_plant("decoupled")
    >>> isinstance(plant, rrr.Plant), plant.nx, plant.nu
    (True, 9, 6)
    >>> x = plant.rest_state((0.5, 0.35, 0.0))  # at rest at the home pose
    >>> u = np.array([1.0, 0, 0, 0, 0, 0])       # 1 V on motor 1
    >>> print(f"{plant.evaluate_rhs(x, u)[plant.state_index('i1')]:.0f}")  # di1/dt [A/s]
    12500
    """

    name: str
    params: RobotParams
    settings: dict
    state_names: tuple
    input_names: tuple
    output_names: tuple
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    # The symbolic model is built on first use: a mismatched copy of a plant that is only
    # stepped (by compiled code with the motor parameters as inputs) never builds it.
    @functools.cached_property
    def _functions(self):
        build = _decoupled if isinstance(self, DecoupledPlant) else _multibody
        xdot, y, energy, x, u = build(self.params, self.gear_ratio,
                                      self.settings["gravity_m_s2"], self.settings["mode"])
        # common-subexpression elimination: the IK terms recur in every body's Jacobian
        xdot, y, energy = ca.cse(xdot), ca.cse(y), ca.cse(energy)
        n = self.name
        return (ca.Function(f"{n}_rhs", [x, u], [xdot], ["x", "u"], ["xdot"]),
                ca.Function(f"{n}_output", [x, u], [y], ["x", "u"], ["y"]),
                ca.Function(f"{n}_energy", [x], [energy], ["x"], ["E"]))

    @property
    def rhs(self) -> ca.Function:
        """Right-hand side ``rhs(x, u) -> xdot`` of the continuous-time model (CasADi, SI).

        States and inputs as ``state_names`` and ``input_names`` order them; built
        (symbolically, not compiled) on first use.
        """
        return self._functions[0]

    @property
    def output(self) -> ca.Function:
        """Output map ``output(x, u) -> y`` in the order of ``output_names`` (CasADi)."""
        return self._functions[1]

    @property
    def energy(self) -> ca.Function:
        """Stored energy ``energy(x) -> E`` [J] (CasADi).

        Kinetic (rotors; on the multibody plant also links and platform) plus potential
        (in-plane gravity, multibody only) plus magnetic (1/2 La i^2) energy.
        """
        return self._functions[2]

    @property
    def nx(self) -> int:
        """Number of states (9)."""
        return len(self.state_names)

    @property
    def nu(self) -> int:
        """Number of inputs (6: three voltages, three load torques)."""
        return len(self.input_names)

    @property
    def gear_ratio(self) -> float:
        """Gear ratio N [-]: motor shaft angle per joint angle, theta_m = N theta."""
        return self.settings["gear_ratio"]

    def state_index(self, name) -> int:
        """Position of a state in the state vector.

        Parameters
        ----------
        name : str
            A name of ``state_names`` (``"theta_m1"``, ``"i2"``, ``"x"``, ...).

        Returns
        -------
        int
            Its index, from 0.

        Raises
        ------
        ValueError
            If the plant has no state of that name.
        """
        return self.state_names.index(name)

    def output_index(self, name) -> int:
        """Position of an output in the output vector.

        Parameters
        ----------
        name : str
            A name of ``output_names`` (``"theta1"``, ``"omega_m3"``, ...).

        Returns
        -------
        int
            Its index, from 0.

        Raises
        ------
        ValueError
            If the plant has no output of that name.
        """
        return self.output_names.index(name)

    def rest_state(self, pose) -> np.ndarray:
        """The state at rest (zero rates and currents) with the platform at ``pose``.

        Parameters
        ----------
        pose : array_like
            Platform pose (x [m], y [m], phi [rad]), shape (3,).

        Returns
        -------
        numpy.ndarray
            The state, shape (9,), in the order of ``state_names``.
        """
        raise NotImplementedError

    #: whether the plant's state holds the platform pose (measured), or the pose follows
    #: from the joint angles by forward kinematics
    measures_pose = False
    #: whether an optimal control problem may expand the symbolic step into scalar
    #: expressions (not the multibody RK4: hundreds of intervals of it would not fit)
    expandable = False
    #: whether :meth:`shooting_step` has second derivatives (the multibody one has only
    #: its compiled Jacobian: a solver approximates the Hessian)
    shooting_second_derivatives = True

    def with_params(self, params: RobotParams) -> Plant:
        """The same model (class, gear ratio, gravity, working mode) with other parameters.

        This is how a mismatched plant is made: the truth the controller's nominal model
        differs from (see :meth:`rrr_analysis.Mismatch.apply`).

        Parameters
        ----------
        params : RobotParams
            The new geometry, masses and motor.

        Returns
        -------
        Plant
            A new plant of the same class and settings.
        """
        return make_plant(self.name, params, gear_ratio=self.gear_ratio,
                          gravity_m_s2=self.settings["gravity_m_s2"],
                          mode=self.settings["mode"])

    def default_substeps(self, dt_s) -> int:
        """Integration substeps per period ``dt_s`` when the setting ``substeps`` is null.

        Parameters
        ----------
        dt_s : float
            Control period [s].

        Returns
        -------
        int
            The number of substeps (1 here: the decoupled plant is stepped exactly).
        """
        return 1

    def shooting_step(self, dt_s, substeps=None) -> ca.Function:
        """The step an optimal control problem calls at every interval.

        The step of the plant's ``symbolic_step(dt_s, substeps)``,
        ``step(x, u, constants) -> x_next``, differentiated as CasADi does.

        Parameters
        ----------
        dt_s : float
            Interval (control period) [s].
        substeps : int or None, optional
            Integration substeps per interval; default None (:meth:`default_substeps`).

        Returns
        -------
        casadi.Function
            ``step(x, u, constants) -> x_next``.
        """
        return self.symbolic_step(dt_s, substeps).step

    def stepper(self, dt_s, substeps=None, integrator="rk4") -> Stepper:
        """A ``Stepper`` over periods of ``dt_s`` with the input held (cached).

        The simulator's step-by-step engine: ``step(x, u) -> x`` over one period and
        ``measure(x, last_theta)``.  Building one compiles its code (cached on disk).

        Parameters
        ----------
        dt_s : float
            Period over which the input is held [s].
        substeps : int or None, optional
            RK4 substeps per period (multibody only); default None
            (:meth:`default_substeps`).
        integrator : {"rk4", "cvodes"}, optional
            Compiled fixed-step RK4 (default), or a tight CVODES integration for checking
            (multibody only; the decoupled plant is always stepped exactly by its ZOH).

        Returns
        -------
        Stepper
            The stepper, the same object for the same arguments (cached per period,
            substeps and integrator).

        Raises
        ------
        ValueError
            For an unknown ``integrator`` (multibody plant).
        """
        key = ("stepper", float(dt_s), substeps, integrator)
        if key not in self._cache:
            self._cache[key] = self._make_stepper(float(dt_s), substeps, integrator)
        return self._cache[key]

    def platform_pose(self, t, theta, pose_ref, recorded):
        """The platform poses of a run: measured, or solved from the joint angles.

        ``recorded`` (the measured poses) when the plant measures them (multibody), else
        the forward kinematics of the joint angles ``theta`` (decoupled).

        Parameters
        ----------
        t : numpy.ndarray
            Sample times, shape (n,) [s] (to date a divergence).
        theta : numpy.ndarray
            Joint angles, shape (n, 3) [rad].
        pose_ref : numpy.ndarray
            Reference poses (x [m], y [m], phi [rad]), shape (n, 3): the forward
            kinematics' initial guesses.
        recorded : numpy.ndarray or None
            Measured poses, shape (n, 3) [m, m, rad], or None if the plant measures none.

        Returns
        -------
        numpy.ndarray
            Platform poses (x [m], y [m], phi [rad]), shape (n, 3).

        Raises
        ------
        SimulationDivergedError
            When the joint angles assemble no pose near the reference, or only in another
            working mode.
        """
        return recorded

    def evaluate_rhs(self, x, u) -> np.ndarray:
        """The state derivative dx/dt at one state and input, as numbers.

        Parameters
        ----------
        x : array_like
            State, shape (9,), in the order and SI units of ``state_names`` ([rad],
            [rad/s], [A]; [m], [m/s] on the multibody plant).
        u : array_like
            Input (V1..3 [V], tau_L1..3 [N m]), shape (6,).

        Returns
        -------
        numpy.ndarray
            The state derivative, shape (9,), in the state's units per second.
        """
        return np.asarray(self.rhs(x, u)).ravel()

    def evaluate_output(self, x, u) -> np.ndarray:
        """The output y at one state and input, as numbers.

        Parameters
        ----------
        x : array_like
            State, shape (9,), in the order and SI units of ``state_names`` ([rad],
            [rad/s], [A]; [m], [m/s] on the multibody plant).
        u : array_like
            Input (V1..3 [V], tau_L1..3 [N m]), shape (6,).

        Returns
        -------
        numpy.ndarray
            The outputs, in the order of ``output_names`` ([rad], [rad/s], [A]; [m],
            [rad]): shape (12,), or (15,) on the multibody plant.
        """
        return np.asarray(self.output(x, u)).ravel()

    def nlsys(self) -> control.NonlinearIOSystem:
        """The plant as a python-control nonlinear I/O system (continuous time).

        States, inputs and outputs carry the plant's names, so
        ``control.interconnect`` can connect them by signal name.

        Returns
        -------
        control.NonlinearIOSystem
            ``dx/dt = rhs(x, u)``, ``y = output(x, u)``, named after the plant.
        """
        return control.nlsys(
            lambda t, x, u, params: self.evaluate_rhs(x, u),
            lambda t, x, u, params: self.evaluate_output(x, u),
            states=list(self.state_names), inputs=list(self.input_names),
            outputs=list(self.output_names), name=self.name)

    def integrator(self, dt_s, solver="cvodes", **options) -> ca.Function:
        """A CasADi integrator over one sample: ``F(x0=x, u=u) -> xf``.

        ``u`` is held constant over the sample.  Cached per period, solver and options.

        Parameters
        ----------
        dt_s : float
            Sample period [s].
        solver : str, optional
            A CasADi integrator plugin (default ``"cvodes"``).
        **options
            Options of ``casadi.integrator`` (defaults: ``reltol=1e-10``,
            ``abstol=1e-12``).

        Returns
        -------
        casadi.Function
            ``F(x0=x, u=u)`` with ``F(...)["xf"]`` the state after ``dt_s``.
        """
        key = (float(dt_s), solver, tuple(sorted(options.items())))
        if key not in self._cache:
            x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu)
            opts = {"reltol": 1e-10, "abstol": 1e-12}
            opts.update(options)
            self._cache[key] = ca.integrator(f"{self.name}_step", solver,
                                             {"x": x, "u": u, "ode": self.rhs(x, u)},
                                             0.0, float(dt_s), opts)
        return self._cache[key]

    def zoh(self, dt_s):
        """Exact ZOH discretization (Ad, Bd) of a linear plant (the decoupled one).

        Parameters
        ----------
        dt_s : float
            Sample period [s].

        Returns
        -------
        Ad : numpy.ndarray
            Discrete state matrix, shape (9, 9) (on a linear plant).
        Bd : numpy.ndarray
            Discrete input matrix, shape (9, 6).

        Raises
        ------
        ValueError
            On a nonlinear plant (the multibody one): use :meth:`integrator`, or
            :func:`linearize` and discretize the linear model.
        """
        raise ValueError(f"plant {self.name!r} is nonlinear: use integrator(), or "
                         "linearize() and discretize the linear model")

    def operating_point(self, pose, vel, acc):
        """State and input that follow the pose with the given velocity and acceleration.

        The inverse dynamics: the state matches the pose and its rate exactly, the currents
        give the torques of the acceleration, and the voltages are Ra i + Kb omega_m (the
        La di/dt term of the voltage, about 1e-4 of it here, is neglected).  Load torques
        are zero.

        Parameters
        ----------
        pose : array_like
            Platform pose (x [m], y [m], phi [rad]), shape (3,).
        vel : array_like
            Its time derivative, shape (3,) [m/s, m/s, rad/s].
        acc : array_like
            Its second time derivative, shape (3,) [m/s^2, m/s^2, rad/s^2].

        Returns
        -------
        x0 : numpy.ndarray
            State, shape (9,), in the order of ``state_names``.
        u0 : numpy.ndarray
            Input (V1..3 [V], tau_L1..3 = 0 [N m]), shape (6,).
        """
        raise NotImplementedError


class Stepper:
    """Propagates a plant over one period with the input held, and measures its state.

    ``step(x, u) -> x`` (u = voltages and load torques, (6,)); ``measure(x, last_theta)``
    -> :class:`~rrr_analysis.controllers.law.Measurement`-like tuple
    ``(theta_m, omega_m, current, pose, theta)``: motor shaft angles (unwrapped), speeds,
    currents, the pose (None when the plant does not measure it) and the joint angles.
    ``check(pose)``: None, or why the pose is outside the workspace.
    """

    def check(self, pose):
        return None


class DecoupledPlant(Plant):
    """Three independent motors, eqs. (5)-(6): linear, stepped exactly (ZOH).

    The model the paper's SMC is designed on.  Each motor drives its actuated joint through
    the gear ratio N (1 by default: theta_m = theta); the mechanism does not load the
    motors, and the platform pose follows from the joint angles by forward kinematics.
    States ``theta_m1..3`` [rad], ``omega_m1..3`` [rad/s], ``i1..3`` [A]; outputs
    ``theta1..3``, ``theta_m1..3``, ``omega_m1..3``, ``i1..3``.  Build it with
    ``make_plant("decoupled")``.

    Parameters
    ----------
    name : {"decoupled", "multibody"}
        Which model (one of :data:`rrr_analysis.dynamics.PLANTS`).
    params : RobotParams
        Geometry, masses and motor of the robot.
    settings : dict
        ``gear_ratio`` [-], ``gravity_m_s2`` [m/s^2] and ``mode``, as for :class:`Plant`.
    state_names : tuple of str
        Names of the 9 states (``STATES``).
    input_names : tuple of str
        Names of the 6 inputs.
    output_names : tuple of str
        Names of the outputs (``OUTPUTS``).

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> plant = rrr.make_plant("decoupled")
    >>> Ad, Bd = plant.zoh(0.01)        # exact over a 10 ms control period
    >>> Ad.shape, Bd.shape
    ((9, 9), (9, 6))
    >>> print(np.round(plant.rest_state((0.5, 0.35, 0.0))[:3], 4))  # theta_m at home [rad]
    [ 2.3173 -2.1304  0.4072]
    """

    STATES = _names("theta_m") + _names("omega_m") + _names("i")
    OUTPUTS = _OUTPUTS
    #: its symbolic step is small enough to expand into scalar expressions (an optimal
    #: control problem over hundreds of intervals then evaluates several times faster)
    expandable = True
    #: its platform_pose takes rows already solved (``solved``): a batch of runs solves
    #: their forward kinematics in one call
    solves_poses_in_batches = True

    def rest_state(self, pose) -> np.ndarray:
        """The state at rest (zero rates and currents) with the platform at ``pose``.

        Parameters
        ----------
        pose : array_like
            Platform pose (x [m], y [m], phi [rad]), shape (3,).

        Returns
        -------
        numpy.ndarray
            (N theta [rad], 0 [rad/s], 0 [A]), shape (9,): the motor shaft angles of the
            inverse kinematics in the plant's working mode.

        Raises
        ------
        UnreachablePoseError
            If the pose cannot be assembled.
        """
        pose = np.asarray(pose, dtype=float)
        theta = kin.inverse_kinematics(pose, self.params, self.settings.get("mode"))
        return np.concatenate([self.gear_ratio * theta, np.zeros(6)])

    def zoh(self, dt_s):
        """Exact ZOH discretization (Ad, Bd) of the three motors (cached per period).

        ``x[k+1] = Ad x[k] + Bd u[k]`` with the input held over the period: the three
        motors' :func:`motor_zoh`, interleaved in the plant's state order (all shaft angles,
        then all speeds, then all currents).

        Parameters
        ----------
        dt_s : float
            Sample period [s].

        Returns
        -------
        Ad : numpy.ndarray
            Discrete state matrix, shape (9, 9) (a copy: editing it changes no cache).
        Bd : numpy.ndarray
            Discrete input matrix, shape (9, 6).
        """
        key = ("zoh", float(dt_s))
        if key not in self._cache:
            # A and B straight from the right-hand side's expressions (linear: no point to
            # evaluate at), without building the plant's Functions: a mismatch draw needs
            # only these (bitwise the Jacobians of linearize)
            xdot, _, _, x, u = _decoupled(self.params, self.gear_ratio,
                                          self.settings["gravity_m_s2"], self.settings["mode"])
            A, B = (np.asarray(ca.evalf(ca.jacobian(xdot, v))) for v in (x, u))
            self._cache[key] = _zoh(A, B, dt_s)
        Ad, Bd = self._cache[key]
        return Ad.copy(), Bd.copy()

    def _make_stepper(self, dt_s, substeps, integrator):
        return _ZOHStepper(self.symbolic_step(dt_s))

    def symbolic_step(self, dt_s, substeps=None) -> SymbolicPlant:
        """The step over ``dt_s`` for the engine's compiled loop: the ZOH.

        Ad and Bd are inputs (the ``constants``), so a new period or motor compiles nothing.

        Parameters
        ----------
        dt_s : float
            Control period [s].
        substeps : int or None, optional
            Unused (the ZOH is exact); accepted for the common interface.

        Returns
        -------
        SymbolicPlant
            ``step(x, u, constants) -> x_next``, ``measure`` and the constants (Ad and Bd,
            column-major, 81 + 54 values).
        """
        Ad, Bd = self.zoh(dt_s)
        return SymbolicPlant(_zoh_functions(), _zoh_measure(),
                             np.concatenate([Ad.ravel(order="F"), Bd.ravel(order="F")]))

    def platform_pose(self, t, theta, pose_ref, recorded=None, solved=None):
        """The forward kinematics of the measured joint angles from the reference poses.

        Parameters
        ----------
        t : numpy.ndarray
            Sample times, shape (n,) [s] (to date a divergence).
        theta : numpy.ndarray
            Measured joint angles, shape (n, 3) [rad].
        pose_ref : numpy.ndarray
            Reference poses (x [m], y [m], phi [rad]), shape (n, 3): the initial guesses.
        recorded : None, optional
            Unused (the decoupled plant measures no pose); default None.
        solved : tuple or None, optional
            ``(poses, converged)``: the rows already solved by
            ``rrr_analysis.kinematics.forward_kinematics_rows`` (a batch of runs solves them
            in one call); default None (solve here).

        Returns
        -------
        numpy.ndarray
            Platform poses (x [m], y [m], phi [rad]), shape (n, 3).

        Raises
        ------
        SimulationDivergedError
            When the joint angles assemble no pose near the reference, or only in another
            working mode.
        """
        from .errors import ForwardKinematicsError, SimulationDivergedError

        params = self.params

        def left(k):
            return SimulationDivergedError(
                t[k], f"the measured joint angles {np.round(theta[k], 6).tolist()} rad "
                      "assemble no platform pose near the reference (the platform left the "
                      "workspace)")

        if solved is not None and not np.all(solved[1]):
            raise left(int(np.argmin(solved[1])))  # the first row that did not converge
        try:
            pose = solved[0] if solved is not None else \
                kin.forward_kinematics(theta, pose_ref, params, compiled=True)
        except ForwardKinematicsError as exc:
            raise left(exc.index or 0) from exc
        mode = np.asarray(self.settings["mode"])
        modes = kin.working_mode(pose, theta, params)
        bad = np.flatnonzero(np.any(modes != mode, axis=1))
        if bad.size:
            k = int(bad[0])
            raise SimulationDivergedError(
                t[k], f"the measured joint angles assemble only in working mode "
                      f"{modes[k].tolist()}, not {mode.tolist()}")
        return pose

    def operating_point(self, pose, vel, acc):
        """State and input that follow the pose with the given velocity and acceleration.

        The motors' inverse dynamics: i = (J N theta'' + b N theta') / Kt and
        V = Ra i + Kb N theta' (La di/dt neglected); the shaft angles are N times the joint
        angles wrapped to (-pi, pi].

        Parameters
        ----------
        pose : array_like
            Platform pose (x [m], y [m], phi [rad]), shape (3,).
        vel : array_like
            Its time derivative, shape (3,) [m/s, m/s, rad/s].
        acc : array_like
            Its second time derivative, shape (3,) [m/s^2, m/s^2, rad/s^2].

        Returns
        -------
        x0 : numpy.ndarray
            State (theta_m [rad], omega_m [rad/s], i [A]), shape (9,).
        u0 : numpy.ndarray
            Input (V1..3 [V], tau_L1..3 = 0 [N m]), shape (6,).
        """
        mot, N = self.params.motor, self.gear_ratio
        theta, theta_dot, theta_ddot = (a[0] for a in kin.actuator_trajectory(
            pose, vel, acc, params=self.params, mode=self.settings["mode"]))  # exact by AD
        w = N * theta_dot
        i = (mot.J * N * theta_ddot + mot.b * w) / mot.Kt
        x0 = np.concatenate([N * np.angle(np.exp(1j * theta)), w, i])
        return x0, np.concatenate([mot.Ra * i + mot.Kb * w, np.zeros(3)])


@functools.lru_cache(maxsize=1)
def _zoh_functions():
    x, u, p = ca.SX.sym("x", 9), ca.SX.sym("u", 6), ca.SX.sym("constants", 81 + 54)
    Ad, Bd = ca.reshape(p[:81], 9, 9), ca.reshape(p[81:], 9, 6)
    return ca.Function("zoh_step", [x, u, p], [Ad @ x + Bd @ u], ["x", "u", "constants"],
                       ["x_next"])


@functools.lru_cache(maxsize=1)
def _zoh_measure():
    x, last = ca.SX.sym("x", 9), ca.SX.sym("last", 3)
    return ca.Function("zoh_measure", [x, last],
                       [x, ca.DM.zeros(3), ca.DM.ones(3), last, ca.DM.zeros(3)],
                       ["x", "last"], ["measurement", "pose", "margin", "last_next",
                                       "theta_raw"])


@dataclass(frozen=True, eq=False)
class SymbolicPlant:
    """A plant's step for the engine's compiled loop.

    ``step(x, u, constants) -> x_next``; ``measure(x, last) -> (measurement, pose, margin,
    last_next, theta_raw)``: measurement = (theta_m, omega_m, current) with the joint angles
    unwrapped from ``last`` (the previous sample's), the pose (zeros where it is not
    measured), the workspace margin (positive inside) and the joint angles as the plant
    gives them (folded; zeros where they are not needed); ``constants`` the numbers passed
    in at run time.
    """

    step: ca.Function
    measure: ca.Function
    constants: np.ndarray


class _ZOHStepper(Stepper):
    """x_next = Ad x + Bd u, through the compiled step of the engine's compiled loop, so
    that both loops sum the products in the same order (numpy's matrix product sums in an
    order that depends on the BLAS build and the CPU)."""

    def __init__(self, symp: SymbolicPlant):
        from ._compile import compiled

        self._x, self._u, self._xf = np.zeros(9), np.zeros(6), np.zeros(9)
        self._p = np.array(symp.constants, dtype=float)
        self._f = compiled(symp.step)  # alive as long as the buffer
        self._buf, self._trigger = self._f.buffer()
        for i, a in enumerate((self._x, self._u, self._p)):
            self._buf.set_arg(i, memoryview(a))
        self._buf.set_res(0, memoryview(self._xf))

    def step(self, x, u):
        self._x[:], self._u[:] = x, u
        self._trigger()
        return self._xf.copy()

    def measure(self, x, last_theta=None):
        return x[0:3], x[3:6], x[6:9], None, None


class MultibodyPlant(Plant):
    """The three motors driving the closed chain through the gear ratio: the multibody plant.

    Nonlinear, stepped by compiled fixed-step RK4 (or CVODES, for checking); the pose is
    measured.  Lagrange's equations in the pose X = (x, y, phi), with the rotors:
    M(X) X'' + c(X, X') + dV/dX = J^T tau with tau_i = N (Kt i_i - tau_L,i) - b N^2 theta_i',
    and La di/dt = V - Ra i - Kb N theta'.  States ``x, y, phi`` ([m], [m], [rad]), their
    rates ``xdot, ydot, phidot`` ([m/s], [m/s], [rad/s]) and ``i1..3`` [A]; outputs those
    of :class:`DecoupledPlant` plus ``x, y, phi``.  Build it with ``make_plant("multibody")``
    (default gear ratio 130, :data:`rrr_analysis.dynamics.DEFAULT_GEAR_RATIO`).  Evaluating
    :attr:`Plant.rhs` is cheap; :meth:`Plant.stepper`, :meth:`shooting_step` and
    :meth:`collocation_rhs` compile C code (seconds to minutes the first time, cached on
    disk).

    Parameters
    ----------
    name : {"decoupled", "multibody"}
        Which model (one of :data:`rrr_analysis.dynamics.PLANTS`).
    params : RobotParams
        Geometry, masses and motor of the robot.
    settings : dict
        ``gear_ratio`` [-], ``gravity_m_s2`` [m/s^2] and ``mode``, as for :class:`Plant`.
    state_names : tuple of str
        Names of the 9 states (``STATES``).
    input_names : tuple of str
        Names of the 6 inputs.
    output_names : tuple of str
        Names of the outputs (``OUTPUTS``).

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> plant = rrr.make_plant("multibody")
    >>> plant.state_names[:6], plant.gear_ratio
    (('x', 'y', 'phi', 'xdot', 'ydot', 'phidot'), 130.0)
    >>> x = plant.rest_state((0.5, 0.35, 0.0))
    >>> xdot = plant.evaluate_rhs(x, [0.0, 0, 0, 0, 0, 0])  # no voltage: stays at rest
    >>> bool(np.allclose(xdot, 0.0))
    True
    >>> x0, u0 = plant.operating_point((0.53, 0.35, 0.0), (0.0, 0.0314, 0.0), (0.0, 0, 0))
    >>> print(np.round(u0[:3], 3))  # voltages holding that velocity [V]
    [ 0.157 -1.497  1.676]
    """

    measures_pose = True
    shooting_second_derivatives = False
    STATES = ("x", "y", "phi", "xdot", "ydot", "phidot") + _names("i")
    OUTPUTS = _OUTPUTS + ("x", "y", "phi")

    def rest_state(self, pose) -> np.ndarray:
        """The state at rest (zero rates and currents) with the platform at ``pose``.

        Parameters
        ----------
        pose : array_like
            Platform pose (x [m], y [m], phi [rad]), shape (3,).

        Returns
        -------
        numpy.ndarray
            (pose, 0 [m/s, m/s, rad/s], 0 [A]), shape (9,).

        Raises
        ------
        UnreachablePoseError
            If the pose cannot be assembled in the plant's working mode.
        """
        pose = np.asarray(pose, dtype=float)
        kin.inverse_kinematics(pose, self.params, self.settings["mode"])  # reachable?
        return np.concatenate([pose, np.zeros(6)])

    def default_substeps(self, dt_s) -> int:
        """RK4 substeps per period ``dt_s`` when the setting ``substeps`` is null.

        Substeps of at most ``RK4_SUBSTEP_S`` (0.5 ms) and at most ``2.5 La / Ra``, so that
        ``h |lambda| <= 2.5`` for the motor's electrical pole (``|lambda| <= Ra / La``),
        inside RK4's real stability interval (2.785): a faster motor than the paper's gets
        more substeps instead of a step that diverges. (The paper's motor, and any within
        25 % of its ``La / Ra``, keeps 0.5 ms: a mismatch draw compiles nothing new.)

        Parameters
        ----------
        dt_s : float
            Control period [s].

        Returns
        -------
        int
            The ceiling of ``dt_s / h``, at least 1 (20 for the paper's motor at 10 ms, whose
            ``2.5 La / Ra`` is 0.63 ms).
        """
        motor = self.params.motor
        h = min(RK4_SUBSTEP_S, 2.5 * motor.La / motor.Ra)
        return max(1, int(np.ceil(dt_s / h - 1e-9)))

    def _make_stepper(self, dt_s, substeps, integrator):
        return _RK4Stepper(self, dt_s, substeps or self.default_substeps(dt_s), integrator)

    def symbolic_step(self, dt_s, substeps=None) -> SymbolicPlant:
        """The RK4 step over ``dt_s`` for the engine's compiled loop (symbolic, uncompiled).

        The motor parameters are inputs (the ``constants``), so a mismatch draw compiles
        nothing; built once per geometry, masses, gear ratio and period.

        Parameters
        ----------
        dt_s : float
            Control period [s].
        substeps : int or None, optional
            RK4 substeps per period; default None (:meth:`default_substeps`).

        Returns
        -------
        SymbolicPlant
            ``step(x, u, constants) -> x_next``, ``measure`` and the constants (the motor's
            J, Kt, Kb, Ra, b, La in SI units).
        """
        p = self.params
        step, measure = _multibody_symbolic(p.geometry, p.masses, self.gear_ratio,
                                            self.settings["gravity_m_s2"],
                                            self.settings["mode"], float(dt_s),
                                            substeps or self.default_substeps(dt_s))
        return SymbolicPlant(step, measure, np.array([getattr(p.motor, k)
                                                      for k in MOTOR_INPUTS], dtype=float))

    def shooting_step(self, dt_s, substeps=None) -> ca.Function:
        """The symbolic step compiled with its Jacobian, for an optimal control problem.

        The step an optimal control problem calls at every interval: the simulator's
        arithmetic with a compiled Jacobian (chain rule through the RK4 stages, in the same
        library, from the on-disk cache).  It has no second derivatives (a solver
        approximates the Hessian).  Compiling it the first time is slow.

        Parameters
        ----------
        dt_s : float
            Interval (control period) [s].
        substeps : int or None, optional
            RK4 substeps per interval; default None (:meth:`default_substeps`).

        Returns
        -------
        casadi.Function
            ``step(x, u, constants) -> x_next``, compiled.
        """
        from ._compile import compiled

        p, n = self.params, substeps or self.default_substeps(dt_s)
        key = (p.geometry, p.masses, self.gear_ratio, self.settings["gravity_m_s2"],
               self.settings["mode"], float(dt_s), n)
        return compiled(_multibody_symbolic(*key)[0], _multibody_step_jacobian(*key))

    def collocation_rhs(self) -> ca.Function:
        """The right-hand side without load torques, compiled with its derivatives.

        ``rhs(x, v) -> xdot`` (v the voltages [V]), compiled with its Jacobian and the
        Hessian of ``lam . xdot`` (in one library from the on-disk cache, shared by all
        motor parameters): the right-hand side an optimal control problem calls at every
        collocation point, with compiled first and second derivatives.  Compiling it the
        first time takes seconds.

        Returns
        -------
        casadi.Function
            ``multibody_collocation_rhs(x, v) -> xdot`` with this plant's motor.
        """
        from ._compile import compiled

        p = self.params
        key = (p.geometry, p.masses, self.gear_ratio, self.settings["gravity_m_s2"],
               self.settings["mode"])
        # -O0: at -O1 the compiler spends 33-44 s on the Hessian's 51,000 operations for a
        # circle 20 % faster (measured: -O0 builds in about 3 s)
        f = compiled(*_multibody_rhs_derivatives(*key), opt_level=0)
        x, v = ca.MX.sym("x", 9), ca.MX.sym("v", 3)
        c = ca.DM([getattr(p.motor, k) for k in MOTOR_INPUTS])
        return ca.Function("multibody_collocation_rhs", [x, v], [f(x, v, c)], ["x", "v"],
                           ["xdot"])

    def operating_point(self, pose, vel, acc):
        """State and input that follow the pose with the given velocity and acceleration.

        The currents solve the model's own right-hand side for the acceleration (it is
        affine in them); the voltages are Ra i + Kb N theta' (La di/dt neglected).

        Parameters
        ----------
        pose : array_like
            Platform pose (x [m], y [m], phi [rad]), shape (3,).
        vel : array_like
            Its time derivative, shape (3,) [m/s, m/s, rad/s].
        acc : array_like
            Its second time derivative, shape (3,) [m/s^2, m/s^2, rad/s^2].

        Returns
        -------
        x0 : numpy.ndarray
            State (pose, vel, i [A]), shape (9,).
        u0 : numpy.ndarray
            Input (V1..3 [V], tau_L1..3 = 0 [N m]), shape (6,).
        """
        mot = self.params.motor
        theta_dot = kin.actuator_trajectory(pose, vel, acc, params=self.params,
                                            mode=self.settings["mode"])[1][0]
        w = self.gear_ratio * theta_dot
        # torque from the model itself: solve rhs(x, u) = [vel, acc, *] for the currents
        x0 = np.concatenate([pose, vel, np.zeros(3)])
        f0 = self.evaluate_rhs(x0, np.zeros(6))[3:6]
        cols = []
        for k in range(3):
            xk = x0.copy()
            xk[6 + k] = 1.0
            cols.append(self.evaluate_rhs(xk, np.zeros(6))[3:6] - f0)
        i = np.linalg.solve(np.array(cols).T, acc - f0)
        x0[6:] = i
        return x0, np.concatenate([mot.Ra * i + mot.Kb * w, np.zeros(3)])


#: the motor parameters that are inputs of the compiled multibody step, in this order
MOTOR_INPUTS = ("J", "Kt", "Kb", "Ra", "b", "La")


@functools.lru_cache(maxsize=16)
def _multibody_rhs_p(geometry, masses, gear_ratio, gravity, mode):
    """The multibody right-hand side with the motor parameters as inputs,
    ``multibody_rhs_p(x, u, motor) -> xdot``, and the output expressions ``y`` of ``x``."""
    from .params import RobotParams

    params = RobotParams(geometry=geometry, masses=masses)
    p = ca.SX.sym("motor", len(MOTOR_INPUTS))
    motor = type("SymbolicMotor", (), dict(zip(MOTOR_INPUTS, ca.vertsplit(p), strict=True)))
    xdot, y, _, xs, us = _multibody(params, gear_ratio, gravity, mode, motor=motor)
    rhs = ca.Function("multibody_rhs_p", [xs, us, p], [ca.cse(xdot)], ["x", "u", "motor"],
                      ["xdot"])
    return rhs, y, xs


@functools.lru_cache(maxsize=16)
def _multibody_step_jacobian(geometry, masses, gear_ratio, gravity, mode, dt_s, substeps):
    """The Jacobian of :func:`_multibody_symbolic`'s step, ``jac_multibody_symbolic_step``
    (CasADi's convention for a Function's Jacobian), by the chain rule through the RK4
    stages: per stage one compiled-size call of the right-hand side and its Jacobian, and
    9 x 15 matrix products.  The same derivative as CasADi's own (tested), at about a
    quarter of the arithmetic and with a loop's memory footprint: an optimal control
    problem evaluates it at every interval of every iteration.  The derivative with
    respect to the motor parameters is structurally zero: they are the plant's constants,
    never decision variables."""
    rhs = _multibody_rhs_p(geometry, masses, gear_ratio, gravity, mode)[0]
    xs, us, ps = rhs.sx_in()
    xdot = rhs(xs, us, ps)
    rj = ca.Function("multibody_rhs_jac", [xs, us, ps],
                     [xdot, ca.cse(ca.jacobian(xdot, ca.vertcat(xs, us)))],
                     ["x", "u", "motor"], ["xdot", "jac"])
    h = dt_s / substeps  # as the 'rk' integrator divides its interval
    x, u, c = ca.MX.sym("x", 9), ca.MX.sym("u", 6), ca.MX.sym("motor", len(MOTOR_INPUTS))
    A, B = ca.MX.sym("A", 9, 9), ca.MX.sym("B", 9, 6)
    S = ca.DM(np.hstack([np.eye(9), np.zeros((9, 6))]))  # d(x, u) / d(x, u) at a stage
    E = ca.DM(np.hstack([np.zeros((6, 9)), np.eye(6)]))

    def stage(xi, dxi):  # k = f(xi, u) and dk / d(x, u)
        f, jf = rj(xi, u, c)
        return f, jf[:, :9] @ dxi + jf[:, 9:] @ E

    k1, d1 = stage(x, S)
    k2, d2 = stage(x + h / 2 * k1, S + h / 2 * d1)
    k3, d3 = stage(x + h / 2 * k2, S + h / 2 * d2)
    k4, d4 = stage(x + h * k3, S + h * d3)
    d = S + h / 6 * (d1 + 2 * d2 + 2 * d3 + d4)  # of the substep x + h/6 (k1 + ... + k4)
    xn = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    sub = ca.Function("multibody_substep_sens", [ca.vertcat(x, ca.vec(A), ca.vec(B)), u, c],
                      [ca.vertcat(xn, ca.vec(d[:, :9] @ A), ca.vec(d[:, :9] @ B + d[:, 9:]))])
    nc = len(MOTOR_INPUTS)
    x0, u0, c0 = ca.MX.sym("x", 9), ca.MX.sym("u", 6), ca.MX.sym("constants", nc)
    s0 = ca.vertcat(x0, ca.vec(ca.DM.eye(9)), ca.DM.zeros(54))
    end = sub.mapaccum(substeps)(s0, ca.repmat(u0, 1, substeps),
                                 ca.repmat(c0, 1, substeps))[:, -1]
    return ca.Function(
        "jac_multibody_symbolic_step",
        [x0, u0, c0, ca.MX.sym("out_x_next", ca.Sparsity(9, 1))],
        [ca.reshape(end[9:90], 9, 9), ca.reshape(end[90:144], 9, 6), ca.MX(9, nc)],
        ["x", "u", "constants", "out_x_next"],
        ["jac_x_next_x", "jac_x_next_u", "jac_x_next_constants"])


@functools.lru_cache(maxsize=16)
def _multibody_rhs_derivatives(geometry, masses, gear_ratio, gravity, mode):
    """The multibody right-hand side without load torques, ``multibody_rhs_v(x, v, motor)
    -> xdot``, and its derivatives by CasADi's names for them, to be compiled into one
    library with it: the Jacobian ``jac_multibody_rhs_v``, the gradient of ``lam . xdot``
    ``adj1_multibody_rhs_v`` (reverse mode, ``lam`` its input ``adj_xdot``) and that
    gradient's Jacobian ``jac_adj1_multibody_rhs_v``: the Hessian of ``lam . xdot`` and the
    transposed Jacobian.  A collocation problem calls the right-hand side at every
    collocation point; so differentiated, its constraint Jacobian and the Hessian of its
    Lagrangian are compiled code (the Hessian by CasADi's own reverse-then-Jacobian
    costs half again as much arithmetic as this symbolic one).  The derivatives with
    respect to the motor parameters are structurally zero: they are the plant's constants,
    never decision variables.  Returns the four Functions, uncompiled."""
    rhs = _multibody_rhs_p(geometry, masses, gear_ratio, gravity, mode)[0]
    nc = len(MOTOR_INPUTS)
    x, v, c = ca.SX.sym("x", 9), ca.SX.sym("v", 3), ca.SX.sym("motor", nc)
    lam = ca.SX.sym("adj_xdot", 9)
    xdot = rhs(x, ca.vertcat(v, ca.SX.zeros(3)), c)
    f = ca.Function("multibody_rhs_v", [x, v, c], [xdot], ["x", "v", "motor"], ["xdot"])
    xv = ca.vertcat(x, v)
    J = ca.jacobian(xdot, xv)
    L = ca.dot(lam, xdot)
    H = ca.hessian(L, xv)[0]
    grad = ca.gradient(L, xv)

    def zero(rows, cols=1):
        return ca.SX(rows, cols)

    # CasADi's signatures: a Jacobian takes the inputs and the (unused, empty) outputs and
    # gives d output / d input per output and input; reverse mode takes the inputs, the
    # outputs and their adjoint seeds and gives the inputs' adjoints
    ins, sizes = ["x", "v", "motor"], [9, 3, nc]
    jac = ca.Function(
        "jac_multibody_rhs_v", [x, v, c, zero(9)],
        ca.cse([J[:, :9], J[:, 9:], zero(9, nc)]), [*ins, "out_xdot"],
        [f"jac_xdot_{i}" for i in ins])
    adj = ca.Function(
        "adj1_multibody_rhs_v", [x, v, c, zero(9), lam],
        ca.cse([grad[:9], grad[9:], zero(nc)]), [*ins, "out_xdot", "adj_xdot"],
        [f"adj_{i}" for i in ins])
    blocks = []
    for rows, m in ((slice(0, 9), 9), (slice(9, 12), 3)):
        blocks += [H[rows, :9], H[rows, 9:], zero(m, nc), zero(m, 9), J[:, rows].T]
    blocks += [zero(nc, n) for n in (*sizes, 9, 9)]
    adj_in = [*ins, "out_xdot", "adj_xdot"]
    hess = ca.Function(
        "jac_adj1_multibody_rhs_v", [x, v, c, zero(9), lam, *(zero(n) for n in sizes)],
        ca.cse(blocks), [*adj_in, *(f"out_adj_{i}" for i in ins)],
        [f"jac_adj_{o}_{i}" for o in ins for i in adj_in])
    return f, jac, adj, hess


@functools.lru_cache(maxsize=16)
def _multibody_symbolic(geometry, masses, gear_ratio, gravity, mode, dt_s, substeps):
    """The multibody step and measurement of :class:`SymbolicPlant`, uncompiled (the
    engine compiles them into its loop, the step-by-step stepper each by itself), built
    once per geometry, masses, gear ratio and period: the motor parameters are inputs, so
    a mismatch draw builds and compiles nothing."""
    from .params import RobotParams

    params = RobotParams(geometry=geometry, masses=masses)
    rhs, y, xs = _multibody_rhs_p(geometry, masses, gear_ratio, gravity, mode)
    x, u, m = ca.MX.sym("x", 9), ca.MX.sym("u", 6), ca.MX.sym("motor", len(MOTOR_INPUTS))
    F = ca.integrator("multibody_rk4", "rk", {"x": x, "u": u, "p": m, "ode": rhs(x, u, m)},
                      0.0, dt_s, {"number_of_finite_elements": substeps, "simplify": True})
    step = ca.Function("multibody_symbolic_step", [x, u, m], [F(x0=x, u=u, p=m)["xf"]],
                       ["x", "u", "constants"], ["x_next"])
    o = {k: MultibodyPlant.OUTPUTS.index(k) for k in ("theta1", "omega_m1", "i1", "x")}
    xsx, last = ca.SX.sym("x", 9), ca.SX.sym("last", 3)
    yv = ca.Function("multibody_output", [xs], [ca.cse(y)], ["x"], ["y"])(xsx)
    theta = yv[o["theta1"]:o["theta1"] + 3]
    d = theta - last
    th = last + ca.atan2(ca.sin(d), ca.cos(d))  # unwrapped by whole turns of the joint
    pose = yv[o["x"]:o["x"] + 3]
    measure = ca.Function(
        "multibody_symbolic_measure", [xsx, last],
        [ca.vertcat(gear_ratio * th, yv[o["omega_m1"]:o["omega_m1"] + 3],
                    yv[o["i1"]:o["i1"] + 3]), pose, kin.model(params).reach(pose), th, theta],
        ["x", "last"], ["measurement", "pose", "margin", "last_next", "theta_raw"])
    return step, measure


class _RK4Stepper(Stepper):
    """The plant's symbolic step (RK4 over one period, the motor parameters as inputs) and
    measurement (joint angles unwrapped, pose, workspace margin), each compiled and called
    without copies (``buffer``): the functions of the engine's compiled loop, one period
    at a time.  ``integrator='cvodes'`` (for checking) steps a tight BDF integrator of the
    plant's own model instead."""

    def __init__(self, plant, dt_s, substeps, integrator):
        from ._compile import compiled

        symp = plant.symbolic_step(dt_s, substeps)
        if integrator == "rk4":
            step = compiled(symp.step)
        elif integrator == "cvodes":
            F = plant.integrator(dt_s, reltol=1e-11, abstol=1e-13)
            x, u = ca.MX.sym("x", 9), ca.MX.sym("u", 6)
            c = ca.MX.sym("constants", len(symp.constants))
            step = ca.Function("multibody_cvodes_step", [x, u, c], [F(x0=x, u=u)["xf"]],
                               ["x", "u", "constants"], ["x_next"])
        else:
            raise ValueError(f"integrator = {integrator!r}: choose 'rk4' or 'cvodes'")
        measure = compiled(symp.measure)
        self._functions = (step, measure)  # alive as long as their buffers
        self._x, self._u, self._xf = np.zeros(9), np.zeros(6), np.zeros(9)
        self._p = np.array(symp.constants, dtype=float)
        self._step_buf, self._step = step.buffer()
        for i, a in enumerate((self._x, self._u, self._p)):
            self._step_buf.set_arg(i, memoryview(a))
        self._step_buf.set_res(0, memoryview(self._xf))
        self._mx, self._last = np.zeros(9), np.zeros(3)
        self._out = {name: np.zeros(9 if name == "measurement" else 3)
                     for name in measure.name_out()}
        self._meas_buf, self._measure = measure.buffer()
        for i, a in enumerate((self._mx, self._last)):
            self._meas_buf.set_arg(i, memoryview(a))
        for i, name in enumerate(measure.name_out()):
            self._meas_buf.set_res(i, memoryview(self._out[name]))

    def step(self, x, u):
        self._x[:], self._u[:] = x, u
        self._step()
        return self._xf.copy()

    def measure(self, x, last_theta):
        self._mx[:] = x
        if last_theta is None:  # the first sample: the joint angles as the plant folds them
            self._last[:] = 0.0
            self._measure()
            self._last[:] = self._out["theta_raw"]
        else:
            self._last[:] = last_theta
        self._measure()
        o = self._out
        m = o["measurement"].copy()
        self._last_margin = o["margin"].copy()
        return m[0:3], m[3:6], m[6:9], o["pose"].copy(), o["last_next"].copy()

    def check(self, pose):
        margin = self._last_margin
        return workspace_divergence(pose, margin) if np.any(margin < 0) else None


def workspace_divergence(pose, margin) -> str:
    """Why a pose with a negative workspace margin (per chain) diverged: the words both
    of the simulator's loops report."""
    return (f"platform pose {np.round(pose, 6).tolist()} left the workspace (chain "
            f"{int(np.argmin(margin)) + 1})")


def _decoupled(params: RobotParams, gear_ratio, gravity_m_s2, mode):
    mot = params.motor
    x, u = ca.SX.sym("x", 9), ca.SX.sym("u", 6)
    th, w, i = x[0:3], x[3:6], x[6:9]
    V, tau = u[0:3], u[3:6]
    xdot = ca.vertcat(w, (mot.Kt * i - mot.b * w - tau) / mot.J,
                      (V - mot.Ra * i - mot.Kb * w) / mot.La)
    y = ca.vertcat(th / gear_ratio, th, w, i)
    energy = 0.5 * mot.J * ca.sumsqr(w) + 0.5 * mot.La * ca.sumsqr(i)
    return xdot, y, energy, x, u


def _multibody(params: RobotParams, gear_ratio, gravity_m_s2, mode, motor=None):
    """The multibody model's expressions; ``motor`` (any object with J, Kt, Kb, Ra, b, La,
    numbers or SX symbols) replaces ``params.motor``."""
    mot = motor if motor is not None else params.motor
    N = gear_ratio
    x, u = ca.SX.sym("x", 9), ca.SX.sym("u", 6)
    X, Xd, i = x[0:3], x[3:6], x[6:9]
    V, tau_L = u[0:3], u[3:6]
    theta, bodies, M = _mass_matrix_sx(params, X, ca.DM(mode))
    Jth = ca.jacobian(theta, X)  # theta_dot = J X_dot
    M = M + N**2 * mot.J * Jth.T @ Jth  # rotors
    # Velocity-product terms by projection (Kane / Newton-Euler): for each body
    # c += m Jg^T (dJg/dt X') + I Jw^T (dJw/dt X'), the second directional derivative of its
    # position along X'.  Equal to Lagrange's d(M X')/dX X' - dT/dX (tested), and much
    # cheaper than differentiating M.
    coriolis = ca.SX.zeros(3)
    for com, angle, mass, inertia in bodies:
        Jg, Jw = ca.jacobian(com, X), ca.jacobian(angle, X)
        coriolis += mass * Jg.T @ ca.jtimes(Jg @ Xd, X, Xd)
        coriolis += inertia * Jw.T @ ca.jtimes(Jw @ Xd, X, Xd)
    coriolis += N**2 * mot.J * Jth.T @ ca.jtimes(Jth @ Xd, X, Xd)
    g = ca.DM(gravity_m_s2)
    potential = -sum(mass * ca.dot(g, com) for com, _, mass, _ in bodies)
    T = 0.5 * ca.dot(Xd, M @ Xd)
    theta_dot = Jth @ Xd
    tau = N * (mot.Kt * i - tau_L) - mot.b * N**2 * theta_dot
    Xdd = ca.solve(M, Jth.T @ tau - coriolis - ca.gradient(potential, X))
    di = (V - mot.Ra * i - mot.Kb * N * theta_dot) / mot.La
    xdot = ca.vertcat(Xd, Xdd, di)
    y = ca.vertcat(theta, N * theta, N * theta_dot, i, X)
    energy = T + potential + 0.5 * mot.La * ca.sumsqr(i)
    return xdot, y, energy, x, u


def make_plant(name, params=None, *, gear_ratio=None, gravity_m_s2=(0.0, 0.0), mode=None):
    """Build a plant by name.

    Building is cheap: the symbolic model is made on first use and nothing is compiled
    until a stepper or an optimal control problem asks for it.

    Parameters
    ----------
    name : {"decoupled", "multibody"}
        ``"decoupled"``: three independent motors, eqs. (5)-(6) (the model the paper's SMC
        is designed on; the platform pose follows by forward kinematics), a
        :class:`DecoupledPlant`.  ``"multibody"``: the three motors driving the closed
        chain through the gear ratio, a :class:`MultibodyPlant`.
    params : RobotParams, optional
        Geometry, masses and motor; default :meth:`rrr_analysis.RobotParams.paper` (Table 1).
    gear_ratio : float, optional
        Motor shaft angle per joint angle [-] (theta_m = N theta; any positive real);
        default ``DEFAULT_GEAR_RATIO[name]`` (1 decoupled, 130 multibody).
    gravity_m_s2 : tuple of float, optional
        In-plane gravity vector (gx, gy) [m/s^2], used by the multibody plant only;
        default (0, 0), the horizontal plane.
    mode : sequence of int, optional
        Working mode, one sign (+1 or -1) per chain; default ``params.geometry.mode``.

    Returns
    -------
    Plant
        A :class:`DecoupledPlant` or a :class:`MultibodyPlant`.

    Raises
    ------
    ValueError
        For an unknown name, a non-positive gear ratio, or a gravity vector that is not
        two numbers.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> plant = rrr.make_plant("decoupled")
    >>> type(plant).__name__, plant.gear_ratio, plant.input_names
    ('DecoupledPlant', 1.0, ('V1', 'V2', 'V3', 'tau_L1', 'tau_L2', 'tau_L3'))
    >>> geared = rrr.make_plant("multibody", gear_ratio=100, gravity_m_s2=(0.0, -9.81))
    >>> geared.settings
    {'gear_ratio': 100.0, 'gravity_m_s2': (0.0, -9.81), 'mode': (1, 1, 1)}
    >>> rrr.make_plant("rigid")
    Traceback (most recent call last):
    ...
    ValueError: plant 'rigid': unknown (choose from decoupled, multibody)
    """
    if name not in PLANTS:
        raise ValueError(f"plant {name!r}: unknown (choose from {', '.join(PLANTS)})")
    params = params if params is not None else RobotParams.paper()
    N = DEFAULT_GEAR_RATIO[name] if gear_ratio is None else float(gear_ratio)
    if not N > 0:
        raise ValueError(f"gear_ratio = {gear_ratio!r}: must be positive")
    gravity = tuple(float(v) for v in gravity_m_s2)
    if len(gravity) != 2:
        raise ValueError(f"gravity_m_s2 = {gravity_m_s2!r}: expected an in-plane vector (gx, gy)")
    m = tuple(int(v) for v in kin._mode(mode, params))
    cls = {"decoupled": DecoupledPlant, "multibody": MultibodyPlant}[name]  # names at the edge
    return cls(name=name, params=params,
               settings={"gear_ratio": N, "gravity_m_s2": gravity, "mode": m},
               state_names=cls.STATES, input_names=_INPUTS, output_names=cls.OUTPUTS)


# -- linearization ---------------------------------------------------------------------------

def _jacobians(plant: Plant, x0, u0):
    key = "jacobians"
    if key not in plant._cache:
        x, u = ca.SX.sym("x", plant.nx), ca.SX.sym("u", plant.nu)
        f, h = plant.rhs(x, u), plant.output(x, u)
        plant._cache[key] = ca.Function(
            f"{plant.name}_linearization", [x, u],
            [ca.jacobian(f, x), ca.jacobian(f, u), ca.jacobian(h, x), ca.jacobian(h, u)],
            ["x", "u"], ["A", "B", "C", "D"])
    return {k: np.asarray(M) for k, M in plant._cache[key](x=x0, u=u0).items()}


def linearize(plant: Plant, x0, u0) -> control.StateSpace:
    """Exact linearization at (x0, u0) by CasADi AD, with named states, inputs, outputs.

    (x0, u0) need not be an equilibrium: along a trajectory the result is the local
    linear time-varying model dx' = A dx + B du, dy = C dx + D du in the deviations from
    (x0, u0).  The Jacobian Function is built once per plant.

    Parameters
    ----------
    plant : Plant
        The plant (:func:`make_plant`).
    x0 : array_like
        State to linearize at, shape (9,), in the order of ``plant.state_names`` and in SI
        units ([rad], [rad/s], [A]; [m], [m/s] for the multibody pose and its rate).
    u0 : array_like
        Input to linearize at (V1..3 [V], tau_L1..3 [N m]), shape (6,).

    Returns
    -------
    control.StateSpace
        Continuous-time (A, B, C, D) named ``"<plant>_lin"``, with the plant's state,
        input and output names (so ``control.interconnect`` connects it by signal name).

    Raises
    ------
    ValueError
        If ``x0`` or ``u0`` has the wrong number of values.

    See Also
    --------
    trajectory_operating_point : A state and input on the reference to linearize at.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> plant = rrr.make_plant("decoupled")
    >>> sys = rrr.linearize(plant, plant.rest_state((0.5, 0.35, 0.0)), np.zeros(6))
    >>> sys.nstates, sys.ninputs, sys.noutputs
    (9, 6, 12)
    >>> print(np.round(np.sort(np.linalg.eigvals(sys.A).real), 1))  # poles [1/s], x3
    [-3086.2 -3086.2 -3086.2  -864.8  -864.8  -864.8     0.      0.      0. ]
    """
    x0 = np.asarray(x0, dtype=float).ravel()
    u0 = np.asarray(u0, dtype=float).ravel()
    if x0.shape != (plant.nx,) or u0.shape != (plant.nu,):
        raise ValueError(f"linearize: x0 needs {plant.nx} and u0 {plant.nu} values, got "
                         f"{x0.shape} and {u0.shape}")
    jac = _jacobians(plant, x0, u0)
    A, B, C, D = (jac[k] for k in ("A", "B", "C", "D"))
    return control.StateSpace(A, B, C, D, states=list(plant.state_names),
                              inputs=list(plant.input_names), outputs=list(plant.output_names),
                              name=f"{plant.name}_lin")


def trajectory_operating_point(plant: Plant, t_s: float, trajectory=None):
    """State and input on a reference trajectory at time ``t_s``.

    The state follows the reference exactly; the input is the inverse dynamics: the joint
    torques that produce the reference acceleration, the currents that give them, and the
    voltages Ra i + Kb w (the La di/dt term, 1e-4 of it here, is neglected).  This is
    :meth:`Plant.operating_point` at the reference's pose, velocity and acceleration, and
    the point to :func:`linearize` at for a local model along the trajectory.

    Parameters
    ----------
    plant : Plant
        The plant (:func:`make_plant`); it decides the meaning of the state.
    t_s : float
        Time on the trajectory [s].
    trajectory : object with ``sample(t)``, optional
        Default: the paper's circle (:class:`~rrr_analysis.CircleTrajectory`);
        pass a scenario's ``trajectory`` for its own reference.

    Returns
    -------
    x0 : numpy.ndarray
        State, shape (9,), in the order of ``plant.state_names``: (theta_m [rad],
        omega_m [rad/s], i [A]) on the decoupled plant, (pose [m, m, rad],
        its rate [m/s, m/s, rad/s], i [A]) on the multibody plant.
    u0 : numpy.ndarray
        Input (V1..3 [V], tau_L1..3 = 0 [N m]), shape (6,).

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> plant = rrr.make_plant("decoupled")
    >>> x0, u0 = rrr.trajectory_operating_point(plant, 1.5)  # a quarter of the circle
    >>> print(np.round(x0[3:6], 4))  # motor speeds there [rad/s]
    [ 0.1096 -0.0146 -0.1098]
    >>> print(np.round(u0, 4))  # the voltages that hold them [V]; no load torque
    [ 0.0104 -0.0014 -0.0104  0.      0.      0.    ]
    >>> sys = rrr.linearize(plant, x0, u0)  # the local model there
    """
    from .trajectories import CircleTrajectory

    trajectory = trajectory if trajectory is not None else CircleTrajectory()
    pose, vel, acc = (a[0] for a in trajectory.sample([t_s]))
    return plant.operating_point(pose, vel, acc)
