r"""The fast controller: eqs. 8-10 and 19-21 at a cost that follows the agents, not the map.

:class:`FastController` evaluates exactly the formulas of
:class:`~descswarm_geo.controller.Controller` (same constructor, same
:class:`~descswarm_geo.controller.Terms`, same windows for the same
``window_tol``), but it keeps the grid fields between calls and only touches
the cells that can change:

* the obstacle descriptor ``d_obs`` (eq. 8), the target ``d*`` (zeroed on
  known obstacle cells), the error ``e = d* - D - d_obs`` and the running sum
  ``sum_c f(e) sigma`` (``J_df`` without dV) live in the controller;
* per call, each agent's descriptor is removed from its previous window and
  added on its new one (``e -= dv``); ``d_obs`` and ``e`` change on the cells
  of the obstacles whose barrier sum ``H_k = sum_i h(x_ik)`` changed; ``d*``
  and ``e`` change where the caller says the target changed (``changed``);
  ``J_df`` is updated by the change of ``f`` on exactly those cells;
* ``f(e)`` and ``f_e`` are pointwise functions of ``e`` and of the obstacle
  flag (eqs. 12-15), and ``D = d* - d_obs - e``: they are recomputed from
  ``e`` where needed instead of being stored, so the kernels read and write
  one (G,) float field per cell, and ``Terms.D`` is computed when it is
  first read.

The work of a call is one fused pass per grid row crossed by a window (see
:mod:`descswarm_geo._kernels`): the coverage change, the update of ``D``,
``e`` and ``J_df``, and the task term ``u_task_i = sum_c f_e dd_i/dp_i sigma
dV`` of every agent whose window crosses the row.  A window is the agent's
cells within its support radius (:meth:`Grid.ball`, the exact controller's
windows): a disc in 2-D, a ball in 3-D, one run of cells per row, so about
pi/4 (2-D) or pi/6 (3-D) of its bounding box.  A Gaussian window is the
outer product of per-axis tables (``A t_x(a) t_y(b) [t_z(c)]``), so it costs
no exponential per cell; sigmoid and field-of-view windows are evaluated cell
by cell in the same pass.  Rows are shared by the threads (numba
``prange``), with results that do not depend on the thread count.

Drift.  Incremental updates add and subtract the same values, so ``e`` and
``d_obs`` drift only by rounding.  Every ``resync`` calls the controller
restarts exactly: ``e = d* - d_obs`` on every cell any window covered since
the last restart, ``d_obs`` recomputed on the obstacle cells, the windows
added again and ``J_df`` summed over the whole grid (the one O(G) step, once
per ``resync`` calls).  The state
is then the one a fresh controller computes from scratch (tested, as is the
drift before a restart: below 1e-9 relative).

Incremental targets.  ``evaluate(states, dstar, changed=...)`` takes the full
``dstar`` as :meth:`Controller.evaluate` does, and ``changed`` says where it
may differ from the ``dstar`` of the previous call: ``None`` (anywhere: every
cell is compared, O(G)), a :class:`Region`, or flat indices.  For effective
coverage (eq. 7), ``Z`` and so ``d*`` change only where ``D != 0``, i.e. on
the windows of the previous call, :meth:`FastController.support`;
:class:`TaskTarget` keeps ``Z`` and ``d*`` and updates them there.  A
dynamic task with ``decay > 0`` changes ``Z`` everywhere and falls back to
the full update (``changed=None``).

The (G,) fields of the returned :class:`Terms` (``e``, ``D``, ``d_obs``,
``dstar``) are read-only views of the controller's state (``D`` computed
from them on first access): they are valid until the next
:meth:`~FastController.evaluate` or :meth:`~FastController.set_obstacles`;
copy them to keep them.

Examples
--------
>>> from descswarm_geo import Grid
>>> from descswarm_geo.descriptors import Gaussian
>>> g = Grid.from_bounds([[0, 0], [10, 10]], 0.25)
>>> fast = FastController(g, [Gaussian(sigma=1.0)])
>>> exact = Controller(g, [Gaussian(sigma=1.0)])
>>> p = np.array([[2.0, 5.0, 0.0]])
>>> a, b = fast.evaluate(p, np.ones(g.size)), exact.evaluate(p, np.ones(g.size))
>>> bool(np.allclose(a.u, b.u, rtol=1e-12, atol=1e-14)), bool(abs(a.J - b.J) < 1e-12 * b.J)
(True, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .controller import Controller, Terms
from .descriptors import Gaussian, Sigmoid, SigmoidFOV
from .errors import ConfigError
from .tasks import DynamicTask, EffectiveTask, StaticTask

__all__ = ["FastController", "Region", "TaskTarget", "kernels_cached", "warm_up"]

#: work chunks of the parallel kernels (fixed, so results do not depend on the thread count)
NCHUNK = 16
#: runs longer than this are split so that one long run is still shared by the threads
_PIECE = 1 << 14


def _kernels():
    """The numba kernels, imported on first use (numba is an optional, heavy import)."""
    try:
        from . import _kernels as k
    except ImportError as exc:  # pragma: no cover - numba is a dependency
        raise ImportError(
            "the fast controller needs numba (pip install numba); use Controller, or "
            "Simulation(..., fast=False), without it"
        ) from exc
    return k


def _readonly(a):
    v = a.view()
    v.flags.writeable = False
    return v


class _Terms(Terms):
    """:class:`Terms` whose coverage ``D = d* - d_obs - e`` is computed on first access.

    The fast controller does not store D (one (G,) field less to read and
    write per cell); this is the same field up to rounding.
    """

    @property
    def D(self):
        D = self.__dict__.get("_D")
        if D is None:
            D = np.subtract(self.dstar, self.d_obs)  # one (G,) array, no temporary
            D -= self.e
            D.flags.writeable = False
            object.__setattr__(self, "_D", D)
        return D

    @D.setter
    def D(self, value):  # called once, by the dataclass __init__
        object.__setattr__(self, "_D", value)


# ------------------------------------------------------------------ regions
@dataclass(frozen=True, eq=False)
class Region:
    """A set of grid cells as disjoint, sorted runs of flat indices.

    Attributes
    ----------
    G : int
        Number of cells of the grid the region lives on.
    starts, stops : ndarray of shape (R,), int64
        Run j holds the flat indices ``starts[j] <= c < stops[j]``; runs are
        disjoint and sorted.

    Examples
    --------
    >>> r = Region.from_indices(10, [7, 2, 3, 4, 3])
    >>> r.starts.tolist(), r.stops.tolist(), r.size
    ([2, 7], [5, 8], 4)
    >>> Region.empty(10).size, Region.everything(10).size
    (0, 10)
    """

    G: int
    starts: np.ndarray
    stops: np.ndarray

    @classmethod
    def empty(cls, G: int) -> Region:
        """No cell."""
        z = np.zeros(0, dtype=np.int64)
        return cls(int(G), z, z.copy())

    @classmethod
    def everything(cls, G: int) -> Region:
        """Every cell."""
        return cls(int(G), np.zeros(1, dtype=np.int64), np.full(1, int(G), dtype=np.int64))

    @classmethod
    def from_indices(cls, G: int, index) -> Region:
        """The cells with the given flat indices (any order, repeats allowed)."""
        idx = np.unique(np.asarray(index).reshape(-1))
        if idx.size == 0:
            return cls.empty(G)
        if not np.issubdtype(idx.dtype, np.integer):
            raise ConfigError(f"changed: expected flat cell indices (integers), got dtype {idx.dtype}")
        if idx[0] < 0 or idx[-1] >= G:
            raise ConfigError(f"changed: flat cell indices must be in [0, {G}), got {idx[0]} .. {idx[-1]}")
        idx = idx.astype(np.int64)
        brk = np.flatnonzero(np.diff(idx) != 1)
        starts = np.concatenate([idx[:1], idx[brk + 1]])
        stops = np.concatenate([idx[brk] + 1, idx[-1:] + 1])
        return cls(int(G), starts, stops)

    @classmethod
    def from_boxes(cls, grid, start, stop) -> Region:
        """The union of boxes of cells, ``start[b] <= multi-index < stop[b]`` per axis.

        Parameters
        ----------
        grid : Grid
        start, stop : array_like of shape (B, m), int
            Per-axis index ranges, as :meth:`Grid.index_range` returns them.
        """
        lo = np.atleast_2d(np.asarray(start, dtype=np.int64))
        hi = np.atleast_2d(np.asarray(stop, dtype=np.int64))
        if lo.shape != hi.shape or lo.shape[1] != grid.dim:
            raise ConfigError(
                f"boxes: start and stop must both be (B, {grid.dim}), got {lo.shape} and {hi.shape}"
            )
        lo3, hi3 = _boxes3(grid, lo, hi)
        return _runs_of_boxes(grid, lo3, hi3)

    @property
    def size(self) -> int:
        """Number of cells."""
        return int(np.sum(self.stops - self.starts))

    def indices(self) -> np.ndarray:
        """Flat indices ``(size,)``, increasing."""
        lengths = self.stops - self.starts
        if lengths.size == 0:
            return np.zeros(0, dtype=np.int64)
        first = np.repeat(self.starts - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
        return first + np.arange(int(lengths.sum()), dtype=np.int64)

    def pieces(self, length: int = _PIECE):
        """``(starts, stops)`` with runs longer than ``length`` split (for parallel kernels)."""
        n = self.stops - self.starts
        if n.size == 0 or n.max() <= length:
            return self.starts, self.stops
        parts = np.maximum(1, -(-n // length))
        owner = np.repeat(np.arange(n.size), parts)
        k = np.arange(owner.size) - np.repeat(np.cumsum(parts) - parts, parts)
        starts = self.starts[owner] + k * length
        stops = np.minimum(starts + length, self.stops[owner])
        return starts.astype(np.int64), stops.astype(np.int64)


def _boxes3(grid, lo, hi):
    """Per-axis boxes ``(B, m)`` to the kernels' 3-axis layout ``(B, 3)``."""
    if grid.dim == 3:
        return np.ascontiguousarray(lo, dtype=np.int64), np.ascontiguousarray(hi, dtype=np.int64)
    B = lo.shape[0]
    lo3 = np.zeros((B, 3), dtype=np.int64)
    hi3 = np.ones((B, 3), dtype=np.int64)
    lo3[:, 1:] = lo
    hi3[:, 1:] = hi
    return lo3, hi3


