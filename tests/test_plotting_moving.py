"""Moving obstacles in the figures: the pose helper, mission.png, the 3-D map, the GIF, replot.

The runs are synthetic (hand-made arrays with an ``obstacle_pose``), so nothing
here simulates or compiles a kernel.  Expected vertices are worked out by hand
in the comments, not with the code under test.
"""

import math

import numpy as np
import pytest
import shapely
import yaml
from test_plotting import _MeshSet, close, make_view, pixels_at

from descswarm_geo.errors import ConfigError, MapError
from descswarm_geo.fileio import write_npz, write_yaml
from descswarm_geo.geometry.planar import PolygonObstacles, box
from descswarm_geo.grid import Grid
from descswarm_geo.mapfile import load_map
from descswarm_geo.plotting import (
    OBSTACLE_COLOR,
    MissionView,
    animate_mission,
    mission_figure,
    plot_mission,
    posed_geometry,
    reference_points,
)
from descswarm_geo.plotting.animation import _animation_2d, _animation_3d
from descswarm_geo.plotting.poses import pose_matrix
from descswarm_geo.rundir import load_run, mission_view, replot

T = 11
S = np.linspace(0.0, 1.0, T)
STATIC = box([1, 1], [3, 3])
MOVER = box([12, 4], [16, 6])  # reference point (14, 5)
# the mover's pose: from (dx, dy, yaw) = (1, 0, 0) to (-8, 2, pi/2)
POSE = np.zeros((T, 2, 3))
POSE[:, 1, 0] = 1.0 - 9.0 * S
POSE[:, 1, 1] = 2.0 * S
POSE[:, 1, 2] = 0.5 * math.pi * S
# by hand: rotating a quarter turn about (14, 5) maps (14 + a, 5 + b) to (14 - b, 5 + a);
# the corners (12, 4), (16, 4), (16, 6), (12, 6) go to (15, 3), (15, 7), (13, 7), (13, 3),
# then + (-8, 2): the final pose is the rectangle [5, 7] x [5, 9]
FINAL_MOVER = {(7.0, 5.0), (7.0, 9.0), (5.0, 9.0), (5.0, 5.0)}
START_MOVER = {(13.0, 4.0), (17.0, 4.0), (17.0, 6.0), (13.0, 6.0)}  # the map box + (1, 0)
STATIC_CORNERS = {(1.0, 1.0), (3.0, 1.0), (3.0, 3.0), (1.0, 3.0)}


def corners(vertices):
    return {(round(float(x), 9) + 0.0, round(float(y), 9) + 0.0) for x, y in vertices}


def rings(path):
    """The rings of a compound matplotlib Path, as vertex sets (closing vertex dropped)."""
    from matplotlib.path import Path

    out, ring = [], []
    for v, code in zip(path.vertices, path.codes):
        if code == Path.MOVETO and ring:
            out.append(corners(ring))
            ring = []
        if code != Path.CLOSEPOLY:
            ring.append(v)
    if ring:
        out.append(corners(ring))
    return out


def moving_view(pose=POSE, **kw):
    grid = Grid.from_bounds([[0, 0], [20, 10]], 0.5)
    p = np.zeros((T, 1, 3))
    p[:, 0, 0] = np.linspace(1.0, 19.0, T)
    p[:, 0, 1] = 8.5
    obs = PolygonObstacles([STATIC, MOVER], ["static", "mover"])
    return MissionView(grid, obs, t=0.1 * np.arange(T), p=p, obstacle_pose=pose, **kw)


def by_gid(ax, gid):
    return [a for a in ax.get_children() if a.get_gid() == gid]


