"""Mission metrics, the content of ``metrics.json``.

All safety figures are measured against the *true* obstacles, known or not,
at every recorded state.
"""

from __future__ import annotations

import math
import platform

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

__all__ = [
    "compute_metrics",
    "obstacle_clearance",
    "pair_distance_range",
    "path_lengths",
    "versions",
]


def versions() -> dict:
    """Versions of Python and of the libraries a result depends on."""
    from importlib import metadata

    out = {"python": platform.python_version(), "machine": platform.machine()}
    for dist in (
        "descswarm_geo",
        "numpy",
        "numba",
        "llvmlite",
        "scipy",
        "shapely",
        "trimesh",
        "python-fcl",
    ):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def _diameter(pos):
    if pos.shape[0] > 64:
        try:
            pos = pos[ConvexHull(pos).vertices]
        except QhullError:  # degenerate (collinear) sets: fall back to all points
            pass
    diff = pos[:, None, :] - pos[None, :, :]
    return float(np.sqrt(np.max(np.einsum("ijk,ijk->ij", diff, diff))))


def pair_distance_range(p) -> tuple:
    """Smallest and largest distance between two agents over all states.

    Parameters
    ----------
    p : ndarray of shape (T, N, m)
        Positions.

    Returns
    -------
    (min, max) : tuple of float
        ``(inf, 0)`` when there are fewer than two agents.
    """
    T, N = p.shape[:2]
    if N < 2:
        return math.inf, 0.0
    lo, hi = math.inf, 0.0
    for k in range(T):
        pos = p[k]
        d, _ = cKDTree(pos).query(pos, k=2)
        lo = min(lo, float(d[:, 1].min()))
        hi = max(hi, _diameter(pos))
    return lo, hi


def obstacle_clearance(obstacles, points, grid) -> tuple:
    """``(min signed distance, points with signed distance <= 0)`` of ``points`` to ``obstacles``.

    The same figures as ``signed_distance(points)``, from a range query first:
    a point inside or on an obstacle, and the closest point whenever it is
    within the range, are among the pairs the query returns; only when no
    point comes within the range (1 % of the domain's diagonal) is every
    point's nearest obstacle needed.
    """
    reach = 0.01 * float(np.linalg.norm(grid.hi - grid.lo))
    pairs = obstacles.nearest(points, within=reach)
    if len(pairs):
        hit = np.unique(pairs.agent[pairs.distance <= 0.0])
        return float(pairs.distance.min()), int(hit.size)
    sd = obstacles.signed_distance(points)
    return float(sd.min()), int(np.count_nonzero(sd <= 0.0))


