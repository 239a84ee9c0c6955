"""Missions with moving obstacles: the controllers at Q_obs^k(t) and c_i^k(t) (eqs. 8-10), the
guard against obstacles driven at agents, the recorded poses, detection, the map format."""

import copy

import numpy as np
import pytest
import shapely.affinity
import yaml

from descswarm_geo.errors import MapError
from descswarm_geo.geometry.planar import PolygonObstacles
from descswarm_geo.mapfile import apply_overrides, load_map
from descswarm_geo.rundir import load_run, save_run
from descswarm_geo.simulation import Simulation
from descswarm_geo.spec import validate
from descswarm_geo.task_target import TaskTarget

CROSSING = {
    "name": "crossing",
    "domain": {"bounds": [[0, 0], [20, 20]], "resolution": 0.5},
    "obstacles": [
        {"box": {"min": [2, 9], "max": [4, 11]},
         "motion": {"velocity": [1.5, 0.0], "yaw_rate": 0.3}},
        {"circle": {"center": [15, 4], "radius": 1.5},
         "motion": {"waypoints": [[15, 4], [15, 16]], "speed": 1.0, "loop": True}},
        {"box": {"min": [16, 16], "max": [18, 18]}},
    ],
    "agents": [
        {"position": [8, 10], "descriptor": {"type": "gaussian", "sigma": 1.5}},
        {"position": [13, 10], "descriptor": {"type": "gaussian", "sigma": 1.5}},
        {"position": [6, 14], "descriptor": {"type": "gaussian", "sigma": 1.5}},
    ],
    "controller": {"obstacle": {"r": 0.5, "R": 3.0}},
    "simulation": {"dt": 0.05, "steps": 60, "max_speed": 2.0},
}

#: one agent that does not move by itself (demand 0 and the positive weight: f_e = 0
#: everywhere, so u_task = u_obs = 0), and a box driven straight at it
RAM = {
    "name": "ram",
    "domain": {"bounds": [[0, 0], [20, 20]], "resolution": 0.5},
    "task": {"demand": 0.0},
    "obstacles": [{"box": {"min": [5, 9], "max": [7, 11]}, "motion": {"velocity": [1.0, 0.0]}}],
    "agents": [{"position": [10, 10], "descriptor": {"type": "gaussian", "sigma": 1.0}}],
    "controller": {"obstacle": {"r": 0.5, "R": 1.0}, "weight": {"kind": "positive"}},
    "simulation": {"dt": 0.05, "steps": 100, "max_speed": 2.0},
}


def scenario(tmp_path, data, **over):
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(apply_overrides(data, over) if over else data))
    return load_map(p)


def _clearance(sc, p, poses):
    """Signed distance ``(T, N)`` of recorded positions to the obstacles at recorded poses."""
    moved = sc.obstacles_at(0.0)
    out = []
    for k in range(p.shape[0]):
        moved.set_poses(poses[k])
        out.append(moved.signed_distance(p[k, :, :2]))
    return np.array(out)


def test_fast_path_is_the_exact_controller_with_moving_obstacles(tmp_path):
    # the fast path updates its grid state on the swept cells only; it must agree with the
    # exact controller, which uses the masks Q_obs^k(t) afresh at every step (eqs. 8-10)
    sc = scenario(tmp_path, CROSSING, **{"simulation.steps": 30})
    fast = Simulation(sc, fast=True).run(progress=False)
    exact = Simulation(sc, fast=False).run(progress=False)
    assert np.abs(exact.u_obs).max() > 0.1  # the obstacles act on the agents
    np.testing.assert_allclose(fast.p, exact.p, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.J, exact.J, rtol=1e-9)
    np.testing.assert_allclose(fast.u_obs, exact.u_obs, rtol=0, atol=1e-8)
    assert fast.metrics["collisions"] == 0 and fast.metrics["unavoidable_contacts"] == 0


