"""Where the cost J_df comes from: its part on known obstacle cells.

``J_df = sum_c f(e) sigma dV`` (eqs. 12-15) splits exactly by cell into

* the free cells, where ``e = d* - D``: the coverage still missing;
* the known obstacle cells, where ``d* = 0`` and ``e = -(D + d_obs)``: the
  coverage spilled onto obstacles plus the obstacle descriptor d_obs of eq. 8
  (the barrier).  :func:`obstacle_cost` is this part, ``J_obs``.

On a map with many walls ``J_obs`` is most of J at the start (agents near
walls put their coverage and the barrier on obstacle cells) and falls within a
few steps as they move off: ``cost.png`` draws it beside the free part and
omega J_ca so that the first drop of J is seen for what it is.
"""

from __future__ import annotations

import weakref

import numpy as np

from .controller import clip_levels

__all__ = ["obstacle_cost"]


#: up to this many known obstacle cells, every one is summed (a pass over them costs less
#: than finding the few that can be non-zero); beyond it only those (fast controller)
DENSE_MAX = 1 << 16
#: controller -> (its on_obstacle array, the flat indices of its True cells)
_CELLS = weakref.WeakKeyDictionary()


def _all_obstacle_cells(controller):
    """``flatnonzero(controller.on_obstacle)``, computed once per obstacle set."""
    on_obstacle = controller.on_obstacle
    cached = _CELLS.get(controller)
    if cached is None or cached[0] is not on_obstacle:
        cached = (on_obstacle, np.flatnonzero(on_obstacle))
        _CELLS[controller] = cached
    return cached[1]


def _obstacle_cells(controller, terms):
    """Known obstacle cells where ``f(e)`` can be non-zero, as increasing flat indices.

    The exact controller, or at most :data:`DENSE_MAX` of them: every known
    obstacle cell.  Else, the fast controller (it has ``support()``): the
    obstacle cells of the agents' windows (D > 0 only there) and the cells of
    the obstacles within R of an agent (d_obs > 0 only there); on the other
    obstacle cells e = 0 (up to the fast path's rounding drift), hence f = 0
    for every weight.
    """
    cells = _all_obstacle_cells(controller)
    support = getattr(controller, "support", None)
    if support is None or cells.size <= DENSE_MAX:
        return cells
    region = support()  # runs [start, stop) of window cells
    first = np.searchsorted(cells, region.starts)
    count = np.searchsorted(cells, region.stops) - first
    at = np.repeat(first - np.cumsum(count) + count, count) + np.arange(int(count.sum()))
    parts = [cells[at]]
    masks = controller.masks
    for k in _distinct(terms.pairs.obstacle):
        parts.append(masks.indices[masks.indptr[k]:masks.indptr[k + 1]])
    return _distinct(np.concatenate(parts)) if len(parts) > 1 else parts[0]


def _distinct(a):
    """The distinct values of ``a``, increasing (by sorting: numpy's hash-based ``unique`` is
    slower on these small integer arrays)."""
    a = np.sort(a)
    return a[np.concatenate(([True], a[1:] != a[:-1]))] if a.size else a


def obstacle_cost(controller, terms) -> float:
    """``J_obs = sum over known obstacle cells of f(e) sigma dV``: the part of J_df there.

    Parameters
    ----------
    controller : Controller or FastController
        The controller that returned ``terms``, in the state it was left in
        (call this before its next ``evaluate``).
    terms : Terms
        Its last evaluation.

    Returns
    -------
    float
        ``0 <= J_obs <= terms.J_df``; ``J_df - J_obs`` is the part on free cells.

    Examples
    --------
    >>> from descswarm_geo import Grid
    >>> from descswarm_geo.controller import Controller
    >>> from descswarm_geo.descriptors import Gaussian
    >>> g = Grid.from_bounds([[0, 0], [4, 4]], 0.5)
    >>> c = Controller(g, [Gaussian(sigma=1.0)])
    >>> t = c.evaluate(np.array([[2.0, 2.0, 0.0]]), np.ones(g.size))
    >>> obstacle_cost(c, t)  # no obstacles: all of J_df is on free cells
    0.0
    """
    cells = _obstacle_cells(controller, terms)
    if cells.size == 0:
        return 0.0
    _, g = clip_levels(controller.weight.kind, controller.weight.floor)
    # every weight is f = max(g, e)^2 with g from clip_levels (eqs. 12-15); no BLAS call (its
    # threads cost more than they save on arrays this size)
    f = np.maximum(np.asarray(terms.e)[cells], g)
    f *= f
    imp = controller.importance
    if np.ndim(imp):
        f *= imp[cells]
    return float(f.sum()) * (float(imp) if not np.ndim(imp) else 1.0) * float(controller.grid.dV)
