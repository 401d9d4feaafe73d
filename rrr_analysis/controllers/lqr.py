"""Discrete LQR with integral action on the exact ZOH motor model: ``LQR`` (per actuator)
and ``SYNC-LQR`` (the three motors together, with a cross-coupled synchronization cost).

The model (one motor, at its shaft; the same on both plants: on the multibody plant the
mechanism's load is a disturbance the integral absorbs).  With the control period dt and
the exact zero-order hold of eqs. (5)-(6), (Ad, Bd) = :func:`~rrr_analysis.dynamics.motor_zoh`,
the error state is x~ = (theta - theta_r, omega - omega_r, i - i_r) at the motor shaft and
the integral state z is the integral of the *joint* angle error, rectangle rule::

    x~[k+1] = Ad x~[k] + Bd (V[k] - V_ff[k]) - d[k]
    z[k+1]  = z[k] + dt (theta[k] - theta_r[k]) / N

with N the gear ratio and d[k] = x_r[k+1] - Ad x_r[k] - Bd V_ff[k] the reference's defect
(zero for a reference the model can follow with the voltage held over each period: rest or
constant speed; the MPC models it from its preview, the LQR leaves it to the integral).

The reference state follows from the trajectory's derivatives by the motor's torque
balance, i_r = (J theta_r'' + b theta_r') / Kt, and the feedforward voltage is the one that
holds it, V_ff = Ra i_r + Kb theta_r' (the La di_r/dt term is dropped: La/Ra = 0.25 ms).

The control is V = V_ff - K (x~, z), saturated at +/- v_max; an actuator's integral stops
while its voltage is saturated in the direction its own integral gain would push it
further (``anti_windup``).

The cost (per control period) weighs the errors at the joints, e_joint = e_motor / N, so
that the same weights mean the same on the decoupled (N = 1) and the geared (N = 130)
plant: stage cost q_angle e^2 + q_rate e'^2 + q_current i~^2 + q_integral z^2
+ r_voltage (V - V_ff)^2 per actuator, and for ``SYNC-LQR`` plus ``sync_weight`` times
the sum over the pairs of (e_i - e_j)^2.  :func:`cost_matrices` builds (Q, R);
:meth:`LQRLaw.gain` turns (A, B, Q, R) into the gain, :meth:`LQRLaw.gains` picks the gains
of a step and :meth:`LQRLaw.feedback` applies them, so a scheduled (time-varying) LQR
(:mod:`.tvlqr`) overrides :meth:`LQRLaw.gains` and the error state and keeps the rest.
"""

from __future__ import annotations

import numpy as np

from ..dynamics import motor_zoh
from .law import LawContext

__all__ = ["NX", "augmented_model", "stacked_model", "cost_matrices", "reference_state",
           "reference_defect", "dlqr", "LQRLaw"]

#: states per actuator: theta~, omega~, i~ (motor shaft), z (integral of the joint error)
NX = 4


def augmented_model(motor, dt_s: float, gear_ratio: float = 1.0):
    """One actuator's discrete model with its integral state (see the module docstring).

    Returns
    -------
    A : ndarray (4, 4)
        x = (theta_m, omega_m, i, z); z[k+1] = z[k] + dt theta_m[k] / N.
    B : ndarray (4, 1)
        The voltage's column (the load torque is a disturbance, not modelled).
    """
    Ad, Bd = motor_zoh(motor, dt_s)
    A = np.zeros((NX, NX))
    A[:3, :3] = Ad
    A[3, 0] = dt_s / gear_ratio
    A[3, 3] = 1.0
    B = np.zeros((NX, 1))
    B[:3, 0] = Bd[:, 0]
    return A, B


def stacked_model(motor, dt_s: float, gear_ratio: float = 1.0, n: int = 3):
    """The ``n`` actuators' models side by side: state (x_1, ..., x_n), x_j of
    :func:`augmented_model`, inputs (V_1, ..., V_n).  Returns A (4n, 4n), B (4n, n)."""
    A1, B1 = augmented_model(motor, dt_s, gear_ratio)
    return np.kron(np.eye(n), A1), np.kron(np.eye(n), B1)


