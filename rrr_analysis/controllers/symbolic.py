"""The paper's laws as CasADi steps, for the engine's compiled loop.

Each builder returns ``step(state, reference, measurement, constants) -> (voltage,
state_next, record)`` with the arithmetic of the Python law in the same order (so the
compiled loop and the Python steps agree bitwise on the paper's cases, and to rounding
everywhere): NONSYNC is :meth:`SMC.voltage` with the saturation of
:meth:`Controller.step`; SYNC2 adds :meth:`PIDNN.step` and its anti-windup.  Branches
(guards, the first step) are ``if_else`` selections, which keep the values exact.

reference = (theta_m, dtheta_m, ddtheta_m), measurement = (theta_m, omega_m, current), each
3 values at the motor shafts.
"""

from __future__ import annotations

import casadi as ca

from .pidnn import OTHERS, PIDNN

__all__ = ["smc_step", "sync2_step", "SMC_CONSTANTS", "PIDNN_CONSTANTS", "pidnn_state0",
           "SYNC2_RECORDS"]

#: the SMC's numbers, in the order of the constants vector
SMC_CONSTANTS = ("gain", "w_coeff", "di_coeff", "C", "K", "switching_gain",
                 "boundary_layer", "dt_s", "v_max_V")
#: the PIDNNC's numbers, after the SMC's
PIDNN_CONSTANTS = ("Kj", "in_gain", "eps_min", "output_gain_V", "w_min", "q_min", "du_min",
                   "eta_max", "w_out0", "gear_ratio", "two")
#: per actuator: W (3 x 2, row-major), a1, prev_in (2), prev_w3 (2), prev_y (2), u_prev,
#: u_prev2, sign (2); then one flag "a previous step exists"
_PER_K = 17
#: the record of a SYNC2 step: (name, width)
SYNC2_RECORDS = (("v_track_V", 3), ("saturated", 3), ("v_sync_V", 3),
                 ("pidnn_row", 3 * sum(w for _, w in PIDNN.RECORD)),
                 *((f"guard_{g}", 1) for g in PIDNN.GUARDS))


def _smc(state_smc, ref, meas, q, measured_didt, switching):
    th_r, dth_r, ddth_r = ref[0:3], ref[3:6], ref[6:9]
    th, w, cur = meas[0:3], meas[3:6], meas[6:9]
    gain, w_coeff, di_coeff, C, K, sw, layer, dt, _ = (q[i] for i in range(9))
    e, de = th_r - th, dth_r - w
    sigma = de + C * e  # eq. (7)
    bracket = ddth_r + C * dth_r + w_coeff * w + K * sigma
    state_next = state_smc
    if measured_didt:
        i_prev, started = state_smc[0:3], state_smc[3]
        bracket = ca.if_else(started, bracket + di_coeff * (cur - i_prev) / dt, bracket)
        state_next = ca.vertcat(cur, 1)
    if switching:
        bracket = bracket + sw * ca.fmin(ca.fmax(sigma / layer, -1), 1)
    return gain * bracket, state_next  # eq. (12)


def _saturate(v, v_max):
    """clip(v, -v_max, v_max) with numpy's NaN: a NaN stays NaN (``fmin`` and ``fmax``, C's,
    return the other operand: the compiled loop would go on with -v_max where the Python
    steps stop at the law's NaN voltage)."""
    low = ca.if_else(v < -v_max, -v_max, v)
    return ca.if_else(low > v_max, v_max, low)


def _names():
    return ["state", "reference", "measurement", "constants"], \
        ["voltage", "state_next", "record"]


