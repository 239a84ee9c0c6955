"""Where a map's moving obstacles go during the mission: ``descswarm info``'s summary.

For each obstacle with a pose law (``motion:``), :func:`motion_summary` gives the law
(its kind, speed or velocity, reference point) and its *reach*: the axis-aligned
bounds swept by its footprint over the mission, ``t`` in ``[0, steps dt]``, and the
first time the footprint reaches outside the domain bounds.  shapely and trimesh are
imported inside the functions.
"""

from __future__ import annotations

import numpy as np

from .geometry.motion import ConstantVelocity, Keyframes, Waypoints

__all__ = ["describe_line", "motion_summary", "reach_line", "swept_bounds", "warning"]

#: vertices x poses per vectorised block
_BLOCK = 1 << 20


def swept_bounds(vertices, ref, poses):
    """Bounds of a rigid footprint at each of S poses.

    Parameters
    ----------
    vertices : ndarray of shape (P, m)
        Points whose bounds are the footprint's (a polygon's ring, a mesh's hull).
    ref : ndarray of shape (m,)
        The reference point the yaw turns about.
    poses : ndarray of shape (S, m + 1)
        ``(d, yaw)`` rows: ``x' = R(yaw) (x - ref) + ref + d``.

    Returns
    -------
    lo, hi : ndarray of shape (S, m)

    Examples
    --------
    >>> square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    >>> lo, hi = swept_bounds(square, np.array([1.0, 1.0]), np.array([[3.0, 0.0, np.pi / 4]]))
    >>> np.round(lo, 6).tolist(), np.round(hi, 6).tolist()
    ([[2.585786, -0.414214]], [[5.414214, 2.414214]])
    """
    v = np.asarray(vertices, dtype=float)
    ref = np.asarray(ref, dtype=float)
    poses = np.asarray(poses, dtype=float)
    m = ref.shape[0]
    rel = v - ref
    S = poses.shape[0]
    lo, hi = np.empty((S, m)), np.empty((S, m))
    step = max(1, _BLOCK // max(1, len(v)))
    for a in range(0, S, step):
        yaw = poses[a:a + step, m][:, None]
        c, s = np.cos(yaw), np.sin(yaw)
        turned = [c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]]
        if m == 3:
            turned.append(np.broadcast_to(rel[:, 2], turned[0].shape))
        for i, x in enumerate(turned):
            shift = ref[i] + poses[a:a + step, i]
            lo[a:a + step, i] = x.min(axis=1) + shift
            hi[a:a + step, i] = x.max(axis=1) + shift
    return lo, hi


def _corners(law, t_end: float) -> np.ndarray:
    """Times in ``[0, t_end]`` where the law's translation bends (waypoints, keyframes)."""
    if isinstance(law, Waypoints):
        path = np.concatenate([law.points, law.points[:1]]) if law.loop else law.points
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
        laps = int(min(law.speed * t_end / cum[-1], 10_000)) + 1 if law.loop else 1
        s = (cum[None, :] + cum[-1] * np.arange(laps)[:, None]).ravel()
        t = s / law.speed
        return t[t <= t_end]
    if isinstance(law, Keyframes):
        return law.times[(law.times >= 0) & (law.times <= t_end)]
    return np.zeros(0)


def _vertices(obstacles, k: int, dim: int) -> np.ndarray:
    """Points with the bounds of obstacle k under any rotation about z (a polygon's hull
    corners, a mesh's vertices)."""
    if dim == 2:
        import shapely

        return shapely.get_coordinates(shapely.convex_hull(obstacles.geoms[k]))
    return np.asarray(obstacles.meshes[k].vertices, dtype=float)


def _describe(law) -> dict:
    """The law's kind and its speed or velocity (map units per second, radians per second)."""
    if isinstance(law, ConstantVelocity):
        return {"motion": "velocity", "velocity": law.velocity.tolist(),
                "yaw_rate": law.yaw_rate, "speed": law.speed_bound()}
    if isinstance(law, Waypoints):
        return {"motion": "waypoints", "speed": law.speed, "loop": law.loop,
                "waypoints": law.points.tolist()}
    if isinstance(law, Keyframes):
        return {"motion": "keyframes", "speed": law.speed_bound(),
                "yaw_rate": law.yaw_rate_bound(),
                "keyframes": [float(law.times[0]), float(law.times[-1]), len(law.times)]}
    return {"motion": type(law).__name__, "speed": law.speed_bound()}