def _shape3(grid):
    return (1, *grid.shape) if grid.dim == 2 else tuple(grid.shape)


def _runs_of_boxes(grid, lo3, hi3) -> Region:
    k = _kernels()
    n0, n1, n2 = _shape3(grid)
    if lo3.shape[0] == 0:
        return Region.empty(grid.size)
    order = np.argsort(lo3[:, 2], kind="stable").astype(np.int64)
    none = np.zeros_like(lo3)
    rows, ptr, seg, _ = k.build_rows(none, none, lo3, hi3, order, n0, n1)
    starts, stops = k.rows_to_runs(rows, ptr, seg, lo3, hi3, n2)
    return Region(grid.size, starts, stops)


def _as_region(changed, G):
    if changed is None:
        return None
    if isinstance(changed, Region):
        if changed.G != G:
            raise ConfigError(f"changed: a Region of a grid with {changed.G} cells, this grid has {G}")
        return changed
    return Region.from_indices(G, changed)


# --------------------------------------------------------------- controller
class FastController(Controller):
    """:class:`~descswarm_geo.controller.Controller` with incremental, fused evaluation.

    Same parameters as :class:`~descswarm_geo.controller.Controller`, plus

    Parameters
    ----------
    resync : int
        Every ``resync`` calls the grid state is rebuilt exactly (see the
        module docstring); 1 rebuilds on every call.  Default 50.

    Notes
    -----
    Descriptors must be :class:`~descswarm_geo.descriptors.Gaussian`,
    :class:`~descswarm_geo.descriptors.Sigmoid` or
    :class:`~descswarm_geo.descriptors.SigmoidFOV` (the kernels implement
    their formulas); other kinds raise :class:`ConfigError`.

    The first call, and the first after :meth:`set_obstacles`, computes the
    state from scratch (O(G)); the others cost O(cells of the windows + cells
    of the obstacles whose H_k changed + cells of ``changed``).
    """

    def __init__(self, grid, descriptors, *, resync: int = 50, **kw):
        if isinstance(resync, bool) or not isinstance(resync, (int, np.integer)) or resync < 1:
            raise ConfigError(f"resync: must be an integer >= 1, got {resync!r}")
        self.resync = int(resync)
        self._valid = False
        super().__init__(grid, descriptors, **kw)
        self._k = _kernels()
        N = len(self.descriptors)
        kind = np.zeros(N, dtype=np.int64)
        par = np.zeros((N, 6))
        for i, d in enumerate(self.descriptors):
            if type(d) is Gaussian:
                s2 = d.sigma * d.sigma
                kind[i] = self._k.KIND_GAUSSIAN
                par[i] = (d.peak, d.sigma, 0.0, 0.0, 1.0 / s2, s2)
            elif type(d) is SigmoidFOV:
                kind[i] = self._k.KIND_FOV
                par[i] = (d.peak, d.range, d.steepness, d.fov, d.angular_steepness, 0.0)
            elif type(d) is Sigmoid:
                kind[i] = self._k.KIND_SIGMOID
                par[i] = (d.peak, d.range, d.steepness, 0.0, 0.0, 0.0)
            else:
                raise ConfigError(
                    f"agents[{i}].descriptor: the fast controller implements gaussian, sigmoid and "
                    f"sigmoid_fov descriptors, got {type(d).__name__}; use Controller for it"
                )
        self._kind = kind
        self._par = par
        self._gauss = kind == self._k.KIND_GAUSSIAN
        self._radii = np.asarray(self._radius, dtype=float).reshape(N, 1)
        self._rad = np.ascontiguousarray(self._radii[:, 0])
        g = self.grid
        self._shape3 = _shape3(g)
        if g.dim == 2:
            self._lo3 = np.array([0.0, g.lo[0], g.lo[1]])
            self._step3 = np.array([1.0, g.step[0], g.step[1]])
        else:
            self._lo3 = np.asarray(g.lo, dtype=float).copy()
            self._step3 = np.asarray(g.step, dtype=float).copy()
        kind_w = self.weight.kind
        if kind_w == "quadratic":
            self._gfree = self._gobs = -math.inf
        elif kind_w == "positive":
            self._gfree = self._gobs = 0.0
        else:
            self._gfree, self._gobs = 0.0, -self.weight.floor
        if np.isscalar(self.importance):
            self._imp_scale = float(self.importance)
            self._imp = np.ones(1)
            self._has_imp = False
        else:
            self._imp_scale = 1.0
            self._imp = np.ascontiguousarray(self.importance, dtype=float)
            self._has_imp = True

    # ---------------------------------------------------------- obstacles
    def set_obstacles(self, obstacles, masks=None):
        """Replace the known obstacle set; the next call rebuilds the state from scratch."""
        super().set_obstacles(obstacles, masks)
        self._indptr = np.ascontiguousarray(self.masks.indptr, dtype=np.int64)
        self._indices = np.ascontiguousarray(self.masks.indices, dtype=np.int64)
        self._obstacle_cells = np.flatnonzero(self.on_obstacle).astype(np.int64)
        self._valid = False

    # -------------------------------------------------------------- pieces
    def _states3(self, p):
        N = p.shape[0]
        st = np.zeros((N, 4))
        if self.m == 2:
            st[:, 1:] = p[:, :3]
        else:
            st[:] = p[:, :4]
        return st

    def _boxes(self, positions):
        """Window boxes of all agents, as :meth:`Grid.window` (vectorised), 3-axis layout."""
        g = self.grid
        n = np.asarray(g.shape)
        eps = 1e-9
        lo = positions - self._radii
        hi = positions + self._radii
        start = np.clip(np.ceil((lo - g.lo) / g.step - 0.5 - eps), 0, n).astype(np.int64)
        stop = np.clip(np.floor((hi - g.lo) / g.step - 0.5 + eps) + 1, 0, n).astype(np.int64)
        stop = np.maximum(stop, start)
        return _boxes3(g, start, stop)

    def _tables(self, st3, lo, hi):
        """Per-axis Gaussian tables ``(tab, dtab, off)`` of the windows ``[lo, hi)``."""
        N = st3.shape[0]
        lengths = np.where(self._gauss[:, None], hi - lo, 0).reshape(-1)
        off = (np.cumsum(lengths) - lengths).reshape(N, 3).astype(np.int64)
        total = int(lengths.sum())
        tab = np.empty(total)
        dtab = np.empty(total)
        self._k.gaussian_args(self._kind, self._par, st3, lo, hi, off, self._lo3, self._step3, self.m,
                              tab, dtab)
        np.exp(tab, out=tab)
        return tab, dtab, off

    def _window_pass(self, eag, old, new, skip):
        """Run the fused kernel on entries: agent ``eag``, boxes/offsets/states ``old`` and ``new``."""
        k = self._k
        n0, n1, n2 = self._shape3
        N = len(self.descriptors)
        olo, ohi, ooff, ost, tab_old = old
        nlo, nhi, noff, nst, tab_new, dtab_new = new
        empty_o = np.any(ohi <= olo, axis=1)
        empty_n = np.any(nhi <= nlo, axis=1)
        key = np.where(empty_o, nlo[:, 2], np.where(empty_n, olo[:, 2], np.minimum(olo[:, 2], nlo[:, 2])))
        order = np.argsort(key, kind="stable").astype(np.int64)
        rows, ptr, seg, maxcount = k.build_rows(olo, ohi, nlo, nhi, order, n0, n1)
        dJ, U = k.window_pass(
            self._e, self.on_obstacle, self._imp, self._has_imp, self._gfree, self._gobs,
            n1, n2, self._lo3, self._step3, self.m,
            rows, ptr, seg, maxcount,
            eag, olo, ohi, ooff, ost, nlo, nhi, noff, nst, skip, self._rad,
            self._kind, self._par, tab_old, tab_new, dtab_new, N, NCHUNK,
        )
        return float(dJ.sum()), U.sum(axis=0)

    def _dstar_update(self, dstar, region):
        if region is None:
            region = Region.everything(self.grid.size)
        starts, stops = region.pieces()
        if starts.size == 0:
            return 0.0
        dJ = self._k.runs_dstar(starts, stops, dstar, self._ds, self._e, self.on_obstacle,
                                self._imp, self._has_imp, self._gfree, self._gobs, NCHUNK)
        return float(dJ.sum())

    def _rebuild(self, dstar, region, H, st3, lo, hi, tab, dtab, off):
        """Exact state at the new windows (from scratch if invalid, else on the swept cells)."""
        k = self._k
        G = self.grid.size
        if not self._valid:
            self._dobs = np.zeros(G)
            self._ds = np.where(self.on_obstacle, 0.0, dstar)
            self._e = self._ds.copy()
            sweep_lo, sweep_hi = lo.copy(), hi.copy()
        else:
            self._dstar_update(dstar, region)
            # every cell that can hold drift: those covered by a window since the last
            # restart, and those whose target changed (e was updated there by differences)
            sweep_lo = np.minimum(self._sweep_lo, lo)
            sweep_hi = np.maximum(self._sweep_hi, hi)
            sweep = _runs_of_boxes(self.grid, sweep_lo, sweep_hi)
            for part in (sweep, Region.everything(G) if region is None else region):
                starts, stops = part.pieces()
                if starts.size:
                    k.runs_reset(starts, stops, self._ds, self._e, self._dobs, NCHUNK)
        k.obstacle_exact(self._indptr, self._indices, H, self._dobs, self._obstacle_cells, self._ds, self._e)
        N = st3.shape[0]
        none = np.zeros_like(lo)
        _, U = self._window_pass(np.arange(N, dtype=np.int64), (none, none, none, st3, tab),
                                 (lo, hi, off, st3, tab, dtab), np.zeros(N, dtype=bool))
        self._J = float(k.cost_sum(self._e, self.on_obstacle, self._imp, self._has_imp, self._gfree,
                                   self._gobs, NCHUNK))
        self._sweep_lo, self._sweep_hi = lo.copy(), hi.copy()
        self._since = 0
        self._valid = True
        return U

    def _incremental(self, dstar, region, H, st3, lo, hi, tab, dtab, off):
        """Update the state from the previous windows to the new ones."""
        k = self._k
        dJ = 0.0
        dH = H - self._H
        krows = np.flatnonzero(dH != 0.0).astype(np.int64)
        if krows.size:
            dJ += k.obstacle_update(self._indptr, self._indices, krows, dH, self._e, self._dobs, self._imp,
                                    self._has_imp, self._gobs)
        dJ += self._dstar_update(dstar, region)
        N = st3.shape[0]
        olo, ohi, ooff, ost = self._lo, self._hi, self._off, self._st3
        moved = ~(np.all(st3 == ost, axis=1) & np.all(lo == olo, axis=1) & np.all(hi == ohi, axis=1))
        # one entry per agent (old and new window); a move to a window that does not meet
        # the old one becomes two entries, old-only and new-only
        meet = np.all(np.maximum(olo, lo) < np.minimum(ohi, hi), axis=1)
        split = np.flatnonzero(moved & ~meet & np.all(ohi > olo, axis=1) & np.all(hi > lo, axis=1))
        keep_old = moved.copy()
        keep_old[split] = False
        none = np.zeros((N, 3), dtype=np.int64)
        kc = keep_old[:, None]
        eag = np.concatenate([np.arange(N, dtype=np.int64), split])
        old = (np.concatenate([np.where(kc, olo, 0), olo[split]]),
               np.concatenate([np.where(kc, ohi, 0), ohi[split]]),
               np.concatenate([ooff, ooff[split]]), np.concatenate([ost, ost[split]]), self._tab)
        new = (np.concatenate([lo, none[split]]), np.concatenate([hi, none[split]]),
               np.concatenate([off, off[split]]), np.concatenate([st3, st3[split]]), tab, dtab)
        skip = np.concatenate([~moved, np.zeros(split.size, dtype=bool)])
        dJw, U = self._window_pass(eag, old, new, skip)
        self._J += dJ + dJw
        self._sweep_lo = np.minimum(self._sweep_lo, lo)
        self._sweep_hi = np.maximum(self._sweep_hi, hi)
        self._since += 1
        return U

    # ------------------------------------------------------------ evaluate
    def evaluate(self, states, dstar, changed=None) -> Terms:
        """All controller terms at ``states`` for the target ``dstar``, incrementally.

        Parameters
        ----------
        states : ndarray of shape (N, n)
            Agent states, position then heading (radians).
        dstar : ndarray of shape (G,)
            Task descriptor d*; zeroed here on known obstacle cells.
        changed : None, Region or array_like of int, optional
            Where ``dstar`` may differ from the ``dstar`` of the previous
            call: None (default) means anywhere, and every cell is compared;
            an empty region means nowhere.  Ignored on a call that rebuilds
            from scratch (the first one, the first after
            :meth:`set_obstacles`).

        Returns
        -------
        Terms
            As :meth:`Controller.evaluate`; the (G,) fields are read-only
            views of the controller's state, valid until the next call.
        """
        p = self._check_states(states)
        G = self.grid.size
        dstar = np.asarray(dstar, dtype=float)
        if dstar.shape != (G,):
            raise ConfigError(f"dstar: expected shape ({G},), got {dstar.shape}")
        region = _as_region(changed, G)
        m, n = self.m, self.n
        positions = p[:, :m]
        st3 = self._states3(p)
        lo, hi = self._boxes(positions)
        tab, dtab, off = self._tables(st3, lo, hi)

        # obstacle descriptor function, eq. 8
        pairs, H, x, hs = self.barrier_sums(positions)

        if not self._valid or self._since + 1 >= self.resync:
            U = self._rebuild(dstar, region, H, st3, lo, hi, tab, dtab, off)
        else:
            U = self._incremental(dstar, region, H, st3, lo, hi, tab, dtab, off)
        self._H = H
        self._st3, self._lo, self._hi = st3, lo, hi
        self._tab, self._off = tab, off

        dV = self.grid.dV
        scale = dV * self._imp_scale
        u_task = U[:, :n] * scale
        J_df = self._J * scale

        u_obs, off = self.obstacle_velocity(
            positions, pairs, x, hs,
            lambda ks: self._k.mask_weights(self._indptr, self._indices, ks, self._e, self._imp,
                                            self._has_imp, self._gobs) * scale)

        u_ca, J_ca = self.collision_terms(positions)
        u = self.beta * (u_task + u_obs) + u_ca
        J = J_df + self.omega * J_ca
        return _Terms(u_task, u_obs, u_ca, u, J_df, J_ca, J, _readonly(self._e), None,
                      _readonly(self._dobs), _readonly(self._ds), pairs, obstacle_switched_off=off)

    def support(self) -> Region:
        """The cells of the windows of the last call: where ``D`` may be non-zero.

        Effective coverage (eq. 7) changes ``Z``, hence ``d*``, only there.
        """
        if getattr(self, "_lo", None) is None:
            return Region.empty(self.grid.size)
        return _runs_of_boxes(self.grid, self._lo, self._hi)


