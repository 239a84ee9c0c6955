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

import numpy as np

from .controller import clip_levels, weight

__all__ = ["obstacle_cost"]


def _obstacle_cells(controller, terms):
    """Known obstacle cells where ``f(e)`` can be non-zero, as increasing flat indices.

    The exact controller: every known obstacle cell.  The fast one (it has
    ``support()``): the obstacle cells of the agents' windows (D > 0 only
    there) and the cells of the obstacles within R of an agent (d_obs > 0 only
    there); on the other obstacle cells e = 0, hence f = 0 for every weight.
    """
    on_obstacle = controller.on_obstacle
    support = getattr(controller, "support", None)
    if support is None:
        return np.flatnonzero(on_obstacle)
    window = support().indices()
    parts = [window[on_obstacle[window]]]
    masks = controller.masks
    for k in np.unique(terms.pairs.obstacle):
        parts.append(masks.indices[masks.indptr[k]:masks.indptr[k + 1]])
    return np.unique(np.concatenate(parts)) if len(parts) > 1 else parts[0]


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
    kind = controller.weight.kind
    _, g = clip_levels(kind, controller.weight.floor)
    f, _ = weight(np.asarray(terms.e)[cells], g, kind)
    imp = controller.importance
    total = float(f @ imp[cells]) if np.ndim(imp) else float(f.sum()) * float(imp)
    return total * float(controller.grid.dV)
