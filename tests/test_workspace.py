import json

import numpy as np
import pytest
from matplotlib.figure import Figure
from numpy.testing import assert_allclose

from rrr_analysis import kinematics as kin
from rrr_analysis import workspace as ws
from rrr_analysis.cli import workspace_main
from rrr_analysis.errors import TrajectoryError
from rrr_analysis.params import RobotParams
from rrr_analysis.scenarios import paper_trajectory, reference_circle

PAPER = RobotParams.paper()


def _annulus_distance(pose):
    """Exact distance to the boundary of the intersection of the three reach annuli."""
    g = PAPER.geometry
    c, s = np.cos(pose[2]), np.sin(pose[2])
    R = np.array([[c, -s], [s, c]])
    d = []
    for i in range(3):
        r = np.linalg.norm(pose[:2] - (g.base_array[i] - R @ g.platform_array[i]))
        d += [g.link1[i] + g.link2[i] - r, r - abs(g.link1[i] - g.link2[i])]
    return min(d)


def test_reachable_region_is_the_intersection_of_annuli():
    m = ws.fixed_orientation_map(resolution=120)
    X, Y = np.meshgrid(m.x_m, m.y_m)
    exact = np.array([_annulus_distance([x, y, 0.0]) for x, y in zip(X.ravel(), Y.ravel(),
                                                                      strict=True)])
    assert_allclose(m.reach_margin_m.ravel() >= 0, exact >= 0)
    # area against a fine Monte Carlo estimate of the same region
    rng = np.random.default_rng(0)
    x0, x1, y0, y1 = ws.default_bounds()
    pts = np.column_stack([rng.uniform(x0, x1, 200_000), rng.uniform(y0, y1, 200_000),
                           np.zeros(200_000)])
    km = kin.model(PAPER)
    inside = km.evaluate(km.reach, pts)[0].min(axis=1) >= 0
    mc_area = inside.mean() * (x1 - x0) * (y1 - y0)
    assert m.reachable_area_m2 == pytest.approx(mc_area, rel=0.03)
    # the measures are NaN exactly where unreachable, finite elsewhere
    assert np.all(np.isnan(m.condition_number[~m.reachable]))
    assert np.all(np.isfinite(m.det_A_normalized[m.reachable]))


def test_map_contains_a_type_II_locus_with_det_A_changing_sign():
    m = ws.fixed_orientation_map(resolution=150)
    d = m.det_A_normalized[m.reachable]
    assert d.min() < 0 < d.max()


def test_type_I_distance_is_the_annulus_distance():
    poses = np.array([[0.5, 0.35, 0.0], [0.45, 0.3, 0.1], [0.55, 0.42, -0.1], [0.1, 0.3, 0.0]])
    d1, _ = ws.distance_to_singularity(poses)
    exact = np.array([_annulus_distance(p) for p in poses])
    assert np.all(exact > 0)
    assert_allclose(d1, exact, rtol=1e-5, atol=2e-7)


def test_type_II_distance_matches_a_dense_grid_contour():
    pose = np.array([0.35, -0.1, 0.0])
    _, d2 = ws.distance_to_singularity(pose[None])
    m = ws.fixed_orientation_map(resolution=700, bounds=(0.0, 0.6, -0.3, 0.3))
    fig = Figure()
    cs = fig.add_subplot().contour(m.x_m, m.y_m, np.ma.masked_invalid(m.det_A_normalized),
                                   levels=[0.0])
    pts = np.vstack([p for p in cs.allsegs[0] if len(p)])
    dense = np.min(np.linalg.norm(pts - pose[:2], axis=1))
    assert d2[0] == pytest.approx(dense, abs=2e-3)


def test_paper_trajectory_check():
    t, poses = paper_trajectory()
    c = ws.check_trajectory(t, poses)
    assert c.ok and c.samples == 601
    m = kin.singularity_measures(poses)
    assert c.min_abs_det_A_normalized == pytest.approx(np.abs(m.det_A_normalized).min())
    assert c.max_condition_number == pytest.approx(m.condition_number.max())
    exact = min(_annulus_distance(p) for p in poses)
    assert c.min_distance_type_I_m == pytest.approx(exact, rel=2e-3)
    assert c.min_distance_m == min(c.min_distance_type_I_m, c.min_distance_type_II_m)


def test_trajectory_leaving_the_workspace_is_reported():
    t = np.linspace(0, 1, 50)
    poses = np.column_stack([0.5 + 0.8 * t, np.full(50, 0.35), np.zeros(50)])
    c = ws.check_trajectory(t, poses)
    assert not c.inside_workspace and not c.ok
    first = t[np.argmax([_annulus_distance(p) < 0 for p in poses])]
    assert c.first_outside_time_s == pytest.approx(first)


