"""Every check of LQRSettings, MPCSettings and NMPCSettings, with its whole message.

Written against the mutants of controllers/optimal_settings.py (the shared _positive,
_non_negative and _whole_numbers helpers and the three __post_init__): each refused value
is a constructor call whose whole error message is written out here by hand, and each
accepted edge value (0 where >= 0 is allowed, the smallest positive float where > 0, 1
where a whole number >= 1 is, every allowed choice) constructs.  The defaults are the
documented ones (the class docstrings).  Constructor calls only: milliseconds each.
"""

import pytest

from rrr_analysis.controllers.optimal_settings import (
    DENSE_ONLY,
    NLP_SOLVERS,
    QP_SOLVERS,
    SPARSE_ONLY,
    LQRSettings,
    MPCSettings,
    NMPCSettings,
)

NAN = float("nan")
TINY = 5e-324  # the smallest positive float: accepted where a value must be > 0


def _message(cls, **kwargs):
    with pytest.raises(ValueError) as exc:
        cls(**kwargs)
    return str(exc.value)


# --- defaults (the docstrings' values) ---------------------------------------------------

def test_lqr_defaults_are_the_documented_ones():
    s = LQRSettings()
    assert (s.q_angle, s.q_rate, s.q_current, s.q_integral, s.r_voltage, s.sync_weight) \
        == (1e6, 1.0, 0.0, 1e8, 1e-2, 1e6)
    assert s.anti_windup is True


def test_mpc_defaults_are_the_documented_ones():
    s = MPCSettings()
    assert (s.horizon, s.solver, s.terminal, s.max_iter) == (20, "daqp", "riccati", 200)
    assert s.current_limit is True and s.condensed is True and s.model_defect is True


def test_nmpc_defaults_are_the_documented_ones():
    s = NMPCSettings()
    assert (s.horizon, s.solver, s.max_iter, s.qp_solver) == (5, "sqpmethod", 50, "daqp")
    assert s.rti is True and s.model_substeps is None


def test_solver_lists_are_the_documented_ones():
    assert QP_SOLVERS == ("osqp", "qrqp", "hpipm", "daqp", "qpoases")
    assert NLP_SOLVERS == ("ipopt", "fatrop", "sqpmethod")
    assert NMPCSettings.QP_SOLVERS == ("daqp", "qpoases", "qrqp", "osqp")
    assert SPARSE_ONLY == ("hpipm",) and DENSE_ONLY == ("daqp", "qpoases", "qrqp")


# --- LQRSettings --------------------------------------------------------------------------

LQR_NON_NEGATIVE = ("q_rate", "q_current", "q_integral", "sync_weight")
LQR_POSITIVE = ("q_angle", "r_voltage")


@pytest.mark.parametrize("value, shown", [(-1.0, "-1.0"), (-TINY, "-5e-324"), (NAN, "nan"),
                                          (-3, "-3")])
@pytest.mark.parametrize("name", LQR_NON_NEGATIVE)
def test_lqr_refuses_a_negative_or_nan_weight_by_name(name, value, shown):
    assert _message(LQRSettings, **{name: value}) == f"LQR {name} = {shown}: must be >= 0"


@pytest.mark.parametrize("value, shown", [(0.0, "0.0"), (0, "0"), (-1e-3, "-0.001"),
                                          (NAN, "nan")])
@pytest.mark.parametrize("name", LQR_POSITIVE)
def test_lqr_refuses_a_q_angle_or_r_voltage_that_is_not_positive(name, value, shown):
    assert _message(LQRSettings, **{name: value}) == f"LQR {name} = {shown}: must be positive"


def test_lqr_names_every_negative_weight_in_one_message_in_field_order():
    assert _message(LQRSettings, q_rate=-1.0, q_current=-2.0, q_integral=-3.0,
                    sync_weight=-4.0) == ("LQR q_rate = -1.0, q_current = -2.0, "
                                          "q_integral = -3.0, sync_weight = -4.0: "
                                          "must be >= 0")
    assert _message(LQRSettings, q_current=-2.0, sync_weight=NAN) == (
        "LQR q_current = -2.0, sync_weight = nan: must be >= 0")