def test_recorded_u_obs_replays_against_eq_10_at_the_recorded_pose(tmp_path):
    # brute force: for recorded states, the obstacles built afresh (shapely.affinity) at the
    # recorded obstacle_pose and the exact controller's eq. 10 give the recorded u_obs
    sc = scenario(tmp_path, CROSSING)
    res = Simulation(sc, fast=True).run(progress=False)
    dstar = TaskTarget(sc.task, sc.grid).dstar  # a static task: d* does not change
    checked = 0
    for k in range(0, res.p.shape[0], 6):
        geoms = []
        for j, (g, law) in enumerate(zip(sc.obstacles.geoms, sc.motion)):
            dx, dy, yaw = res.obstacle_pose[k, j]
            if law is not None:
                g = shapely.affinity.rotate(g, yaw, origin=tuple(law.reference),
                                            use_radians=True)
                g = shapely.affinity.translate(g, dx, dy)
            geoms.append(g)
        built = PolygonObstacles(geoms, sc.obstacles.names)
        terms = sc.controller(built).evaluate(res.p[k], dstar)
        np.testing.assert_allclose(res.u_obs[k], terms.u_obs, rtol=0, atol=1e-5)
        checked += int(np.abs(terms.u_obs).max() > 1e-3)
    assert checked >= 3  # the replay met states where the obstacle term acts


def test_guard_keeps_an_agent_clear_of_an_obstacle_driven_at_it(tmp_path):
    # the agent does not move by itself; the box comes at 1 m/s < max_speed = 2 m/s, so it can
    # get away: no recorded state within r of the box at that time, none in between either
    sc = scenario(tmp_path, RAM)
    res = Simulation(sc).run(progress=False)
    r = sc.obstacle_term.r
    sd = _clearance(sc, res.p, res.obstacle_pose)
    assert sd.min() >= r - 1e-9
    assert res.p[-1, 0, 0] > 12.0  # it was pushed ahead of the box
    # swept: half way through each step (agent and box), still outside the box
    mid_p = 0.5 * (res.p[1:] + res.p[:-1])
    mid_pose = 0.5 * (res.obstacle_pose[1:] + res.obstacle_pose[:-1])
    assert _clearance(sc, mid_p, mid_pose).min() > 0
    m = res.metrics
    assert m["collisions"] == 0 and m["unavoidable_contacts"] == 0
    assert m["min_obstacle_distance"] >= r - 1e-9 and m["guard_interventions"] > 0


def test_an_obstacle_faster_than_the_agent_is_an_unavoidable_contact_not_a_crash(tmp_path):
    sc = scenario(tmp_path, RAM, **{"obstacles[0].motion.velocity": [4.0, 0.0]})
    res = Simulation(sc).run(progress=False)
    assert res.steps == 100  # ran to the end
    m = res.metrics
    assert m["unavoidable_contacts"] > 0 and m["collisions"] > 0
    # while in contact the agent ran away from the box at its top speed
    moved = np.linalg.norm(np.diff(res.p[:, 0, :2], axis=0), axis=1)
    assert moved.max() == pytest.approx(2.0 * 0.05, rel=1e-9)


def test_obstacle_pose_is_recorded_and_resolved_yaml_keeps_the_motion(tmp_path):
    sc = scenario(tmp_path, CROSSING, **{"simulation.steps": 4})
    res = Simulation(sc).run(progress=False)
    save_run(res, tmp_path / "run", plots=False)
    run = load_run(tmp_path / "run")
    pose = run.arrays["obstacle_pose"]
    assert pose.shape == (5, 3, 3)
    assert np.all(pose[:, 2] == 0.0)  # the static box
    for k, t in enumerate(run.arrays["t"]):
        np.testing.assert_allclose(pose[k, 0], [1.5 * t, 0.0, 0.3 * t], atol=1e-12)
        np.testing.assert_allclose(pose[k, 1], [0.0, 1.0 * t - 0.0, 0.0], atol=1e-12)
    motion = run.resolved["obstacles"][0]["motion"]
    assert motion["reference"] == [3.0, 10.0] and motion["velocity"] == [1.5, 0.0]
    again = load_map(tmp_path / "run" / "resolved.yaml")
    np.testing.assert_array_equal(again.motion[1].pose(2.0), sc.motion[1].pose(2.0))


