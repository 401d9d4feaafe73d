"""Is the motor model of eqs. (5)-(6) passive with Table 1's constants?

The stored energy E = 1/2 J w^2 + 1/2 La i^2 of one motor changes at
dE/dt = (Kt - Kb) i w - Ra i^2 - b w^2 + V i - w tau_L.  In SI units Kt and Kb are the same
constant of one motor; Table 1 gives Kt = 0.0302 N m/A and Kb = 0.0946 V s/rad, and then
the unforced part is indefinite: the model creates energy.  The rates below come from the
plant's own CasADi Functions (gradient of ``energy`` along ``rhs``), not from the formula.
"""

import dataclasses

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_analysis.analysis.smc import motor_power_balance
from rrr_analysis.dynamics import make_plant
from rrr_analysis.params import RobotParams

PAPER = RobotParams.paper()


def _with_motor(**changes):
    return dataclasses.replace(PAPER, motor=dataclasses.replace(PAPER.motor, **changes))


def _energy_rate(params):
    """dE/dt(x, u) of the decoupled plant (3 motors): grad E(x) . rhs(x, u), in W."""
    plant = make_plant("decoupled", params)
    x, u = ca.SX.sym("x", plant.nx), ca.SX.sym("u", plant.nu)
    rate = ca.dot(ca.gradient(plant.energy(x), x), plant.rhs(x, u))
    return plant, ca.Function("energy_rate", [x, u], [rate], ["x", "u"], ["dE_dt"])


def _state(plant, w, i):
    """All three motors at speed ``w`` (rad/s) and current ``i`` (A), angles zero."""
    x = np.zeros(plant.nx)
    for k in range(3):
        x[plant.state_index(f"omega_m{k + 1}")] = w[k] if np.ndim(w) else w
        x[plant.state_index(f"i{k + 1}")] = i[k] if np.ndim(i) else i
    return x


def _unforced_rate(rate, plant, w, i):
    return float(rate(_state(plant, w, i), np.zeros(plant.nu)))


def _rk4(plant, x, u, h):
    f = plant.evaluate_rhs
    k1 = f(x, u)
    k2 = f(x + h / 2 * k1, u)
    k3 = f(x + h / 2 * k2, u)
    k4 = f(x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_the_paper_motor_creates_energy_at_a_braking_state():
    plant, rate = _energy_rate(PAPER)
    m = PAPER.motor
    w, i = 10.0, -1.0  # rad/s, A: the current opposes the motion, no voltage, no load
    one_motor = (m.Kt - m.Kb) * i * w - m.Ra * i**2 - m.b * w**2
    assert one_motor == pytest.approx(0.32666, rel=1e-4)  # W
    assert _unforced_rate(rate, plant, w, i) == pytest.approx(3 * one_motor, rel=1e-12)
    assert _unforced_rate(rate, plant, w, i) > 0
    # the stored energy of a short unforced stretch of the trajectory does rise
    x0 = _state(plant, w, i)
    h = 1e-7  # s, well below the electrical time constant La / Ra = 0.25 ms
    E0 = float(plant.energy(x0))
    E1 = float(plant.energy(_rk4(plant, x0, np.zeros(plant.nu), h)))
    assert E1 > E0
    assert (E1 - E0) / h == pytest.approx(3 * one_motor, rel=1e-2)


def test_the_power_balance_of_the_plant_is_the_quadratic_form():
    plant, rate = _energy_rate(PAPER)
    Q = motor_power_balance(PAPER.motor)
    rng = np.random.default_rng(0)
    for _ in range(20):
        w, i = rng.normal(0, 20, 3), rng.normal(0, 2, 3)
        V, tau = rng.normal(0, 10, 3), rng.normal(0, 0.05, 3)
        x = _state(plant, w, i)
        got = float(rate(x, np.concatenate([V, tau])))
        want = sum(np.array([w[k], i[k]]) @ Q @ np.array([w[k], i[k]]) for k in range(3))
        want += V @ i - w @ tau
        assert got == pytest.approx(want, rel=1e-10, abs=1e-12)
    # and the Hessian of the unforced rate in (w1, i1) is 2 Q
    x, u = ca.SX.sym("x", plant.nx), ca.SX.sym("u", plant.nu)
    z = ca.vertcat(x[plant.state_index("omega_m1")], x[plant.state_index("i1")])
    H, _ = ca.hessian(rate(x, u), z)
    H = ca.Function("H", [x, u], [H])(np.zeros(plant.nx), np.zeros(plant.nu))
    assert_allclose(np.array(H), 2 * Q, rtol=1e-12)


def test_with_equal_constants_the_motor_is_passive():
    params = _with_motor(Kb=PAPER.motor.Kt)
    plant, rate = _energy_rate(params)
    assert np.all(np.linalg.eigvalsh(motor_power_balance(params.motor)) <= 0)
    rng = np.random.default_rng(1)
    scale = np.concatenate([np.full(3, 0.5), np.full(3, 50.0), np.full(3, 5.0)])
    for _ in range(2000):
        x = rng.normal(size=plant.nx) * scale
        assert float(rate(x, np.zeros(plant.nu))) <= 1e-12
        # with inputs: the stored energy rises by at most the supplied power V i - w tau
        V, tau = rng.normal(0, 10, 3), rng.normal(0, 0.05, 3)
        supplied = V @ x[6:9] - x[3:6] @ tau
        assert float(rate(x, np.concatenate([V, tau]))) <= supplied + 1e-9


# Kb = Kt + c * 2 sqrt(Ra b): indefinite iff |c| > 1; the last one is Table 1's Kb
_THRESHOLD = 2 * np.sqrt(PAPER.motor.Ra * PAPER.motor.b)


@pytest.mark.parametrize("Kb", [PAPER.motor.Kt + c * _THRESHOLD
                                for c in (0.0, 0.5, 0.95, -0.95, 1.05, -1.05, 3.0)]
                         + [PAPER.motor.Kb])
def test_the_indefiniteness_criterion_matches_an_energy_creating_state(Kb):
    params = _with_motor(Kb=Kb)
    m = params.motor
    plant, rate = _energy_rate(params)
    indefinite = (m.Kb - m.Kt) ** 2 / 4 > m.Ra * m.b
    lam, vec = np.linalg.eigh(motor_power_balance(m))
    assert (lam[-1] > 0) == indefinite
    # the most energy-creating direction (w, i), read off the plant's own Functions
    w, i = vec[:, -1] / np.max(np.abs(vec[:, -1]))
    best = _unforced_rate(rate, plant, w, i)
    assert best == pytest.approx(3 * lam[-1] * (w**2 + i**2), rel=1e-9, abs=1e-15)
    # no state creates more energy than that direction (a random search)
    rng = np.random.default_rng(2)
    ratio = []
    for _ in range(500):
        w_r, i_r = rng.normal(size=3), rng.normal(size=3)
        ratio.append(_unforced_rate(rate, plant, w_r, i_r) / (w_r @ w_r + i_r @ i_r))
    assert max(ratio) <= lam[-1] + 1e-12
    if indefinite:
        assert best > 0
    else:
        assert best <= 1e-15 and max(ratio) <= 1e-12
