import dataclasses
import json

import matplotlib.image as plt_image
import numpy as np
import pytest
from matplotlib.figure import Figure
from numpy.testing import assert_allclose

from rrr_analysis import kinematics as kin
from rrr_analysis import workspace as ws
from rrr_analysis.cli import workspace_main
from rrr_analysis.errors import EmptyWorkspaceError, TrajectoryError
from rrr_analysis.params import Geometry, RobotParams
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
    inside = km.evaluate(km.reach, pose=pts)["margin"].min(axis=1) >= 0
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


def test_maps_are_evaluated_in_chunks_of_the_kinematics_setting(monkeypatch):
    whole = ws.fixed_orientation_map(resolution=10)
    rows, mapped = [], kin.batch.BatchEvaluator.mapped

    def spy(self, f, n):  # one call per chunk
        rows.append(n)
        return mapped(self, f, n)

    monkeypatch.setattr(kin.batch.BatchEvaluator, "mapped", spy)
    monkeypatch.setattr(kin, "CHUNK", 16)
    chunked = ws.fixed_orientation_map(resolution=10)
    # 100 poses in blocks of 4 CHUNK = 64 rows (64 + 36), each block in chunks of 16
    assert rows == [16, 16, 16, 16, 16, 16, 4]
    for name in ("reach_margin_m", "det_A_normalized", "det_B_normalized", "condition_number"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name))


def test_orientation_workspace():
    o = ws.orientation_workspace(resolution=40, n_phi=72)
    km = kin.model(PAPER)
    iy, ix = 20, 20
    poses = np.column_stack([np.full(72, o.x_m[ix]), np.full(72, o.y_m[iy]), o.phi_rad])
    expected = km.evaluate(km.reach, pose=poses)["margin"].min(axis=1) >= 0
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
    ("1,0.5,0.35,0\n0,0.5,0.35,0\n", "line 2 .*column t = '0': time does not increase"),
    ("0,0.5,0.35,0\n0,0.5,0.36,0\n", "line 2 .*column t = '0': time does not increase"),
    ("", "0 trajectory samples: need at least 2"),
    ("t,x,y,phi\n0,0.5,0.35,0\n", "1 trajectory samples: need at least 2"),
    ("0,0.5,0.35,0\n1,0.5,nan,0\n", r"line 2 \(data row 2\), column y = 'nan': not a finite"),
    ("t,x,y,phi\n0,0.5,0.35,0\n1,0.5,0.35,-inf\n",
     r"line 3 \(data row 2\), column phi = '-inf': not a finite"),
    ("inf,0.5,0.35,0\n1,0.5,0.35,0\n", r"line 1 \(data row 1\), column t = 'inf'"),
    ("0,0.5,0.35,0\n\n1,0.5,,0\n", r"line 3 \(data row 2\), column y = '': not a number"),
])
def test_bad_csv(tmp_path, text, fragment):
    path = _write(tmp_path, text)
    with pytest.raises(TrajectoryError, match=fragment) as e:
        ws.load_trajectory_csv(path)
    assert str(path) in str(e.value)


def test_csv_that_is_not_utf8(tmp_path):
    path = tmp_path / "latin1.csv"
    text = "t,x,y,phi\n0,0.5,0.35,0\n1,0.5,0.35,0 # caf\u00e9\n"
    path.write_bytes(text.encode("latin-1"))
    offset = text.index("\u00e9")
    with pytest.raises(TrajectoryError, match=rf"not UTF-8 text: byte b'\\xe9' at byte offset "
                                              rf"{offset} \(line 3\)") as e:
        ws.load_trajectory_csv(path)
    assert str(path) in str(e.value)


def test_csv_with_a_byte_order_mark(tmp_path):
    path = tmp_path / "bom.csv"
    path.write_bytes("t,x,y,phi\n0,0.5,0.35,0\n1,0.5,0.36,0\n".encode("utf-8-sig"))
    t, poses = ws.load_trajectory_csv(path)
    assert_allclose(t, [0, 1])
    assert_allclose(poses[:, 1], [0.35, 0.36])