def path_lengths(t, u, m) -> np.ndarray:
    """Length of each agent's path: ``sum_k (t_{k+1} - t_k) |u_k|`` over the steps taken.

    Parameters
    ----------
    t : ndarray of shape (T,)
    u : ndarray of shape (T, N, n)
        Applied velocities (the last state's was never applied).
    m : int
        Position dimension.

    Returns
    -------
    ndarray of shape (N,)
        The sum of the step lengths: a single integrator's straight steps, a
        unicycle's arcs (``|v| dt``, with ``v_z`` a helix, in 3-D).

    Examples
    --------
    >>> u = np.array([[[3.0, 4.0, 0.0]], [[1.0, 0.0, 0.0]], [[9.0, 9.0, 0.0]]])
    >>> path_lengths(np.array([0.0, 0.5, 1.0]), u, 2).tolist()
    [3.0]
    """
    if t.shape[0] < 2:
        return np.zeros(u.shape[1])
    speed = np.linalg.norm(u[:-1, :, :m], axis=2)
    return np.diff(t) @ speed


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def compute_metrics(
    result,
    *,
    wall_time_s,
    guard_interventions,
    deadlock,
    unavoidable_contacts=0,
    deadlock_step,
    stopped,
    gain_warning=None,
    sensor=None,
    switched_off=None,
    evaluation=None,
) -> dict:
    """The metrics of a finished run (see ``docs/outputs.md`` for each key)."""
    sc = result.scenario
    m = sc.grid.dim
    T, N = result.p.shape[:2]
    pos = result.p[:, :, :m]
    flat = pos.reshape(-1, m)
    obstacles = sc.obstacles
    poses = getattr(result, "obstacle_pose", None)
    if poses is not None and sc.moving and flat.shape[0]:
        # moving obstacles: each state against the obstacles where they were at its time
        moved = sc.obstacles_at(0.0)
        min_obstacle, collisions = math.inf, 0
        for k in range(T):
            moved.set_poses(poses[k])
            lo_k, hit = obstacle_clearance(moved, pos[k], sc.grid)
            min_obstacle, collisions = min(min_obstacle, lo_k), collisions + hit
    elif obstacles is not None and len(obstacles) and flat.shape[0]:
        min_obstacle, collisions = obstacle_clearance(obstacles, flat, sc.grid)
    else:
        min_obstacle, collisions = math.inf, 0
    lo, hi = pair_distance_range(pos)
    steps = T - 1
    metrics = {
        "name": sc.name,
        "steps": steps,
        "t_final": float(result.t[-1]),
        "J_initial": float(result.J[0]),
        "J_final": float(result.J[-1]),
        "J_df_final": float(result.J_df[-1]),
        "J_ca_final": float(result.J_ca[-1]),
        "min_obstacle_distance": _num(min_obstacle),
        "collisions": collisions,
        "min_pair_distance": _num(lo),
        "max_pair_distance": _num(hi) if N > 1 else None,
        "guard_interventions": int(guard_interventions),
        # agent-steps at which a moving obstacle came within r of an agent that could not get
        # away at its top speed (docs/moving-obstacles.md)
        "unavoidable_contacts": int(unavoidable_contacts),
        # the run-time form of finding 2 (docs/theory.md): recorded states at which some
        # (agent, obstacle) pair within R had a non-zero barrier slope but u_obs = 0, because the
        # weight clipped f_e to 0 on every cell of that obstacle, and those pairs summed over states
        "obstacle_term_switched_off_steps": 0
        if switched_off is None
        else int(np.count_nonzero(switched_off)),
        "obstacle_term_switched_off_pairs": 0
        if switched_off is None
        else int(np.sum(switched_off)),
        "deadlock": bool(deadlock),
        "deadlock_step": deadlock_step,
        "stopped": stopped,
        "interrupted": bool(result.interrupted),
        "coverage_fraction": None,
        "path_length": [float(x) for x in path_lengths(result.t, result.u, m)],
        "max_abs_v": None,
        "max_abs_omega": None,
        "gain_warning": gain_warning,
        # "fast" or "exact": the path that evaluated the controller (simulation.evaluation)
        "evaluation": evaluation,
        "wall_time_s": float(wall_time_s),
        "steps_per_s": float(steps / wall_time_s) if wall_time_s > 0 else None,
        "versions": versions(),
    }
    v, omega = getattr(result, "v", None), getattr(result, "omega", None)
    if v is not None and np.any(np.isfinite(v)):
        metrics["max_abs_v"] = float(np.nanmax(np.abs(v)))
        metrics["max_abs_omega"] = float(np.nanmax(np.abs(omega)))
    if result.task_state is not None:
        demand = sc.task.demand_field(sc.grid)
        # the cells that count: in the coverage area (all without one) and outside obstacles
        area = sc.area_mask
        free = np.ones(sc.grid.size, dtype=bool) if area is None else area.copy()
        if obstacles is not None and len(obstacles):
            if poses is not None and sc.moving:  # the obstacles where they are at the end
                obstacles = sc.obstacles_at(0.0)
                obstacles.set_poses(poses[-1])
            free[obstacles.masks(sc.grid).indices] = False
        ok = (result.task_state >= demand) & free
        metrics["coverage_fraction"] = float(ok.sum() / max(1, free.sum()))
    if sensor is not None:
        metrics.update(sensor.metrics(result))
    return metrics
