"""The target d* of a task kept step by step beside the controller (:class:`TaskTarget`).

The task classes (:mod:`descswarm_geo.tasks`) say what ``Z`` and ``d*`` are;
:class:`TaskTarget` holds them during a mission and advances them, on the
whole grid or only where they can change (the fast path's numba kernels,
imported on first use).
"""

from __future__ import annotations

import numpy as np

from ._kernel_args import NCHUNK, Demand
from .region import Region
from .tasks import DynamicTask, EffectiveTask, StaticTask

__all__ = ["TaskTarget"]


def _kernels():
    from . import _kernels as k

    return k


def _readonly(a):
    v = a.view()
    v.flags.writeable = False
    return v


def _is_terms(coverage):
    """Controller terms (D read from ``dstar - d_obs - e``), rather than the coverage D itself."""
    return all(hasattr(coverage, name) for name in ("dstar", "d_obs", "e"))


class TaskTarget:
    """The target d* of a task and its state Z, advanced step by step.

    Kept incrementally next to a :class:`~descswarm_geo.fast.FastController`
    (``incremental=True``), or recomputed on the whole grid as the exact path
    does.

    Parameters
    ----------
    task : Task
    grid : Grid
    state : ndarray of shape (G,) or None, optional
        Initial task state (``task.initial_state(grid)`` by default); it is
        updated in place.
    incremental : bool
        True (default): update ``state`` and ``dstar`` only where they can
        change (see Notes).  False: ``task.advance`` and ``task.target`` on
        the whole grid at every step (the exact path's rule).

    Attributes
    ----------
    state : ndarray of shape (G,) or None
        The accumulated coverage Z (None for a static task).
    dstar : ndarray of shape (G,)
        The current target, before obstacle cells are zeroed.

    Notes
    -----
    :meth:`advance` is ``task.advance`` followed by ``task.target``, done only
    where they can change: nowhere for a static task, on the windows of the
    last evaluation for effective coverage (and a dynamic task with decay 0,
    both with ``incremental``), everywhere (the task's own methods, O(G)) for
    a dynamic task with decay, any other task class, or without
    ``incremental``.  For effective coverage (eq. 7) ``Z`` and so ``d*``
    change only where ``D != 0``, i.e. on the windows of the last evaluation
    (:meth:`FastController.support`); a dynamic task with ``decay > 0``
    changes ``Z`` everywhere.

    Examples
    --------
    >>> from descswarm_geo import Grid
    >>> g = Grid.from_bounds([[0, 0], [1, 1]], 0.5)
    >>> t = TaskTarget(EffectiveTask(demand=1.0), g)
    >>> changed = t.advance(np.full(g.size, 2.0), 0.25, Region.from_indices(g.size, [0, 1]))
    >>> t.dstar.tolist(), changed.size
    ([0.5, 0.5, 1.0, 1.0], 2)
    """

    def __init__(self, task, grid, state=None, *, incremental=True):
        self.task = task
        self.grid = grid
        self.state = task.initial_state(grid) if state is None else np.asarray(state, dtype=float)
        # a fresh array (or, for a static task, one that is never written): no copy needed
        self.dstar = np.asarray(task.target(grid, self.state), dtype=float)
        exact = type(task)
        self.incremental = bool(incremental)
        self._static = exact is StaticTask or not task.stateful
        self._local = self.incremental and (
            exact is EffectiveTask or (exact is DynamicTask and task.decay == 0.0)
        )
        if self._local:
            demand = task.demand
            # (field, has_field, value): the kernels' Demand
            if np.isscalar(demand):
                self._demand = (np.zeros(1), False, float(demand))
            else:
                self._demand = (task.demand_field(grid), True, 0.0)

    def advance(self, coverage, dt, support):
        """One explicit Euler step of the task state.

        Parameters
        ----------
        coverage : Terms or ndarray of shape (G,)
            The terms of the last evaluation (D is then read as
            ``dstar - d_obs - e`` where it is needed only), or D itself.
        dt : float
        support : Region, callable or None
            Where D may be non-zero (:meth:`FastController.support`, or that
            method itself: it is called only when needed); not read without
            ``incremental``.

        Returns
        -------
        Region or None
            Where ``dstar`` may have changed (None: anywhere), to pass as
            ``changed`` to :meth:`FastController.evaluate`.
        """
        G = self.grid.size
        if self._static:
            return Region.empty(G)
        if self._local:
            if callable(support):
                support = support()
            starts, stops = support.pieces()
            if starts.size:
                # read-only views throughout: one compiled version of the kernel
                none = _readonly(np.zeros(1))
                if _is_terms(coverage):
                    args = tuple(_readonly(np.ascontiguousarray(a, dtype=float))
                                 for a in (coverage.dstar, coverage.d_obs, coverage.e))
                    args = (none, *args, True)
                else:
                    args = (
                        _readonly(np.ascontiguousarray(coverage, dtype=float)),
                        none,
                        none,
                        none,
                        False,
                    )
                k = _kernels()
                k.runs_effective(
                    starts,
                    stops,
                    self.state,
                    self.dstar,
                    *args,
                    Demand(*self._demand),
                    float(dt),
                    NCHUNK,
                )
            return support
        D = coverage.D if _is_terms(coverage) else coverage
        self.state = self.task.advance(self.state, D, dt)
        self.dstar = np.asarray(self.task.target(self.grid, self.state), dtype=float)
        return None
