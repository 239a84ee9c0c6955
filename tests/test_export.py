"""ROS 2 bag export, read back with a second library (mcap + mcap-ros2-support, not rosbags)."""

import json
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import yaml

from descswarm_geo.cli import main
from descswarm_geo.errors import DependencyError, MapError
from descswarm_geo.export import export_grid, export_rosbag2
from descswarm_geo.mapfile import load_map

pytest.importorskip("rosbags")
mcap_reader = pytest.importorskip("mcap.reader")
mcap_ros2_decoder = pytest.importorskip("mcap_ros2.decoder")

ROOT = Path(__file__).resolve().parents[1]


def _run(tmp_path_factory, name, steps):
    """A run directory of a shipped map (absolute map path, so resolved.yaml's data paths are)."""
    out = tmp_path_factory.mktemp(name) / "run"
    code = main(
        [
            "run",
            str(ROOT / "maps" / f"{name}.yaml"),
            "--out",
            str(out),
            "--steps",
            str(steps),
            "--no-plots",
            "--quiet",
        ]
    )
    assert code == 0
    return out


@pytest.fixture(scope="module")
def ros_run(tmp_path_factory):
    return _run(tmp_path_factory, "ros_house", 20)


@pytest.fixture(scope="module")
def fig3_run(tmp_path_factory):
    return _run(tmp_path_factory, "fig3", 20)