def smc_step(measured_didt: bool, switching: bool) -> ca.Function:
    """NONSYNC: the SMC of eq. (12) and the saturation."""
    state, ref = ca.SX.sym("state", 4), ca.SX.sym("reference", 9)
    meas, q = ca.SX.sym("measurement", 9), ca.SX.sym("constants", len(SMC_CONSTANTS))
    v_track, state_next = _smc(state, ref, meas, q, measured_didt, switching)
    v_max = q[8]
    v = _saturate(v_track, v_max)
    return ca.Function("nonsync_step", [state, ref, meas, q],
                       [v, state_next, ca.vertcat(v_track, ca.fabs(v_track) > v_max)],
                       *_names())


def pidnn_state0(settings) -> list:
    """The PIDNNC's initial state in the layout of :func:`sync2_step`."""
    w0 = settings.w_hidden0
    per_k = [w0] * 6 + [0.0] + [0.0, 0.0] + [w0, w0] + [0.0, 0.0] + [0.0, 0.0] + \
        [float(settings.sign0)] * 2
    return per_k * 3 + [0.0]


def _pidnn(state, e, q, clip_inputs, clip_eta, learning):
    """Eqs. (13)-(34) as in :meth:`PIDNN.step`; returns (u (3), a1, a1_before, next state
    without the anti-windup, record row, guard counts)."""
    Kj, g, eps_min, out_gain, w_min, q_min, du_min, eta_max, wo = (q[i] for i in range(9))
    two = q[10]

    def square(v):
        # Python's float ** 2 is libm's pow(v, 2), which can differ from v * v in the last
        # bit; CasADi turns a constant exponent 2 into v * v, an input exponent into pow
        return v ** two

    started = state[3 * _PER_K]
    rows, nxt, u_all, a1_all, a1_before_all = [], [], [], [], []
    hits = {name: 0 for name in PIDNN.GUARDS}
    per = [state[k * _PER_K:(k + 1) * _PER_K] for k in range(3)]
    y_all = [[e[m], e[n]] for m, n in OTHERS.tolist()]
    for k, (m, n) in enumerate(OTHERS.tolist()):
        s = per[k]
        W = [[s[2 * i], s[2 * i + 1]] for i in range(3)]
        a1, prev_in, prev_w3 = s[6], [s[7], s[8]], [s[9], s[10]]
        prev_y, u_prev, u_prev2, sign = [s[11], s[12]], s[13], s[14], [s[15], s[16]]
        eps = [e[k] - e[m], e[k] - e[n]]  # eqs. (14)-(15)
        x = [g * (v - eps_min) - 1.0 for v in eps]  # eq. (16)
        if clip_inputs:
            x = [ca.fmin(ca.fmax(v, -1.0), 1.0) for v in x]
        du = u_prev - u_prev2
        new_sign = []
        for j in range(2):
            dy = y_all[k][j] - prev_y[j]
            ok = ca.logic_and(ca.fabs(du) >= du_min, dy != 0.0)
            flipped = ca.if_else(dy * du > 0, 1.0, -1.0)
            new_sign.append(ca.if_else(ca.logic_and(started, ok), flipped, sign[j]))
            hits["du_small"] += ca.if_else(ca.logic_and(started, ca.logic_not(ok)), 1, 0)
        sign = new_sign
        p = eps[0] * sign[0] + eps[1] * sign[1]  # eq. (23)
        S, pinned = [0.0, 0.0], [0, 0]
        for j in range(2):  # S_j = sum_i w_i / w_ij, with the w_ij guard
            for i in range(3):
                w = W[i][j]
                small = ca.fabs(w) < w_min
                pinned[j] += ca.if_else(small, 1, 0)
                w = ca.if_else(small, ca.if_else(w < 0, -w_min, w_min), w)
                S[j] = S[j] + wo / w
        hits["w_small"] += pinned[0] + pinned[1]
        qv = p * (x[0] * x[0] + x[1] * x[1])  # eq. (31)
        A = eps[0] * Kj * S[0] + eps[1] * Kj * S[1]
        B = square(Kj * S[0]) + square(Kj * S[1])
        if learning:
            guard = ca.logic_or(ca.fabs(qv) < q_min, B == 0.0)
            eta = ca.if_else(guard, 0.0, -A / (B * qv))  # eq. (34)
            source = ca.if_else(guard, 1, 0)
            hits["q_small"] += ca.if_else(guard, 1, 0)
        else:
            eta, source = ca.SX(0.0), ca.SX(3)
        if clip_eta:
            over = ca.fabs(eta) > eta_max
            hits["eta_clipped"] += ca.if_else(over, 1, 0)
            eta = ca.if_else(over, ca.fmin(ca.fmax(eta, -eta_max), eta_max), eta)
            source = ca.if_else(over, 2, source)
        qeta = qv * eta
        d_eps = [Kj * S[0] * qeta, Kj * S[1] * qeta]  # eq. (33)
        a1_before = a1
        a1 = a1 + (W[0][0] * x[0] + W[0][1] * x[1])  # eqs. (17)-(18)
        a2 = W[1][0] * x[0] + W[1][1] * x[1]
        a3 = (W[2][0] * x[0] + W[2][1] * x[1]
              - prev_w3[0] * prev_in[0] - prev_w3[1] * prev_in[1])
        u = out_gain * (wo * a1 + wo * a2 + wo * a3)
        step = eta * p
        W_next = [[W[i][j] + step * wo * x[j] for j in range(2)] for i in range(3)]  # eq. (22)
        rows += [eta, p, qv, *S, *eps, *x, *d_eps, (A + 0.5 * B * qeta) * qeta,
                 0.5 * (square(eps[0]) + square(eps[1])), u, *pinned, source]
        nxt.append([*(W_next[i][j] for i in range(3) for j in range(2)), a1, *x,
                    W[2][0], W[2][1], *y_all[k], u, u_prev, *sign])
        u_all.append(u)
        a1_all.append(a1)
        a1_before_all.append(a1_before)
    return u_all, a1_all, a1_before_all, nxt, rows, hits