# ------------------------------------------------------------------ the pose helper
def test_posed_polygon_matches_hand_computed_vertices():
    rect = box([0, 0], [4, 2])  # reference point (2, 1)
    # a quarter turn about (2, 1) maps (2 + a, 1 + b) to (2 - b, 1 + a), then + (10, 0)
    moved = posed_geometry(rect, [10.0, 0.0, math.pi / 2], [2.0, 1.0])
    assert corners(moved.exterior.coords) == {(13.0, -1.0), (13.0, 3.0), (11.0, 3.0), (11.0, -1.0)}
    # 30 degrees: the corner (4, 0) is (2, -1) from the reference point, which turns to
    # (2 cos 30 + sin 30, 2 sin 30 - cos 30) = (sqrt(3) + 1/2, 1 - sqrt(3)/2)
    moved = posed_geometry(rect, [0.5, -2.0, math.radians(30)], [2.0, 1.0])
    want = (2.0 + math.sqrt(3) + 0.5 + 0.5, 1.0 + 1.0 - math.sqrt(3) / 2 - 2.0)
    got = np.asarray(moved.exterior.coords)
    assert np.min(np.hypot(*(got - want).T)) < 1e-12
    assert moved.area == pytest.approx(8.0, abs=1e-12)
    assert rect.bounds == (0.0, 0.0, 4.0, 2.0)  # the input is not modified
    # the zero pose is the map geometry; the reference point moves by d only
    assert shapely.equals_exact(posed_geometry(rect, [0, 0, 0], [2, 1]), rect, 0.0)
    assert np.allclose(pose_matrix([3.0, 4.0, 1.234], [2.0, 1.0]) @ [2.0, 1.0, 1.0], [5, 5, 1])


def test_posed_mesh_matches_hand_computed_vertices():
    trimesh = pytest.importorskip("trimesh")
    mesh = trimesh.creation.box((4.0, 2.0, 2.0)).apply_translation((2.0, 1.0, 1.0))
    before = mesh.vertices.copy()
    moved = posed_geometry(mesh, [10.0, 0.0, 5.0, math.pi / 2], [2.0, 1.0, 1.0])
    # a quarter turn about the vertical through (2, 1): (x, y, z) -> (3 - y, x - 1, z),
    # then + (10, 0, 5)
    x, y, z = before.T
    assert np.allclose(moved.vertices, np.column_stack([13.0 - y, x - 1.0, z + 5.0]), atol=1e-12)
    assert np.array_equal(mesh.vertices, before)  # the input is not modified
    assert np.array_equal(moved.faces, mesh.faces)


def test_pose_rejects_a_pose_of_the_wrong_length():
    with pytest.raises(ConfigError, match=r"pose: expected \(m \+ 1,\) values"):
        pose_matrix([1.0, 2.0], [0.0, 0.0])
    with pytest.raises(ConfigError, match=r"got pose \(3,\) and reference point \(3,\)"):
        posed_geometry(STATIC, [1.0, 2.0, 0.0], [0.0, 0.0, 0.0])


def test_reference_points_are_the_map_centroids():
    obs = PolygonObstacles([STATIC, MOVER])
    assert np.allclose(reference_points(obs), [[2.0, 2.0], [14.0, 5.0]])
    assert reference_points(None).shape == (0, 2)
    pytest.importorskip("trimesh")
    from descswarm_geo.geometry import mesh

    solids = mesh.MeshObstacles([mesh.box(np.array([1.0, 2, 3]), np.array([3.0, 6, 4])),
                                 mesh.sphere(np.array([5.0, 5, 2]), 1.5)])
    assert np.allclose(reference_points(solids), [[2.0, 4.0, 3.5], [5.0, 5.0, 2.0]], atol=1e-9)


# ------------------------------------------------------------------ mission.png
def test_mission_png_final_pose_filled_start_outlined_path_drawn(tmp_path):
    view = moving_view()
    assert view.moving.tolist() == [False, True]
    fig = mission_figure(view, background="none")
    ax = fig.axes[0]
    (fill,) = by_gid(ax, "obstacles")
    got = rings(fill.get_path())
    assert sorted(map(sorted, got)) == sorted(map(sorted, [STATIC_CORNERS, FINAL_MOVER]))
    (start,) = by_gid(ax, "obstacle_start")
    assert rings(start.get_path()) == [START_MOVER]
    assert start.get_facecolor()[3] == 0.0  # outlined, not filled
    (line,) = by_gid(ax, "obstacle_path")
    assert np.allclose(line.get_xdata(), 14.0 + POSE[:, 1, 0])
    assert np.allclose(line.get_ydata(), 5.0 + POSE[:, 1, 1])
    labels = ax.get_legend_handles_labels()[1]
    assert "moving obstacle path" in labels and "moving obstacle at start" in labels
    # the file plot_mission writes (the same figure): the final pose is filled, the map
    # pose is not
    path = plot_mission(view, tmp_path / "moving.png", background="none")
    px = pixels_at(fig, path, [(6.0, 7.0), (14.5, 4.5)])
    assert close(px[0], OBSTACLE_COLOR), px[0]
    assert not close(px[1], OBSTACLE_COLOR, tol=40), px[1]