def cost_matrices(settings, gear_ratio: float = 1.0, n: int = 3, sync: bool = True):
    """The stage cost x' Q x + u' R u of the stacked model (:func:`stacked_model`).

    Parameters
    ----------
    settings : LQRSettings
        The weights, at the joints.
    gear_ratio : float
        N: a motor angle or rate error e_m is the joint error e_m / N.
    n : int
        Number of actuators.
    sync : bool
        Add ``settings.sync_weight`` times the sum over all pairs (i < j) of
        (e_i - e_j)^2, e the joint angle errors (False: the per-actuator LQR's cost).

    Returns
    -------
    Q : ndarray (4n, 4n)
    R : ndarray (n, n)
    """
    s, N2 = settings, gear_ratio ** 2
    Q1 = np.diag([s.q_angle / N2, s.q_rate / N2, s.q_current, s.q_integral])
    Q = np.kron(np.eye(n), Q1)
    if sync and s.sync_weight:
        # sum_{i<j} (e_i - e_j)^2 = e' (n I - 1 1') e
        L = n * np.eye(n) - np.ones((n, n))
        angle = np.zeros((NX, NX))
        angle[0, 0] = 1.0
        Q = Q + s.sync_weight / N2 * np.kron(L, angle)
    return Q, s.r_voltage * np.eye(n)


def reference_state(motor, theta_m, dtheta_m, ddtheta_m):
    """The reference state at the motor shaft and the voltage that holds it.

    Arrays of any (matching) shape, at the motor shaft.  Returns (x_r, V_ff): x_r stacks
    (theta_r, omega_r, i_r) on a new last axis, i_r = (J theta_r'' + b theta_r') / Kt and
    V_ff = Ra i_r + Kb theta_r'.
    """
    m = motor
    theta_m, dtheta_m, ddtheta_m = (np.asarray(a, dtype=float)
                                    for a in (theta_m, dtheta_m, ddtheta_m))
    i_r = (m.J * ddtheta_m + m.b * dtheta_m) / m.Kt
    return np.stack([theta_m, dtheta_m, i_r], axis=-1), m.Ra * i_r + m.Kb * dtheta_m


def reference_defect(Ad, Bd, x_r, v_ff):
    """d[k] = x_r[k+1] - Ad x_r[k] - Bd V_ff[k] of one actuator's reference: x_r (n + 1, 3),
    v_ff (n + 1,); returns (n, 3).  Zero for a reference the model follows exactly."""
    return x_r[1:] - x_r[:-1] @ Ad.T - np.outer(v_ff[:-1], Bd[:, 0])


def dlqr(A, B, Q, R):
    """python-control's ``dlqr``: returns (K, P), u = -K x, P the Riccati solution."""
    import control

    K, P, _ = control.dlqr(A, B, Q, R)
    return np.asarray(K), np.asarray(P)


