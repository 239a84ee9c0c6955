"""Surface-only meshes (``solid=False``, map key ``solid: false``) and the mesh checks' messages.

Oracles independent of the module: trimesh's own closest point on triangles
scanned over every triangle (``trimesh.triangles.closest_point``), and its
edge grouping for the number of boundary edges.
"""

import importlib.util
import textwrap
from pathlib import Path

import numpy as np
import pytest
import trimesh

from descswarm_geo.errors import ConfigError, GeometryError, MapError
from descswarm_geo.geometry._mesh_check import edge_counts, surface_defects
from descswarm_geo.geometry.mesh import MeshObstacles, box
from descswarm_geo.grid import Grid
from descswarm_geo.mapfile import load_map

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location(
    "examples_walls_room", ROOT / "examples" / "walls_room.py"
)
_example = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_example)
walls_room_mesh = _example.walls_room_mesh

TOL = 1e-9


def brute_closest(mesh, points):
    """Closest points ``(n, 3)`` and distances ``(n,)`` by trimesh over every triangle."""
    tri = np.asarray(mesh.triangles)
    F, n = len(tri), len(points)
    c = trimesh.triangles.closest_point(np.tile(tri, (n, 1, 1)), np.repeat(points, F, axis=0))
    c = c.reshape(n, F, 3)
    d = np.linalg.norm(c - points[:, None], axis=2)
    j = d.argmin(axis=1)
    return c[np.arange(n), j], d[np.arange(n), j]


def _boundary_edges(mesh):
    return len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))


@pytest.fixture(scope="module")
def walls():
    return walls_room_mesh()


# ------------------------------------------------------------ distances
def test_unsigned_distance_and_nearest_points_match_a_full_scan(walls):
    obs = MeshObstacles([walls], ["room"], solid=False)
    rng = np.random.default_rng(3)
    lo, hi = walls.bounds
    pts = lo + rng.uniform(-0.3, 1.3, (60, 3)) * (hi - lo)
    # and points just off the walls, the partition's free edge and the open top rim
    near = np.array([[0.01, 2.0, 1.0], [3.0 - 1e-6, 1.0, 1.0], [3.0, 3.0 + 1e-4, 1.2],
                     [6.0, 2.5, 2.5 + 1e-3], [2.0, 5.0 + 1e-7, 2.4], [1.5, 1.5, 1e-5]])
    pts = np.vstack([pts, near])
    _, d_ref = brute_closest(walls, pts)
    res = obs.nearest(pts, within=np.inf)
    assert res.agent.tolist() == list(range(len(pts)))
    assert np.all(res.distance >= 0)
    assert np.abs(res.distance - d_ref).max() <= TOL
    # the nearest point is on the surface at the reported distance (ties may pick another)
    assert np.abs(np.linalg.norm(res.point - pts, axis=1) - d_ref).max() <= TOL
    assert brute_closest(walls, res.point)[1].max() <= TOL
    assert np.abs(obs.signed_distance(pts) - d_ref).max() <= TOL
    inside = np.array([[1.0, 1.0, 1.0]])  # in the room: the distance is positive, to a wall
    assert obs.signed_distance(inside).tolist() == [1.0]


def test_a_surface_has_no_inside_and_no_mask_cells(walls):
    crate = box([4.0, 3.5, 0.0], [5.0, 4.5, 0.8])
    mixed = MeshObstacles([walls, crate], ["room", "crate"], solid=[False, True])
    alone = MeshObstacles([crate], ["crate"])
    assert not mixed.solid and mixed.solid_flags.tolist() == [False, True]
    grid = Grid([-1, -1, -0.5], [7, 6, 3.5], 0.25)
    M = mixed.masks(grid)
    assert M.shape == (2, grid.size)
    assert M[[0]].nnz == 0  # nothing inside the room's walls, although they enclose it
    assert M[[1]].indices.tolist() == alone.masks(grid).indices.tolist() and M[[1]].nnz > 0
    pts = np.array([[1.0, 1.0, 1.0], [3.0, 1.0, 1.0], [4.5, 4.0, 0.4], [0.0, 2.0, 1.0]])
    assert mixed.contains(pts).tolist() == [False, False, True, False]
    assert mixed.measures().tolist() == [0.0, pytest.approx(0.8)]
    d = mixed.signed_distance(pts)
    assert d[2] < 0 and d[0] > 0 and d[1] == 0.0 and d[3] == 0.0
    sub = mixed.subset([1, 0])
    assert sub.solid_flags.tolist() == [True, False] and sub.names == ("crate", "room")


