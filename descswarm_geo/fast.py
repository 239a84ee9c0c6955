r"""The fast controller: eqs. 8-10 and 19-21 at a cost that follows the agents, not the map.

:class:`FastController` evaluates exactly the formulas of
:class:`~descswarm_geo.controller.Controller` (same constructor, same
:class:`~descswarm_geo.controller.Terms`, same windows for the same
``window_tol``), but it keeps the grid fields (``e``, ``d_obs``, ``d*`` and
``sum f(e) sigma``) between calls and updates them only on the cells that can
change: the windows of the agents that moved, the obstacles whose barrier sum
changed and the cells where the caller says d* changed (``changed``).  Every
``resync`` calls it restarts exactly.  :class:`NaiveController` is the
full-grid reference the fast path is checked against.  ``docs/fast-path.md``
explains the incremental state, the drift, the kernels and their layout.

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

import numpy as np

from ._kernel_args import NCHUNK, Agents, Cells, Layout, Masks, RowLists, Windows
from .controller import Controller, Terms, clip_levels
from .descriptors import KERNEL_PARAMS, KIND_GAUSSIAN
from .errors import ConfigError
from .region import Region, boxes_3axis, runs_of_boxes, shape_3axis

__all__ = ["FastController", "NaiveController", "kernels_cached"]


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


#: a Gaussian-only swarm's window pass goes through its rows in sub-blocks of BLOCK_ROWS rows,
#: entry by entry, when the axis-2 tables a row reads average more than BLOCK_MIN_BYTES: then
#: they no longer stay in the core's caches from one row to the next, and reading each once a
#: sub-block pays (same bits either way; docs/fast-path.md, "Sub-blocks")
BLOCK_ROWS = 8
BLOCK_MIN_BYTES = 128 * 1024
#: Gaussian table cells from which the tables are computed on all threads, where that pays for
#: the parallel region (grid1024's 18 k cells take 72 us on one thread; agents1000's 570 k,
#: 2.3 ms on one and 1.5 ms on two)
PARALLEL_TABLES_MIN = 100_000


def table_bytes_per_row(windows, nrows):
    """Bytes of axis-2 Gaussian tables a window pass reads per row it visits, on average, over
    ``nrows`` rows: those of the entries' new ``windows`` (Windows), counted twice for the old
    and the new side of a step.  The new windows stand for the old ones (a step moves them
    little), so that a first pass, which has no old windows, takes the same path as the steps
    after it and a mission compiles one build of the kernel."""
    ext = np.maximum(windows.hi - windows.lo, 0)
    return 16.0 * int((ext[:, 0] * ext[:, 1] * ext[:, 2]).sum()) / max(nrows, 1)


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


def _as_region(changed, G):
    if changed is None:
        return None
    if isinstance(changed, Region):
        if changed.G != G:
            raise ConfigError(
                f"changed: a Region of a grid with {changed.G} cells, this grid has {G}"
            )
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
    their formulas: their ``kernel_kind`` is set); other kinds, subclasses
    included, raise :class:`ConfigError`.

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
        # tests and warm_up set these to 0 (always) or inf (never)
        self._block_bytes = BLOCK_MIN_BYTES
        self._parallel_tables = PARALLEL_TABLES_MIN
        N = len(self.descriptors)
        kind = np.zeros(N, dtype=np.int64)
        params = np.zeros(N, dtype=KERNEL_PARAMS)
        for i, d in enumerate(self.descriptors):
            if d.kernel_kind is None:
                raise ConfigError(
                    f"agents[{i}].descriptor: the fast controller implements gaussian, sigmoid and "
                    f"sigmoid_fov descriptors, got {type(d).__name__}; use Controller for it"
                )
            kind[i] = d.kernel_kind
            for name, value in d.kernel_params().items():
                params[i][name] = value
        self._gauss = kind == KIND_GAUSSIAN
        self._radii = np.asarray(self._radius, dtype=float).reshape(N, 1)
        self._agents = Agents(np.ascontiguousarray(self._radii[:, 0]), kind, params)
        g = self.grid
        self._shape3 = shape_3axis(g)
        if g.dim == 2:
            lo3 = np.array([0.0, g.lo[0], g.lo[1]])
            step3 = np.array([1.0, g.step[0], g.step[1]])
        else:
            lo3 = np.asarray(g.lo, dtype=float).copy()
            step3 = np.asarray(g.step, dtype=float).copy()
        self._layout = Layout(self._shape3[1], self._shape3[2], lo3, step3, self.m)
        self._clip_free, self._clip_obstacle = clip_levels(self.weight.kind, self.weight.floor)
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
        self._masks = Masks(np.ascontiguousarray(self.masks.indptr, dtype=np.int64),
                                       np.ascontiguousarray(self.masks.indices, dtype=np.int64))
        self._obstacle_cells = np.flatnonzero(self.on_obstacle).astype(np.int64)
        self._moved = []  # obstacle moves not yet applied to the grid state
        self._valid = False

    def move_obstacles(self, change):
        """The known obstacles moved (see :meth:`Controller.move_obstacles`).

        The grid state follows on the changed cells only: ``d_obs`` there gains
        or loses the barrier sum H_k (of the last call) of each obstacle that
        entered or left them, with J; d* becomes 0 or the task's value there at
        the next :meth:`evaluate`, which adds the cells to ``changed``.
        """
        if not self._valid:  # the next call starts from scratch
            cells = super().move_obstacles(change)
        else:
            cells = change.cells
            e, imp = self._e, self._imp
            g_free, g_obstacle = self._clip_free, self._clip_obstacle
            fo = np.maximum(e[cells], np.where(self.on_obstacle[cells], g_obstacle, g_free))
            super().move_obstacles(change)
            dobs = self._dobs
            before = dobs[cells]
            for k, cells_in, cells_out in zip(change.rows, change.entered, change.left):
                h = self._H[k]
                if h != 0.0:
                    dobs[cells_in] += h
                    dobs[cells_out] -= h
            left = cells[~self.on_obstacle[cells]]
            dobs[left] = 0.0  # no obstacle there now: exactly 0, not a difference of sums
            e[cells] -= dobs[cells] - before
            fn = np.maximum(e[cells], np.where(self.on_obstacle[cells], g_obstacle, g_free))
            w = imp[cells] if self._has_imp else 1.0
            self._J += float(np.sum((fn * fn - fo * fo) * w))
            self._moved.append(cells)
        self._masks = Masks(np.ascontiguousarray(self.masks.indptr, dtype=np.int64),
                            np.ascontiguousarray(self.masks.indices, dtype=np.int64))
        self._obstacle_cells = None  # counted again when a restart needs them
        return cells

    def _moved_region(self, region):
        """``region`` (None: everywhere) with the cells the obstacles moved over added."""
        if not self._moved or region is None:
            return region
        G = self.grid.size
        extra = Region.from_indices(G, np.concatenate(self._moved))
        if region.starts.size == 0 or extra.starts.size == 0:
            return extra if region.starts.size == 0 else region
        starts = np.concatenate([region.starts, extra.starts])
        stops = np.concatenate([region.stops, extra.stops])
        order = np.argsort(starts, kind="stable")
        starts, stops = starts[order], stops[order]
        reach = np.maximum.accumulate(stops)
        new = np.concatenate([[True], starts[1:] > reach[:-1]])
        first = np.flatnonzero(new)
        last = np.concatenate([first[1:], [starts.size]]) - 1
        return Region(G, starts[first], reach[last])

    def _cells(self):
        """The kernels' view of the grid fields (error, obstacle flags, importance, clip levels)."""
        return Cells(self._e, self.on_obstacle, self._imp, self._has_imp, self._clip_free,
                             self._clip_obstacle)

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
        return boxes_3axis(g, start, stop)

    def _tables(self, st3, lo, hi):
        """Per-axis Gaussian tables ``(tab, dtab, off)`` of the windows ``[lo, hi)``."""
        N = st3.shape[0]
        lengths = np.where(self._gauss[:, None], hi - lo, 0).reshape(-1)
        off = (np.cumsum(lengths) - lengths).reshape(N, 3).astype(np.int64)
        total = int(lengths.sum())
        tab = np.empty(total)
        dtab = np.empty(total)
        k = self._k
        tables = k.gaussian_tables_parallel if total >= self._parallel_tables else k.gaussian_tables
        tables(self._agents, st3, lo, hi, off, self._layout, tab, dtab)
        return tab, dtab, off

    def _value_boxes(self, lo, hi):
        """Offsets ``(N,)`` of the sigmoid agents' boxes ``[lo, hi)`` in one array, and the array
        (uninitialised: the kernel writes the windows' values into it)."""
        sizes = np.where(self._gauss, 0, np.prod(hi - lo, axis=1))
        voff = (np.cumsum(sizes) - sizes).astype(np.int64)
        return voff, np.empty(max(int(sizes.sum()), 1))

    def _window_pass(self, entry_agent, old, new, skip):
        """Run the fused kernel on entries: agent ``entry_agent``, windows ``old`` and ``new``
        (Windows)."""
        k = self._k
        n0, n1, _ = self._shape3
        order = k.entry_order(old.lo, old.hi, new.lo, new.hi)
        rows, ptr, seg, maxcount = k.build_rows(old.lo, old.hi, new.lo, new.hi, order, n0, n1)
        # None: a Gaussian-only swarm, whose kernel is compiled without the sigmoid rows
        gauss_only = bool(self._gauss.all())
        sigmoid = None if gauss_only else True
        block = None
        rank = order[:0]  # each entry's place in order: read by the sub-block pass only
        if gauss_only and table_bytes_per_row(new, rows.size) > self._block_bytes:
            block = BLOCK_ROWS
            rank = np.empty_like(order)
            rank[order] = np.arange(order.size)
        row_lists = RowLists(rows, ptr, seg, maxcount, rank)
        dJ, U = k.window_pass(self._cells(), self._layout, row_lists, entry_agent, old, new, skip,
                              self._agents, NCHUNK, sigmoid, block)
        return float(dJ.sum()), U.sum(axis=0)

    def _dstar_update(self, dstar, region):
        if region is None:
            region = Region.everything(self.grid.size)
        starts, stops = region.pieces()
        if starts.size == 0:
            return 0.0
        dJ = self._k.runs_dstar(starts, stops, dstar, self._ds, self._cells(), NCHUNK)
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
            sweep = runs_of_boxes(self.grid, sweep_lo, sweep_hi)
            for part in (sweep, Region.everything(G) if region is None else region):
                starts, stops = part.pieces()
                if starts.size:
                    k.runs_reset(starts, stops, self._ds, self._e, self._dobs, NCHUNK)
        if self._obstacle_cells is None:
            self._obstacle_cells = np.flatnonzero(self.on_obstacle).astype(np.int64)
        k.obstacle_exact(self._masks, H, self._dobs, self._obstacle_cells, self._ds, self._e)
        N = st3.shape[0]
        none = np.zeros_like(lo)
        voff, vals = self._value_boxes(lo, hi)
        _, U = self._window_pass(
            np.arange(N, dtype=np.int64),
            Windows(none, none, none, st3, tab, dtab, np.zeros(N, dtype=np.int64), vals),
            Windows(lo, hi, off, st3, tab, dtab, voff, vals),
            np.zeros(N, dtype=bool),
        )
        self._voff, self._vals = voff, vals
        self._J = float(k.cost_sum(self._cells(), NCHUNK))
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
            dJ += k.obstacle_update(self._masks, krows, dH, self._cells(), self._dobs)
        dJ += self._dstar_update(dstar, region)
        voff, vals = self._value_boxes(lo, hi)
        # one entry per agent (old and new window); a move to a window that does not meet
        # the old one becomes two entries, old-only and new-only
        eag, skip, *sides = k.incremental_entries(self._st3, self._lo, self._hi, self._off,
                                                  self._voff, st3, lo, hi, off, voff)
        olo, ohi, ooff, ost, ovoff, nlo, nhi, noff, nst, nvoff = sides
        old = Windows(olo, ohi, ooff, ost, self._tab, self._dtab, ovoff, self._vals)
        new = Windows(nlo, nhi, noff, nst, tab, dtab, nvoff, vals)
        dJw, U = self._window_pass(eag, old, new, skip)
        self._voff, self._vals = voff, vals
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
        region = self._moved_region(_as_region(changed, G))
        self._moved = []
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
        self._tab, self._dtab, self._off = tab, dtab, off

        dV = self.grid.dV
        scale = dV * self._imp_scale
        u_task = U[:, :n] * scale
        J_df = self._J * scale

        u_obs, off = self.obstacle_velocity(
            positions, pairs, x, hs,
            lambda ks: self._k.mask_weights(self._masks, ks, self._cells()) * scale)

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
        return runs_of_boxes(self.grid, self._lo, self._hi)


