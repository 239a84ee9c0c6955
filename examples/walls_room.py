"""A walls-only room: a surface mesh (``solid: false``) that no solid could be.

``maps/mesh_walls.yaml`` reads ``maps/generated/walls_room.obj``: a 6 m x 5 m
room, 2.5 m high, with its floor and four walls but no ceiling (open at the
top, as a Gazebo room is), and a zero-thickness partition wall from the
middle of one long side.  The mesh is open (its boundary is the top edge of
the walls and of the partition) and the partition meets the floor and a wall
along T-junctions, so as a solid it would be refused; as a surface it has
unsigned distances and no inside.  Five agents start inside, on both sides of
the partition, with demand everywhere (also outside the room and above it).

The obstacle term u_obs sums over an obstacle's cells (eq. 10) and a surface
has none, so only the safety guard keeps the agents the obstacle term's r
from the walls; the checks: no recorded state within r of the surface and no
step that passes through it (each step segment is tested against every
triangle).

Run ``python examples/walls_room.py`` (``--write`` regenerates the OBJ file
from :func:`walls_room_mesh`); :func:`main` prints the numbers and returns them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
MAP = ROOT / "maps" / "mesh_walls.yaml"
MESH = ROOT / "maps" / "generated" / "walls_room.obj"

#: the room's box [lo, hi] in metres and the partition's end (x, y_max)
ROOM = ((0.0, 0.0, 0.0), (6.0, 5.0, 2.5))
PARTITION = (3.0, 3.0)


def walls_room_mesh():
    """The room's floor and walls (no ceiling) and the partition, as one open trimesh."""
    import trimesh

    lo, hi = np.array(ROOM[0]), np.array(ROOM[1])
    shell = trimesh.creation.box(bounds=np.stack([lo, hi]))
    shell = trimesh.Trimesh(shell.vertices, shell.faces[shell.face_normals[:, 2] < 0.5])
    x, y1 = PARTITION
    quad = np.array([[x, lo[1], lo[2]], [x, y1, lo[2]], [x, y1, hi[2]], [x, lo[1], hi[2]]])
    partition = trimesh.Trimesh(quad, [[0, 1, 2], [0, 2, 3]])
    return trimesh.util.concatenate([shell, partition])


def crossing_steps(mesh, positions) -> int:
    """How many steps ``positions[k] -> positions[k + 1]`` ``(T, N, 3)`` cross a triangle."""
    from trimesh.ray.ray_triangle import RayMeshIntersector

    a = positions[:-1].reshape(-1, 3)
    b = positions[1:].reshape(-1, 3)
    length = np.linalg.norm(b - a, axis=1)
    moved = length > 0
    a, length = a[moved], length[moved]
    dirs = (b[moved] - a) / length[:, None]
    loc, ray, _ = RayMeshIntersector(mesh).intersects_location(a, dirs, multiple_hits=True)
    t = np.einsum("ij,ij->i", loc - a[ray], dirs[ray])
    return int(np.unique(ray[t <= length[ray]]).size)


def main(steps=None, *, write=False) -> dict:
    """Run the walls-only room for ``steps`` (default the map's); the numbers and checks."""
    from descswarm_geo.mapfile import load_map
    from descswarm_geo.simulation import Simulation

    if write:
        MESH.parent.mkdir(exist_ok=True)
        walls_room_mesh().export(MESH)
    sc = load_map(MAP)
    res = Simulation(sc).run(steps=steps, progress=False)
    m = res.metrics
    mesh = sc.obstacles.meshes[0]
    r = sc.obstacle_term.r
    out = {
        "steps": m["steps"],
        "obstacle_r": r,
        "min_obstacle_distance": m["min_obstacle_distance"],
        "collisions": m["collisions"],
        "guard_interventions": m["guard_interventions"],
        "crossing_steps": crossing_steps(mesh, res.p[:, :, :3]),
        "mask_cells": int(sc.obstacles.masks(sc.grid).nnz),
        "J_initial": m["J_initial"],
        "J_final": m["J_final"],
    }
    out["checks"] = {
        "no state within r of the walls": out["min_obstacle_distance"] >= r,
        "no collisions": out["collisions"] == 0,
        "no step through a wall": out["crossing_steps"] == 0,
        "a surface has no mask cells": out["mask_cells"] == 0,
    }
    for key, value in out.items():
        print(f"{key:24s} {value}")
    return out


if __name__ == "__main__":
    main(write="--write" in sys.argv[1:])