def test_runs_without_poses_draw_as_before():
    """No obstacle_pose, or all zeros (no obstacle moves): the map geometry, no extra artists."""
    still = np.zeros((40, 2, 3))
    figs = [mission_figure(make_view()), mission_figure(make_view(obstacle_pose=still))]
    for fig in figs:
        ax = fig.axes[0]
        assert not by_gid(ax, "obstacle_start") and not by_gid(ax, "obstacle_path")
        assert "moving obstacle path" not in ax.get_legend_handles_labels()[1]
    paths = [by_gid(fig.axes[0], "obstacles")[0].get_path() for fig in figs]
    assert np.array_equal(paths[0].vertices, paths[1].vertices)
    assert np.array_equal(paths[0].codes, paths[1].codes)
    for fig in figs:
        fig.canvas.draw()
    assert np.array_equal(np.asarray(figs[0].canvas.buffer_rgba()),
                          np.asarray(figs[1].canvas.buffer_rgba()))


def test_detection_draws_the_known_part_where_it_was_seen():
    """The known geometry comes posed (where it was last seen) and is drawn as given."""
    seen = box([13, 4], [15, 6])  # part of the mover at its start pose
    view = moving_view(known=[shapely.Polygon(), seen], detected=np.full((T, 2), 0.5))
    ax = mission_figure(view).axes[0]
    (known,) = by_gid(ax, "known")
    assert rings(known.get_path()) == [corners(seen.exterior.coords[:-1])]
    assert len(rings(by_gid(ax, "obstacles")[0].get_path())) == 2


def test_view_rejects_a_wrong_shaped_pose():
    with pytest.raises(ConfigError, match=r"obstacle_pose: expected shape \(T, K, 3\) = "
                       r"\(11, 2, 3\) \(dx, dy, yaw .*got \(11, 1, 3\)"):
        moving_view(POSE[:, :1])
    bad = POSE.copy()
    bad[3, 1, 2] = np.nan
    with pytest.raises(ConfigError, match="obstacle_pose: poses must be finite"):
        moving_view(bad)
    with pytest.raises(ConfigError, match=r"obstacle_ref: expected shape \(2, 2\)"):
        moving_view(obstacle_ref=np.zeros((2, 3)))


# ------------------------------------------------------------------ the GIF
def test_animation_moves_the_obstacle_each_frame(tmp_path):
    view = moving_view()
    from descswarm_geo.plotting._common import _figure

    fig = _figure((6, 3), 50)
    update = _animation_2d(fig, view, None, None)
    ax = fig.axes[0]
    static = [p for p in ax.patches if p.get_gid() is None]
    assert [rings(p.get_path()) for p in static] == [[STATIC_CORNERS]]
    for s, want in ((0, START_MOVER), (T - 1, FINAL_MOVER)):
        update(s)
        (mover,) = by_gid(ax, "moving_obstacles")
        assert rings(mover.get_path()) == [want]
    out = animate_mission(view, tmp_path / "moving.gif", frames=3, dpi=40)
    from PIL import Image

    with Image.open(out) as im:
        assert im.n_frames == 3


# ------------------------------------------------------------------ 3-D
def view_3d_moving():
    trimesh = pytest.importorskip("trimesh")
    grid = Grid.from_bounds([[0, 0, 0], [10, 10, 5]], 0.5)
    p = np.zeros((T, 1, 4))
    p[:, 0, 0], p[:, 0, 1], p[:, 0, 2] = np.linspace(1, 9, T), 5.0, 2.0

    meshes = _MeshSet([
        trimesh.creation.box((2.0, 2.0, 2.0)).apply_translation((2.0, 2.0, 1.0)),
        trimesh.creation.box((3.0, 1.0, 1.0)).apply_translation((7.0, 7.0, 2.0)),
    ])
    pose = np.zeros((T, 2, 4))
    pose[:, 1, 0], pose[:, 1, 2], pose[:, 1, 3] = -4.0 * S, S, 0.5 * math.pi * S
    return MissionView(grid, meshes, t=0.1 * np.arange(T), p=p, obstacle_pose=pose), pose


