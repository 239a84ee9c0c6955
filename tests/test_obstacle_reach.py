"""``descswarm info`` on moving obstacles: each law, its reach over [0, steps dt], and a warning
when the footprint leaves the domain (descswarm_geo/obstacle_reach.py)."""

import json

import numpy as np
import pytest
import yaml

from descswarm_geo.cli import main
from descswarm_geo.mapfile import load_map
from descswarm_geo.obstacle_reach import swept_bounds
from descswarm_geo.plotting.poses import posed_geometry

MAP = {
    "version": 1,
    "name": "reach",
    "domain": {"bounds": [[0, 0], [10, 10]], "resolution": 1.0},
    "obstacles": [
        # straight out through x = 10: its right edge 2 + 2 t is at 10 at t = 4, past it at 4.5
        {"box": {"min": [1, 1], "max": [2, 2]}, "name": "runaway", "motion": {"velocity": [2, 0]}},
        {"circle": {"center": [8, 8], "radius": 1.0}, "name": "pillar"},
        # an L turning about its corner, drifting up
        {"polygon": [[4, 4], [6, 4], [6, 5], [5, 5], [5, 6], [4, 6]], "name": "ell",
         "motion": {"velocity": [0, 0.2], "yaw_rate": 0.7, "reference": [4, 4]}},
        # down and back up, once: it turns at y = 3.3 at t = 2.35, between two states
        {"box": {"min": [2.5, 7.5], "max": [3.5, 8.5]}, "name": "cart",
         "motion": {"waypoints": [[3, 8], [3, 3.3], [3, 6]], "speed": 2.0}},
    ],
    "agents": [{"position": [8.5, 5.5], "descriptor": {"type": "gaussian", "sigma": 1.0}}],
    "controller": {"obstacle": {"r": 0.2, "R": 0.5}},
    "simulation": {"dt": 0.5, "steps": 10},
}


@pytest.fixture
def map_file(tmp_path):
    path = tmp_path / "reach.yaml"
    path.write_text(yaml.safe_dump(MAP))
    return path


def test_info_json_gives_each_law_its_reach_and_when_it_leaves(map_file, capsys):
    assert main(["info", str(map_file), "--json"]) == 0
    out, err = capsys.readouterr()
    moving = json.loads(out)["moving_obstacles"]
    assert [(e["index"], e["name"], e["motion"]) for e in moving] == \
        [(0, "runaway", "velocity"), (2, "ell", "velocity"), (3, "cart", "waypoints")]
    runaway, ell, cart = moving
    assert runaway["velocity"] == [2.0, 0.0] and runaway["reference"] == [1.5, 1.5]
    assert runaway["t_end"] == 5.0
    np.testing.assert_allclose(runaway["reach"], [[1.0, 1.0], [12.0, 2.0]], rtol=0, atol=1e-12)
    assert runaway["leaves_domain_at"] == 4.5
    assert cart["speed"] == 2.0 and cart["loop"] is False
    # the lowest point, y = 3.3 - 0.5, is at t = 2.35 (the states at 2 and 2.5 have it at 3.5
    # and 3.6 - 0.5): the reach has the path's corner
    np.testing.assert_allclose(cart["reach"], [[2.5, 2.8], [3.5, 8.5]], rtol=0, atol=1e-12)
    assert ell["yaw_rate"] == 0.7 and ell["reference"] == [4.0, 4.0]
    assert ell["leaves_domain_at"] is None and cart["leaves_domain_at"] is None
    # the turning L: its posed geometry's bounds at every state, by shapely (the reach at states)
    sc = load_map(map_file, check_memory=False)
    law = sc.motion[2]
    boxes = np.array([posed_geometry(sc.obstacles.geoms[2], law.pose(t), law.reference).bounds
                      for t in np.arange(11) * 0.5])
    np.testing.assert_allclose(ell["reach"], [boxes[:, :2].min(0), boxes[:, 2:].max(0)],
                               rtol=0, atol=1e-12)
    assert err.strip().splitlines() == [
        (
            "descswarm: warning: obstacle 0 (runaway): reaches outside the domain [[0.0, 0.0], "
            "[10.0, 10.0]] at t = 4.5 s (its reach [[1.0, 1.0], [12.0, 2.0]])"
        )
    ]


def test_info_text_lines_and_a_static_map_has_none(map_file, tmp_path, capsys):
    assert main(["info", str(map_file)]) == 0
    out, err = capsys.readouterr()
    lines = [x.strip() for x in out.splitlines()]
    i = lines.index("moving_obstacles: 3")
    assert lines[i + 1] == ("obstacle 0: runaway: velocity [2.0, 0.0]/s, yaw_rate 0 rad/s, "
                            "reference [1.5, 1.5]")
    assert lines[i + 2] == "reach: [[1.0, 1.0], [12.0, 2.0]] over t in [0, 5] s"
    assert lines[i + 5] == \
        "obstacle 3: cart: waypoints (3, once) at speed 2/s, reference [3.0, 8.0]"
    assert "reaches outside the domain" in err
    still = dict(MAP, obstacles=[{k: v for k, v in o.items() if k != "motion"}
                                 for o in MAP["obstacles"]])
    (tmp_path / "still.yaml").write_text(yaml.safe_dump(still))
    assert main(["info", str(tmp_path / "still.yaml"), "--json"]) == 0
    out, err = capsys.readouterr()
    assert "moving_obstacles" not in json.loads(out) and err == ""


def test_swept_bounds_of_a_turned_3d_box():
    corners = np.array([[x, y, z] for x in (0, 2) for y in (0, 1) for z in (0, 3)], float)
    lo, hi = swept_bounds(corners, np.zeros(3), np.array([[1.0, 0.0, 0.5, np.pi / 2],
                                                          [0.0, 0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(lo, [[0.0, 0.0, 0.5], [0, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(hi, [[1.0, 2.0, 3.5], [2, 1, 3]], atol=1e-12)
