"""The obstacle-set interface shared by the 2-D and 3-D backends.

Nothing here imports shapely, trimesh or fcl, so the controller can depend on
this module alone.  Sign convention everywhere: the signed distance is
positive outside an obstacle, zero on its boundary, negative inside.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

__all__ = ["NearestPoints", "ObstacleSet", "empty_nearest"]


@dataclass(frozen=True, eq=False)
class NearestPoints:
    """Nearest obstacle points c_i^k for (agent, obstacle) pairs within a range.

    Attributes
    ----------
    agent : ndarray of shape (P,), int
        Row of the query point (agent i) of each pair.
    obstacle : ndarray of shape (P,), int
        Obstacle index k of each pair.
    point : ndarray of shape (P, m)
        c_i^k: the nearest point of obstacle k's *boundary* to agent i (inside
        or outside, the closest boundary point).
    distance : ndarray of shape (P,)
        Signed distance from agent i to obstacle k (> 0 outside, 0 on the
        boundary, < 0 inside).

    Pairs are sorted by (agent, obstacle).
    """

    agent: np.ndarray
    obstacle: np.ndarray
    point: np.ndarray
    distance: np.ndarray

    def __len__(self) -> int:
        return int(self.agent.shape[0])


def empty_nearest(dim: int) -> NearestPoints:
    """A :class:`NearestPoints` with no pairs, in ``dim`` dimensions."""
    return NearestPoints(
        np.zeros(0, dtype=np.intp),
        np.zeros(0, dtype=np.intp),
        np.zeros((0, dim)),
        np.zeros(0),
    )


class ObstacleSet(ABC):
    """K obstacles in m dimensions (m = 2 or 3), indexed 0 .. K-1.

    Backends: :class:`descswarm_geo.geometry.planar.PolygonObstacles` (shapely)
    and :class:`descswarm_geo.geometry.mesh.MeshObstacles` (trimesh + FCL).
    """

    #: number of spatial dimensions m
    dim: int

    @property
    @abstractmethod
    def names(self) -> tuple:
        """Names of the obstacles, ``(K,)`` strings."""

    def __len__(self) -> int:
        return len(self.names)

    @abstractmethod
    def nearest(self, points, *, within: float) -> NearestPoints:
        """Nearest points and signed distances of all pairs within ``within``.

        Parameters
        ----------
        points : ndarray of shape (N, m)
            Query points (agent positions).
        within : float
            Influence distance R; only pairs with signed distance < R are
            returned (points inside an obstacle always are).

        Returns
        -------
        NearestPoints
        """

    @abstractmethod
    def signed_distance(self, points) -> np.ndarray:
        """Signed distance ``(N,)`` from each point to the nearest obstacle.

        ``+inf`` when the set is empty.
        """

    @abstractmethod
    def contains(self, points) -> np.ndarray:
        """``(N,)`` bool: point lies in the closed region of some obstacle."""

    @abstractmethod
    def masks(self, grid):
        """Rasterised obstacle masks Q_obs^k on ``grid``.

        Returns
        -------
        scipy.sparse.csr_array of shape (K, G), float64
            Entry (k, c) is 1 iff the centre of cell c lies in the closed
            region of obstacle k.  Overlapping obstacles share cells.
        """

    @abstractmethod
    def measures(self) -> np.ndarray:
        """Area (2-D) or volume (3-D) of each obstacle, ``(K,)``."""

    @abstractmethod
    def bounds(self) -> np.ndarray:
        """``(K, 2, m)`` axis-aligned bounding boxes ``[lo, hi]`` per obstacle."""

    def subset(self, indices) -> ObstacleSet:
        """The obstacles at ``indices`` (ints, or a (K,) bool mask), as a new set.

        Both backends implement it; derived sets (such as the sensor's known
        parts) need not.
        """
        raise NotImplementedError(f"{type(self).__name__} does not support subset()")


def subset_indices(indices, K: int) -> np.ndarray:
    """Obstacle indices ``(k,)`` from ints or a ``(K,)`` bool mask, checked against K."""
    from ..errors import ConfigError

    idx = np.asarray(indices)
    if idx.dtype == bool:
        if idx.shape != (K,):
            raise ConfigError(f"indices: a bool mask needs shape ({K},), got {idx.shape}")
        idx = np.flatnonzero(idx)
    idx = idx.reshape(-1)
    if idx.size and (not np.issubdtype(idx.dtype, np.integer) or idx.min() < 0 or idx.max() >= K):
        raise ConfigError(f"indices: expected integers in [0, {K}), got {idx.tolist()}")
    return idx