def kernels_cached():
    """Whether numba's cache already holds every kernel (True, False, or None: cannot tell).

    False means that the next mission in a new process compiles them first
    (about 30 s, once per machine and version); the command line says so
    before it does.
    """
    import os

    try:
        k = _kernels()
        paths = [getattr(k, name)._cache._cache_file._index_path for name in k.__all__
                 if hasattr(getattr(k, name), "_cache")]
    except (AttributeError, TypeError, ImportError):  # numba internals moved: do not guess
        return None
    return bool(paths) and all(os.path.exists(p) for p in paths)


def warm_up():
    """Load (or compile, the first time on a machine) every kernel, on a tiny problem.

    numba compiles a kernel on its first call, and loads it from its cache on
    the first call of each process; benchmarks call this first so that
    neither is counted in step rates.  Needs shapely (planar obstacles).
    """
    from .controller import CollisionTerm, ObstacleTerm, Weight
    from .geometry.planar import PolygonObstacles, box
    from .grid import Grid

    g = Grid.from_bounds([[0, 0], [4, 3]], 0.25)
    descs = [Gaussian(sigma=0.4), Sigmoid(range=0.5, steepness=6.0), SigmoidFOV(range=0.6, steepness=6.0)]
    obst = PolygonObstacles([box([1.8, 1.2], [2.2, 1.6])])
    ctl = FastController(g, descs, resync=2, weight=Weight("quadratic"),
                         obstacle=ObstacleTerm(0.05, 0.8, 2.0),
                         collision=CollisionTerm(r=0.05, R=0.1, D=0.5, d=1.0), obstacles=obst)
    p = np.array([[1.0, 1.0, 0.0], [2.6, 1.4, 1.0], [1.5, 2.0, -1.0]])
    target = TaskTarget(EffectiveTask(1.0), g)
    changed = None
    for k in range(4):
        t = ctl.evaluate(p + 0.05 * k, target.dstar, changed=changed)
        changed = target.advance(t, 0.1, ctl.support)
    ctl.evaluate(p, target.dstar)


