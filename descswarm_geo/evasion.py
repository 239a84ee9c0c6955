"""The safety guard's part for moving obstacles: swept checks and the escape step.

With static obstacles the guard only shortens steps (:mod:`descswarm_geo.simulation`).
An obstacle that moves can reach an agent that stands still, so for moving
obstacles the guard also

* checks each candidate step *swept*: at the step's end, with the obstacles
  at their poses at ``t + dt``, and at ``n - 1`` intermediate fractions
  ``s = j / n`` (the agent at ``base + s (end - base)``, the obstacles at
  ``t + s dt``), with ``n`` large enough that the agent's motion relative to
  any obstacle between two checks is at most r (so no obstacle is passed
  through between them);
* when no shortened step keeps the rule, not even standing still, moves the
  agent away at its top speed (:func:`escape_steps`): away from the nearest
  obstacle point at ``t + dt`` or, if that breaks the rule too, in the first of
  12 directions round it that keeps it; if none does, in the one that ends
  farthest out, and the agent-step is an *unavoidable contact*
  (``metrics.json``: ``unavoidable_contacts``).

``docs/moving-obstacles.md`` states the rules and their limits.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["escape_steps", "substeps"]

#: at most this many swept checks per step
MAX_SUBSTEPS = 16
#: escape directions tried, in order: straight away, then alternately either side, then back
_ANGLES = np.radians([0, 30, -30, 60, -60, 90, -90, 120, -120, 150, -150, 180])


def substeps(known, t, dt, reach, r):
    """``[(s, poses), ...]``: the intermediate fractions of a step to check, with the poses.

    Parameters
    ----------
    known : MovingObstacles
    t, dt : float
        The step runs from t to t + dt.
    reach : float
        The longest agent step (<= r when the guard caps steps).
    r : float
        The obstacle term's safety distance, > 0.
    """
    move = max((known.speed_bound(int(k), r) for k in known.moving), default=0.0) * dt
    n = min(MAX_SUBSTEPS, max(1, math.ceil((reach + move) / r - 1e-12)))
    return [(j / n, known.poses_at(t + dt * j / n)) for j in range(1, n)]


def _directions(away, dim):
    """``(12, E, m)`` unit directions: ``away`` turned by the escape angles in the xy plane."""
    c, s = np.cos(_ANGLES)[:, None], np.sin(_ANGLES)[:, None]
    out = np.repeat(away[None], _ANGLES.size, axis=0)
    out[:, :, 0] = c * away[None, :, 0] - s * away[None, :, 1]
    out[:, :, 1] = s * away[None, :, 0] + c * away[None, :, 1]
    return out


def escape_steps(known, base, floor, poses_next, subs, length, *, within):
    """Escape displacements for agents that cannot keep the obstacle rule by shortening.

    Parameters
    ----------
    known : MovingObstacles
        The known obstacles (at the current time t).
    base : ndarray of shape (E, m)
        The agents' positions at t.
    floor : ndarray of shape (E,)
        How close each may come (:meth:`Simulation._obstacle_floor`).
    poses_next : ndarray of shape (K, m + 1)
        The obstacles' poses at t + dt.
    subs : list of (float, ndarray)
        The swept checks (:func:`substeps`).
    length : float
        The step length the agents can make (top speed times dt, at most r).
    within : float
        Range of the nearest-point query that finds what to escape from.

    Returns
    -------
    steps : ndarray of shape (E, m)
        Each agent's displacement over the step.
    kept : ndarray of shape (E,), bool
        Whether the step keeps the rule; False: an unavoidable contact.
    """
    E, m = base.shape
    away = np.zeros((E, m))
    away[:, 0] = 1.0
    near = known.nearest(base, within=within, poses=poses_next)
    if len(near):
        # per agent its nearest pair: pairs are sorted by agent, take the least distance
        order = np.lexsort((near.distance, near.agent))
        first = order[np.concatenate([[True], np.diff(near.agent[order]) != 0])]
        vec = base[near.agent[first]] - near.point[first]
        vec *= np.where(near.distance[first] < 0, -1.0, 1.0)[:, None]  # inside: out via c
        norm = np.linalg.norm(vec, axis=1)
        ok = norm > 0
        away[near.agent[first][ok]] = vec[ok] / norm[ok, None]
    dirs = _directions(away, m)  # (D, E, m)
    D = dirs.shape[0]
    ends = base[None] + length * dirs
    flat_end = ends.reshape(-1, m)
    fl = np.tile(floor, D)
    score = known.signed_distance(flat_end, poses=poses_next) - fl
    start = np.tile(base, (D, 1))
    for s, poses in subs:
        mid = start + s * (flat_end - start)
        score = np.minimum(score, known.signed_distance(mid, poses=poses) - fl)
    score = score.reshape(D, E)
    good = score >= 0
    pick = np.where(good.any(axis=0), np.argmax(good, axis=0), np.argmax(score, axis=0))
    steps = length * dirs[pick, np.arange(E)]
    return steps, good.any(axis=0)