def test_a_static_mission_records_no_pose(tmp_path):
    data = copy.deepcopy(CROSSING)
    for o in data["obstacles"]:
        o.pop("motion", None)
    sc = scenario(tmp_path, data, **{"simulation.steps": 3})
    res = Simulation(sc).run(progress=False)
    assert sc.motion is None and res.obstacle_pose is None
    assert res.metrics["unavoidable_contacts"] == 0


def test_a_moving_obstacle_is_known_where_it_was_last_seen(tmp_path):
    # detection: while an agent senses some of the box its known pose is its pose; once it
    # has left every sensed region, the known pose stays where it was last seen
    data = apply_overrides(RAM, {
        "obstacles[0]": {"box": {"min": [11, 9], "max": [12, 11]},
                         "motion": {"velocity": [1.0, 0.0]}},
        "agents[0].descriptor": {"type": "sigmoid", "range": 3.0, "steepness": 4.0},
        "sensing.detection": True,
        "simulation.steps": 80,
    })
    sc = scenario(tmp_path, data)
    sim = Simulation(sc)
    law = sim.sensor.tracked[0]
    assert law.seen
    res = sim.run(progress=False)
    assert res.metrics["first_seen_step"] == [0]
    known = res.known_geometry["known_pose"][0]
    true = res.obstacle_pose[-1, 0]
    assert not law.seen and known[0] < true[0] - 1.0
    # the box's near face (x = 11 + dx) left the 3 m range of the agent at x = 10 at dx ~ 2
    assert known[0] == pytest.approx(law.seen_at * 1.0) and 1.5 < known[0] < 2.5
    assert sim.controller.obstacles.poses()[0, 0] == pytest.approx(known[0])


@pytest.mark.parametrize(
    "motion, message",
    [
        ({"velocity": [1, 0, 0]}, r"motion\.velocity: expected 2 components"),
        ({"waypoints": [[1, 1]], "speed": 1}, r"motion\.waypoints: needs at least 2 waypoints"),
        ({"waypoints": [[1, 1], [2, 2]], "speed": 0}, r"motion\.speed: must be in \(0, "),
        ({"keyframes": [[0, 1, 1], [0, 2, 2]]}, r"motion\.keyframes\[1\]\[0\]: times must"),
        ({"keyframes": [[0, 1, 1, 0, 0], [1, 2, 2, 0, 0]]},
         r"motion\.keyframes\[0\]: expected rows \[t, x, y\(, yaw\)\] in 2-D, got 5"),
        ({"velocity": [1, float("nan")]}, r"motion\.velocity\[1\]: must be finite"),
        ({"velocity": [1, 0], "waypoints": [[0, 0], [1, 1]]},
         r"motion: expected exactly one of \['velocity', 'waypoints', 'keyframes'\]"),
        ({"waypoints": [[1, 1], [1, 1]], "speed": 1}, r"motion\.waypoints: the path has length 0"),
    ],
)
def test_motion_errors_name_the_file_and_key(motion, message):
    raw = apply_overrides(RAM, {"obstacles[0].motion": motion})
    with pytest.raises(MapError, match=r"^m\.yaml: obstacles\[0\]\." + message):
        validate(raw, file="m.yaml")


def test_rasters_take_no_motion():
    raw = apply_overrides(RAM, {"obstacles[0]": {"movingai": "x.map",
                                                 "motion": {"velocity": [1, 0]}}})
    with pytest.raises(MapError, match=r"obstacles\[0\]"):
        validate(raw, file="m.yaml")


THREE_D = {
    "name": "m3",
    "domain": {"bounds": [[0, 0, 0], [8, 8, 4]], "resolution": 0.5},
    "obstacles": [
        {"box": {"min": [1, 3, 1], "max": [2, 5, 3]},
         "motion": {"velocity": [0.8, 0.0, 0.0], "yaw_rate": 0.3}},
        {"sphere": {"center": [6, 6, 2], "radius": 0.8}},
    ],
    "agents": [
        {"position": [4, 4, 2], "descriptor": {"type": "gaussian", "sigma": 1.0}},
        {"position": [6, 2, 2], "descriptor": {"type": "gaussian", "sigma": 1.0}},
    ],
    "controller": {"obstacle": {"r": 0.3, "R": 1.5}},
    "simulation": {"dt": 0.05, "steps": 30, "max_speed": 1.0},
}