def faces_3d(coll):
    faces = getattr(coll, "_faces", None)
    if faces is None:
        pytest.skip("this matplotlib keeps a Poly3DCollection's vertices elsewhere")
    return np.asarray(faces, dtype=float)


def test_3d_mission_draws_final_pose_and_path():
    view, pose = view_3d_moving()
    ax = mission_figure(view).axes[0]
    (coll,) = by_gid(ax, "obstacles")
    pts = faces_3d(coll).reshape(-1, 3)
    # the 3 x 1 x 1 box about (7, 7, 2) turned a quarter: 1 x 3 x 1, moved to (3, 7, 3)
    mover = pts[np.abs(pts[:, 2] - 3.0) <= 0.5 + 1e-9]  # the static box is below z = 2
    assert np.allclose(mover.min(axis=0), [2.5, 5.5, 2.5]) and np.allclose(
        mover.max(axis=0), [3.5, 8.5, 3.5]
    )
    static = pts[pts[:, 2] <= 2.0 + 1e-9]
    assert np.allclose(static.min(axis=0), [1, 1, 0]) and np.allclose(static.max(axis=0), [3, 3, 2])
    (line,) = by_gid(ax, "obstacle_path")
    x, y, z = line.get_data_3d()
    assert np.allclose(x, 7.0 + pose[:, 1, 0]) and np.allclose(z, 2.0 + pose[:, 1, 2])
    assert np.allclose(y, 7.0)


def test_3d_animation_moves_the_mesh():
    view, _ = view_3d_moving()
    from descswarm_geo.plotting._common import _figure

    fig = _figure((4, 4), 40)
    update = _animation_3d(fig, view)
    ax = fig.axes[0]
    (static,) = by_gid(ax, "obstacles")
    assert np.allclose(faces_3d(static).reshape(-1, 3).max(axis=0), [3, 3, 2])
    # the map pose at the start; turned a quarter and moved to (3, 7, 3) at the end
    ends = ((0, [5.5, 6.5, 1.5], [8.5, 7.5, 2.5]), (T - 1, [2.5, 5.5, 2.5], [3.5, 8.5, 3.5]))
    for s, lo, hi in ends:
        update(s)
        (mover,) = by_gid(ax, "moving_obstacles")
        pts = faces_3d(mover).reshape(-1, 3)
        assert np.allclose(pts.min(axis=0), lo) and np.allclose(pts.max(axis=0), hi)


# ------------------------------------------------------------------ replot from a run directory
MAP = {
    "version": 1,
    "name": "moving",
    "domain": {"bounds": [[0, 0], [20, 10]], "resolution": 0.5},
    "obstacles": [
        {"box": {"min": [1, 1], "max": [3, 3]}, "name": "static"},
        {"polygon": [[12, 4], [16, 4], [16, 6], [12, 6]], "name": "mover"},
    ],
    "task": {"type": "static"},
    "agents": [
        {"position": [1, 8.5], "descriptor": {"type": "gaussian", "peak": 1.0, "sigma": 1.0}}
    ],
    "controller": {"beta": 1.0, "obstacle": {"r": 0.2, "R": 2.0, "M": 5.0}},
    "sensing": {"detection": False},
    "simulation": {"dt": 0.1, "steps": 10},
}


@pytest.fixture
def moving_run(tmp_path):
    """A hand-made run directory: resolved.yaml of a real map, trajectory.npz by hand."""
    src = tmp_path / "moving.yaml"
    src.write_text(yaml.safe_dump(MAP))
    out = tmp_path / "run"
    out.mkdir()
    write_yaml(out / "resolved.yaml", load_map(src).resolved)
    p = np.zeros((T, 1, 3))
    p[:, 0, 0], p[:, 0, 1] = np.linspace(1.0, 19.0, T), 8.5
    J = np.linspace(2.0, 1.0, T)
    arrays = {"t": 0.1 * np.arange(T), "p": p, "J_df": J, "J_ca": 0 * J, "J": J,
              "obstacle_pose": POSE}
    write_npz(out / "trajectory.npz", arrays)
    return out, arrays


