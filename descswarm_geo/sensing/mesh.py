"""Incremental detection of mesh obstacles: :class:`MeshSensor` (3-D, ``docs/sensing.md``).

Known sub-faces (each mesh subdivided to ``max_edge``) and known voxels of
the obstacles' masks, looked up through k-d trees; with occlusion every sample
is tested with trimesh's ray intersector.  trimesh and scipy are imported
when a sensor is built.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from ..geometry.known import KnownSurfaces
from .base import Sensor, check_states, in_sensed_region

__all__ = ["MeshSensor"]


class MeshSensor(Sensor):
    """Incremental detection of :class:`MeshObstacles` (3-D): known faces and voxels.

    Parameters
    ----------
    obstacles : MeshObstacles
        The true obstacles (solid ones, and surfaces: known by their faces only).
    grid : Grid
        The 3-D grid (the voxels are the cells of the obstacles' masks).
    descriptors : sequence of Descriptor, length N
    threshold : float
        tau > 0.
    occlusion : bool, optional
        Test the line of sight of every sample with trimesh's ray intersector.
    known : array_like of bool, shape (K,), optional
        Obstacles known from the start (every face and voxel).
    max_edge : float, optional
        Longest sub-face edge used for sensing (default: half the smallest
        non-empty sensing range, at least the largest grid step).
    states : ndarray of shape (N, 4), optional
        Initial states, sensed as step 0.
    history : bool, optional
        Keep ``(step, k, known sub-face indices, known cell entries)`` per change.

    Examples
    --------
    >>> from descswarm_geo import Grid
    >>> from descswarm_geo.descriptors import Sigmoid
    >>> from descswarm_geo.geometry.mesh import MeshObstacles, box
    >>> obs = MeshObstacles([box([1, -1, -1], [3, 1, 1])])
    >>> s = MeshSensor(obs, Grid.from_bounds([[-2, -2, -2], [4, 2, 2]], 0.25), [Sigmoid(range=2.0)],
    ...                threshold=0.5, states=np.zeros((1, 4)))
    >>> bool(0 < s.fractions()[0] < 0.5), len(s.known_obstacles())
    (True, 1)
    """

    dim = 3

    def __init__(
        self,
        obstacles,
        grid,
        descriptors,
        *,
        threshold,
        occlusion=False,
        known=None,
        max_edge=None,
        states=None,
        history=False,
    ):
        import trimesh
        from scipy.spatial import cKDTree

        super().__init__(
            obstacles,
            grid,
            descriptors,
            threshold=threshold,
            occlusion=occlusion,
            known=known,
            history=history,
        )
        K = self.K
        radii = [ls.radius for ls in self.level_sets if not ls.empty]
        if max_edge is None:
            max_edge = max(0.5 * min(radii), float(np.max(grid.step)))
        self.max_edge = float(max_edge)
        if not (math.isfinite(self.max_edge) and self.max_edge > 0):
            raise ConfigError(f"max_edge: must be > 0, got {max_edge!r}")
        meshes = obstacles.meshes if K else ()
        self._meshes = meshes
        tris, owner, parent, sub_v, sub_f, offsets = [], [], [], [], [], [0]
        for k, m in enumerate(meshes):
            v, f, idx = trimesh.remesh.subdivide_to_size(
                m.vertices, m.faces, self.max_edge, return_index=True
            )
            sub_v.append(np.asarray(v, dtype=float))
            sub_f.append(np.asarray(f, dtype=np.int64))
            tris.append(sub_v[-1][sub_f[-1]])
            owner.append(np.full(len(f), k, dtype=np.intp))
            parent.append(np.asarray(idx, dtype=np.int64))
            offsets.append(offsets[-1] + len(f))
        self._sub_v, self._sub_f = sub_v, sub_f
        self._face_offsets = np.asarray(offsets, dtype=np.int64)
        self._tris = np.concatenate(tris) if tris else np.zeros((0, 3, 3))
        self._face_owner = np.concatenate(owner) if owner else np.zeros(0, dtype=np.intp)
        self._face_parent = np.concatenate(parent) if parent else np.zeros(0, dtype=np.int64)
        self._face_area = trimesh.triangles.area(self._tris) if len(self._tris) else np.zeros(0)
        centroid = self._tris.mean(axis=1) if len(self._tris) else np.zeros((0, 3))
        self._centroid = centroid
        reach = (
            np.linalg.norm(self._tris - centroid[:, None], axis=2).max(axis=1)
            if len(self._tris)
            else np.zeros(0)
        )
        self._reach = float(reach.max(initial=0.0))
        self._face_tree = cKDTree(centroid) if len(centroid) else None
        self._surface_area = np.bincount(self._face_owner, weights=self._face_area, minlength=K)

        masks = obstacles.masks(grid) if K else None
        if K:
            counts = np.diff(masks.indptr)
            self._cell_owner = np.repeat(np.arange(K, dtype=np.intp), counts)
            self._cell = masks.indices.astype(np.int64)
            multi = np.stack(np.unravel_index(self._cell, grid.shape), axis=1)
            self._cell_centre = grid.lo + (multi + 0.5) * grid.step
            self._cell_count = counts.astype(float)
        else:
            self._cell_owner = np.zeros(0, dtype=np.intp)
            self._cell = np.zeros(0, dtype=np.int64)
            self._cell_centre = np.zeros((0, 3))
            self._cell_count = np.zeros(0)
        self._cell_tree = cKDTree(self._cell_centre) if len(self._cell) else None

        init_f = self.initially_known[self._face_owner] if K else np.zeros(0, dtype=bool)
        init_c = self.initially_known[self._cell_owner] if K else np.zeros(0, dtype=bool)
        self._face_known = init_f.copy()
        self._cell_known = init_c.copy()
        self._surfaces = [None] * K
        self._scene_scale = float(max(1.0, np.abs(obstacles.bounds()).max())) if K else 1.0
        self._ray = None
        if self.occlusion and K:
            combined = trimesh.util.concatenate(list(meshes))
            self._ray_normals = np.asarray(combined.face_normals, dtype=float)
            # a surface obstacle (solid=False) has no inside to leave: any face of it blocks
            solid = getattr(obstacles, "solid_flags", np.ones(K, dtype=bool))
            self._ray_blocks = np.repeat(~solid, [len(m.faces) for m in meshes])
            # trimesh's own float64 ray-triangle code, explicitly: ``combined.ray`` would be
            # embree's float32 intersector wherever the optional embreex package is installed
            from trimesh.ray.ray_triangle import RayMeshIntersector

            self._ray = RayMeshIntersector(combined)
        if self.history is not None:
            for k in np.flatnonzero(self.initially_known):
                self._record([k], step=0)
        if states is not None:
            self._sense(states)

    # -------------------------------------------------------------- sensing
    def _visible(self, origins, targets):
        """``(P,)`` bool: the segment origin -> target leaves no obstacle before the target."""
        P = origins.shape[0]
        out = np.ones(P, dtype=bool)
        if P == 0 or self._ray is None:
            return out
        vec = targets - origins
        dist = np.linalg.norm(vec, axis=1)
        ok = dist > 0
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return out
        dirs = vec[idx] / dist[idx, None]
        loc, ray, tri = self._ray.intersects_location(origins[idx], dirs, multiple_hits=True)
        if len(ray) == 0:
            return out
        t = np.einsum("ij,ij->i", loc - origins[idx][ray], dirs[ray])
        leaving = np.einsum("ij,ij->i", dirs[ray], self._ray_normals[tri]) > 0
        leaving |= self._ray_blocks[tri]
        tol = 1e-4 * dist[idx][ray] + 1e-6 * self._scene_scale
        hidden = leaving & (t < dist[idx][ray] - tol)
        blocked = np.zeros(idx.size, dtype=bool)
        blocked[ray[hidden]] = True
        out[idx[blocked]] = False
        return out

    def _hits(self, p, *, unknown_only=True):
        """Sub-faces and voxels that some agent at states ``p`` senses (lines of sight tested
        when occlusion is on): ``(face candidates, face ok, cell candidates, cell ok)``, lists of
        arrays; ``unknown_only`` skips what is known already."""
        import trimesh

        face_cand, face_ok = [], []
        cell_cand, cell_ok = [], []
        ray_o, ray_t, ray_item = [], [], []  # occlusion: sample rays, item = (kind, candidate slot)
        for i, (ls, s) in enumerate(zip(self.level_sets, p)):
            if ls.empty:
                continue
            x = s[:3]
            if self._face_tree is not None:
                cand = np.asarray(
                    self._face_tree.query_ball_point(x, ls.radius + self._reach), dtype=np.int64
                )
                if unknown_only:
                    cand = cand[~self._face_known[cand]]
                if cand.size:
                    tri = self._tris[cand]
                    closest = trimesh.triangles.closest_point(
                        tri, np.repeat(x[None], cand.size, axis=0)
                    )
                    samples = np.concatenate(
                        [tri, self._centroid[cand][:, None], closest[:, None]], axis=1
                    )
                    inside = in_sensed_region(ls, s, samples.reshape(-1, 3)).reshape(cand.size, 5)
                    if self.occlusion:
                        r, c = np.nonzero(inside)
                        ray_o.append(np.repeat(x[None], r.size, axis=0))
                        ray_t.append(samples[r, c])
                        ray_item.append((0, len(face_cand), r))
                        face_ok.append(np.zeros(cand.size, dtype=bool))
                    else:
                        face_ok.append(inside.any(axis=1))
                    face_cand.append(cand)
            if self._cell_tree is not None:
                cand = np.asarray(self._cell_tree.query_ball_point(x, ls.radius), dtype=np.int64)
                if unknown_only:
                    cand = cand[~self._cell_known[cand]]
                if cand.size:
                    inside = in_sensed_region(ls, s, self._cell_centre[cand])
                    if self.occlusion:
                        r = np.flatnonzero(inside)
                        ray_o.append(np.repeat(x[None], r.size, axis=0))
                        ray_t.append(self._cell_centre[cand[r]])
                        ray_item.append((1, len(cell_cand), r))
                        cell_ok.append(np.zeros(cand.size, dtype=bool))
                    else:
                        cell_ok.append(inside)
                    cell_cand.append(cand)
        if self.occlusion and ray_o:
            vis = self._visible(np.concatenate(ray_o), np.concatenate(ray_t))
            pos = 0
            for (kind, slot, rows), o in zip(ray_item, ray_o):
                v = vis[pos : pos + len(o)]
                pos += len(o)
                target = face_ok if kind == 0 else cell_ok
                np.logical_or.at(target[slot], rows[v], True)
        return face_cand, face_ok, cell_cand, cell_ok

    def in_view(self, states) -> np.ndarray:
        """``(K,)`` bool: some agent at ``states`` ``(N, 4)`` senses some sample (a sub-face's
        vertex, centroid or nearest point, or a voxel centre) of each obstacle, known or not."""
        p = check_states(states, len(self.level_sets), 3)
        out = np.zeros(self.K, dtype=bool)
        if not self.K:
            return out
        face_cand, face_ok, cell_cand, cell_ok = self._hits(p, unknown_only=False)
        for cand, ok in zip(face_cand, face_ok):
            out[self._face_owner[cand[ok]]] = True
        for cand, ok in zip(cell_cand, cell_ok):
            out[self._cell_owner[cand[ok]]] = True
        return out

    def _sense_all(self, p):
        changed = np.zeros(self.K, dtype=bool)
        face_cand, face_ok, cell_cand, cell_ok = self._hits(p)
        for cand, ok in zip(face_cand, face_ok):
            new = cand[ok & ~self._face_known[cand]]
            if new.size:
                self._face_known[new] = True
                owners = np.unique(self._face_owner[new])
                changed[owners] = True
                for k in owners:
                    self._surfaces[k] = None
        for cand, ok in zip(cell_cand, cell_ok):
            new = cand[ok & ~self._cell_known[cand]]
            if new.size:
                self._cell_known[new] = True
                changed[np.unique(self._cell_owner[new])] = True
        return changed

    def _measure_known(self):
        cells = np.bincount(self._cell_owner[self._cell_known], minlength=self.K).astype(float)
        faces = np.bincount(
            self._face_owner[self._face_known],
            weights=self._face_area[self._face_known],
            minlength=self.K,
        )
        return cells + faces

    def _compute_fractions(self):
        cells = np.bincount(self._cell_owner[self._cell_known], minlength=self.K).astype(float)
        area = np.bincount(
            self._face_owner[self._face_known],
            weights=self._face_area[self._face_known],
            minlength=self.K,
        )
        with np.errstate(invalid="ignore", divide="ignore"):
            by_volume = np.where(
                self._cell_count > 0, cells / np.where(self._cell_count > 0, self._cell_count, 1), 0
            )
            by_area = np.where(
                self._surface_area > 0,
                area / np.where(self._surface_area > 0, self._surface_area, 1),
                0,
            )
        return np.clip(np.where(self._cell_count > 0, by_volume, by_area), 0.0, 1.0)

    def _weights(self):
        return self._cell_count * self.grid.dV

    def _record(self, changed, step=None):
        step = self.step if step is None else step
        for k in changed:
            f0, f1 = self._face_offsets[k], self._face_offsets[k + 1]
            faces = np.flatnonzero(self._face_known[f0:f1])
            cells = self._cell[(self._cell_owner == k) & self._cell_known]
            self.history.append((step, int(k), faces, cells))

    # ------------------------------------------------------------- outputs
    def known_faces(self, k) -> np.ndarray:
        """Indices of the faces of obstacle k's mesh with a known sub-face, sorted ``(F_k,)``."""
        f0, f1 = self._face_offsets[k], self._face_offsets[k + 1]
        return np.unique(self._face_parent[f0:f1][self._face_known[f0:f1]])

    def known_cells(self, k) -> np.ndarray:
        """Flat grid indices of obstacle k's known voxels ``(C_k,)``."""
        return self._cell[(self._cell_owner == k) & self._cell_known]

    def _surface(self, k):
        import trimesh

        from ..geometry.mesh import MeshObstacles

        if self._surfaces[k] is None:
            f0, f1 = self._face_offsets[k], self._face_offsets[k + 1]
            faces = self._sub_f[k][self._face_known[f0:f1]]
            mesh = trimesh.Trimesh(vertices=self._sub_v[k], faces=faces, process=False)
            self._surfaces[k] = MeshObstacles(
                [mesh], [self.obstacles.names[k]], solid=False
            )
        return self._surfaces[k]

    def known_obstacles(self):
        """A :class:`KnownSurfaces` of the obstacles with at least one known sub-face."""
        if self._known_set is None:
            has = np.bincount(self._face_owner[self._face_known], minlength=self.K) > 0
            idx = np.flatnonzero(has).astype(np.intp)
            self._known_index = idx
            self._known_set = KnownSurfaces(
                [self._surface(k) for k in idx],
                [self.obstacles.names[k] for k in idx],
                [self.known_cells(k) for k in idx],
                self.grid,
            )
        return self._known_set

    def known_masks(self):
        """Known voxels ``(J, G)``, rows as :meth:`known_obstacles`."""
        return self.known_obstacles().masks(self.grid)

    def known_at(self, step):
        """Per obstacle ``(sub-face indices, cell indices)`` known after ``step``.

        Needs ``history=True``.
        """
        if self.history is None:
            raise ConfigError("known_at: build the sensor with history=True to look back in time")
        out = [(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))] * self.K
        out = list(out)
        for s, k, faces, cells in self.history:
            if s > step:
                break
            out[k] = (faces, cells)
        return out

    def known_geometry(self) -> dict:
        """``{"dim": 3, ..., "obstacles": [...]}`` for ``known.json``.

        Each obstacle entry has ``index``, ``name``, ``fraction``,
        ``first_seen_step``, ``known_at_start``, ``faces`` (known face
        indices of the obstacle's mesh, as in ``MeshObstacles.meshes[k]``),
        ``n_faces`` and ``known_cells`` / ``mask_cells`` (voxel counts).
        """
        entries = []
        for k in range(self.K):
            e = self._entry(k)
            e["faces"] = self.known_faces(k).tolist()
            e["n_faces"] = len(self._meshes[k].faces)
            e["known_cells"] = int(np.count_nonzero(self._cell_known[self._cell_owner == k]))
            e["mask_cells"] = int(self._cell_count[k])
            entries.append(e)
        return {
            "dim": 3,
            "step": int(self.step),
            "threshold": self.threshold,
            "occlusion": self.occlusion,
            "max_edge": self.max_edge,
            "obstacles": entries,
        }