class LQRLaw:
    """``LQR`` (one 4-state LQR per actuator) or ``SYNC-LQR`` (one 12-state LQR, sync cost).

    ``sync=False``: one 4-state LQR per actuator; ``sync=True``: one 12-state LQR with the
    pairwise synchronization cost; see the module docstring.  Built by name with
    :func:`~rrr_analysis.controllers.make_law` (``"LQR"``; ``"SYNC-LQR"`` is
    :class:`~rrr_analysis.controllers.tvlqr.ScheduledLQRLaw`, this law on the decoupled
    plant).

    Records per step: ``v_track_V`` (V_ff minus the per-actuator LQR's feedback),
    ``v_sync_V`` (SYNC-LQR: what its gain adds to that; zero for LQR), ``saturated``,
    ``v_ff_V`` and ``integral`` (z, rad s at the joints).

    Attributes after :meth:`reset`: ``K`` (3, 12) the gain on the stacked state
    (:func:`stacked_model`), ``P`` the Riccati solution, ``K_track`` the per-actuator gain
    (block diagonal), ``A``, ``B``, ``Q``, ``R``.

    Parameters
    ----------
    settings : ControlSettings or None, optional
        Reads the weights of ``lqr`` (:class:`~rrr_analysis.LQRSettings`).  Default None:
        the defaults.
    sync : bool, optional
        Add the pairwise synchronization cost (SYNC-LQR).  Default False.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> from rrr_analysis.controllers import LQRLaw
    >>> law = LQRLaw(sync=True)
    >>> result = rrr.simulate(1, law, duration_s=0.3)
    >>> law.name, law.K.shape
    ('SYNC-LQR', (3, 12))
    >>> print(f"{result.metrics()['rms_platform_error_mm']:.2f} mm")
    5.46 mm
    """

    preview = 0

    def __init__(self, settings=None, sync: bool = False):
        from . import ControlSettings

        self.settings = settings if settings is not None else ControlSettings()
        self.sync = bool(sync)
        self.name = "SYNC-LQR" if self.sync else "LQR"

    def __repr__(self):
        return f"LQRLaw(sync={self.sync})"

    def model(self, context: LawContext):
        """(A, B) of the stacked model for the run (:func:`stacked_model`)."""
        return stacked_model(context.motor, context.dt_s, context.gear_ratio)

    def gain(self, A, B, Q, R):
        """The feedback gain K (u = -K x) and the cost-to-go P for (A, B, Q, R)."""
        return dlqr(A, B, Q, R)

    def reset(self, context: LawContext):
        """Build the model and the gains for the run and clear the integrals.

        Parameters
        ----------
        context : LawContext
            The run: nominal motor and plant, law period ``dt_s`` [s], gear ratio, amplifier
            limit ``v_max_V`` [V].
        """
        s = self.settings.lqr
        self.motor, self.dt, self.N = context.motor, context.dt_s, context.gear_ratio
        self.v_max = context.v_max_V
        self.A, self.B = self.model(context)
        # the per-actuator LQR: one 4-state design, the same for each motor
        A1, B1 = self.A[:NX, :NX], self.B[:NX, :1]
        Q1, R1 = cost_matrices(s, self.N, n=1, sync=False)
        K1, P1 = self.gain(A1, B1, Q1, R1)
        self.K_track = np.kron(np.eye(3), K1)
        self.Q, self.R = cost_matrices(s, self.N, sync=self.sync)
        if self.sync:
            self.K, self.P = self.gain(self.A, self.B, self.Q, self.R)
        else:
            self.K, self.P = self.K_track, np.kron(np.eye(3), P1)
        self._kz = np.diag(self.K[:, NX - 1::NX])  # each actuator's own integral gain
        self.z = np.zeros(3)

    def error_state(self, reference, measurement):
        """(stacked error state (12,), V_ff (3,)) at this step."""
        x_r, v_ff = reference_state(self.motor, reference.theta_m, reference.dtheta_m,
                                    reference.ddtheta_m)
        x = np.stack([measurement.theta_m, measurement.omega_m, measurement.current], axis=1)
        e = np.empty((3, NX))
        e[:, :3] = x - x_r
        e[:, 3] = self.z
        return e.ravel(), v_ff

    def integrate(self, e_theta_m, v, saturated, kz=None):
        """z[k+1] = z[k] + dt e[k] / N, held per actuator while saturated the way its own
        integral gain ``kz`` (default: this law's) pushes (``anti_windup``)."""
        dz = self.dt * e_theta_m / self.N
        if self.settings.lqr.anti_windup:
            kz = self._kz if kz is None else kz
            pushes = -kz * dz  # the voltage change the integration would cause
            dz = np.where(saturated & (np.sign(pushes) == np.sign(v)), 0.0, dz)
        self.z = self.z + dz

    def gains(self, k: int):
        """(K_track, K, kz) applied at step ``k``: the per-actuator gain, the applied gain
        and each actuator's own integral gain (a scheduled LQR returns its own)."""
        return self.K_track, self.K, self._kz

    def feedback(self, k, x, v_ff, e_theta_m):
        """The voltage and record of step ``k`` for the error state ``x`` (with the
        integral), the feedforward ``v_ff`` and the motor angle errors ``e_theta_m``; the
        integral advances."""
        K_track, K, kz = self.gains(k)
        v_track = v_ff - K_track @ x
        v = v_ff - K @ x
        saturated = np.abs(v) > self.v_max
        self.integrate(e_theta_m, v, saturated, kz)
        record = {"v_track_V": v_track, "v_sync_V": v - v_track, "saturated": saturated,
                  "v_ff_V": v_ff, "integral": self.z.copy()}
        return np.clip(v, -self.v_max, self.v_max), record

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
            The measured motor angles [rad], rates [rad/s] and currents [A].

        Returns
        -------
        voltage : numpy.ndarray
            Motor voltages, shape (3,) [V], within +/- ``v_max_V``.
        record : dict
            This step's record (see the class docstring).
        """
        xe, v_ff = self.error_state(reference, measurement)
        return self.feedback(k, xe, v_ff, xe[::NX])

