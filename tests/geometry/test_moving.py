"""Moving obstacles (geometry/moving.py, geometry/motion.py): a moved obstacle answers as the
same geometry built at the moved pose (eq. 8's c_i^k(t) and Q_obs^k(t))."""

import math

import numpy as np
import pytest
import shapely
import shapely.affinity
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as hs

from descswarm_geo.geometry._footprint import scanline_keys
from descswarm_geo.geometry.mesh import MeshObstacles
from descswarm_geo.geometry.mesh import box as mesh_box
from descswarm_geo.geometry.motion import ConstantVelocity, Keyframes, Waypoints, body_to_world
from descswarm_geo.geometry.moving import MovingObstacles
from descswarm_geo.geometry.planar import PolygonObstacles, box
from descswarm_geo.grid import Grid
from tests import strategies as st

GRID2 = Grid.from_bounds([[-30, -30], [30, 30]], 0.5)
GRID3 = Grid.from_bounds([[-6, -6, -3], [6, 6, 3]], 0.25)


def _at_pose(static, ref, pose):
    d = np.asarray(pose[:-1], dtype=float)
    law = ConstantVelocity(np.asarray(ref, dtype=float), velocity=d, yaw_rate=float(pose[-1]))
    return MovingObstacles(static, [law], t=1.0)


def _planar_moved(geom, ref, pose):
    g = shapely.affinity.rotate(geom, pose[2], origin=tuple(ref), use_radians=True)
    return shapely.affinity.translate(g, pose[0], pose[1])


def _masks_agree(moving, reference, grid, tol=1e-9):
    """Same cells, but for centres within ``tol`` of the boundary (rounding decides those)."""
    a = moving.masks(grid).toarray()[0] > 0
    b = reference.masks(grid).toarray()[0] > 0
    differ = np.flatnonzero(a != b)
    if not differ.size:
        return True
    d = reference.signed_distance(grid.centres()[differ])
    return bool(np.all(np.abs(d) <= tol))


@settings(max_examples=25)
@given(geom=st.polygons(), pose=st.obstacle_poses(2),
       points=st.planar_points(1, 20))
def test_planar_moved_obstacle_is_the_geometry_built_at_the_pose(geom, pose, points):
    # eq. 8 at time t: nearest points, signed distances, containment and masks of a moved
    # polygon are those of the polygon built at the moved pose
    ref = np.array(geom.centroid.coords[0])
    moving = _at_pose(PolygonObstacles([geom]), ref, pose)
    built = PolygonObstacles([_planar_moved(geom, ref, pose)])
    p = np.asarray(points, dtype=float)
    a, b = moving.nearest(p, within=6.0), built.nearest(p, within=6.0)
    close = np.abs(built.signed_distance(p) - 6.0) < 1e-9  # at the range's edge either way
    keep_a = ~close[a.agent]
    keep_b = ~close[b.agent]
    assert np.array_equal(a.agent[keep_a], b.agent[keep_b])
    np.testing.assert_allclose(a.distance[keep_a], b.distance[keep_b], atol=1e-9)
    # the nearest point need not be unique (a point on the medial axis is as far from two
    # edges): each reported point lies on the moved boundary, at the reported distance
    moved = _planar_moved(geom, ref, pose)
    on = shapely.distance(moved.boundary, shapely.points(a.point[keep_a]))
    np.testing.assert_allclose(on, 0.0, atol=1e-7)
    gap = np.linalg.norm(p[a.agent[keep_a]] - a.point[keep_a], axis=1)
    np.testing.assert_allclose(gap, np.abs(a.distance[keep_a]), atol=1e-7)
    np.testing.assert_allclose(moving.signed_distance(p), built.signed_distance(p), atol=1e-9)
    edge = np.abs(built.signed_distance(p)) < 1e-9
    assert np.array_equal(moving.contains(p)[~edge], built.contains(p)[~edge])
    assert _masks_agree(moving, built, GRID2)
    # the box at the pose holds the moved obstacle (the moved map box: not always the tightest)
    lo, hi = moving.bounds()[0]
    assert np.all(lo <= built.bounds()[0][0] + 1e-9) and np.all(hi >= built.bounds()[0][1] - 1e-9)


def _mesh_moved(mesh, ref, pose):
    m = mesh.copy()
    T = trimesh.transformations.rotation_matrix(pose[3], [0, 0, 1], point=ref)
    T[:3, 3] += pose[:3]
    m.apply_transform(T)
    return m


