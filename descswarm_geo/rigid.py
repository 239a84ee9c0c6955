r"""The rigid transform of a moving obstacle: rotation about z, world <-> body frame.

A pose ``(d, yaw)`` maps a point of the obstacle's map geometry to the world
at time t: ``x = Rot(yaw) (x_map - ref) + ref + d``.  The simulation
(:mod:`.geometry.motion`, :mod:`.geometry.moving`, :mod:`.sensing.moving`)
and the figures (:mod:`.plotting.poses`) use these same three functions, so a
drawn obstacle sits exactly where the simulation had it.

This module is in the bottom layer beside :mod:`.grid`: it imports numpy only.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["body_to_world", "rotation", "world_to_body"]


def rotation(yaw, dim: int) -> np.ndarray:
    """The rotation matrix ``(m, m)`` of ``yaw`` radians about the z axis.

    Examples
    --------
    >>> rotation(math.pi / 2, 2).round(12).tolist()
    [[0.0, -1.0], [1.0, 0.0]]
    """
    c, s = math.cos(float(yaw)), math.sin(float(yaw))
    if dim == 2:
        return np.array([[c, -s], [s, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def world_to_body(points, ref, pose) -> np.ndarray:
    """World points ``(N, m)`` in the obstacle's map frame at ``pose`` (the inverse transform).

    ``x_map = Rot(-yaw) (x - ref - d) + ref``; rows ``x R`` with ``R = Rot(yaw)``
    apply ``Rot(-yaw)`` to each row.
    """
    p = np.asarray(points, dtype=float)
    m = p.shape[1]
    d, yaw = pose[:m], float(pose[m])
    rel = p - (ref + d)
    if yaw != 0.0:
        rel = rel @ rotation(yaw, m)
    return rel + ref


def body_to_world(points, ref, pose) -> np.ndarray:
    """Map-frame points ``(N, m)`` of an obstacle at ``pose`` in world coordinates."""
    p = np.asarray(points, dtype=float)
    m = p.shape[1]
    d, yaw = pose[:m], float(pose[m])
    rel = p - ref
    if yaw != 0.0:
        rel = rel @ rotation(yaw, m).T
    return rel + ref + d