def test_lqr_names_both_non_positive_weights_in_one_message():
    assert _message(LQRSettings, q_angle=0.0, r_voltage=-1.0) == (
        "LQR q_angle = 0.0, r_voltage = -1.0: must be positive")
    assert _message(LQRSettings, r_voltage=0.0) == "LQR r_voltage = 0.0: must be positive"


def test_lqr_checks_the_non_negative_weights_before_the_positive_ones():
    assert _message(LQRSettings, q_rate=-1.0, q_angle=0.0) == "LQR q_rate = -1.0: must be >= 0"


@pytest.mark.parametrize("name", LQR_NON_NEGATIVE)
def test_lqr_accepts_a_zero_weight_where_non_negative(name):
    assert getattr(LQRSettings(**{name: 0.0}), name) == 0.0


@pytest.mark.parametrize("value", [TINY, 1e-300, 0.5, 1.0])
@pytest.mark.parametrize("name", LQR_POSITIVE)
def test_lqr_accepts_any_positive_q_angle_and_r_voltage(name, value):
    assert getattr(LQRSettings(**{name: value}), name) == value


def test_lqr_accepts_all_edges_at_once():
    s = LQRSettings(q_angle=TINY, q_rate=0.0, q_current=0.0, q_integral=0.0,
                    r_voltage=TINY, sync_weight=0.0)
    assert (s.q_angle, s.r_voltage, s.q_rate, s.q_integral) == (TINY, TINY, 0.0, 0.0)


# --- whole numbers (MPC and NMPC horizon and max_iter) ------------------------------------

NOT_WHOLE = [(0, "0"), (-1, "-1"), (1.5, "1.5"), (2.0, "2.0"), (NAN, "nan"), (True, "True"),
             (False, "False"), ("3", "'3'"), (None, "None")]


@pytest.mark.parametrize("value, shown", NOT_WHOLE)
@pytest.mark.parametrize("cls, prefix", [(MPCSettings, "MPC"), (NMPCSettings, "NMPC")])
@pytest.mark.parametrize("name", ["horizon", "max_iter"])
def test_horizon_and_max_iter_must_be_whole_numbers_from_one(cls, prefix, name, value,
                                                             shown):
    assert _message(cls, **{name: value}) == (
        f"{prefix} {name} = {shown}: must be a whole number >= 1")


@pytest.mark.parametrize("cls, prefix", [(MPCSettings, "MPC"), (NMPCSettings, "NMPC")])
def test_horizon_is_checked_before_max_iter(cls, prefix):
    assert _message(cls, horizon=0, max_iter=0) == (
        f"{prefix} horizon = 0: must be a whole number >= 1")


@pytest.mark.parametrize("value", [1, 2, 37])
@pytest.mark.parametrize("cls", [MPCSettings, NMPCSettings])
def test_horizon_and_max_iter_accept_whole_numbers_from_one(cls, value):
    s = cls(horizon=value, max_iter=value)
    assert (s.horizon, s.max_iter) == (value, value)


# --- MPCSettings --------------------------------------------------------------------------

@pytest.mark.parametrize("solver", ["gurobi", "DAQP", "", None])
def test_mpc_refuses_an_unknown_solver_with_the_choices(solver):
    assert _message(MPCSettings, solver=solver) == (
        f"MPC solver = {solver!r}: choose from osqp, qrqp, hpipm, daqp, qpoases")


@pytest.mark.parametrize("terminal", ["lqr", "Riccati", "", None])
def test_mpc_refuses_an_unknown_terminal_cost(terminal):
    assert _message(MPCSettings, terminal=terminal) == (
        f"MPC terminal = {terminal!r}: choose 'riccati' or 'none'")


@pytest.mark.parametrize("terminal", ["riccati", "none"])
def test_mpc_accepts_each_terminal_cost(terminal):
    assert MPCSettings(terminal=terminal).terminal == terminal


@pytest.mark.parametrize("value", [1, 0, "yes", None, 1.0])
@pytest.mark.parametrize("name", ["current_limit", "condensed", "model_defect"])
def test_mpc_refuses_a_flag_that_is_not_a_bool(name, value):
    assert _message(MPCSettings, **{name: value}) == (
        f"MPC {name} = {value!r}: must be true or false")