def read_bag(bag: Path):
    """Topic -> list of (schema name, log time, decoded message), read with mcap_ros2."""
    (file,) = sorted(bag.glob("*.mcap"))
    topics = defaultdict(list)
    with open(file, "rb") as fh:
        reader = mcap_reader.make_reader(fh, decoder_factories=[mcap_ros2_decoder.DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            topics[channel.topic].append((schema.name, message.log_time, decoded))
    return topics


def _export(run, tmp_path, *args):
    bag = tmp_path / "bag"
    code = main(["export", str(run), "--format", "rosbag2", "--out", str(bag), *args])
    assert code == 0
    return bag, read_bag(bag)


def _arrays(run):
    with np.load(run / "trajectory.npz") as data:
        return {k: data[k] for k in data.files}


def _ns(t, epoch_ns=0):
    return [epoch_ns + round(float(x) * 1e9) for x in t]


def _stamp(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _yaw(q):
    return 2.0 * math.atan2(q.z, q.w)


def _same_angle(a, b):
    return abs(math.remainder(a - b, 2 * math.pi))


def _check_pose(pose, state, dim):
    """Position exactly as in trajectory.npz (float64), heading as the yaw of the quaternion."""
    assert (pose.position.x, pose.position.y) == (state[0], state[1])
    assert pose.position.z == (state[2] if dim == 3 else 0.0)
    assert pose.orientation.x == 0.0 and pose.orientation.y == 0.0
    assert _same_angle(_yaw(pose.orientation), state[dim]) < 1e-12


def _cells(msg):
    """OccupancyGrid data as (height, width) rows and the centre of every cell, from the message
    alone."""
    info = msg.info
    rows = np.asarray(msg.data, dtype=np.int8).reshape(info.height, info.width)
    col, row = np.meshgrid(np.arange(info.width), np.arange(info.height))
    centres = np.stack([info.origin.position.x + (col.ravel() + 0.5) * info.resolution,
                        info.origin.position.y + (row.ravel() + 0.5) * info.resolution], axis=1)
    return rows, centres


def test_ros_map_bag_topics_types_counts_and_poses(ros_run, tmp_path, capsys):
    bag, topics = _export(ros_run, tmp_path, "--coverage-every", "5")
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    a = _arrays(ros_run)
    p, t = a["p"], a["t"]
    T, N, _ = p.shape
    assert (T, N) == (21, 5)
    agents = {f"/agents/agent_{i}/path": ("nav_msgs/msg/Path", 1) for i in range(N)}
    expected = {
        "/map": ("nav_msgs/msg/OccupancyGrid", 1),
        "/tf_static": ("tf2_msgs/msg/TFMessage", 1),
        "/tf": ("tf2_msgs/msg/TFMessage", T),
        "/agents/poses": ("geometry_msgs/msg/PoseArray", T),
        "/coverage": ("nav_msgs/msg/OccupancyGrid", 5),
        **agents,
    }  # states 0, 5, 10, 15, 20
    assert {k: (v[0][0], len(v)) for k, v in topics.items()} == expected
    assert summary["topics"] == {k: n for k, (_, n) in expected.items()}
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["relative_file_paths"] == ["bag.mcap"]
    assert meta["message_count"] == sum(n for _, n in expected.values())
    assert {x["topic_metadata"]["name"]: x["topic_metadata"]["type"]
            for x in meta["topics_with_message_count"]} == {k: v for k, (v, _) in expected.items()}
    ns = _ns(t)
    # poses per step, stamped with the run's time
    for k, (_, log_time, msg) in enumerate(topics["/agents/poses"]):
        assert log_time == ns[k] == _stamp(msg.header) and msg.header.frame_id == "map"
        assert len(msg.poses) == N
        for i in range(N):
            _check_pose(msg.poses[i], p[k, i], 2)
    # one transform per agent per step, map -> agent_<i>/base_link
    for k, (_, log_time, msg) in enumerate(topics["/tf"]):
        assert log_time == ns[k]
        assert [(x.header.frame_id, x.child_frame_id) for x in msg.transforms] == \
            [("map", f"agent_{i}/base_link") for i in range(N)]
        for i, x in enumerate(msg.transforms):
            assert (x.transform.translation.x, x.transform.translation.y) == (
                p[k, i, 0],
                p[k, i, 1],
            )
            assert _same_angle(_yaw(x.transform.rotation), p[k, i, 2]) < 1e-12
    (_, _, static), = topics["/tf_static"]
    (tf,) = static.transforms
    assert (tf.header.frame_id, tf.child_frame_id) == ("world", "map")
    assert (tf.transform.rotation.w, tf.transform.translation.x) == (1.0, 0.0)
    # each agent's whole path, once, at the last stamp
    for i in range(N):
        ((_, log_time, path),) = topics[f"/agents/agent_{i}/path"]
        assert log_time == ns[-1] and path.header.frame_id == "map"
        assert [_stamp(ps.header) for ps in path.poses] == ns
        for k, ps in enumerate(path.poses):
            _check_pose(ps.pose, p[k, i], 2)
    # coverage frames at the states they say
    assert [lt for _, lt, _ in topics["/coverage"]] == [ns[k] for k in (0, 5, 10, 15, 20)]


def test_ros_map_cells_are_the_obstacle_masks(ros_run, tmp_path):
    _, topics = _export(ros_run, tmp_path, "--coverage-every", "0")
    assert "/coverage" not in topics
    ((_, log_time, msg),) = topics["/map"]
    assert log_time == 0 and msg.header.frame_id == "map"
    sc = load_map(ros_run / "resolved.yaml", check_memory=False)
    g = sc.grid
    # the house's grid has non-square cells (20 m / 133 and 13 m / 87), which OccupancyGrid
    # cannot hold: the raster is drawn on square cells of the map's resolution from the same corner
    assert not math.isclose(g.step[0], g.step[1])
    assert math.isclose(msg.info.resolution, 0.15, rel_tol=1e-7)
    assert (msg.info.origin.position.x, msg.info.origin.position.y) == (-10.0, -6.5)
    assert (msg.info.width, msg.info.height) == (134, 87)  # covers [-10, 10.1] x [-6.5, 6.55]
    rows, centres = _cells(msg)
    # -1: the map's unknown space (domain.area defaults to free: outside the coverage area)
    assert set(np.unique(rows).tolist()) == {-1, 0, 100}
    # map_server convention, checked from the message alone: data[row * width + col] is the
    # cell whose lower-left corner is origin + (col, row) * resolution, 100 where it is an obstacle
    inside = sc.obstacles.contains(centres).reshape(rows.shape)
    np.testing.assert_array_equal(rows == 100, inside)
    known = sc.area.contains(centres).reshape(rows.shape)
    np.testing.assert_array_equal(rows == -1, ~known & ~inside)
    assert 0.01 < inside.mean() < 0.5  # the walls (3 % of the cells), not an empty or full raster
    masks = np.zeros(export_grid(g).size, dtype=bool)
    masks[sc.obstacles.masks(export_grid(g)).indices] = True
    np.testing.assert_array_equal(rows == 100, masks.reshape(134, 87).T)


def test_unknown_space_is_minus_one_in_the_map(tmp_path_factory, tmp_path):
    """A map_server map with unknown cells: /map has -1 exactly on them (outside domain.area)."""
    from test_area import house_map, unknown_cells

    folder = tmp_path_factory.mktemp("unknown")
    run = folder / "run"
    args = ["--out", str(run), "--steps", "2", "--no-plots", "--quiet"]
    assert main(["run", str(house_map(folder)), *args]) == 0
    _, topics = _export(run, tmp_path, "--coverage-every", "0")
    ((_, _, msg),) = topics["/map"]
    sc = load_map(run / "resolved.yaml", check_memory=False)
    g = sc.grid
    assert export_grid(g) is g and (msg.info.width, msg.info.height) == g.shape
    rows = np.asarray(msg.data, dtype=np.int8).reshape(g.shape[1], g.shape[0])
    unknown = unknown_cells().reshape(g.shape).T
    masks = np.zeros(g.size, dtype=bool)
    masks[sc.obstacles.masks(g).indices] = True
    occupied = masks.reshape(g.shape).T
    assert unknown.any() and occupied.any() and not (unknown & occupied).any()
    np.testing.assert_array_equal(rows == -1, unknown)
    np.testing.assert_array_equal(rows == 100, occupied)
    np.testing.assert_array_equal(rows == 0, ~unknown & ~occupied)


def test_square_grid_map_is_the_runs_masks_and_coverage_its_D(fig3_run, tmp_path, capsys):
    _, topics = _export(fig3_run, tmp_path, "--coverage-every", "7")
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    sc = load_map(fig3_run / "resolved.yaml", check_memory=False)
    g = sc.grid
    assert g.shape == (100, 50) and export_grid(g) is g
    ((_, _, msg),) = topics["/map"]
    assert (msg.info.width, msg.info.height) == g.shape
    rows, centres = _cells(msg)
    masks = np.zeros(g.size, dtype=bool)
    masks[sc.obstacles.masks(g).indices] = True
    np.testing.assert_array_equal(rows == 100, masks.reshape(g.shape).T)
    assert int((rows == 100).sum()) == int(masks.sum()) > 0
    # resolution is float32
    np.testing.assert_allclose(
        centres, g.centres()[np.lexsort((g.centres()[:, 0], g.centres()[:, 1]))], atol=1e-5)
    a = _arrays(fig3_run)
    T = a["p"].shape[0]
    assert [lt for _, lt, _ in topics["/coverage"]] == [_ns(a["t"])[k] for k in (0, 7, 14, 20)]
    # the last frame is the simulator's own final D, on the documented 0..100 scale
    assert summary["coverage_scale"] == 1.0  # the demand's value
    (_, _, last) = topics["/coverage"][-1]
    expected = np.clip(np.rint(100 * a["final_coverage"].reshape(g.shape).T), 0, 100)
    np.testing.assert_array_equal(np.asarray(last.data).reshape(50, 100), expected)
    assert 0 < expected.max() <= 100 and T == 21
    # agent 0 has a field of view; its heading changes, and the yaw follows it
    (_, _, poses) = topics["/agents/poses"][-1]
    assert a["p"][-1, 0, 2] != 0.0
    _check_pose(poses.poses[0], a["p"][-1, 0], 2)


def test_epoch_offset_and_growing_paths(fig3_run, tmp_path):
    _, topics = _export(fig3_run, tmp_path, "--epoch", "1700000000.25", "--path-every", "8",
                        "--coverage-every", "0")
    a = _arrays(fig3_run)
    ns = _ns(a["t"], 1_700_000_000_250_000_000)
    assert [lt for _, lt, _ in topics["/agents/poses"]] == ns
    assert [_stamp(m.header) for _, _, m in topics["/agents/poses"]] == ns
    assert topics["/map"][0][1] == ns[0]
    paths = topics["/agents/agent_3/path"]
    assert [(lt, len(m.poses)) for _, lt, m in paths] == [(ns[0], 1), (ns[8], 9), (ns[16], 17),
                                                          (ns[20], 21)]
    for k, ps in enumerate(paths[-1][2].poses):
        _check_pose(ps.pose, a["p"][k, 3], 2)


def test_3d_run_poses_have_z_and_the_map_is_the_column_projection(tmp_path_factory, tmp_path):
    run = _run(tmp_path_factory, "mesh_room", 4)
    _, topics = _export(run, tmp_path, "--coverage-every", "2")
    a = _arrays(run)
    p = a["p"]
    assert p.shape[2] == 4
    for k, (_, _, msg) in enumerate(topics["/agents/poses"]):
        for i, pose in enumerate(msg.poses):
            _check_pose(pose, p[k, i], 3)
    assert p[:, :, 2].min() > 0.5  # z really is carried
    sc = load_map(run / "resolved.yaml", check_memory=False)
    g = sc.grid
    ((_, _, m),) = topics["/map"]
    assert (m.info.width, m.info.height) == g.shape[:2] and m.info.origin.position.z == g.lo[2]
    masks = np.zeros(g.size, dtype=bool)
    masks[sc.obstacles.masks(g).indices] = True
    column = masks.reshape(g.shape).any(axis=2).T
    np.testing.assert_array_equal(np.asarray(m.data).reshape(column.shape) == 100, column)
    assert len(topics["/coverage"]) == 3


def test_export_accepts_a_loaded_run(fig3_run, tmp_path):
    from descswarm_geo.rundir import load_run

    s = export_rosbag2(load_run(fig3_run), tmp_path / "b0", coverage_every=0)
    assert s["topics"]["/agents/poses"] == 21


def test_errors_name_the_file(fig3_run, tmp_path, capsys):
    import shutil

    missing = tmp_path / "nowhere"
    assert main(["export", str(missing), "--out", str(tmp_path / "b1")]) == 2
    assert str(missing) in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["export", str(empty), "--out", str(tmp_path / "b1")]) == 2
    assert capsys.readouterr().err.strip() == \
        f"descswarm: error: {empty}: not a run directory (no trajectory.npz)"
    damaged = tmp_path / "damaged"
    shutil.copytree(fig3_run, damaged)
    data = (damaged / "trajectory.npz").read_bytes()
    (damaged / "trajectory.npz").write_bytes(data[: len(data) // 3])
    assert main(["export", str(damaged), "--out", str(tmp_path / "b2")]) == 2
    err = capsys.readouterr().err
    assert f"{damaged / 'trajectory.npz'}: cannot be read" in err and "Traceback" not in err
    no_map = tmp_path / "no_map"
    shutil.copytree(fig3_run, no_map)
    (no_map / "resolved.yaml").unlink()
    assert main(["export", str(no_map), "--out", str(tmp_path / "b3")]) == 2
    assert f"{no_map / 'resolved.yaml'}: missing" in capsys.readouterr().err
    bad_yaml = tmp_path / "bad_yaml"
    shutil.copytree(fig3_run, bad_yaml)
    (bad_yaml / "resolved.yaml").write_text("domain: [unclosed\n")
    assert main(["export", str(bad_yaml), "--out", str(tmp_path / "b4")]) == 2
    assert f"{bad_yaml / 'resolved.yaml'}: cannot be read" in capsys.readouterr().err
    for b in ("b1", "b2", "b3", "b4"):
        assert not (tmp_path / b).exists()
    assert not list(tmp_path.glob(".b*"))  # no half-written bag left beside
    for option in ("--coverage-every", "--path-every"):
        assert main(["export", str(fig3_run), "--out", str(tmp_path / "b5"), option, "-1"]) == 2
        assert (
            f"{option[2:].replace('-', '_')}: expected an integer >= 0, got -1"
            in capsys.readouterr().err
        )
    assert (
        main(["export", str(fig3_run), "--out", str(tmp_path / "b5"), "--epoch", "yesterday"]) == 2
    )
    assert "epoch: expected seconds since 1970" in capsys.readouterr().err
    (tmp_path / "taken").mkdir()
    assert main(["export", str(fig3_run), "--out", str(tmp_path / "taken")]) == 2
    assert "exists already" in capsys.readouterr().err


def test_damaged_arrays_are_refused_with_the_file(fig3_run, tmp_path):
    from types import SimpleNamespace

    a = _arrays(fig3_run)
    run = SimpleNamespace(dir=fig3_run, arrays={"t": a["t"][:-1], "p": a["p"]})
    with pytest.raises(MapError, match=r"trajectory\.npz: p: expected shape"):
        export_rosbag2(run, tmp_path / "b")
    with pytest.raises(MapError, match=r"trajectory\.npz: expected arrays t and p"):
        export_rosbag2(SimpleNamespace(dir=fig3_run, arrays={"t": a["t"]}), tmp_path / "b")


def test_missing_rosbags_names_the_extra(fig3_run, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "rosbags.rosbag2", None)
    with pytest.raises(DependencyError, match=r"descswarm_geo\[ros\]") as info:
        export_rosbag2(fig3_run, tmp_path / "b")
    assert isinstance(info.value, ImportError)
    assert main(["export", str(fig3_run), "--out", str(tmp_path / "b")]) == 2
    assert "pip install 'descswarm_geo[ros]'" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_every_export_option_has_help():
    from descswarm_geo.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    export = sub.choices["export"]
    options = [a for a in export._actions if a.dest != "help"]
    assert {a.dest for a in options} >= {"run_dir", "format", "out", "coverage_every", "path_every",
                                         "epoch", "coverage_scale"}
    assert all(a.help for a in options)
