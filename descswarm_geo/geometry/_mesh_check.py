"""Preparing and checking the meshes of :class:`~descswarm_geo.geometry.mesh.MeshObstacles`.

Vertices are merged by position (:func:`merge`), then a *solid* obstacle must
be a closed, consistently wound surface enclosing a volume (turned outward if
inverted); a *surface* obstacle (``solid=False``, map key ``solid: false``) is
used as it is.  :func:`surface_defects` says what keeps a mesh from being
closed, so that an error can name it (an open boundary, non-manifold edges,
inconsistent winding) together with the way to accept the mesh as a surface.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

from ..errors import GeometryError
from ._triangles import local_frame

__all__ = ["edge_counts", "merge", "prepare", "surface_defects", "volume"]

#: vertices that agree to this many decimals are merged (trimesh's tol.merge = 1e-8 m);
#: :func:`merge` adds one per factor of 10 that a mesh is smaller than 1 m
_MERGE_DIGITS = 8
#: coordinates times 10**digits must stay well inside int64 (trimesh rounds them to integers)
_MERGE_COORD_LIMIT = 1e17

#: how to accept an open mesh, in the Python API and in a map file
SURFACE_HINT = (
    "if it is meant as a surface (walls, a room open at the top: unsigned distances, no "
    "interior), mark it as one: `solid: false` in its map-file obstacle entry, or solid=False "
    "for it in MeshObstacles"
)
#: how to make a mesh solid
REPAIR_HINT = (
    "to use it as a solid, repair it first, e.g. trimesh.repair.fill_holes(mesh), "
    "trimesh.repair.fix_winding(mesh), trimesh.repair.fix_normals(mesh), or mesh.convex_hull"
)


def volume(mesh: trimesh.Trimesh, origin: np.ndarray, unit: float) -> float:
    """Signed volume of a closed mesh, computed in its local frame (exact to rounding of its
    size)."""
    local = trimesh.Trimesh((np.asarray(mesh.vertices) - origin) / unit, mesh.faces, process=False)
    return float(local.volume) * unit**3


def merge(mesh: trimesh.Trimesh) -> None:
    """Merge vertices by position (ignoring normals and uv), in place.

    trimesh's default compares 8 decimals (1e-8 m); a mesh smaller than 1 m
    gets one decimal more per factor of 10 (coincidence then means 1e-8 of its
    size or closer), and coordinates so large that ``x * 10**digits`` would
    leave int64 get fewer (their ulp is coarser than the decimals dropped).
    """
    v = np.asarray(mesh.vertices)
    digits = _MERGE_DIGITS
    if len(v):
        size = float(np.ptp(v, axis=0).max())
        if 0 < size < 1:
            digits += math.floor(-math.log10(size))
        magnitude = float(np.abs(v).max())
        if magnitude > 0:
            digits = min(digits, math.floor(math.log10(_MERGE_COORD_LIMIT / magnitude)))
    mesh.merge_vertices(merge_tex=True, merge_norm=True, digits_vertex=digits)
    mesh.remove_unreferenced_vertices()


def edge_counts(faces: np.ndarray) -> tuple[int, int, int]:
    """``(boundary, non_manifold, flipped)``: counts of the defective edges of a triangle mesh.

    An edge on one face only is a boundary edge (the mesh is open there); an
    edge on more than two faces is non-manifold; an edge on two faces that
    both run along it in the same direction (instead of opposite ones) is
    wound inconsistently.  ``faces`` is ``(F, 3)`` vertex indices (vertices
    already merged by position); all three are 0 for a closed, consistently
    wound surface.
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        return 0, 0, 0
    a = f.reshape(-1)
    b = np.roll(f, -1, axis=1).reshape(-1)  # directed edges a -> b, three per face
    key = np.minimum(a, b) * (int(f.max()) + 1) + np.maximum(a, b)
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    forward = np.bincount(inverse, weights=(a < b).astype(float), minlength=len(counts))
    return (
        int(np.count_nonzero(counts == 1)),
        int(np.count_nonzero(counts > 2)),
        int(np.count_nonzero((counts == 2) & (forward != 1))),
    )


def surface_defects(faces: np.ndarray) -> list[str]:
    """What keeps a triangle mesh from being closed and consistently wound.

    Parameters
    ----------
    faces : ndarray of shape (F, 3), int
        Vertex indices of the triangles (vertices already merged by position).

    Returns
    -------
    list of str
        One phrase per kind of defect of :func:`edge_counts`, with its count;
        empty for a closed, consistently wound surface.

    Examples
    --------
    >>> surface_defects(np.array([[0, 1, 2], [0, 2, 3]]))
    ['an open boundary: 4 boundary edges (each on one face only)']
    """
    boundary, branching, flipped = edge_counts(faces)
    out = []
    if boundary:
        out.append(f"an open boundary: {boundary} boundary edges (each on one face only)")
    if branching:
        out.append(f"non-manifold edges: {branching} edges on more than two faces each")
    if flipped:
        out.append(
            f"inconsistent winding: {flipped} edges whose two faces run the same way along it"
        )
    return out


def prepare(mesh, label: str, solid: bool) -> trimesh.Trimesh:
    """Positions-only copy with merged vertices; a solid one checked (and turned outward).

    Raises
    ------
    GeometryError
        Starting with ``label``: no triangles, non-finite vertices, or (solid
        only) a mesh that is not closed and consistently wound or encloses no
        volume; the message says what is wrong and how to accept or repair it.
    """
    if not isinstance(mesh, trimesh.Trimesh):
        raise GeometryError(f"{label}: expected a trimesh.Trimesh, got {type(mesh).__name__}")
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(faces) == 0:
        raise GeometryError(f"{label}: mesh has no triangles")
    if not np.all(np.isfinite(vertices)):
        raise GeometryError(f"{label}: vertex coordinates must be finite")
    # positions only: normals and uv would keep coincident vertices apart
    m = trimesh.Trimesh(vertices=vertices.copy(), faces=faces.copy(), process=False)
    merge(m)
    if not solid:
        return m
    defects = surface_defects(m.faces)
    if defects:
        boundary, branching, _ = edge_counts(m.faces)
        what = "not watertight" if boundary or branching else "not consistently wound"
        raise GeometryError(
            f"{label}: expected a closed, consistently wound surface for a solid obstacle "
            f"(inside/outside is undefined otherwise), got a mesh that is {what} after merging "
            f"vertices by position ({len(m.faces)} faces): {'; '.join(defects)}; "
            f"{SURFACE_HINT}; {REPAIR_HINT}"
        )
    v = volume(m, *local_frame(*m.bounds))
    if v < 0:
        m.invert()
        v = -v
    if not v > 0:
        raise GeometryError(
            f"{label}: expected a closed mesh enclosing a volume for a solid obstacle, got "
            f"volume {v}; {SURFACE_HINT}; {REPAIR_HINT}"
        )
    return m
