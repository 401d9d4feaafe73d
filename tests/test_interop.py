"""Interoperability with the scientific-Python ecosystem: results as pandas tables,
python-control time responses and matplotlib figures; the plant in control.interconnect."""

import subprocess
import sys

import control
import numpy as np
import pytest

import rrr_analysis as rrr


@pytest.fixture(scope="module")
def run():
    return rrr.simulate(1, "NONSYNC", duration_s=0.5)


def test_import_rrr_analysis_imports_no_pandas():
    """pandas is an optional extra: neither the package nor the modules of the results
    whose ``to_pandas`` imports it load it."""
    code = ("import sys, rrr_analysis, rrr_analysis.simulation, rrr_analysis.optimal.ocp, "
            "rrr_analysis.study.run; print('pandas' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_simulation_to_pandas_columns_are_the_arrays_with_units(run):
    df = run.to_pandas()
    n = len(run.t)
    assert len(df) == n == 51
    expected = {"t_s": run.t, "x_m": run.pose[:, 0], "y_m": run.pose[:, 1],
                "phi_rad": run.pose[:, 2], "x_ref_m": run.pose_ref[:, 0],
                "y_ref_m": run.pose_ref[:, 1], "phi_ref_rad": run.pose_ref[:, 2],
                "platform_error_mm": run.platform_error_m * 1e3}
    for k in range(3):
        j = k + 1
        expected.update({
            f"theta{j}_rad": run.theta[:, k], f"theta{j}_ref_rad": run.theta_ref[:, k],
            f"e{j}_rad": run.theta_ref[:, k] - run.theta[:, k],
            f"omega_m{j}_rad_s": run.omega_m[:, k], f"i{j}_A": run.current[:, k]})
    for name, values in expected.items():
        np.testing.assert_array_equal(df[name].to_numpy(), values, err_msg=name)
    for k in range(3):  # held per period: sample k's is the one applied from it on
        j = k + 1
        for name, a in ((f"V{j}_V", run.voltage), (f"tau_L{j}_Nm", run.disturbance)):
            np.testing.assert_array_equal(df[name].to_numpy()[:-1], a[:, k], err_msg=name)
            assert np.isnan(df[name].iloc[-1]), name
    held = {f"{p}{j}_{u}" for j in (1, 2, 3) for p, u in (("V", "V"), ("tau_L", "Nm"))}
    assert set(df.columns) == set(expected) | held
    assert not df.drop(columns=sorted(held)).isna().to_numpy().any()


def test_simulation_to_timeresponse_is_python_control_s(run):
    tr = run.to_timeresponse()
    n = len(run.t)
    assert isinstance(tr, control.TimeResponseData)
    np.testing.assert_array_equal(tr.time, run.t)
    assert tr.outputs.shape == (6, n) and tr.inputs.shape == (3, n)
    assert tr.states.shape == (9, n)
    assert tr.output_labels == ["theta1", "theta2", "theta3", "x", "y", "phi"]
    assert tr.input_labels == ["V1", "V2", "V3"]
    plant = rrr.make_plant("decoupled", rrr.RobotParams())
    assert tr.state_labels == list(plant.state_names)  # the plant's own names
    np.testing.assert_array_equal(tr.outputs[:3], run.theta.T)
    np.testing.assert_array_equal(tr.outputs[3:], run.pose.T)
    N = run.settings["gear_ratio"]
    np.testing.assert_array_equal(tr.states[:3], run.theta.T * N)  # motor angles
    np.testing.assert_array_equal(tr.states[3:6], run.omega_m.T)
    np.testing.assert_array_equal(tr.states[6:], run.current.T)
    np.testing.assert_array_equal(tr.inputs[:, :-1], run.voltage.T)
    assert np.isnan(tr.inputs[:, -1]).all()
    assert "1" in tr.title and "NONSYNC" in tr.title
    theirs, ours = tr.to_pandas(), run.to_pandas()
    assert len(theirs) == len(ours)
    np.testing.assert_array_equal(theirs["time"], ours["t_s"])
    np.testing.assert_array_equal(theirs["theta2"], ours["theta2_rad"])
    np.testing.assert_array_equal(theirs["V1"], ours["V1_V"])  # NaN included
    np.testing.assert_array_equal(theirs["i3"], ours["i3_A"])


@pytest.mark.parametrize("kind, ylabel, lines", [
    ("tracking", "joint angle (rad)", 6), ("errors", "tracking error (rad)", 3),
    ("voltages", "voltage (V)", 3), ("currents", "current (A)", 3)])
def test_simulation_plot_kinds(run, kind, ylabel, lines):
    from matplotlib.figure import Figure

    fig = run.plot(kind)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    assert ax.get_xlabel() == "t (s)" and ax.get_ylabel() == ylabel
    assert len(ax.lines) == lines
    np.testing.assert_array_equal(ax.lines[0].get_xdata(), run.t)
    if kind == "tracking":  # measured then reference, joint by joint
        np.testing.assert_array_equal(ax.lines[0].get_ydata(), run.theta[:, 0])
        np.testing.assert_array_equal(ax.lines[1].get_ydata(), run.theta_ref[:, 0])


def test_simulation_plot_on_given_axes_and_pyplot_untouched(run):
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    before = plt.get_fignums()
    run.plot("errors")
    assert plt.get_fignums() == before
    fig = Figure()
    ax1, ax2 = fig.subplots(1, 2)
    assert run.plot("currents", ax=ax2) is fig
    assert len(ax2.lines) == 3 and len(ax1.lines) == 0


def test_simulation_plot_unknown_kind_is_named(run):
    with pytest.raises(ValueError, match=r"'phase'.*'tracking', 'errors', 'voltages', "
                                         r"'currents'"):
        run.plot("phase")


def test_ocp_to_pandas_columns_are_the_solution_s_arrays():
    from rrr_analysis.optimal import best_tracking

    sol = best_tracking(rrr.get_scenario(1).replace(duration_s=0.3))
    df = sol.to_pandas()
    assert len(df) == len(sol.t) == 31
    np.testing.assert_array_equal(df["t_s"], sol.t)
    for i, name in enumerate(("x_m", "y_m", "phi_rad")):
        np.testing.assert_array_equal(df[name], sol.pose[:, i])
    units = {"theta_m": "rad", "omega_m": "rad_s", "i": "A"}
    for j, name in enumerate(sol.plant.state_names):  # theta_m1 .. i3
        unit = units[name.rstrip("123")]
        np.testing.assert_array_equal(df[f"{name}_{unit}"], sol.state[:, j], err_msg=name)
    for k in range(3):
        np.testing.assert_array_equal(df[f"V{k + 1}_V"].to_numpy()[:-1], sol.voltage[:, k])
        assert np.isnan(df[f"V{k + 1}_V"].iloc[-1])
    assert df.shape[1] == 1 + 3 + 3 + 9


SMALL_STUDY = """
[study]
name = "tiny"
case = "1"
laws = ["NONSYNC"]
design = "random"
n = 2
seed = 5
chunk_size = 2
metrics = ["rms_platform_error_mm"]
[study.overrides]
duration_s = 0.3
[vary."mismatch.Kb"]
distribution = "uniform"
low = 0.95
high = 1.03
"""


def test_study_to_pandas_is_a_copy_of_the_runs_table():
    pytest.importorskip("pandas")
    from rrr_analysis.study import Study, run_study

    res = run_study(Study.from_toml(SMALL_STUDY), workers=0, progress=False)
    df = res.to_pandas()
    assert df.equals(res.runs) and len(df) == 2
    assert df is not res.runs
    df.iloc[0, 0] = None  # changing the copy leaves the result's table alone
    assert not df.equals(res.runs)


def test_the_plant_closes_a_loop_with_python_control_s_own_tools():
    """Plant.nlsys()'s signal names (V1..3, tau_L1..3 in; theta1..3, omega_m1..3, ... out)
    connect by name in control.interconnect with a proportional-derivative law on the joint
    errors, V = Kp (r - theta) - Kd omega_m / N; input_output_response over 0.2 s agrees
    with the closed loop integrated exactly (matrix exponential of the motors' own
    matrices, eqs. (5)-(6)) to 1e-8 rad and 1e-7 V."""
    import scipy.linalg as sla

    from rrr_analysis.dynamics import motor_matrices

    params = rrr.RobotParams()
    plant = rrr.make_plant("decoupled", params)
    N, I3 = plant.gear_ratio, np.eye(3)
    Kp, Kd = 20.0, 1.0  # V/rad, V s/rad
    pd = control.ss(np.zeros((0, 0)), np.zeros((0, 9)), np.zeros((3, 0)),
                    np.hstack([Kp * I3, -Kp * I3, -Kd / N * I3]),
                    inputs=["r1", "r2", "r3", "theta1", "theta2", "theta3",
                            "omega_m1", "omega_m2", "omega_m3"],
                    outputs=["V1", "V2", "V3"], name="pd")
    loop = control.interconnect(
        [plant.nlsys(), pd], inplist=["r1", "r2", "r3", "tau_L1", "tau_L2", "tau_L3"],
        outlist=["theta1", "theta2", "theta3", "V1", "V2", "V3"], name="loop",
        ignore_outputs=[f"{s}{j}" for s in ("theta_m", "i") for j in (1, 2, 3)])
    assert loop.ninputs == 6 and loop.noutputs == 6 and loop.nstates == 9
    r = np.array([0.1, -0.05, 0.2])  # rad, a step from rest at zero
    t = np.linspace(0.0, 0.2, 201)
    U = np.concatenate([r, np.zeros(3)])[:, None] * np.ones_like(t)
    resp = control.input_output_response(loop, t, U, X0=np.zeros(9),
                                         solve_ivp_method="LSODA",
                                         solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    assert resp.success
    # reference: the motors' matrices, states grouped (theta_m1..3, omega_m1..3, i1..3)
    Am, Bm = motor_matrices(params.motor)
    A, Bv = np.kron(Am, I3), np.kron(Bm, I3)[:, :3]
    Ct = np.hstack([I3 / N, np.zeros((3, 6))])
    Cw = np.hstack([np.zeros((3, 3)), I3, np.zeros((3, 3))])
    M = np.zeros((10, 10))
    M[:9, :9] = A - Bv @ (Kp * Ct + Kd / N * Cw)
    M[:9, 9] = Bv @ (Kp * r)
    X = np.array([sla.expm(M * tk)[:9, 9] for tk in t])  # from x0 = 0
    theta = X[:, :3] / N
    V = Kp * (r - theta) - Kd / N * X[:, 3:6]
    np.testing.assert_allclose(resp.outputs[:3].T, theta, rtol=0, atol=1e-8)
    np.testing.assert_allclose(resp.outputs[3:].T, V, rtol=0, atol=1e-7)
    assert np.abs(theta[-1] - r).max() < 0.1 * np.abs(r).max()  # it did track the step


def test_timeresponse_motor_angles_carry_the_gear_ratio():
    """On the multibody plant (N = 130) the state theta_m is N times the joint angle."""
    r = rrr.simulate(rrr.get_scenario(1).replace(duration_s=0.1, plant="multibody"),
                     "NONSYNC")
    tr = r.to_timeresponse()
    assert r.settings["gear_ratio"] == 130.0 and tr.sysname == "multibody"
    np.testing.assert_allclose(tr.states[:3], 130.0 * r.theta.T, rtol=1e-15)
    np.testing.assert_array_equal(tr.outputs[:3], r.theta.T)


def test_ocp_result_has_the_shape_of_a_simulation_result():
    """OCPResult: plot(kind) and to_timeresponse() as SimulationResult has them, through
    the playback (which reproduces the prediction)."""
    from rrr_analysis.optimal import best_tracking

    sol = best_tracking(rrr.get_scenario(1).replace(duration_s=0.3))
    resp = sol.to_timeresponse()
    np.testing.assert_allclose(resp.time, sol.t)
    # the played-back voltages are the solution's, held over each interval
    np.testing.assert_allclose(resp.inputs[:3, :-1], sol.voltage.T, atol=1e-12)
    assert list(resp.input_labels[:3]) == ["V1", "V2", "V3"]
    fig = sol.plot("errors")
    assert [line.get_label() for line in fig.axes[0].lines] == ["e1", "e2", "e3"]
    assert len(sol.plot().axes) == 3  # the solution against its limits
    with pytest.raises(ValueError, match="plot kind 'bode'"):
        sol.plot("bode")


def test_study_result_plots_its_figures_and_names_what_it_cannot_draw():
    pytest.importorskip("pandas")
    from rrr_analysis.study import Study, run_study

    res = run_study(Study.from_toml(SMALL_STUDY), workers=0, progress=False)
    fig = res.plot()
    # the study's metric (the only one it records) per law, and the success rates
    assert [ax.get_ylabel() for ax in fig.axes] == ["RMS platform error (mm)",
                                                    "success rate (%)"]
    with pytest.raises(ValueError, match="needs a grid design"):
        res.plot("stability")
    with pytest.raises(ValueError, match="law 'SYNC9'"):
        res.plot("stability", law="SYNC9")
    with pytest.raises(ValueError, match="plot kind 'map'"):
        res.plot("map")