def motion_summary(scenario) -> list:
    """Each moving obstacle's law and reach over the mission.

    The footprint's bounds are evaluated at the recorded states' times
    ``t_k = k dt``, ``k = 0 .. steps``, and at the times the law's path bends
    (waypoints, keyframes); between them the reference point moves in a straight
    line, so the reach is exact for obstacles that do not turn (a turning one can
    reach between two states beyond the bounds at both by at most
    ``rho dyaw**2 / 8``, rho its largest distance from the reference point and
    dyaw its turn between the two).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    list of dict
        One per moving obstacle, in map order: ``index``, ``name``, ``motion``
        (``velocity``, ``waypoints`` or ``keyframes``) and its parameters
        (``speed``, ``velocity`` / ``yaw_rate``, ``loop``, ...), ``reference``
        ``(m,)``, ``reach`` ``[lo, hi]`` over ``t`` in ``[0, t_end]``,
        ``t_end = steps dt``, and ``leaves_domain_at``: the first of those times
        at which the footprint reaches outside the domain bounds (None if never).
    """
    if scenario.motion is None:
        return []
    g = scenario.grid
    dim = g.dim
    t_end = scenario.simulation.steps * scenario.simulation.dt
    steps = np.arange(scenario.simulation.steps + 1) * scenario.simulation.dt
    tol = 1e-9 * max(1.0, float(np.max(np.abs(g.bounds))))
    out = []
    for k, law in enumerate(scenario.motion):
        if law is None:
            continue
        times = np.unique(np.concatenate([steps, _corners(law, t_end)]))
        lo, hi = swept_bounds(_vertices(scenario.obstacles, k, dim), law.reference,
                              law.poses(times))
        outside = np.any(lo < g.lo - tol, axis=1) | np.any(hi > g.hi + tol, axis=1)
        first = float(times[np.argmax(outside)]) if outside.any() else None
        entry = {"index": k, "name": scenario.obstacles.names[k], **_describe(law),
                 "reference": law.reference.tolist(),
                 "reach": [lo.min(axis=0).tolist(), hi.max(axis=0).tolist()],
                 "t_end": t_end, "leaves_domain_at": first}
        out.append(entry)
    return out


def describe_line(entry) -> str:
    """One line for ``descswarm info``: the law, its speed and its reference point."""
    ref = [round(c, 3) for c in entry["reference"]]
    kind = entry["motion"]
    if kind == "velocity":
        what = (f"velocity {[round(c, 3) for c in entry['velocity']]}/s, "
                f"yaw_rate {entry['yaw_rate']:g} rad/s")
    elif kind == "waypoints":
        loop = "looping" if entry["loop"] else "once"
        what = f"waypoints ({len(entry['waypoints'])}, {loop}) at speed {entry['speed']:g}/s"
    elif kind == "keyframes":
        t0, t1, n = entry["keyframes"]
        what = (f"keyframes ({n}, t {t0:g}..{t1:g} s), speed up to {entry['speed']:g}/s, "
                f"yaw_rate up to {entry['yaw_rate']:g} rad/s")
    else:
        what = f"{kind}, speed up to {entry['speed']:g}/s"
    return f"{what}, reference {ref}"


def reach_line(entry) -> str:
    """The swept bounds of ``entry`` rounded for the terminal."""
    lo, hi = ([round(c, 3) for c in corner] for corner in entry["reach"])
    return f"{[lo, hi]} over t in [0, {entry['t_end']:g}] s"


def warning(entry, bounds) -> str | None:
    """The ``descswarm info`` warning of an obstacle that reaches outside the domain."""
    if entry["leaves_domain_at"] is None:
        return None
    lo, hi = ([round(c, 3) for c in corner] for corner in entry["reach"])
    box = [[round(float(c), 3) for c in corner] for corner in bounds]
    return (f"obstacle {entry['index']} ({entry['name']}): reaches outside the domain "
            f"{box} at t = {entry['leaves_domain_at']:g} s (its reach {[lo, hi]})")