def test_trajectory_crossing_type_II_is_reported():
    m = ws.fixed_orientation_map(resolution=150)
    # walk along a row of the map through a sign change of det A inside the workspace
    for iy in range(len(m.y_m)):
        row = m.det_A_normalized[iy]
        ok = np.isfinite(row[:-1]) & np.isfinite(row[1:]) & (np.sign(row[:-1]) != np.sign(row[1:]))
        if ok.any():
            ix = int(np.argmax(ok))
            break
    x = np.linspace(m.x_m[ix] - 0.002, m.x_m[ix + 1] + 0.002, 7)
    poses = np.column_stack([x, np.full(7, m.y_m[iy]), np.zeros(7)])
    c = ws.check_trajectory(np.arange(7.0), poses)
    assert c.crosses_singularity and not c.ok


def test_orientation_workspace():
    o = ws.orientation_workspace(resolution=40, n_phi=72)
    km = kin.model(PAPER)
    iy, ix = 20, 20
    poses = np.column_stack([np.full(72, o.x_m[ix]), np.full(72, o.y_m[iy]), o.phi_rad])
    expected = km.evaluate(km.reach, poses)[0].min(axis=1) >= 0
    assert_allclose(o.reachable[iy, ix], expected)
    assert o.range_rad[iy, ix] == pytest.approx(expected.sum() * 2 * np.pi / 72)
    s = o.summary()
    assert 0 < s["all_orientations_area_m2"] < s["any_orientation_area_m2"]


def test_npz_round_trip(tmp_path):
    m = ws.fixed_orientation_map(resolution=30)
    m.to_npz(tmp_path / "m.npz")
    back = ws.WorkspaceMap.from_npz(tmp_path / "m.npz")
    assert_allclose(back.condition_number, m.condition_number)
    assert back.mode == m.mode


def _write(tmp_path, text):
    p = tmp_path / "traj.csv"
    p.write_text(text)
    return p


def test_csv_trajectory(tmp_path):
    t = np.linspace(0, 6, 61)
    poses = reference_circle(t)[0]
    body = "t,x,y,phi\n" + "\n".join(",".join(f"{v:.12g}" for v in (tt, *p))
                                     for tt, p in zip(t, poses, strict=True))
    tt, pp = ws.load_trajectory_csv(_write(tmp_path, body))
    assert_allclose(pp, poses, atol=1e-11)


@pytest.mark.parametrize("text, fragment", [
    ("t,x,y\n0,1,2\n", "header"),
    ("0,0.5,0.35\n", "row 1"),
    ("0,0.5,0.35,0\n1,0.5,abc,0\n", "row 2"),
    ("1,0.5,0.35,0\n0,0.5,0.35,0\n", "time decreases"),
    ("", "no trajectory samples"),
])
def test_bad_csv(tmp_path, text, fragment):
    with pytest.raises(TrajectoryError, match=fragment):
        ws.load_trajectory_csv(_write(tmp_path, text))


def test_cli_check_trajectory(tmp_path, capsys):
    out = tmp_path / "ws"
    rc = workspace_main(["--check-trajectory", "--resolution", "80",
                         "--orientation-resolution", "20", "--n-phi", "36", "--out", str(out)])
    assert rc == 0
    for name in ("workspace.png", "workspace.pdf", "dexterity.png", "dexterity.pdf",
                 "orientation_workspace.png", "workspace_map.npz", "summary.json",
                 "trajectory_check.json"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trajectory_check"]["ok"] is True
    assert summary["workspace"]["reachable_area_m2"] > 0.5
    assert "distance to nearest singular pose" in capsys.readouterr().out


def test_cli_exit_status_for_a_bad_trajectory(tmp_path):
    path = _write(tmp_path, "0,0.5,0.35,0\n1,1.5,0.35,0\n")
    rc = workspace_main(["--check-trajectory", str(path), "--resolution", "40",
                         "--orientation-resolution", "0", "--out", str(tmp_path / "o"),
                         "--quiet"])
    assert rc == 1


@pytest.mark.parametrize("args", [["--check-trajectory", "missing.csv"],
                                  ["--config", "missing.toml"],
                                  ["--resolution", "1"]])
def test_cli_bad_arguments(tmp_path, capsys, args):
    out = tmp_path / "o"
    assert workspace_main([*args, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rrr-workspace: error:") and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_cli_bad_mode():
    with pytest.raises(SystemExit) as e:
        workspace_main(["--mode", "1,2,1"])
    assert e.value.code == 2
