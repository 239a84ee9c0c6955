"""ROS 2 bag export of runs with moving obstacles: ``/obstacles`` markers at the recorded
``obstacle_pose``, ``/map`` with the static obstacles only (read back with mcap, not rosbags)."""

import math
import shutil

import numpy as np
import pytest
import shapely
import yaml
from test_export import _arrays, _ns, _stamp, _yaw, read_bag  # skips without rosbags and mcap

from descswarm_geo.cli import main
from descswarm_geo.mapfile import load_map

#: an L turning about its corner (not its centroid) as it drifts, a box on a looping path,
#: a pillar that stays
MOVING_2D = {
    "version": 1,
    "name": "mv2",
    "domain": {"bounds": [[0, 0], [10, 6]], "resolution": 0.5},
    "obstacles": [
        {"polygon": [[1, 1], [3, 1], [3, 2], [2, 2], [2, 3], [1, 3]], "name": "ell",
         "motion": {"velocity": [1.0, 0.5], "yaw_rate": 0.8, "reference": [1, 1]}},
        {"circle": {"center": [8, 4], "radius": 0.7}, "name": "pillar"},
        {"box": {"min": [6, 0.5], "max": [7, 1.5]}, "name": "cart",
         "motion": {"waypoints": [[6.5, 1], [6.5, 3]], "speed": 2.0, "loop": True}},
    ],
    "agents": [
        {"position": [5, 4.5], "descriptor": {"type": "gaussian", "sigma": 1.0}},
        {"position": [4, 1], "descriptor": {"type": "gaussian", "sigma": 1.0}},
    ],
    "controller": {"obstacle": {"r": 0.3, "R": 1.5}},
    "simulation": {"dt": 0.1, "steps": 5, "max_speed": 2.0},
}

MOVING_3D = {
    "version": 1,
    "name": "mv3",
    "domain": {"bounds": [[0, 0, 0], [6, 6, 3]], "resolution": 0.5},
    "obstacles": [
        {"box": {"min": [1, 1, 0], "max": [2, 3, 1]}, "name": "crate",
         "motion": {"velocity": [0.5, 0.0, 0.2], "yaw_rate": 0.5}},
        {"sphere": {"center": [4.5, 4.5, 1.5], "radius": 0.6}},
    ],
    "agents": [{"position": [4, 2, 1.5], "descriptor": {"type": "gaussian", "sigma": 1.0}}],
    "simulation": {"dt": 0.1, "steps": 4, "max_speed": 2.0},
}


def _run(folder, data):
    (folder / "m.yaml").write_text(yaml.safe_dump(data))
    out = folder / "run"
    args = ["--out", str(out), "--no-plots", "--quiet"]
    assert main(["run", str(folder / "m.yaml"), *args]) == 0
    return out


@pytest.fixture(scope="module")
def moving_run(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("moving2d"), MOVING_2D)


def _export(run, bag):
    assert main(["export", str(run), "--format", "rosbag2", "--out", str(bag)]) == 0
    return read_bag(bag)


def _references(run):
    """``motion.reference`` of each obstacle in resolved.yaml (None for static ones)."""
    resolved = yaml.safe_load((run / "resolved.yaml").read_text())
    return [None if o.get("motion") is None else np.array(o["motion"]["reference"])
            for o in resolved["obstacles"]]


def _world(marker):
    """The marker's points ``(P, 3)`` in ``map``: its pose applied, as RViz draws them."""
    pts = np.array([[q.x, q.y, q.z] for q in marker.points])
    yaw = _yaw(marker.pose.orientation)
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    at = marker.pose.position
    return pts @ rot.T + [at.x, at.y, at.z]