def test_a_3d_moving_box_fast_and_exact_agree_and_poses_have_dz(tmp_path):
    sc = scenario(tmp_path, THREE_D)
    fast = Simulation(sc, fast=True).run(progress=False)
    exact = Simulation(sc, fast=False).run(progress=False)
    np.testing.assert_allclose(fast.p, exact.p, rtol=0, atol=1e-9)
    assert fast.obstacle_pose.shape == (31, 2, 4)  # (dx, dy, dz, yaw)
    np.testing.assert_allclose(fast.obstacle_pose[-1, 0], [0.8 * 1.5, 0, 0, 0.3 * 1.5])
    assert fast.metrics["collisions"] == 0


def test_3d_detection_of_a_moving_box_runs_and_fast_and_exact_agree(tmp_path):
    # the box's known part moves with it while an agent senses it (it is in view at the end)
    sc = scenario(tmp_path, THREE_D, **{"sensing.detection": True})
    sim = Simulation(sc, fast=True)
    fast = sim.run(progress=False)
    exact = Simulation(sc, fast=False).run(progress=False)
    np.testing.assert_allclose(fast.p, exact.p, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(fast.detected, exact.detected)
    seen = fast.metrics["first_seen_step"][0]
    assert seen is not None and fast.detected[seen - 1, 0] == 0 < fast.detected[-1, 0]
    assert sim.sensor.tracked[0].seen
    np.testing.assert_allclose(fast.known_geometry["known_pose"], fast.obstacle_pose[-1])
    np.testing.assert_allclose(sim.controller.obstacles.poses()[0], fast.obstacle_pose[-1, 0])
    assert fast.metrics["collisions"] == 0


#: RAM in 3-D: an agent that stays put, and a box that passes it and leaves its 2 m range
LEAVING_3D = {
    "name": "leaving",
    "domain": {"bounds": [[0, 0, 0], [12, 8, 4]], "resolution": 0.5},
    "task": {"demand": 0.0},
    "obstacles": [{"box": {"min": [4.5, 3.5, 1.5], "max": [5.5, 4.5, 2.5]},
                   "motion": {"velocity": [1.0, 0.0, 0.0]}}],
    "agents": [{"position": [4, 4, 2],
                "descriptor": {"type": "sigmoid", "range": 2.0, "steepness": 4.0}}],
    "controller": {"obstacle": {"r": 0.3, "R": 1.0}, "weight": {"kind": "positive"}},
    "sensing": {"detection": True},
    "simulation": {"dt": 0.05, "steps": 50, "max_speed": 2.0},
}


def test_a_3d_moving_box_is_known_where_it_was_last_seen(tmp_path):
    sc = scenario(tmp_path, LEAVING_3D)
    sim = Simulation(sc)
    law = sim.sensor.tracked[0]
    assert law.seen
    res = sim.run(progress=False)
    assert res.metrics["first_seen_step"] == [0] and res.detected[-1, 0] > 0
    known = res.known_geometry["known_pose"][0]
    assert not law.seen and known == pytest.approx(law.law.pose(law.seen_at).tolist())
    # the near face (x = 4.5 + dx) leaves the 2 m range of the agent at x = 4 at dx ~ 1.5
    assert known[0] == pytest.approx(law.seen_at * 1.0) and 1.2 < known[0] < 1.8
    assert res.obstacle_pose[-1, 0, 0] > known[0] + 0.5
    assert sim.controller.obstacles.poses()[0] == pytest.approx(known)


def test_a_damaged_obstacle_pose_is_refused(tmp_path):
    sc = scenario(tmp_path, CROSSING, **{"simulation.steps": 2})
    res = Simulation(sc).run(progress=False)
    save_run(res, tmp_path / "run", plots=False)
    arrays = dict(np.load(tmp_path / "run" / "trajectory.npz"))
    arrays["obstacle_pose"] = arrays["obstacle_pose"][:, :, :2]
    np.savez(tmp_path / "run" / "trajectory.npz", **arrays)
    with pytest.raises(
        MapError, match=r"obstacle_pose: expected floats of shape \(T, K, 3\) with T = 3 steps"
    ):
        load_run(tmp_path / "run")
