"""The coverage area: the part of the domain where coverage is wanted (map key ``domain.area``).

A :class:`CoverageArea` is a union of raster layers (the mapped cells of
occupancy maps: free or occupied, not unknown) and of shapes (2-D: one shapely
geometry; 3-D: boxes and balls).  Outside it the task descriptor d* is 0, no
random agent is placed and the coverage metrics do not count
(:class:`~descswarm_geo.scenario.Scenario` applies it); ``mission.png`` draws
it and the ROS 2 bag's ``/map`` marks it unknown (-1).  shapely is imported
on first use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

__all__ = ["CoverageArea", "RasterLayer"]


@dataclass(frozen=True, eq=False)
class RasterLayer:
    """The cells of one occupancy raster that lie in the area.

    Attributes
    ----------
    inside : ndarray of shape (H, W), bool
        Cells in the area, row 0 = TOP of the map (image order).
    resolution : float
        Cell side, > 0.
    origin : tuple of float
        ``(x0, y0, yaw)``, ROS map_server placement: lower-left corner of the
        lower-left cell and the counter-clockwise rotation about it (radians).
    """

    inside: np.ndarray
    resolution: float
    origin: tuple

    def contains(self, points) -> np.ndarray:
        """``(P,)`` bool: which points ``(P, 2)`` lie in a cell of the area.

        A point on the edge between two cells counts in the cell above / to the
        right, on the outer edge of the raster in the edge cell; points off the
        raster are outside.
        """
        pts = np.asarray(points, dtype=float)[:, :2]
        x0, y0, yaw = (float(v) for v in self.origin)
        d = pts - np.array([x0, y0])
        if yaw != 0.0:
            c, s = np.cos(yaw), np.sin(yaw)
            d = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])
        H, W = self.inside.shape
        u, v = d[:, 0] / self.resolution, d[:, 1] / self.resolution
        on = (u >= 0) & (u <= W) & (v >= 0) & (v <= H)
        col = np.clip(np.floor(np.where(on, u, 0.0)).astype(np.int64), 0, W - 1)
        row = np.clip(np.floor(np.where(on, v, 0.0)).astype(np.int64), 0, H - 1)
        return on & self.inside[H - 1 - row, col]


@dataclass(frozen=True, eq=False)
class CoverageArea:
    """Where coverage is wanted: the union of raster layers and shapes.

    Attributes
    ----------
    dim : int
        2 or 3, the domain's dimension.
    rasters : tuple of RasterLayer
        2-D only.
    shape : shapely geometry or None
        2-D only: polygons, discs and boxes (their union); the boundary is inside.
    boxes : ndarray of shape (B, 2, m)
        Axis-aligned boxes ``[lo, hi]``, closed (3-D; 2-D boxes may go here too).
    balls : ndarray of shape (K, m + 1)
        Closed balls, centre then radius (3-D).
    what : str
        What the area is, for messages (``"the known cells of the map"``).

    Examples
    --------
    >>> import numpy as np
    >>> from descswarm_geo.grid import Grid
    >>> layer = RasterLayer(np.array([[False, True], [True, True]]), 1.0, (0.0, 0.0, 0.0))
    >>> area = CoverageArea(2, rasters=(layer,))
    >>> area.contains(np.array([[0.5, 1.5], [1.5, 1.5], [0.5, 0.5], [3.0, 0.5]])).tolist()
    [False, True, True, False]
    >>> area.mask(Grid.from_bounds([[0, 0], [2, 2]], 1.0)).tolist()
    [True, False, True, True]
    """

    dim: int
    rasters: tuple = ()
    shape: object = None
    boxes: np.ndarray | None = None
    balls: np.ndarray | None = None
    what: str = "the coverage area"

    def __post_init__(self):
        if self.dim not in (2, 3):
            raise ConfigError(f"area: dim must be 2 or 3, got {self.dim}")
        m = self.dim
        boxes = np.zeros((0, 2, m)) if self.boxes is None else np.asarray(self.boxes, float)
        balls = np.zeros((0, m + 1)) if self.balls is None else np.asarray(self.balls, float)
        if boxes.ndim != 3 or boxes.shape[1:] != (2, m):
            raise ConfigError(f"area: boxes must be (B, 2, {m}), got {boxes.shape}")
        if balls.ndim != 2 or balls.shape[1] != m + 1:
            raise ConfigError(f"area: balls must be (K, {m + 1}), got {balls.shape}")
        if m == 3 and (self.rasters or self.shape is not None):
            raise ConfigError("area: raster layers and planar shapes need a 2-D domain")
        object.__setattr__(self, "rasters", tuple(self.rasters))
        object.__setattr__(self, "boxes", boxes)
        object.__setattr__(self, "balls", balls)

    def contains(self, points) -> np.ndarray:
        """``(P,)`` bool: which points ``(P, m)`` lie in the area."""
        pts = np.asarray(points, dtype=float).reshape(-1, self.dim)
        out = np.zeros(pts.shape[0], dtype=bool)
        for layer in self.rasters:
            out |= layer.contains(pts)
        if self.shape is not None:
            import shapely

            out |= shapely.intersects_xy(self.shape, pts[:, 0], pts[:, 1])
        for lo, hi in self.boxes:
            out |= np.all((pts >= lo) & (pts <= hi), axis=1)
        for ball in self.balls:
            out |= np.linalg.norm(pts - ball[:-1], axis=1) <= ball[-1]
        return out

    def mask(self, grid) -> np.ndarray:
        """``(G,)`` bool: the cells of ``grid`` whose centre lies in the area."""
        return self.contains(grid.centres())
