"""PID neural-network synchronization controller (PIDNNC) with the Lyapunov learning rate,
eqs. (13)-(34), for the three actuators at once.

For actuator k the other two are m = k+1 and n = k+2 (mod 3).  Per control step t:

1. eps_1 = e_k - e_m, eps_2 = e_k - e_n (eqs. 14-15), scaled into in_j by eq. (16)
   (clipped to [-1, 1] when ``clip_inputs``);
2. hidden PID neurons, eq. (17), and output u_k = sum_i w_i a_i, eq. (18), times
   ``output_gain_V`` (the network's output is a voltage added to the SMC's);
3. p(t) of eq. (23) with sgn(dy_j/du_k) from the last two samples: dy_j = y_j(t) - y_j(t-1),
   du_k = u_k(t-1) - u_k(t-2), y_1 = e_m, y_2 = e_n;
4. eta(t) of eq. (34) with S_j = sum_i w_i / w_ij, K_j of eq. (27), q(t) of eq. (31);
5. the hidden weights for t+1, eq. (22): w_ij += eta p w_i in_j.  Only the hidden weights
   learn (eq. (20)); the output weights keep their initial value.

Every division is guarded, with a fallback and a counter:

- ``|w_ij| < w_min``: w_ij is replaced by sign(w_ij) w_min in S_j (``w_small``);
- ``|q| < q_min`` or a zero denominator: eta = 0, no update this step (``q_small``);
- ``|du_k| < du_min`` or dy_j = 0: the last valid sign is kept (``du_small``);
  the sign starts at ``sign0``.

Recorded per step and actuator: eta, p, q, S_j, the predicted d eps_j of eq. (33), the
predicted dV2 of eq. (25) and V2 of eq. (24), from which the simulator forms the realized
dV2 = V2(t+1) - V2(t).  For eq. (34), dV2(eta) = A q eta + B q^2 eta^2 / 2 with
A = sum_j eps_j K_j S_j and B = sum_j K_j^2 S_j^2, so eta of eq. (34) is its minimiser and
the predicted dV2 is -A^2 / (2 B) <= 0; dV2 <= 0 for eta q between 0 and -2 A / B.
Also recorded: ``w_pinned`` (per j, how many of the w_ij in S_j the ``w_min`` guard replaced)
and ``eta_source`` (0: eq. (34) as computed, 1: the ``q_min`` guard set eta = 0, 2: eta
clipped at ``eta_max``, 3: learning switched off), so a check can tell per step whether eta
is eq. (34) of the network's own weights or a guard's substitute.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PIDNNSettings", "PIDNN", "OTHERS"]

#: (m, n) for each actuator k
OTHERS = np.array([[1, 2], [2, 0], [0, 1]])


@dataclass(frozen=True)
class PIDNNSettings:
    """Settings of the PIDNNC (paper: w_i = 1, w_ij = 0.1).

    The group ``pidnn`` of :class:`~rrr_analysis.controllers.ControlSettings`.

    Parameters
    ----------
    eps_min : float, optional
        Lower end of the range of the synchronization errors mapped onto [-1, 1] by
        eq. (16) [rad] at the joints (the controllers pass joint errors, motor shaft errors
        / N, to the sync law).  Default -0.05.
    eps_max : float, optional
        Upper end of that range [rad], > ``eps_min``.  Default 0.05.
    w_hidden0 : float, optional
        Initial hidden weights w_ij [-].  Default 0.1.
    w_out0 : float, optional
        Initial (and fixed) output weights w_i [-].  Default 1.0.
    output_gain_V : float, optional
        Volts per unit of network output u_k [V].  The paper adds u_k to the SMC voltage without
        a unit.  The SMC's whole voltage on the paper's trajectory is about 0.02 V (its gain
        Ra J / Kt is 1.4e-4 V s^2/rad), and the network's integral neuron sums once per
        sample, so a volt per unit makes the loop diverge within 0.2 s.  The default,
        1e-5 V, keeps the initial network's output below 0.1 % of the SMC's voltage; 1e-4 V
        already diverges in case 2 (see the README).
    clip_inputs : bool, optional
        Clip in_j to [-1, 1].  Default True.
    w_min : float, optional
        Guard: a |w_ij| below this is replaced by sign(w_ij) w_min in S_j [-], > 0
        (see the module docstring).  Default 1e-6.
    q_min : float, optional
        Guard: eta = 0 when |q| is below this [-], > 0.  Default 1e-12.
    du_min : float, optional
        Guard: the last sign of dy/du is kept when |du_k| is below this [V], > 0.
        Default 1e-9.
    sign0 : int, optional
        Initial value of sgn(dy/du), +1 (the default) or -1.
    eta_max : float or None, optional
        Optional bound on |eta| [-] (None, the default: eq. (34) as printed).
    learning : bool, optional
        Update the hidden weights (eqs. (22), (34)); default True.  False fixes eta = 0:
        the network keeps its initial weights and acts as a fixed PID on the sync errors,
        the baseline against which the learning rate's effect on V2 is judged.

    Raises
    ------
    ValueError
        For ``eps_min`` >= ``eps_max``, a ``sign0`` other than +/-1, or a non-positive
        guard threshold.

    Examples
    --------
    SYNC2 with a wider error range and the learning switched off:

    >>> import rrr_analysis as rrr
    >>> law = rrr.make_law("SYNC2", {"pidnn": {"eps_min": -0.1, "eps_max": 0.1,
    ...                                        "learning": False}})
    >>> law.settings.pidnn.eps_max, law.settings.pidnn.learning
    (0.1, False)
    """

    eps_min: float = -0.05
    eps_max: float = 0.05
    w_hidden0: float = 0.1
    w_out0: float = 1.0
    output_gain_V: float = 1e-5
    clip_inputs: bool = True
    w_min: float = 1e-6
    q_min: float = 1e-12
    du_min: float = 1e-9
    sign0: int = 1
    eta_max: float | None = None
    learning: bool = True

    def __post_init__(self):
        if not self.eps_max > self.eps_min:
            raise ValueError(f"PIDNN eps range [{self.eps_min!r}, {self.eps_max!r}]: need "
                             "eps_min < eps_max")
        if self.sign0 not in (1, -1):
            raise ValueError(f"PIDNN sign0 = {self.sign0!r}: must be +1 or -1")
        for name in ("w_min", "q_min", "du_min"):
            if not getattr(self, name) > 0:
                raise ValueError(f"PIDNN {name} = {getattr(self, name)!r}: must be positive")


class PIDNN:
    """The PIDNNC of the three actuators; ``step`` returns the sync voltages."""

    GUARDS = ("w_small", "q_small", "du_small", "eta_clipped")

    def __init__(self, settings: PIDNNSettings):
        self.s = settings
        self.Kj = (settings.eps_max - settings.eps_min) / 2.0  # eq. (27), same for j = 1, 2
        self._in_gain = 1.0 / self.Kj  # eq. (16)
        self.reset()

    def reset(self):
        s = self.s
        # Plain Python floats, indexed like the paper: the network is a few dozen scalar
        # operations per actuator, which numpy's per-call overhead would triple.
        self.W = [[[s.w_hidden0] * 2 for _ in range(3)] for _ in range(3)]  # [k][i][j]
        self.wo = [[s.w_out0] * 3 for _ in range(3)]  # [k][i]
        self.a1 = [0.0] * 3
        self._a1_before = [0.0] * 3
        self.prev_in = [[0.0, 0.0] for _ in range(3)]
        self.prev_w3 = [list(self.W[k][2]) for k in range(3)]
        self.prev_y = None
        self.u_prev, self.u_prev2 = [0.0] * 3, [0.0] * 3  # u(t-1), u(t-2)
        self.sign = [[float(s.sign0)] * 2 for _ in range(3)]
        self.guard_hits = dict.fromkeys(self.GUARDS, 0)

    def inputs(self, e):
        """Sync errors (eqs. 14-15) and network inputs (eq. 16), each of shape (3, 2)."""
        e = np.asarray(e, dtype=float)
        eps = e[:, None] - e[OTHERS]
        x = self._in_gain * (eps - self.s.eps_min) - 1.0
        return eps, (np.minimum(np.maximum(x, -1.0), 1.0) if self.s.clip_inputs else x)

    def step(self, e):
        """One control step from the tracking errors e (3,); returns (u_V (3,), record)."""
        s, Kj, g = self.s, self.Kj, self._in_gain
        e = [float(v) for v in e]
        rec = []  # flat, in the order of RECORD (see unpack)
        y_all = [[e[m], e[n]] for m, n in OTHERS.tolist()]
        u_all = [0.0] * 3
        for k, (m, n) in enumerate(OTHERS.tolist()):
            eps = [e[k] - e[m], e[k] - e[n]]  # eqs. (14)-(15)
            x = [g * (v - s.eps_min) - 1.0 for v in eps]  # eq. (16)
            if s.clip_inputs:
                x = [min(max(v, -1.0), 1.0) for v in x]
            # sgn(dy_j / du_k) from the last two samples (eq. 21), with the du guard
            if self.prev_y is not None:
                du = self.u_prev[k] - self.u_prev2[k]
                for j in range(2):
                    dy = y_all[k][j] - self.prev_y[k][j]
                    if abs(du) >= s.du_min and dy != 0.0:
                        self.sign[k][j] = 1.0 if dy * du > 0 else -1.0
                    else:
                        self.guard_hits["du_small"] += 1
            p = eps[0] * self.sign[k][0] + eps[1] * self.sign[k][1]  # eq. (23)
            W, wo = self.W[k], self.wo[k]
            S, pinned = [0.0, 0.0], [0, 0]
            for j in range(2):  # S_j = sum_i w_i / w_ij, with the w_ij guard
                for i in range(3):
                    w = W[i][j]
                    if abs(w) < s.w_min:
                        self.guard_hits["w_small"] += 1
                        pinned[j] += 1
                        w = -s.w_min if w < 0 else s.w_min
                    S[j] += wo[i] / w
            q = p * (x[0] * x[0] + x[1] * x[1])  # eq. (31)
            A = eps[0] * Kj * S[0] + eps[1] * Kj * S[1]
            B = (Kj * S[0]) ** 2 + (Kj * S[1]) ** 2
            source = 0
            if not s.learning:
                eta, source = 0.0, 3
            elif abs(q) < s.q_min or B == 0.0:
                self.guard_hits["q_small"] += 1
                eta, source = 0.0, 1
            else:
                eta = -A / (B * q)  # eq. (34)
            if s.eta_max is not None and abs(eta) > s.eta_max:
                self.guard_hits["eta_clipped"] += 1
                eta, source = min(max(eta, -s.eta_max), s.eta_max), 2
            qeta = q * eta
            d_eps = [Kj * S[0] * qeta, Kj * S[1] * qeta]  # eq. (33)
            # forward pass with w(t), eqs. (17)-(18)
            self._a1_before[k] = self.a1[k]
            self.a1[k] += W[0][0] * x[0] + W[0][1] * x[1]
            a2 = W[1][0] * x[0] + W[1][1] * x[1]
            a3 = (W[2][0] * x[0] + W[2][1] * x[1]
                  - self.prev_w3[k][0] * self.prev_in[k][0]
                  - self.prev_w3[k][1] * self.prev_in[k][1])
            u = s.output_gain_V * (wo[0] * self.a1[k] + wo[1] * a2 + wo[2] * a3)
            self.prev_w3[k] = list(W[2])
            self.prev_in[k] = x
            # weights for t+1, eq. (22)
            step = eta * p
            self.W[k] = [[W[i][j] + step * wo[i] * x[j] for j in range(2)] for i in range(3)]
            u_all[k] = u
            rec += [eta, p, q, *S, *eps, *x, *d_eps,
                    (A + 0.5 * B * qeta) * qeta,  # eq. (25)
                    0.5 * (eps[0] ** 2 + eps[1] ** 2),  # eq. (24)
                    u, *pinned, source]
        self.prev_y = y_all
        self.u_prev2, self.u_prev = self.u_prev, u_all
        return np.array(u_all), rec

    #: per actuator and step: (name, width) in the order of a record row
    RECORD = (("eta", 1), ("p", 1), ("q", 1), ("S", 2), ("eps", 2), ("inputs", 2),
              ("pred_d_eps", 2), ("pred_dV2", 1), ("V2", 1), ("u_sync_V", 1),
              ("w_pinned", 2), ("eta_source", 1))

    @classmethod
    def unpack(cls, rows) -> dict:
        """Named arrays (steps, 3) or (steps, 3, 2) from the records of ``step``."""
        data = np.array(rows, dtype=float).reshape(len(rows), 3, -1)
        out, col = {}, 0
        for name, width in cls.RECORD:
            block = data[:, :, col:col + width]
            out[name] = block[:, :, 0] if width == 1 else block
            col += width
        return out

    def anti_windup(self, v, saturated):
        """Stop integrating where the voltage ``v`` saturates (mask ``saturated``) in the
        direction this step's integration pushes it."""
        w1 = np.array([row[0] for row in self.wo])
        pushing = np.sign(self.integral_increment() * w1) == np.sign(v)
        self.hold_integral(saturated & pushing)

    def hold_integral(self, mask):
        """Anti-windup: undo this step's integration for the actuators in ``mask``."""
        for k in range(3):
            if mask[k]:
                self.a1[k] = self._a1_before[k]

    def integral_increment(self):
        """This step's change of the integral neurons, per actuator."""
        return np.array(self.a1) - np.array(self._a1_before)
