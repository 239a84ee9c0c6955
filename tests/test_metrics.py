"""Mission metrics: the obstacle clearance from a range query equals every point's nearest
obstacle."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import mesh_boxes, mesh_spheres, planar_points, polygon_lists

from descswarm_geo.geometry.mesh import MeshObstacles
from descswarm_geo.geometry.planar import PolygonObstacles, box
from descswarm_geo.grid import Grid
from descswarm_geo.metrics import obstacle_clearance

GRID2 = Grid.from_bounds([[-50, -50], [50, 50]], 1.0)  # range query reach: 1.41 m
GRID3 = Grid.from_bounds([[-10, -10, -10], [10, 10, 10]], 0.5)  # reach: 0.35 m


def _reference(obstacles, points):
    sd = obstacles.signed_distance(points)
    return float(sd.min()), int(np.count_nonzero(sd <= 0.0))


@given(polygon_lists(), planar_points(max_size=40))
def test_planar_clearance_is_the_min_signed_distance(polys, pts):
    obs = PolygonObstacles(polys)
    assert obstacle_clearance(obs, pts, GRID2) == _reference(obs, pts)


@settings(max_examples=30)
@given(st.lists(st.one_of(mesh_boxes(), mesh_spheres()), min_size=1, max_size=3),
       st.lists(st.tuples(*[st.floats(-9, 9)] * 3), min_size=1, max_size=30))
def test_mesh_clearance_is_the_min_signed_distance(meshes, pts):
    obs = MeshObstacles(meshes)
    pts = np.array(pts, dtype=float)
    assert obstacle_clearance(obs, pts, GRID3) == _reference(obs, pts)


def test_clearance_far_from_everything_and_inside():
    obs = PolygonObstacles([box((0, 0), (2, 2))])
    far = np.array([[30.0, 30.0], [-40.0, 10.0]])  # beyond the range query: full fallback
    assert obstacle_clearance(obs, far, GRID2) == _reference(obs, far)
    assert obstacle_clearance(obs, far, GRID2)[0] > 10
    mixed = np.vstack([far, [[1.0, 1.0], [2.0, 1.0], [2.5, 1.0]]])  # inside, on the edge, near
    assert obstacle_clearance(obs, mixed, GRID2) == (-1.0, 2)