def _posed(geom, pose, ref):
    """The pose transform of obstacle_pose, written out here: R(yaw) (x - c) + c + d."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return shapely.transform(geom, lambda x: (x - ref) @ np.array([[c, s], [-s, c]]) + ref
                             + pose[:2])


def test_moving_markers_follow_obstacle_pose_and_map_keeps_static_ones(moving_run, tmp_path):
    topics = _export(moving_run, tmp_path / "bag")
    a = _arrays(moving_run)
    pose, t = a["obstacle_pose"], a["t"]
    T = t.shape[0]
    assert pose.shape == (T, 3, 3) and T == 6
    ns = _ns(t)
    assert len(topics["/obstacles"]) == T
    refs = _references(moving_run)
    sc = load_map(moving_run / "resolved.yaml", check_memory=False)
    for k, (schema, log_time, msg) in enumerate(topics["/obstacles"]):
        assert schema == "visualization_msgs/msg/MarkerArray" and log_time == ns[k]
        # the moving ones only, same ns and id at every state (a viewer replaces the marker)
        assert [(m.ns, m.id, m.text) for m in msg.markers] == \
            [("moving_obstacles", 0, "ell"), ("moving_obstacles", 2, "cart")]
        assert all(m.type == 11 and m.action == 0 and m.header.frame_id == "map"
                   and _stamp(m.header) == ns[k] for m in msg.markers)
    for k in (1, T - 1):  # two states: the L has turned and drifted, the cart gone up and back
        markers = topics["/obstacles"][k][2].markers
        for marker, j in zip(markers, (0, 2)):
            ref, d, yaw = refs[j], pose[k, j, :2], pose[k, j, 2]
            assert j == 2 or ref.tolist() == [1.0, 1.0]
            at = marker.pose.position
            assert (at.x, at.y, at.z) == pytest.approx((*(ref + d), 0.0), abs=1e-12)
            assert abs(math.remainder(_yaw(marker.pose.orientation) - yaw, 2 * math.pi)) < 1e-12
            want = _posed(sc.obstacles.geoms[j], pose[k, j], ref)
            pts = _world(marker)
            assert np.all(pts[:, 2] == 0.0)
            tris = shapely.polygons(pts[:, :2].reshape(-1, 3, 2))
            got = shapely.union_all(tris)
            assert shapely.area(tris).sum() == pytest.approx(want.area, rel=1e-12)
            assert got.symmetric_difference(want).area < 1e-9 * want.area
            assert shapely.distance(shapely.points(pts[:, :2]), want.boundary).max() < 1e-9
    assert pose[1, 0, 2] != 0.0 and np.any(pose[T - 1, 2, :2] != pose[1, 2, :2])
    # /map: the pillar's cells, not the moving obstacles' footprints at their map pose
    ((_, _, m),) = topics["/map"]
    g = sc.grid
    rows = np.asarray(m.data, dtype=np.int8).reshape(g.shape[1], g.shape[0])
    masks = sc.obstacles.masks(g).toarray().astype(bool)
    assert masks[0].any() and masks[2].any()
    np.testing.assert_array_equal(rows == 100, masks[1].reshape(g.shape).T)
    np.testing.assert_array_equal(rows == 0, ~masks[1].reshape(g.shape).T)


def test_3d_moving_mesh_marker_is_the_posed_mesh(tmp_path_factory, tmp_path):
    from descswarm_geo.geometry.motion import body_to_world

    run = _run(tmp_path_factory.mktemp("moving3d"), MOVING_3D)
    topics = _export(run, tmp_path / "bag")
    pose = _arrays(run)["obstacle_pose"]
    assert pose.shape == (5, 2, 4)
    ref = _references(run)[0]
    sc = load_map(run / "resolved.yaml", check_memory=False)
    mesh = sc.obstacles.meshes[0]
    ((_, _, m),) = topics["/map"]  # the sphere's column projection, not the crate's
    masks = sc.obstacles.masks(sc.grid).toarray().astype(bool)
    assert masks[0].any()
    column = masks[1].reshape(sc.grid.shape).any(axis=2).T
    np.testing.assert_array_equal(np.asarray(m.data).reshape(column.shape) == 100, column)
    for k in (2, 4):
        (marker,) = topics["/obstacles"][k][2].markers
        assert marker.id == 0 and len(marker.points) == 3 * len(mesh.faces)
        want = body_to_world(mesh.triangles.reshape(-1, 3), ref, pose[k, 0])
        np.testing.assert_allclose(_world(marker), want, rtol=0, atol=1e-12)


def test_a_pose_for_other_obstacles_is_refused_with_the_file(moving_run, tmp_path, capsys):
    damaged = tmp_path / "damaged"
    shutil.copytree(moving_run, damaged)
    a = _arrays(moving_run)
    a["obstacle_pose"] = a["obstacle_pose"][:, :2]
    np.savez(damaged / "trajectory.npz", **a)
    assert main(["export", str(damaged), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert f"{damaged / 'trajectory.npz'}: obstacle_pose: expected floats of shape (T, 3, 3)" in err
    assert "Traceback" not in err and not (tmp_path / "b").exists()


def test_zero_poses_export_as_a_static_run(moving_run, tmp_path):
    """obstacle_pose of zeros only: nothing moves, so no /obstacles and every obstacle in /map."""
    still = tmp_path / "still"
    shutil.copytree(moving_run, still)
    a = _arrays(moving_run)
    a["obstacle_pose"] = np.zeros_like(a["obstacle_pose"])
    np.savez(still / "trajectory.npz", **a)
    topics = _export(still, tmp_path / "bag")
    assert "/obstacles" not in topics
    sc = load_map(still / "resolved.yaml", check_memory=False)
    g = sc.grid
    ((_, _, m),) = topics["/map"]
    occupied = np.zeros(g.size, dtype=bool)
    occupied[sc.obstacles.masks(g).indices] = True
    rows = np.asarray(m.data, dtype=np.int8).reshape(g.shape[1], g.shape[0])
    np.testing.assert_array_equal(rows == 100, occupied.reshape(g.shape).T)