# ------------------------------------------------------------ reference
class _GradientsOnDemand:
    """Per agent ``(window, gradient)`` as :meth:`Controller.coverage` returns them, each
    gradient computed when it is read (one (G, n) array at a time, not one per agent)."""

    def __init__(self, descriptors, states, window):
        self._descriptors = descriptors
        self._states = states
        self._window = window

    def __len__(self):
        return len(self._descriptors)

    def __iter__(self):
        for desc, state in zip(self._descriptors, self._states):
            yield self._window, desc.value_grad(state, self._window.points)[1]


class NaiveController(Controller):
    """The reference the fast path is checked against: every descriptor on every cell.

    It is :class:`~descswarm_geo.controller.Controller` with ``window_tol =
    0`` (each descriptor evaluated on the whole grid with its own
    :meth:`~descswarm_geo.descriptors.Descriptor.value_grad`, the same
    :meth:`~descswarm_geo.controller.Controller.evaluate`), computed with
    less memory: an agent's (G, n) gradient is computed again when the task
    term reads it instead of being kept for every agent (1000 agents on 2048
    x 2048 cells would need 100 GB).  It shares no code with
    :class:`FastController`'s kernels, so the two agreeing checks them
    (``descswarm bench``, the tests).
    """

    def __init__(self, grid, descriptors, **kw):
        kw["window_tol"] = 0.0
        super().__init__(grid, descriptors, **kw)

    def coverage(self, states):
        """Coverage D ``(G,)`` and per agent ``(window, grad)``, the gradients computed on
        demand."""
        p = self._check_states(states)
        g = self.grid
        whole = g.box((0,) * g.dim, g.shape)
        D = np.zeros(g.size)
        for desc, state in zip(self.descriptors, p):
            D[whole.index] += desc.value_grad(state, whole.points)[0]
        return D, _GradientsOnDemand(self.descriptors, p, whole)


def kernels_cached(names=None):
    """Whether numba's cache already holds every kernel (True, False, or None: cannot tell).

    ``names``: only these kernels (of :mod:`descswarm_geo._kernels` and
    :mod:`descswarm_geo.geometry._footprint_kernels`), e.g. ``["window_pass"]``.

    False means that the next mission in a new process compiles them first
    (minutes on 2 cores, once per machine and version); the command line says so
    before it does.
    """
    import os

    try:
        from .geometry import _footprint_kernels as fp

        paths = [getattr(m, name)._cache._cache_file._index_path for m in (_kernels(), fp)
                 for name in m.__all__ if hasattr(getattr(m, name), "_cache")
                 and (names is None or name in names)]
    except (AttributeError, TypeError, ImportError):  # numba internals moved: do not guess
        return None
    return bool(paths) and all(os.path.exists(p) for p in paths)


