"""``SYNC-LQR`` on the multibody plant: a time-varying LQR scheduled along the trajectory.

On the decoupled plant the three motors are the model of :mod:`.lqr` exactly, and SYNC-LQR
is its time-invariant 12-state design.  On the multibody plant the motors are coupled
through the closed chain: the model is the plant's own linearization along the reference,
:func:`~rrr_analysis.dynamics.linearize` at the operating point of every law period
(:meth:`~rrr_analysis.dynamics.Plant.operating_point`: the reference state and the
inverse-dynamics voltage, the feedforward), discretized with a zero-order hold::

    dx[k+1] = Ad[k] dx[k] + Bd[k] (V[k] - V_ff[k]),      dx = (pose, pose', i) - x_r[k]
    z[k+1]  = z[k] + dt (theta[k] - theta_r[k])           (joint angles, rad s)

The cost is the one of :func:`.lqr.cost_matrices`, at the joints: the joint angle error is
C_theta[k] dx (C_theta = d theta / d pose, the kinematic Jacobian), the joint rate error
C_theta[k] dpose', so q_angle, q_rate, q_current, q_integral, r_voltage and sync_weight mean
what they mean on the decoupled plant.  The gains come from the backward Riccati recursion
over the whole run (``context.n_steps`` periods; the terminal cost is the stationary
solution at the last operating point), computed once in :meth:`reset` (the paper's
600 periods in about 1 s on the development machine).

The state is read from the measurement: the pose, the currents, and the platform rate from
the motor speeds through the kinematic Jacobian at the measured pose,
omega_m = N J(pose) pose'.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .. import kinematics as kin
from ..errors import ConfigError
from .lqr import LQRLaw

__all__ = ["ScheduledLQRLaw", "schedule", "riccati_backward"]


def _zoh(A, B, dt):
    """Exact zero-order-hold discretizations of a stack of (A (m, n, n), B (m, n, p)), in
    one batched matrix exponential."""
    m, n, p = B.shape
    M = np.zeros((m, n + p, n + p))
    M[:, :n, :n], M[:, :n, n:] = A, B
    E = scipy.linalg.expm(M * dt)
    return E[:, :n, :n], E[:, :n, n:]


def schedule(plant, trajectory, dt_s, n_steps):
    """The linearized, discretized model along ``trajectory`` at t = k dt_s,
    k = 0..n_steps, with the integral of the joint errors appended.

    Returns
    -------
    dict
        ``x_r`` (n + 1, 9) and ``v_ff`` (n + 1, 3): the operating points; ``A``
        (n + 1, 12, 12), ``B`` (n + 1, 12, 3): the augmented discrete models; ``C_theta``
        (n + 1, 3, 9): d(joint angles)/d(state).
    """
    from ..dynamics import _jacobians

    t = np.arange(n_steps + 1) * dt_s
    pose, vel, acc = trajectory.sample(t)
    nx = plant.nx
    x_r, v_ff, Ac, Bc, C_theta = [], [], [], [], []
    for k in range(n_steps + 1):
        x0, u0 = plant.operating_point(pose[k], vel[k], acc[k])
        jac = _jacobians(plant, x0, u0)
        x_r.append(x0)
        v_ff.append(u0[:3])
        Ac.append(jac["A"])
        Bc.append(jac["B"][:, :3])
        C_theta.append(jac["C"][:3])  # the joint angles are the first outputs
    Ad, Bd = _zoh(np.array(Ac), np.array(Bc), dt_s)
    C_theta = np.array(C_theta)
    m = n_steps + 1
    A = np.zeros((m, nx + 3, nx + 3))
    A[:, :nx, :nx], A[:, nx:, :nx], A[:, nx:, nx:] = Ad, dt_s * C_theta, np.eye(3)
    B = np.zeros((m, nx + 3, 3))
    B[:, :nx] = Bd
    return {"x_r": np.array(x_r), "v_ff": np.array(v_ff), "A": A, "B": B,
            "C_theta": C_theta}


def riccati_backward(A, B, Q, R, P_final):
    """Gains K[k] (u = -K[k] x) of the finite-horizon LQR with time-varying A[k], B[k],
    Q[k] and constant R, by the backward Riccati recursion from ``P_final`` at the last
    point.  Returns K (n, nu, nx) for k = 0..n - 1."""
    n = len(A) - 1
    P = P_final
    K = np.empty((n, B.shape[2], A.shape[1]))
    for k in range(n - 1, -1, -1):
        BtP = B[k].T @ P
        K[k] = np.linalg.solve(R + BtP @ B[k], BtP @ A[k])
        P = Q[k] + A[k].T @ P @ (A[k] - B[k] @ K[k])
        P = 0.5 * (P + P.T)
    return K


class ScheduledLQRLaw(LQRLaw):
    """``SYNC-LQR``: a 12-state LQR, time-varying along the trajectory on the multibody plant.

    The 12-state LQR of :class:`~rrr_analysis.controllers.lqr.LQRLaw` on the decoupled
    plant, the time-varying LQR of this module's docstring on the multibody plant.

    Records per step (multibody): ``v_track_V`` (the feedforward and the feedback of the
    errors without the synchronization weight's part), ``v_sync_V`` (what the sync weight
    adds), ``saturated``, ``v_ff_V``, ``integral``.

    Parameters
    ----------
    settings : ControlSettings or None, optional
        Reads the weights of ``lqr``.  Default None: the defaults.
    sync : bool, optional
        Include the pairwise synchronization cost.  Default True.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> law = rrr.make_law("SYNC-LQR")
    >>> result = rrr.simulate(1, law, duration_s=0.3)  # decoupled: the constant LQR
    >>> law.scheduled
    False
    """

    def __init__(self, settings=None, sync: bool = True):
        super().__init__(settings, sync=sync)

    def __repr__(self):
        return f"ScheduledLQRLaw(sync={self.sync})"

    def reset(self, context):
        """Design the gains for the run (along the trajectory on the multibody plant).

        Parameters
        ----------
        context : LawContext
            The run: nominal motor and plant, law period ``dt_s`` [s], gear ratio, amplifier
            limit ``v_max_V`` [V], and ``n_steps`` (the length of the schedule).

        Returns
        -------
        None
            The law is ready to step.
        """
        self.scheduled = context.plant_name == "multibody"
        if not self.scheduled:
            return super().reset(context)
        if context.n_steps is None:
            raise ConfigError(f"law {self.name!r}: on the multibody plant it plans over the "
                              "whole run and needs the context's n_steps")
        s = self.settings.lqr
        plant = context.plant
        self.plant, self.dt, self.N = plant, context.dt_s, context.gear_ratio
        self.v_max, self.mode = context.v_max_V, plant.settings["mode"]
        self.params = context.params
        n = int(context.n_steps)
        sch = schedule(plant, context.trajectory, self.dt, n)
        self.x_r, self.v_ff = sch["x_r"], sch["v_ff"]
        Q = np.array([self.stage_cost(C, s, sync=self.sync) for C in sch["C_theta"]])
        R = s.r_voltage * np.eye(3)
        import control

        _, P_final, _ = control.dlqr(sch["A"][-1], sch["B"][-1], Q[-1], R)
        self.K = riccati_backward(sch["A"], sch["B"], Q, R, np.asarray(P_final))
        if self.sync and s.sync_weight:
            Q0 = np.array([self.stage_cost(C, s, sync=False) for C in sch["C_theta"]])
            self.K_track = riccati_backward(sch["A"], sch["B"], Q0, R, np.asarray(
                control.dlqr(sch["A"][-1], sch["B"][-1], Q0[-1], R)[1]))
        else:
            self.K_track = self.K
        nx = plant.nx
        self._kz = np.array([np.diag(K[:, nx:]) for K in self.K])
        self.z = np.zeros(3)

    @staticmethod
    def stage_cost(C_theta, s, sync=True):
        """Q (12, 12) on (pose, pose', i, z) from the joint-level weights (module
        docstring)."""
        n = 3
        W = s.q_angle * np.eye(n)
        if sync and s.sync_weight:
            W = W + s.sync_weight * (n * np.eye(n) - np.ones((n, n)))
        J = C_theta[:, :3]  # d theta / d pose
        Q = np.zeros((12, 12))
        Q[:3, :3] = J.T @ W @ J
        Q[3:6, 3:6] = s.q_rate * J.T @ J
        Q[6:9, 6:9] = s.q_current * np.eye(3)
        Q[9:, 9:] = s.q_integral * np.eye(3)
        return 0.5 * (Q + Q.T)  # exactly symmetric (the products round differently)

    def measured_state(self, measurement):
        """(pose, pose', i) from the measurement (pose' through the kinematic Jacobian)."""
        pose = np.asarray(measurement.pose, dtype=float)
        J = kin.inverse_jacobian(pose, params=self.params, mode=self.mode)
        pose_dot = np.linalg.solve(J, measurement.omega_m / self.N)
        return np.concatenate([pose, pose_dot, measurement.current])

    def gains(self, k):
        if not self.scheduled:
            return super().gains(k)
        return self.K_track[k], self.K[k], self._kz[k]

    def step(self, k, t, reference, measurement):
        """The voltages for this step, and the step's record.

        Parameters
        ----------
        k : int
            Index of the law period.
        t : float
            Time of the step [s].
        reference : Reference
            The reference at this step.
        measurement : Measurement
            The measured motor angles [rad], rates [rad/s] and currents [A] (and the
            pose on the multibody plant).

        Returns
        -------
        voltage : numpy.ndarray
            Motor voltages, shape (3,) [V], within +/- ``v_max_V``.
        record : dict
            This step's record (see the class docstring).
        """
        if not self.scheduled:
            return super().step(k, t, reference, measurement)
        j = min(k, len(self.K) - 1)
        dx = np.concatenate([self.measured_state(measurement) - self.x_r[j], self.z])
        return self.feedback(j, dx, self.v_ff[j], measurement.theta_m - reference.theta_m)
