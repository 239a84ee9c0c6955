"""3-D detection of moving meshes (sensing/moving.py): a mesh sensed in its map frame, with the
agents moved there, is the mesh sensed where it is; the known part sits at its known pose."""

import numpy as np
import pytest
import trimesh

from descswarm_geo import Grid
from descswarm_geo.descriptors import Sigmoid
from descswarm_geo.geometry.mesh import MeshObstacles, box
from descswarm_geo.geometry.motion import ConstantVelocity, body_to_world
from descswarm_geo.geometry.moving import MovingObstacles
from descswarm_geo.sensing import MeshSensor, MovingSensor

GRID = Grid.from_bounds([[0, 0, 0], [10, 8, 4]], 0.25)
LO, HI = np.array([2.0, 3.0, 1.0]), np.array([3.0, 5.0, 3.0])
REF = (LO + HI) / 2
AGENT = np.array([[4.0, 4.0, 2.0, 0.3]])
SENSE = {"threshold": 0.5}


def _moving(velocity, yaw_rate=0.0, t=0.0):
    law = ConstantVelocity(reference=REF, velocity=np.asarray(velocity, float), yaw_rate=yaw_rate)
    return MovingObstacles(MeshObstacles([box(LO, HI)], ["crate"]), [law], t=t)


def test_a_translated_mesh_is_sensed_as_the_mesh_built_there():
    # dx = 1.5 m, a whole number of cells: the body grid's voxels are the world grid's, moved
    moved = _moving([1.5, 0.0, 0.0], t=1.0)
    there = MeshObstacles([box(LO + [1.5, 0, 0], HI + [1.5, 0, 0])], ["crate"])
    desc = [Sigmoid(range=2.0)]
    agent = np.array([[5.5, 4.2, 2.1, 0.3]])
    s = MovingSensor(moved, GRID, desc, states=agent, **SENSE)
    ref = MeshSensor(there, GRID, desc, states=agent, **SENSE)
    inner = s.groups[0][1]
    assert 0 < ref.fractions()[0] < 1
    np.testing.assert_allclose(s.fractions(), ref.fractions(), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(inner.known_faces(0), ref.known_faces(0))
    np.testing.assert_array_equal(np.sort(s.known_masks().indices),
                                  np.sort(ref.known_masks().indices))
    # the whole crate, known from the start: its masks at the pose are those of the moved box
    full = MovingSensor(moved, GRID, desc, known=[True], states=agent, **SENSE)
    np.testing.assert_array_equal(full.known_masks().toarray(), there.masks(GRID).toarray())


def test_the_known_pose_follows_while_in_view_and_stays_where_last_seen():
    moved = _moving([1.0, 0.0, 0.0], yaw_rate=0.5)
    s = MovingSensor(moved, GRID, [Sigmoid(range=2.0)], states=AGENT, **SENSE)
    law = s.tracked[0]
    assert law.seen and s.fractions()[0] > 0
    moved.set_time(0.4)
    s.update(AGENT)
    np.testing.assert_allclose(s.known_obstacles().poses()[0], moved.poses()[0])
    grown = s.fractions()[0]
    moved.set_time(6.0)  # the crate is at x 8-9, out of the 2 m range
    s.update(AGENT)
    assert not law.seen and law.seen_at == pytest.approx(0.4)
    assert s.fractions()[0] == grown  # nothing is forgotten
    known = s.known_obstacles()
    frozen = moved.motions[0].pose(0.4)
    np.testing.assert_allclose(known.poses()[0], frozen)
    out = s.known_geometry()
    assert out["dim"] == 3 and np.allclose(out["known_pose"], [frozen])
    assert out["obstacles"][0]["index"] == 0 and out["obstacles"][0]["faces"]
    # the known surface at the known pose is the known sub-faces built at that pose
    part = s.groups[0][1].known_obstacles()._surfaces[0].meshes[0]
    built = MeshObstacles(
        [trimesh.Trimesh(body_to_world(part.vertices, REF, frozen), part.faces, process=False)],
        solid=False,
    )
    pts = np.random.default_rng(3).uniform([1, 2, 0], [6, 6, 4], (40, 3))
    np.testing.assert_allclose(known.signed_distance(pts), built.signed_distance(pts),
                               rtol=0, atol=1e-9)
    # its known voxels, at the known pose, lie in the crate built at that pose (up to a cell)
    cells = known.masks(GRID).indices
    assert cells.size
    crate = MeshObstacles([trimesh.Trimesh(body_to_world(box(LO, HI).vertices, REF, frozen),
                                           box(LO, HI).faces)])
    centres = GRID.lo + (np.stack(np.unravel_index(cells, GRID.shape), 1) + 0.5) * GRID.step
    assert crate.signed_distance(centres).max() <= 0.5 * np.linalg.norm(GRID.step)
