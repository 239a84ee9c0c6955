"""Random placement of agent groups: uniform draws, kept by a candidate mask and kept apart.

:func:`place_random` draws candidates uniformly in a box, keeps those a mask accepts (the
group's region, clearance from the obstacles, and whatever else the caller requires) and, with
a separation, takes them in draw order, skipping any within the separation of an agent placed
before it (the greedy sequential rule).  A k-d tree (:class:`scipy.spatial.cKDTree`) of the
agents placed so far and of each batch of candidates replaces the pairwise scan: 100,000 agents
place in seconds.  The draws depend only on ``rng``, so a seed always gives the same positions.

This module depends only on numpy and scipy.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PlacementError", "capacity", "place_random"]

#: most candidates drawn at once (bounds the placement's temporary memory)
BATCH = 1 << 16
#: a placement gives up after this many candidate batches in a row that place nobody
STALE_BATCHES = 20
#: ... or after drawing this many times ``max(64, 4 * count)`` candidates in all
MAX_ROUNDS = 200


class PlacementError(ValueError):
    """Fewer agents could be placed than asked; ``placed`` says how many."""

    def __init__(self, message, placed):
        super().__init__(message)
        self.placed = placed


def capacity(extent, separation: float) -> float:
    """Most points ``separation`` apart that a box with side lengths ``extent`` can hold.

    The densest packing of balls of diameter ``separation`` (hexagonal in 2-D, face-centred
    cubic in 3-D) over the box grown by ``separation / 2`` on every side: an upper bound
    (random placement fills about 60 % of it in 2-D).  Infinite for ``separation = 0``.

    Examples
    --------
    >>> round(capacity([10.0, 10.0], 1.0))
    140
    """
    if not separation > 0:
        return math.inf
    dim = len(extent)
    grown = math.prod(float(e) + separation for e in extent)
    if dim == 2:
        ball, density = math.pi * separation**2 / 4, math.pi / (2 * math.sqrt(3))
    else:
        ball, density = math.pi * separation**3 / 6, math.pi / (3 * math.sqrt(2))
    return grown * density / ball


def _greedy(batch, separation):
    """Which rows of ``batch`` (K, m) the sequential rule keeps, as a (K,) bool mask.

    Row j is kept iff no kept row i < j lies closer than ``separation``.  Computed in rounds
    over the close pairs (vectorised): a row all of whose earlier neighbours are dropped is
    kept; an undecided row with a kept earlier neighbour is dropped.  The first undecided row
    is decided in every round.
    """
    from scipy.spatial import cKDTree

    k = batch.shape[0]
    pairs = cKDTree(batch).query_pairs(separation, output_type="ndarray")
    if pairs.shape[0]:
        close = np.sum((batch[pairs[:, 0]] - batch[pairs[:, 1]]) ** 2, axis=1) < separation**2
        pairs = pairs[close]
    if not pairs.shape[0]:
        return np.ones(k, dtype=bool)
    first, second = pairs.min(axis=1), pairs.max(axis=1)
    state = np.zeros(k, dtype=np.int8)  # 0 undecided, 1 kept, -1 dropped
    while True:
        open_ = state[second] == 0
        if not open_.any():
            break
        blocked = np.zeros(k, dtype=bool)
        blocked[second[open_ & (state[first] >= 0)]] = True
        state[(state == 0) & ~blocked] = 1
        hit = (state[first] == 1) & (state[second] == 0)
        state[second[hit]] = -1
    state[state == 0] = 1
    return state == 1


def place_random(rng, count, lo, hi, *, accept=None, separation=0.0, others=None):
    """Place ``count`` points uniformly at random in the box ``[lo, hi]``.

    Parameters
    ----------
    rng : numpy.random.Generator
    count : int
        Points to place, >= 0.
    lo, hi : array_like of shape (m,)
        The box candidates are drawn in.
    accept : callable, optional
        The candidate mask: ``accept(points (K, m)) -> (K,) bool``, True where a point may be
        placed (inside the region, clear of the obstacles, inside the domain's area...).
        None accepts every candidate.
    separation : float
        Least distance between two placed points, and from each point of ``others``
        (0: no separation).
    others : ndarray of shape (P, m), optional
        Points placed before (other agents) that the new ones keep ``separation`` from.

    Returns
    -------
    ndarray of shape (count, m)
        The points, in the order they were accepted.

    Raises
    ------
    PlacementError
        The mask and the separation leave room for fewer points than ``count`` (after
        :data:`MAX_ROUNDS` times ``max(64, 4 count)`` candidates, after :data:`STALE_BATCHES`
        batches in a row that place nobody, or as soon as the last batch's rate of acceptance,
        which only falls, could not place the rest within that many candidates).

    Examples
    --------
    >>> pts = place_random(np.random.default_rng(0), 50, [0, 0], [10, 10], separation=0.5)
    >>> from scipy.spatial.distance import pdist
    >>> pts.shape, bool(pdist(pts).min() >= 0.5)
    ((50, 2), True)
    """
    from scipy.spatial import cKDTree

    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    m = lo.shape[0]
    count = int(count)
    placed = np.empty((count, m))
    n = 0
    sep = float(separation)
    others = np.zeros((0, m)) if others is None else np.asarray(others, dtype=float).reshape(-1, m)
    others_tree = cKDTree(others) if sep > 0 and others.shape[0] else None
    size = min(BATCH, max(64, 4 * count))
    budget = MAX_ROUNDS * max(64, 4 * count)
    drawn = stale = 0
    while n < count:
        if drawn >= budget or stale >= STALE_BATCHES:
            raise PlacementError(f"could place only {n} of {count}", n)
        cand = rng.uniform(lo, hi, size=(size, m))
        drawn += size
        if accept is not None and cand.shape[0]:
            cand = cand[np.asarray(accept(cand), dtype=bool)]
        if sep > 0 and cand.shape[0]:
            for tree in (others_tree, cKDTree(placed[:n]) if n else None):
                if tree is not None and cand.shape[0]:
                    dist, _ = tree.query(cand, distance_upper_bound=sep)
                    cand = cand[~(dist < sep)]
            cand = cand[_greedy(cand, sep)] if cand.shape[0] > 1 else cand
        take = min(cand.shape[0], count - n)
        placed[n:n + take] = cand[:take]
        n += take
        stale = 0 if take else stale + 1
        # the acceptance only falls as the box fills: if even this batch's rate cannot place
        # the rest within the budget, no later one will
        if n < count and take * ((budget - drawn) // size) < count - n:
            raise PlacementError(f"could place only {n} of {count}", n)
    return placed