@settings(max_examples=10)
@given(pose=st.obstacle_poses(3), sides=st.obstacle_poses(3))
def test_mesh_moved_obstacle_is_the_geometry_built_at_the_pose(pose, sides):
    # the same in 3-D (FCL nearest points, winding-number containment, column masks),
    # a yaw about z through the box's centre
    size = 0.5 + np.abs(sides[:3]) / 4.0
    lo = np.array([-1.0, -0.5, -1.0])
    mesh = mesh_box(lo, lo + size)
    ref = lo + size / 2
    pose = pose.copy()
    pose[2] = pose[2] / 4.0  # stay inside the grid's height
    moving = _at_pose(MeshObstacles([mesh]), ref, pose)
    built = MeshObstacles([_mesh_moved(mesh, ref, pose)])
    rng = np.random.default_rng(7)
    p = rng.uniform(-5, 5, (25, 3))
    a, b = moving.nearest(p, within=2.0), built.nearest(p, within=2.0)
    assert np.array_equal(a.agent, b.agent)
    np.testing.assert_allclose(a.distance, b.distance, atol=1e-9)
    np.testing.assert_allclose(a.point, b.point, atol=1e-7)
    np.testing.assert_allclose(moving.signed_distance(p), built.signed_distance(p), atol=1e-9)
    assert np.array_equal(moving.contains(p), built.contains(p))
    assert _masks_agree(moving, built, GRID3)


def test_mask_changes_are_the_cells_that_entered_and_left():
    # incremental masks: between two times only the reported cells change, and the masks
    # assembled from the changes are the masks computed afresh
    geom = shapely.Polygon([[0, 0], [4, 0], [4, 1], [0, 3]])
    law = ConstantVelocity(np.array(geom.centroid.coords[0]), velocity=np.array([0.7, -0.2]),
                           yaw_rate=0.3)
    moving = MovingObstacles(PolygonObstacles([geom, box([10, 10], [12, 12])]), [law, None])
    grid = Grid.from_bounds([[-10, -10], [20, 20]], 0.25)
    before = moving.masks(grid).toarray()
    moving.mask_changes(grid)
    for t in (0.3, 0.9, 2.5):
        moving.set_time(t)
        change = moving.mask_changes(grid)
        after = moving.masks(grid).toarray()
        assert np.array_equal(change.masks.toarray(), after)
        diff = np.flatnonzero(np.any(after != before, axis=0))
        assert np.array_equal(change.cells, diff)
        assert change.rows.tolist() == [0] and before[1].sum() == after[1].sum()
        entered = np.zeros(grid.size, bool)
        entered[change.entered[0]] = True
        assert np.array_equal(entered, (after[0] > before[0]))
        before = after
    # a pose that did not change is not looked at
    assert len(moving.mask_changes(grid).rows) == 0


@settings(max_examples=20)
@given(geoms=hs.lists(hs.one_of(st.polygons(), st.lattice_polygons()), min_size=1, max_size=3),
       speeds=hs.lists(st.obstacle_poses(2), min_size=3, max_size=3),
       times=hs.lists(hs.integers(1, 40), min_size=1, max_size=4))
def test_mask_changes_are_the_set_differences_of_the_footprints(geoms, speeds, times):
    # the incremental masks (footprints as runs, entered / left found run against run) give
    # per step exactly the set differences of the full cell sets of the row scanline at the
    # old and the new pose, sorted and unique, and the masks are those cell sets; rotations,
    # holes, multipolygons and edges through cell centres (lattice polygons, 0.25 m steps)
    laws = [ConstantVelocity(np.array(g.centroid.coords[0]), velocity=v[:2] / 4,
                             yaw_rate=v[2] / 4) for g, v in zip(geoms, speeds)]
    laws[-1] = None if len(geoms) > 1 and speeds[0][0] > 2 else laws[-1]  # sometimes a still one
    moving = MovingObstacles(PolygonObstacles(geoms), laws)
    grid = Grid.from_bounds([[-20, -15], [22, 18]], 0.5)
    ks = [int(k) for k in moving.moving]

    def full():  # the reference: every cell of the row scanline at the current poses
        G = grid.size
        key = scanline_keys(moving._moved_edges(ks, moving.poses()[ks]), grid)
        parts = np.split(np.unique(key), np.searchsorted(np.unique(key), np.arange(1, len(ks)) * G))
        return {k: part - j * G for j, (k, part) in enumerate(zip(ks, parts))}

    moving.mask_changes(grid)
    before = full()
    t = 0.0
    for dt in times:
        t += dt / 10
        moving.set_time(t)
        change = moving.mask_changes(grid)
        after = full()
        M = change.masks.tocsr()
        for k in ks:
            assert np.array_equal(M.indices[M.indptr[k]:M.indptr[k + 1]], after[k])
        came = {k: np.setdiff1d(after[k], before[k]) for k in ks}
        went = {k: np.setdiff1d(before[k], after[k]) for k in ks}
        assert change.rows.tolist() == [k for k in ks if came[k].size or went[k].size]
        for r, k in enumerate(change.rows):
            assert np.array_equal(change.entered[r], came[k])
            assert np.array_equal(change.left[r], went[k])
        before = after