# -------------------------------------------------------------------- tasks
class TaskTarget:
    """The target d* of a task, kept incrementally next to a :class:`FastController`.

    Parameters
    ----------
    task : Task
    grid : Grid
    state : ndarray of shape (G,) or None, optional
        Initial task state (``task.initial_state(grid)`` by default); it is
        updated in place.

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
    last evaluation for effective coverage (and a dynamic task with decay 0),
    everywhere (the task's own methods, O(G)) for a dynamic task with decay
    or any other task class.

    Examples
    --------
    >>> from descswarm_geo import Grid
    >>> g = Grid.from_bounds([[0, 0], [1, 1]], 0.5)
    >>> t = TaskTarget(EffectiveTask(demand=1.0), g)
    >>> changed = t.advance(np.full(g.size, 2.0), 0.25, Region.from_indices(g.size, [0, 1]))
    >>> t.dstar.tolist(), changed.size
    ([0.5, 0.5, 1.0, 1.0], 2)
    """

    def __init__(self, task, grid, state=None):
        self.task = task
        self.grid = grid
        self.state = task.initial_state(grid) if state is None else np.asarray(state, dtype=float)
        # a fresh array (or, for a static task, one that is never written): no copy needed
        self.dstar = np.asarray(task.target(grid, self.state), dtype=float)
        exact = type(task)
        self._static = exact is StaticTask or not task.stateful
        self._local = exact is EffectiveTask or (exact is DynamicTask and task.decay == 0.0)
        if self._local:
            demand = task.demand
            if np.isscalar(demand):
                self._demand, self._has_demand, self._demand0 = np.zeros(1), False, float(demand)
            else:
                self._demand, self._has_demand, self._demand0 = task.demand_field(grid), True, 0.0

    def advance(self, coverage, dt, support):
        """One explicit Euler step of the task state.

        Parameters
        ----------
        coverage : Terms or ndarray of shape (G,)
            The terms of the last evaluation (D is then read as
            ``dstar - d_obs - e`` where it is needed only), or D itself.
        dt : float
        support : Region or callable
            Where D may be non-zero (:meth:`FastController.support`, or that
            method itself: it is called only when needed).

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
                if isinstance(coverage, Terms):
                    args = tuple(_readonly(np.ascontiguousarray(a, dtype=float))
                                 for a in (coverage.dstar, coverage.d_obs, coverage.e))
                    args = (none, *args, True)
                else:
                    args = (_readonly(np.ascontiguousarray(coverage, dtype=float)), none, none, none, False)
                _kernels().runs_effective(starts, stops, self.state, self.dstar, *args, self._demand,
                                          self._has_demand, self._demand0, float(dt), NCHUNK)
            return support
        D = coverage.D if isinstance(coverage, Terms) else coverage
        self.state = self.task.advance(self.state, D, dt)
        self.dstar = np.asarray(self.task.target(self.grid, self.state), dtype=float)
        return None