def test_cli_check_trajectory(tmp_path, capsys):
    out = tmp_path / "ws"
    rc = workspace_main(["--check-trajectory", "--resolution", "80",
                         "--orientation-resolution", "20", "--n-phi", "36", "--out", str(out)])
    assert rc == 0
    for name in ("workspace", "dexterity", "orientation_workspace"):
        img = plt_image.imread(out / f"{name}.png")
        assert min(img.shape[:2]) > 100 and np.ptp(img[..., :3]) > 0.5, name  # a drawing
    for name in ("workspace.pdf", "dexterity.pdf"):
        assert (out / name).read_bytes().startswith(b"%PDF"), name
    summary = json.loads((out / "workspace_summary.json").read_text())
    # the check is that of the paper's trajectory, in the summary and in its own file
    expected = ws.check_trajectory(*paper_trajectory()).to_dict()
    for got in (summary["trajectory_check"],
                json.loads((out / "trajectory_check.json").read_text())):
        assert got.keys() == expected.keys()
        for key, value in expected.items():
            assert got[key] == (pytest.approx(value) if isinstance(value, float) else value), key
    assert expected["ok"] is True
    # the reachable area: the map's grid points inside all three annuli times the cell area
    m = np.load(out / "workspace_map.npz")
    x, y = m["x_m"], m["y_m"]
    assert (len(x), len(y)) == (80, 80)
    inside = sum(_annulus_distance(np.array([xi, yi, 0.0])) >= 0 for xi in x for yi in y)
    cell = (x[1] - x[0]) * (y[1] - y[0])
    assert summary["workspace"]["reachable_area_m2"] == pytest.approx(inside * cell, rel=1e-9)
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


# -- distance to singularities on the paper's circle, against an independent computation --