def test_3d_mask_changes_are_the_set_differences_of_the_meshes_built_at_the_poses():
    # 3-D: the footprints are z-column runs of the moved triangles' crossing count; per step the
    # masks are those of the meshes built at the poses and entered / left the set differences
    ball = trimesh.creation.icosphere(subdivisions=2, radius=1.1)
    cube = mesh_box([1.0, -2.0, -1.0], [2.0, -0.5, 0.5])
    refs = [np.zeros(3), np.array([1.5, -1.25, -0.25])]
    laws = [ConstantVelocity(refs[0], velocity=np.array([0.9, 0.35, -0.2]), yaw_rate=0.4),
            ConstantVelocity(refs[1], velocity=np.array([-0.5, 0.6, 0.3]), yaw_rate=-1.3)]
    moving = MovingObstacles(MeshObstacles([ball, cube]), laws)
    grid = Grid.from_bounds([[-4, -4, -3], [4, 4, 3]], 0.25)

    def built():  # the reference: each mesh moved by trimesh and rasterised afresh
        out = []
        for mesh, ref, pose in zip((ball, cube), refs, moving.poses()):
            M = MeshObstacles([_mesh_moved(mesh, ref, pose)]).masks(grid)
            out.append(np.sort(M.indices))
        return out

    moving.mask_changes(grid)
    before = built()
    for t in (0.25, 0.5, 1.3, 2.0):
        moving.set_time(t)
        change = moving.mask_changes(grid)
        after = built()
        M = change.masks.tocsr()
        assert change.rows.tolist() == [0, 1]
        for k in range(2):
            assert np.array_equal(M.indices[M.indptr[k]:M.indptr[k + 1]], after[k])
            assert np.array_equal(change.entered[k], np.setdiff1d(after[k], before[k]))
            assert np.array_equal(change.left[k], np.setdiff1d(before[k], after[k]))
        before = after


def test_pose_laws():
    ref = np.array([1.0, 1.0])
    v = ConstantVelocity(ref, velocity=np.array([1.0, 2.0]), yaw_rate=0.5)
    assert v.pose(2.0).tolist() == [2.0, 4.0, 1.0]
    w = Waypoints(ref, points=np.array([[0, 0], [2, 0], [2, 2]]), speed=1.0, loop=False)
    assert w.pose(0.0).tolist() == [-1.0, -1.0, 0.0]  # at the first waypoint
    assert w.pose(3.0).tolist() == [1.0, 0.0, 0.0]
    assert w.pose(100.0).tolist() == [1.0, 1.0, 0.0]  # stops at the end
    loop = Waypoints(ref, points=np.array([[0, 0], [2, 0], [2, 2]]), speed=1.0, loop=True)
    total = 4.0 + math.sqrt(8.0)
    np.testing.assert_allclose(loop.pose(total + 1.0), loop.pose(1.0), atol=1e-12)
    k = Keyframes(ref, times=np.array([1.0, 3.0]), positions=np.array([[1, 1], [5, 1]]),
                  yaws=np.array([0.0, 1.0]))
    assert k.pose(0.0).tolist() == [0.0, 0.0, 0.0]  # held before the first
    assert k.pose(2.0).tolist() == [2.0, 0.0, 0.5]
    assert k.pose(9.0).tolist() == [4.0, 0.0, 1.0]  # held after the last
    # the pose is the transform of the map geometry: the reference point goes to ref + d
    np.testing.assert_allclose(body_to_world(ref[None], ref, k.pose(2.0)), [[3.0, 1.0]])


def test_subset_and_static_rows_keep_their_masks():
    geoms = [box([0, 0], [1, 1]), box([5, 5], [6, 6])]
    law = ConstantVelocity(np.array([0.5, 0.5]), velocity=np.array([1.0, 0.0]))
    moving = MovingObstacles(PolygonObstacles(geoms), [law, None], t=2.0)
    sub = moving.subset([0])
    assert sub.t == 2.0 and sub.contains(np.array([[2.5, 0.5]])).tolist() == [True]
    grid = Grid.from_bounds([[-2, -2], [8, 8]], 0.5)
    static_row = PolygonObstacles(geoms).masks(grid).toarray()[1]
    assert np.array_equal(moving.masks(grid).toarray()[1], static_row)
    with pytest.raises(ValueError, match="motions: expected 2 entries"):
        MovingObstacles(PolygonObstacles(geoms), [law])
