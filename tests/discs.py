"""An analytic obstacle set of discs (2-D) or balls (3-D) for controller tests.

It implements :class:`~descswarm_geo.geometry.base.ObstacleSet` with closed
forms, so the controller can be tested without shapely or trimesh.
"""

import numpy as np
import scipy.sparse as sp

from descswarm_geo.geometry.base import NearestPoints, ObstacleSet


class Discs(ObstacleSet):
    def __init__(self, centers, radii):
        self.centers = np.atleast_2d(np.asarray(centers, dtype=float))
        self.radii = np.asarray(radii, dtype=float).reshape(-1)
        self.dim = self.centers.shape[1]

    @property
    def names(self):
        return tuple(f"disc{k}" for k in range(len(self.radii)))

    def _all(self, points):
        p = np.atleast_2d(np.asarray(points, dtype=float))
        diff = p[:, None, :] - self.centers[None, :, :]
        rho = np.linalg.norm(diff, axis=2)
        dist = rho - self.radii[None, :]
        unit = np.where(rho[..., None] > 0, diff / np.where(rho > 0, rho, 1.0)[..., None], 0.0)
        unit[rho == 0, 0] = 1.0
        c = self.centers[None, :, :] + self.radii[None, :, None] * unit
        return dist, c

    def nearest(self, points, *, within):
        dist, c = self._all(points)
        i, k = np.nonzero(dist < within)
        return NearestPoints(i.astype(np.intp), k.astype(np.intp), c[i, k], dist[i, k])

    def signed_distance(self, points):
        if len(self.radii) == 0:
            return np.full(np.atleast_2d(points).shape[0], np.inf)
        return self._all(points)[0].min(axis=1)

    def contains(self, points):
        return self.signed_distance(points) <= 0

    def masks(self, grid):
        dist, _ = self._all(grid.centres())
        return sp.csr_array((dist <= 0).T.astype(float))

    def measures(self):
        return np.pi * self.radii**2 if self.dim == 2 else 4 / 3 * np.pi * self.radii**3

    def bounds(self):
        return np.stack(
            [self.centers - self.radii[:, None], self.centers + self.radii[:, None]], axis=1
        )

    def subset(self, indices):
        idx = np.asarray(indices)
        idx = np.flatnonzero(idx) if idx.dtype == bool else idx.reshape(-1)
        return Discs(self.centers[idx].reshape(-1, self.dim), self.radii[idx])