def test_replot_draws_the_moved_obstacles_from_the_run_directory(moving_run):
    out, _ = moving_run
    # (the GIF gets the same view: test_animation_moves_the_obstacle_each_frame)
    assert [f.name for f in replot(out)] == ["mission.png", "cost.png"]
    run = load_run(out)
    view = mission_view(run.scenario(), run.arrays, known=run.known)
    assert np.allclose(view.obstacle_ref, [[2.0, 2.0], [14.0, 5.0]])
    ax = mission_figure(view).axes[0]
    got = rings(by_gid(ax, "obstacles")[0].get_path())
    assert sorted(map(sorted, got)) == sorted(map(sorted, [STATIC_CORNERS, FINAL_MOVER]))
    assert rings(by_gid(ax, "obstacle_start")[0].get_path()) == [START_MOVER]


@pytest.mark.parametrize(
    ("pose", "got"),
    [
        (POSE[:, :1], r"float64 \(11, 1, 3\)"),  # one obstacle short of the map
        (POSE[:, :, :2], r"float64 \(11, 2, 2\)"),  # no yaw
        (POSE[:5], r"float64 \(5, 2, 3\)"),  # not every step
        (POSE[0], r"float64 \(2, 3\)"),
        (POSE.astype(np.int64), r"int64 \(11, 2, 3\)"),
    ],
)
def test_replot_refuses_a_wrong_shaped_pose_naming_file_and_key(moving_run, pose, got):
    out, arrays = moving_run
    write_npz(out / "trajectory.npz", {**arrays, "obstacle_pose": pose})
    with pytest.raises(MapError, match=r"trajectory\.npz: obstacle_pose: expected floats of shape "
                       r"\(T, (2|K), 3\) with T = 11 steps and \(dx, dy, yaw\) per obstacle.*, got "
                       + got) as err:
        replot(out)
    assert str(out / "trajectory.npz") in str(err.value)
    assert not (out / "mission.png").exists()


def test_replot_refuses_non_finite_poses_and_cli_exits_2(moving_run, capsys):
    from descswarm_geo.cli import main

    out, arrays = moving_run
    bad = POSE.copy()
    bad[4, 1, 0] = np.inf
    write_npz(out / "trajectory.npz", {**arrays, "obstacle_pose": bad})
    with pytest.raises(MapError, match=r"trajectory\.npz: obstacle_pose: expected finite poses"):
        load_run(out)
    assert main(["plot", str(out)]) == 2
    err = capsys.readouterr().err
    assert "obstacle_pose: expected finite poses" in err and "Traceback" not in err


def test_a_run_is_drawn_turned_about_its_motion_reference(tmp_path):
    """The figures turn a moving obstacle about the ``motion.reference`` the simulation used
    (here a corner of an L, 1.5 m from its centroid): the drawn outline at the last state lies
    on the simulated obstacle's boundary at that time."""

    from descswarm_geo.cli import main
    from descswarm_geo.rundir import load_run, mission_view

    spec = {
        "version": 1,
        "name": "l-turn",
        "domain": {"bounds": [[0, 0], [12, 8]], "resolution": 0.25},
        "obstacles": [{
            "polygon": [[4, 3], [7, 3], [7, 4], [5, 4], [5, 6], [4, 6]],
            "motion": {"velocity": [0.2, 0.1], "yaw_rate": 0.5, "reference": [4, 3]},
        }],
        "task": {"type": "static", "demand": 1.0},
        "agents": [
            {"position": [1, 1], "descriptor": {"type": "gaussian", "sigma": 1.0}},
            {"position": [10, 7], "descriptor": {"type": "gaussian", "sigma": 1.0}},
        ],
        "simulation": {"dt": 0.05, "steps": 20, "max_speed": 1.5},
    }
    path = tmp_path / "l.yaml"
    path.write_text(yaml.safe_dump(spec))
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet", "--no-plots"]) == 0
    run = load_run(tmp_path / "run")
    sc = run.scenario()
    view = mission_view(sc, run.arrays)
    last = len(run.arrays["t"]) - 1
    assert view.obstacle_pose[last][0][2] == pytest.approx(0.5 * run.arrays["t"][last])
    drawn = posed_geometry(sc.obstacles.geoms[0], view.obstacle_pose[last][0],
                           view.obstacle_ref[0])
    truth = sc.obstacles_at(float(run.arrays["t"][last]))
    assert np.abs(truth.signed_distance(shapely.get_coordinates(drawn.exterior))).max() < 1e-9