@pytest.mark.parametrize("value", [True, False])
@pytest.mark.parametrize("name", ["current_limit", "model_defect"])
def test_mpc_accepts_either_bool_for_the_flags(name, value):
    assert getattr(MPCSettings(**{name: value}), name) is value


def test_mpc_refuses_hpipm_on_the_condensed_qp():
    assert _message(MPCSettings, solver="hpipm", condensed=True) == (
        "MPC solver = 'hpipm' with condensed = true: hpipm takes the sparse QP "
        "(set condensed = false)")


@pytest.mark.parametrize("solver", ["daqp", "qpoases", "qrqp"])
def test_mpc_refuses_a_dense_solver_on_the_sparse_qp(solver):
    assert _message(MPCSettings, solver=solver, condensed=False) == (
        f"MPC solver = '{solver}' with condensed = false: {solver} is a dense solver and "
        "fails the sparse QP (set condensed = true)")


@pytest.mark.parametrize("solver, condensed", [
    ("osqp", True), ("osqp", False), ("hpipm", False),
    ("daqp", True), ("qpoases", True), ("qrqp", True)])
def test_mpc_accepts_each_solver_on_the_qp_form_it_takes(solver, condensed):
    s = MPCSettings(solver=solver, condensed=condensed)
    assert (s.solver, s.condensed) == (solver, condensed)


def test_mpc_checks_the_flag_type_before_the_solver_and_form():
    # condensed = 1 is not a bool, whatever the solver would make of it
    assert _message(MPCSettings, solver="hpipm", condensed=1) == (
        "MPC condensed = 1: must be true or false")


# --- NMPCSettings -------------------------------------------------------------------------

@pytest.mark.parametrize("solver", ["snopt", "IPOPT", "", None])
def test_nmpc_refuses_an_unknown_nlp_solver_with_the_choices(solver):
    assert _message(NMPCSettings, solver=solver) == (
        f"NMPC solver = {solver!r}: choose from ipopt, fatrop, sqpmethod")


@pytest.mark.parametrize("solver", ["ipopt", "fatrop", "sqpmethod"])
def test_nmpc_accepts_each_nlp_solver(solver):
    assert NMPCSettings(solver=solver).solver == solver


@pytest.mark.parametrize("qp_solver", ["hpipm", "OSQP", "", None])
def test_nmpc_refuses_an_unknown_qp_solver_with_the_choices(qp_solver):
    assert _message(NMPCSettings, qp_solver=qp_solver) == (
        f"NMPC qp_solver = {qp_solver!r}: choose from daqp, qpoases, qrqp, osqp")


@pytest.mark.parametrize("qp_solver", ["daqp", "qpoases", "qrqp", "osqp"])
def test_nmpc_accepts_each_qp_solver(qp_solver):
    assert NMPCSettings(qp_solver=qp_solver).qp_solver == qp_solver


@pytest.mark.parametrize("value, shown", NOT_WHOLE[:-1])  # None is allowed here
def test_nmpc_refuses_model_substeps_that_are_not_none_or_a_whole_number(value, shown):
    assert _message(NMPCSettings, model_substeps=value) == (
        f"NMPC model_substeps = {shown}: must be null or a whole number >= 1")


@pytest.mark.parametrize("value", [None, 1, 2, 14, 20])
def test_nmpc_accepts_model_substeps_none_or_from_one(value):
    assert NMPCSettings(model_substeps=value).model_substeps == value


def test_nmpc_checks_in_order_numbers_solver_qp_solver_substeps():
    bad = {"horizon": 0, "solver": "x", "qp_solver": "y", "model_substeps": 0}
    assert _message(NMPCSettings, **bad) == "NMPC horizon = 0: must be a whole number >= 1"
    del bad["horizon"]
    assert _message(NMPCSettings, **bad) == (
        "NMPC solver = 'x': choose from ipopt, fatrop, sqpmethod")
    del bad["solver"]
    assert _message(NMPCSettings, **bad) == (
        "NMPC qp_solver = 'y': choose from daqp, qpoases, qrqp, osqp")