def _dense_type_II_points(box, h=5e-4, arc_step=1e-5):
    """Points of the type II locus by brute force: nodes of an h-grid next to a sign change
    of det A between reachable neighbours, and samples of the reach circles (the boundary
    of the reachable set) next to a sign change along them.  Within about h of the locus."""
    km = kin.model(PAPER)
    mode = np.array([1.0, 1.0, 1.0])
    x = np.arange(box[0], box[1], h)
    y = np.arange(box[2], box[3], h)
    X, Y = np.meshgrid(x, y)
    grid = km.evaluate(km.det_A_margin, pose=np.column_stack([X.ravel(), Y.ravel(),
                                                              np.zeros(X.size)]), mode=mode)
    r = (grid["margin"].min(axis=1) >= 0).reshape(X.shape)
    dA = grid["det_A_n"][:, 0].reshape(X.shape)
    hit = np.zeros_like(r)
    for a, b in (((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
                 ((slice(1, None), slice(None)), (slice(None, -1), slice(None)))):
        flip = r[a] & r[b] & (np.sign(dA[a]) != np.sign(dA[b]))
        hit[a] |= flip
        hit[b] |= flip
    pts = [np.column_stack([X[hit], Y[hit]])]
    g = PAPER.geometry
    for i in range(3):
        centre = g.base_array[i] - g.platform_array[i]  # phi = 0
        for radius in (abs(g.link1[i] - g.link2[i]), g.link1[i] + g.link2[i]):
            ang = np.arange(0, 2 * np.pi, arc_step / radius)
            q = centre + radius * np.column_stack([np.cos(ang), np.sin(ang)])
            q = q[(q[:, 0] > box[0]) & (q[:, 0] < box[1]) & (q[:, 1] > box[2])
                  & (q[:, 1] < box[3])]
            if len(q) < 2:
                continue
            # on the boundary: inside the other two annuli
            on = np.array([_annulus_distance([*p, 0.0]) for p in q]) > -1e-12
            qd = km.evaluate(km.det_A_margin, pose=np.column_stack([q, np.zeros(len(q))]),
                             mode=mode)["det_A_n"]
            flip = on[1:] & on[:-1] & (np.sign(qd[1:, 0]) != np.sign(qd[:-1, 0]))
            pts.append(q[1:][flip])
    return np.vstack(pts)


def test_distances_on_the_paper_circle_match_an_independent_dense_computation():
    t, poses = paper_trajectory()
    c = ws.check_trajectory(t, poses)
    # type I: the distance to the boundary of the annuli, exactly
    assert c.min_distance_type_I_m == pytest.approx(min(_annulus_distance(p) for p in poses),
                                                    abs=1e-9)
    assert c.min_distance_type_I_m == pytest.approx(0.0860, abs=5e-4)
    # type II: every locus point within 170 mm of the circle, brute force
    box = (0.47 - 0.17, 0.53 + 0.17, 0.32 - 0.17, 0.38 + 0.17)
    pts = _dense_type_II_points(box)
    dense = np.min(np.linalg.norm(poses[:, None, :2] - pts[None], axis=2))
    assert dense < 0.16
    assert c.min_distance_type_II_m == pytest.approx(dense, abs=1e-3)
    # the nearest type II pose lies where the locus meets the boundary in a sliver
    # narrower than 5 mm, which 90 rays with a 5 mm step jumped over (159 mm)
    assert c.min_distance_type_II_m <= 0.1544
    assert c.min_distance_m == pytest.approx(c.min_distance_type_I_m)


@pytest.mark.parametrize("kwargs", [
    {"grid_step_m": 0.04, "refinements": 0},  # the boundary samples alone
    {"boundary_step_m": 1.0},  # 8 boundary samples per circle: the clipped grid edges alone
])
def test_each_search_finds_the_sliver_on_its_own(kwargs):
    pose = paper_trajectory()[1][90]
    exact = ws.distance_to_singularity(pose)[1][0]
    assert exact < 0.1544
    assert ws.distance_to_singularity(pose, **kwargs)[1][0] == pytest.approx(exact, abs=1e-4)


def test_an_edge_leaving_the_workspace_is_clipped_at_the_boundary():
    # x = 0.63: det A changes sign at y ~ 0.5105, the hole of chain 3 starts at y ~ 0.5145
    from rrr_analysis.singular_distance import _Locus

    km = kin.model(PAPER)
    locus = _Locus(km, np.array([1.0, 1.0, 1.0]), PAPER, 0.0)
    a, b = np.array([[0.63, 0.509]]), np.array([[0.63, 0.516]])
    ends = (locus.measure(a), locus.measure(b))
    assert ends[0][0][0] > 0 > ends[1][0][0]
    rows, p_in, p_out = locus.line_brackets(a, b, ends)
    assert list(rows) == [0]
    assert_allclose(p_in, a)
    assert abs(_annulus_distance([*p_out[0], 0.0])) < 1e-12
    assert locus.measure(p_out)[1][0] * ends[0][1][0] < 0


def test_type_II_distance_is_never_below_the_locus():
    """The result is an upper bound: the dense nodes cannot be nearer by more than h."""
    poses = np.array([[0.5, 0.35, 0.0], [0.52, 0.37, 0.0], [0.35, -0.1, 0.0]])
    _, d2 = ws.distance_to_singularity(poses)
    pts = _dense_type_II_points((0.0, 0.8, -0.25, 0.7), h=1e-3, arc_step=5e-5)
    dense = np.min(np.linalg.norm(poses[:, None, :2] - pts[None], axis=2), axis=1)
    assert_allclose(d2, dense, atol=1.5e-3)


def test_distance_is_undefined_outside_the_workspace():
    d1, d2 = ws.distance_to_singularity([[0.5, 0.35, 0.0], [3.0, 0.35, 0.0]])
    assert np.isfinite(d1[0]) and np.isfinite(d2[0])
    assert np.isnan(d1[1]) and np.isnan(d2[1])


def test_unreachable_trajectory_reports_no_distance_and_valid_json(tmp_path):
    t, poses = paper_trajectory()
    far = poses + [2.0, 0.0, 0.0]
    c = ws.check_trajectory(t, far)
    assert not c.inside_workspace and not c.ok
    for name in ("min_distance_m", "min_distance_type_I_m", "min_distance_type_II_m",
                 "min_distance_time_s", "min_abs_det_A_normalized",
                 "min_abs_det_B_normalized", "max_condition_number"):
        assert getattr(c, name) is None, name
    d = json.loads(c.to_json(tmp_path / "c.json"))
    assert d["min_distance_type_II_m"] is None and d["ok"] is False
    json.dumps(c.to_dict(), allow_nan=False)
    assert "0.00 mm" not in c.distances_text() and "undefined" in c.distances_text()


def test_partly_reachable_trajectory_measures_the_reachable_samples(tmp_path):
    path = _write(tmp_path, "0,0.5,0.35,0\n1,1.5,0.35,0\n")
    c = ws.check_trajectory(*ws.load_trajectory_csv(path))
    assert not c.inside_workspace and c.first_outside_time_s == 1.0
    assert c.min_distance_type_I_m == pytest.approx(_annulus_distance([0.5, 0.35, 0.0]))
    assert c.min_distance_type_II_m > 0.1 and c.min_distance_time_s == 0.0
    json.dumps(c.to_dict(), allow_nan=False)


def test_json_never_holds_nan_or_infinity():
    t, poses = paper_trajectory()
    c = ws.check_trajectory(t[:5], poses[:5])
    odd = dataclasses.replace(c, min_distance_type_II_m=float("inf"),
                              max_condition_number=float("nan"))
    d = json.loads(odd.to_json())
    assert d["min_distance_type_II_m"] is None and d["max_condition_number"] is None
    assert "none near" in odd.distances_text()


# -- the singularity tolerance: a touch of either determinant counts ----------------------

def _bisect(f, lo, hi, n=60):
    """The last point of [lo, hi] (scalars) where f is True, f(lo) True and f(hi) False."""
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) else (lo, mid)
    return lo


def _out_and_back(p0, p1, n=21):
    s = np.concatenate([np.linspace(0, 1, n), np.linspace(1, 0, n)[1:]])
    return np.arange(len(s), dtype=float), p0 + s[:, None] * (p1 - p0)


def test_a_trajectory_touching_only_a_type_I_singularity_is_singular():
    # towards the outer boundary of chain 1, stopping just inside it: det B ~ 0, det A not
    g = PAPER.geometry
    centre = g.base_array[0] - g.platform_array[0]
    u = np.array([0.5, 0.35]) - centre
    u /= np.linalg.norm(u)
    p0 = np.array([*(centre + 0.5 * u), 0.0])

    def pose(r):
        return np.array([*(centre + r * u), 0.0])

    r_edge = _bisect(lambda r: _annulus_distance(pose(r)) >= 0, 0.5, 1.2)
    t, poses = _out_and_back(p0, pose(r_edge))
    m = kin.singularity_measures(poses)
    assert abs(m.det_B_normalized[20]) < 1e-3 < np.min(np.abs(m.det_A_normalized))
    c = ws.check_trajectory(t, poses)
    assert c.inside_workspace and c.crosses_singularity and not c.ok
    assert c.first_singular_time_s == t[20]
    assert c.min_abs_det_A_normalized > c.tolerance > c.min_abs_det_B_normalized


def test_a_trajectory_touching_only_a_type_II_singularity_is_singular():
    # towards a type II point, stopping on the near side: |det A| < tol without a sign change
    m = ws.fixed_orientation_map(resolution=150)
    d = m.det_A_normalized
    flip = (np.isfinite(d[:, :-1]) & np.isfinite(d[:, 1:])
            & (np.sign(d[:, :-1]) != np.sign(d[:, 1:])))
    iy, ix = np.argwhere(flip)[0]
    p0 = np.array([m.x_m[ix], m.y_m[iy], 0.0])
    p1 = np.array([m.x_m[ix + 1], m.y_m[iy], 0.0])
    d0 = d[iy, ix]

    def det_a(s):
        return kin.singularity_measures(p0 + s * (p1 - p0)).det_A_normalized

    s_root = _bisect(lambda s: np.sign(det_a(s)) == np.sign(d0), 0.0, 1.0)
    s_touch = _bisect(lambda s: abs(det_a(s)) > 5e-4, 0.0, s_root)
    t, poses = _out_and_back(p0, p0 + s_touch * (p1 - p0))
    meas = kin.singularity_measures(poses)
    assert np.all(np.sign(meas.det_A_normalized) == np.sign(d0))
    assert np.min(np.abs(meas.det_A_normalized)) < 1e-3 < np.min(np.abs(meas.det_B_normalized))
    c = ws.check_trajectory(t, poses)
    assert c.inside_workspace and c.crosses_singularity and not c.ok
    assert c.first_singular_time_s == t[np.argmax(np.abs(meas.det_A_normalized) < 1e-3)]
    assert c.min_abs_det_B_normalized > c.tolerance > c.min_abs_det_A_normalized


# -- empty workspaces and bad arguments ---------------------------------------------------

SHORT = RobotParams(geometry=Geometry(link1=(0.1, 0.1, 0.1), link2=(0.1, 0.1, 0.1)))


def test_links_too_short_give_an_empty_workspace_error():
    with pytest.raises(EmptyWorkspaceError, match=r"workspace is empty at phi = 0 deg: no "
                       r"pose reaches all three chains .*annuli of radii") as e:
        ws.fixed_orientation_map(SHORT, resolution=20)
    assert e.value.phi_rad == 0.0
    with pytest.raises(EmptyWorkspaceError, match="orientation workspace is empty.*l1 = "):
        ws.orientation_workspace(SHORT, resolution=10, n_phi=12)


def test_emptiness_is_decided_exactly():
    # no holes (l1 = l2); the three discs of radius 2 l about A_i - c_i, on a circle of
    # radius 1/sqrt(3) - 0.2 about the base centre, meet only when 2 l >= that radius
    r = 1 / np.sqrt(3) - 0.2
    meets = RobotParams(geometry=Geometry(link1=(r / 2 + 1e-6,) * 3, link2=(r / 2 + 1e-6,) * 3))
    misses = RobotParams(geometry=Geometry(link1=(r / 2 - 1e-6,) * 3,
                                           link2=(r / 2 - 1e-6,) * 3))
    ws.fixed_orientation_map(meets, resolution=5)
    with pytest.raises(EmptyWorkspaceError):
        ws.fixed_orientation_map(misses, resolution=5)


def test_non_finite_orientation_is_an_empty_workspace():
    with pytest.raises(EmptyWorkspaceError, match=r"phi_rad = nan is not finite"):
        ws.fixed_orientation_map(phi_rad=float("nan"), resolution=10)


@pytest.mark.parametrize("kwargs, fragment", [
    ({"bounds": (0.6, 0.2, 0.0, 0.5)}, r"bounds = .*need x_min < x_max, got x_min = 0.6"),
    ({"bounds": (0.0, 0.6, 0.5, 0.5)}, r"bounds = .*need y_min < y_max"),
    ({"bounds": (0.0, 0.6, 0.0, float("inf"))}, r"bounds = .*must be finite"),
    ({"bounds": (0.0, 0.6, 0.0)}, r"bounds = .*four numbers"),
    ({"bounds": "abcd"}, r"bounds = 'abcd': must be four numbers"),
    ({"resolution": 1}, r"resolution = 1: must be an integer >= 2"),
    ({"resolution": 2.5}, r"resolution = 2.5: must be an integer"),
])
def test_bad_map_arguments_name_the_input(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        ws.fixed_orientation_map(**kwargs)
    with pytest.raises(ValueError, match=fragment):
        ws.orientation_workspace(**{"resolution": 5, **kwargs})


def test_bad_orientation_count_names_the_input():
    with pytest.raises(ValueError, match=r"n_phi = 0: must be an integer >= 1"):
        ws.orientation_workspace(resolution=5, n_phi=0)


@pytest.mark.parametrize("kwargs, fragment", [
    ({"grid_step_m": 0.0}, "grid_step_m = 0.0"),
    ({"max_radius_m": float("nan")}, "max_radius_m = nan"),
    ({"refinements": -1}, "refinements = -1"),
    ({"subdivision": 1}, "subdivision = 1"),
])
def test_bad_distance_arguments_name_the_input(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        ws.distance_to_singularity([0.5, 0.35, 0.0], **kwargs)


def test_trajectory_times_must_increase():
    with pytest.raises(TrajectoryError, match=r"t does not increase at sample 2"):
        ws.check_trajectory([0.0, 1.0, 1.0], np.tile([0.5, 0.35, 0.0], (3, 1)))