def test_solid_flags_are_checked_and_the_old_name_still_works(walls):
    with pytest.raises(ConfigError, match=r"solid: expected a bool or 2 bools"):
        MeshObstacles([walls, box([0, 0, 0], [1, 1, 1])], solid=[False])
    with pytest.raises(ConfigError, match="at most one"):
        MeshObstacles([walls], solid=False, require_watertight=False)
    assert not MeshObstacles([walls], require_watertight=False).solid


# ------------------------------------------------------------ what is wrong
def test_an_open_mesh_is_refused_as_a_solid_with_its_boundary_edge_count(walls):
    with pytest.raises(GeometryError) as err:
        MeshObstacles([box([0, 0, 0], [1, 1, 1]), walls], ["crate", "room"])
    msg = str(err.value)
    n = _boundary_edges(walls)
    assert n == 8  # the top rim of the walls (4) and the partition's outline (4)
    assert msg.startswith("obstacle 'room' (index 1): ")
    assert f"an open boundary: {n} boundary edges" in msg and "not watertight" in msg
    assert "`solid: false`" in msg and "solid=False" in msg
    assert "require_watertight" not in msg and "0 open edges" not in msg


def test_non_manifold_edges_are_named():
    # three triangles on one edge (a "book"), closed by nothing: 1 non-manifold edge
    V = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0], [0, 1, 0], [-1, -1, 0]], float)
    mesh = trimesh.Trimesh(V, [[0, 1, 2], [1, 0, 3], [0, 1, 4]], process=False)
    assert edge_counts(mesh.faces)[1] == 1
    with pytest.raises(GeometryError, match="non-manifold edges: 1 edges on more than two"):
        MeshObstacles([mesh], ["book"])
    assert MeshObstacles([mesh], solid=False).signed_distance(np.array([[0, 0, 2.0]])) == 1.0


def test_closed_but_inconsistently_wound_mesh_is_named():
    m = box([0, 0, 0], [1, 1, 1])
    faces = m.faces.copy()
    faces[0] = faces[0][::-1]
    flipped = trimesh.Trimesh(m.vertices, faces, process=False)
    assert surface_defects(flipped.faces) == [
        "inconsistent winding: 3 edges whose two faces run the same way along it"
    ]
    with pytest.raises(GeometryError) as err:
        MeshObstacles([flipped], ["flipped"])
    msg = str(err.value)
    assert "not consistently wound" in msg and "not watertight" not in msg
    assert "`solid: false`" in msg and "fix_winding" in msg


@pytest.mark.parametrize("name", ["box.obj", "torus.STL", "fixed_top.ply"])
def test_closed_shipped_meshes_have_no_defects(name):
    from descswarm_geo.geometry.mesh import load_mesh

    models = ROOT / "tests" / "data" / "realmaps" / "meshes" / "trimesh" / "models"
    assert edge_counts(load_mesh(models / name).faces) == (0, 0, 0)


# ------------------------------------------------------------ map files
def _map(tmp_path, extra=""):
    walls_room_mesh().export(tmp_path / "walls.obj")
    text = textwrap.dedent("""\
        version: 1
        domain: {bounds: [[-1, -1, -0.5], [7, 6, 3.5]], resolution: 0.5}
        obstacles:
          - box: {min: [4, 3.5, 0], max: [5, 4.5, 0.8]}
          - mesh: walls.obj
        """) + extra + textwrap.dedent("""\
        task: {type: static, demand: 1.0}
        agents:
          - position: [1, 1, 1]
            descriptor: {type: gaussian, peak: 1.0, sigma: 0.6}
        """)
    path = tmp_path / "m.yaml"
    path.write_text(text)
    return path


def test_map_refuses_an_open_mesh_naming_its_entry_and_the_key(tmp_path):
    with pytest.raises(MapError) as err:
        load_map(_map(tmp_path))
    msg = str(err.value)
    assert msg.startswith(f"{tmp_path / 'm.yaml'}: obstacles[1]: ")
    assert "open boundary: 8 boundary edges" in msg and "`solid: false`" in msg
    assert "require_watertight" not in msg


def test_map_accepts_an_open_mesh_with_solid_false(tmp_path):
    sc = load_map(_map(tmp_path, "    solid: false\n"))
    obs = sc.obstacles
    assert obs.solid_flags.tolist() == [True, False]
    M = obs.masks(sc.grid)
    assert M[[1]].nnz == 0 and M[[0]].nnz > 0
    assert sc.resolved["obstacles"][1]["solid"] is False
    with pytest.raises(MapError, match=r"obstacles\[1\]: .*open boundary"):
        load_map(_map(tmp_path, "    solid: true\n"))
