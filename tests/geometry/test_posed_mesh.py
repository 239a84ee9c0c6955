"""Masks of a posed mesh obstacle by column runs (geometry/_posed_mesh.py): Q_obs^k(t) of eq. 8
at a pose is the cells whose centre the obstacle holds, the same cells as the moved query points
tested in the map frame (MovingObstacles today) and as the mesh built at the pose (issue 12)."""

import math

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as hs

from descswarm_geo.errors import GeometryError
from descswarm_geo.geometry._footprint import expand_runs
from descswarm_geo.geometry._posed_mesh import posed_mask_cells, posed_mask_runs
from descswarm_geo.geometry.mesh import MeshObstacles
from descswarm_geo.geometry.motion import ConstantVelocity
from descswarm_geo.geometry.moving import MovingObstacles, posed_box_cells
from descswarm_geo.grid import Grid
from tests import strategies as st

GRID = Grid.from_bounds([[-4, -4, -3], [4, 4, 3]], 0.25)


def _bumpy():
    """A concave, star-shaped closed mesh: a z column can cross it four times."""
    m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    v = m.vertices
    r = 1.4 + 0.5 * np.sin(3 * np.arctan2(v[:, 1], v[:, 0])) * np.cos(3 * v[:, 2])
    return trimesh.Trimesh(v * r[:, None], m.faces)


MESHES = {
    "box": lambda: trimesh.creation.box(bounds=[[-1, -0.5, -0.75], [1, 1.0, 0.75]]),
    "icosphere": lambda: trimesh.creation.icosphere(subdivisions=2, radius=1.3),
    "torus": lambda: trimesh.creation.torus(1.2, 0.4, major_sections=24, minor_sections=12),
    "concave": _bumpy,
}
_OBSTACLES = {}


def _obstacles(name):
    if name not in _OBSTACLES:
        mesh = MESHES[name]()
        _OBSTACLES[name] = (mesh, MeshObstacles([mesh]), np.asarray(mesh.centroid))
    return _OBSTACLES[name]


def _check(name, pose):
    """The runs are canonical and their cells are both oracles' cells, with no slack."""
    mesh, obs, ref = _obstacles(name)
    d = np.asarray(pose[:3], dtype=float)
    moving = MovingObstacles(obs, [ConstantVelocity(ref, velocity=d, yaw_rate=float(pose[3]))],
                             t=1.0)
    pose = moving.poses()[0]
    starts, stops = posed_mask_runs(obs, 0, GRID, ref, pose)
    assert starts.dtype == stops.dtype == np.int64
    assert np.all(stops > starts) and np.all(starts[1:] > stops[:-1])  # sorted, disjoint, apart
    cells = posed_mask_cells(obs, 0, GRID, ref, pose)
    assert cells.size == int((stops - starts).sum())
    # the reference path: every cell centre of the posed box moved into the map frame and
    # tested with the static obstacle's closed-region test
    assert np.array_equal(cells, posed_box_cells(obs, obs.bounds()[0], GRID, ref, pose))
    # what mask_changes uses
    assert np.array_equal(cells, expand_runs(*moving._runs_at(0, GRID, pose)))
    # the mesh built at the pose, rasterised by the static column count
    built = mesh.copy()
    T = trimesh.transformations.rotation_matrix(pose[3], [0, 0, 1], point=ref)
    T[:3, 3] += pose[:3]
    built.apply_transform(T)
    assert np.array_equal(cells, np.sort(MeshObstacles([built]).masks(GRID).indices))
    return cells


@pytest.mark.parametrize("name", sorted(MESHES))
def test_posed_masks_at_exact_yaws_and_lattice_shifts(name):
    # yaw 0, +-pi/2 and pi, shifts by whole and half cells (faces of the box then pass exactly
    # through cell centres: on the surface counts in, in both oracles alike), sub-cell offsets,
    # and a shift that pushes the obstacle partly off the grid
    shifts = [(0.0, 0.0, 0.0), (0.125, -0.375, 0.125), (0.5, 0.25, -0.25), (0.03, 0.011, -0.07),
              (3.2, -3.1, 2.0)]
    for k, shift in enumerate(shifts):
        for yaw in (0.0, math.pi / 2, -math.pi / 2, math.pi, 0.7 + 0.3 * k):
            cells = _check(name, np.array([*shift, yaw]))
            assert cells.size > 0


@settings(max_examples=12)
@given(name=hs.sampled_from(sorted(MESHES)), pose=st.obstacle_poses(3))
def test_posed_masks_at_random_poses(name, pose):
    pose = pose.copy()
    pose[2] = pose[2] / 2.0  # mostly inside the grid's height
    _check(name, pose)


def test_posed_masks_of_surfaces_and_off_grid_obstacles_are_empty():
    mesh, obs, ref = _obstacles("icosphere")
    far = np.array([20.0, 0.0, 0.0, 0.3])
    assert posed_mask_cells(obs, 0, GRID, ref, far).size == 0
    walls = MeshObstacles([mesh], solid=False)
    starts, stops = posed_mask_runs(walls, 0, GRID, ref, np.zeros(4))
    assert starts.size == stops.size == 0
    # a box whose only column runs along its vertical edge: no crossing is robust, the one
    # centre on its surface is decided point by point (and is in)
    corner = trimesh.creation.box(bounds=[[0.125, 0.125, 0.0], [0.2, 0.2, 0.2]])
    obs = MeshObstacles([corner])
    cells = posed_mask_cells(obs, 0, GRID, np.zeros(3), np.zeros(4))
    assert cells.tolist() == GRID.flat_index(GRID.cell_index([[0.15, 0.15, 0.15]])).tolist()
    moving = MovingObstacles(obs, [ConstantVelocity(np.zeros(3), velocity=np.zeros(3))])
    assert np.array_equal(cells, expand_runs(*moving._runs_at(0, GRID, np.zeros(4))))
    with pytest.raises(GeometryError, match="3-D grid"):
        posed_mask_runs(obs, 0, Grid.from_bounds([[-4, -4], [4, 4]], 0.25), ref, np.zeros(4))