def sync2_step(measured_didt: bool, switching: bool, clip_inputs: bool, clip_eta: bool,
               learning: bool) -> ca.Function:
    """SYNC2: the SMC plus the PIDNNC on the joint errors, with its anti-windup."""
    n_state = 3 * _PER_K + 1
    state, ref = ca.SX.sym("state", 4 + n_state), ca.SX.sym("reference", 9)
    meas = ca.SX.sym("measurement", 9)
    q = ca.SX.sym("constants", len(SMC_CONSTANTS) + len(PIDNN_CONSTANTS))
    qs, qp = q[:len(SMC_CONSTANTS)], q[len(SMC_CONSTANTS):]
    v_track, smc_next = _smc(state[:4], ref, meas, qs, measured_didt, switching)
    N, v_max = qp[9], qs[8]
    e = [(ref[i] - meas[i]) / N for i in range(3)]  # joint errors
    u, a1, a1_before, nxt, row, hits = _pidnn(state[4:], e, qp, clip_inputs, clip_eta,
                                              learning)
    v_sync = ca.vertcat(*u) * N
    v = v_track + v_sync
    saturated = ca.fabs(v) > v_max
    any_sat = ca.logic_or(ca.logic_or(saturated[0], saturated[1]), saturated[2])
    wo = qp[8]
    for k in range(3):  # anti-windup: hold the integral that pushes into the saturation
        pushing = ca.sign((a1[k] - a1_before[k]) * wo) == ca.sign(v[k])
        hold = ca.logic_and(any_sat, ca.logic_and(saturated[k], pushing))
        nxt[k][6] = ca.if_else(hold, a1_before[k], a1[k])
    state_next = ca.vertcat(smc_next, *(ca.vertcat(*s) for s in nxt), 1)
    record = ca.vertcat(v_track, saturated, v_sync, *row,
                        *(hits[g] for g in PIDNN.GUARDS))
    return ca.Function("sync2_step", [state, ref, meas, q],
                       [_saturate(v, v_max), state_next, record], *_names())
