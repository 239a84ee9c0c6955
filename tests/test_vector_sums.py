"""The window pass's row sums (``_row_kernels._vdot``, ``_vdot2``, ``_vdot3``) and row update
(``_vupdate``, ``_vupdate_imp``): explicit vector code
in a fixed lane order, so they must equal the plain sums to rounding for every length (whole
groups of 8 cells and the tail alike), on slices at any offset, and give the same bits for the
same numbers wherever they sit in memory.  ``_vdot2``'s offsets ``x - y`` are the Gaussian
tables' ``dtab`` bit for bit when ``x`` are the cell centres."""

import numba as nb
import numpy as np
import pytest

from descswarm_geo._row_kernels import _vdot, _vdot2, _vdot3, _vupdate, _vupdate_imp


@nb.njit(cache=False)
def _sums(w, a, b, c, lo, hi):
    x, y = _vdot2(w[lo:hi], a[lo:hi], b[lo:hi], 0.37)
    p, q, r = _vdot3(w[lo:hi], a[lo:hi], b[lo:hi], c[lo:hi])
    return x, y, _vdot(w[lo:hi], a[lo:hi]), p, q, r


@pytest.mark.parametrize("n", [0, 1, 3, 4, 7, 8, 9, 15, 16, 17, 31, 64, 283])
@pytest.mark.parametrize("offset", [0, 1, 5])
def test_vector_sums_are_the_sums(n, offset):
    rng = np.random.default_rng(n + 100 * offset)
    w, a, b, c = (rng.normal(size=n + offset + 3) for _ in range(4))
    lo, hi = offset, offset + n
    x, y, z, p, q, r = _sums(w, a, b, c, lo, hi)
    W, A, B, C = w[lo:hi], a[lo:hi], b[lo:hi], c[lo:hi]
    eps = np.finfo(float).eps
    for got, terms in ((x, W * A), (y, W * A * (B - 0.37)), (z, W * A), (p, W * A), (q, W * B),
                       (r, W * C)):
        # a sum of n terms in any order is within n eps sum|terms| of the exact one
        assert abs(got - terms.sum()) <= 2 * (n + 1) * eps * np.abs(terms).sum()
    if n == 0:
        assert (x, y, z, p, q, r) == (0.0,) * 6
    # the same numbers elsewhere in memory (a fresh copy, aligned differently): the same bits
    w2, a2, b2, c2 = (np.concatenate([[9.0] * 2, v[lo:hi], [9.0]]) for v in (w, a, b, c))
    assert _sums(w2, a2, b2, c2, 2, 2 + n) == (x, y, z, p, q, r)


def test_offsets_from_cell_centres_are_the_gaussian_tables_offsets():
    """The window pass computes a Gaussian run's offsets ``q - p`` from the row's cell centres
    ``lo + (c + 0.5) h`` (NumPy's arithmetic here: the same IEEE operations) instead of reading
    ``dtab``; both must be the same numbers, bit for bit, or the task term would depend on
    which one a path uses."""
    from descswarm_geo._kernel_args import Agents, Layout
    from descswarm_geo._kernels import gaussian_tables, gaussian_tables_parallel
    from descswarm_geo.descriptors import KERNEL_PARAMS, KIND_GAUSSIAN, Gaussian

    rng = np.random.default_rng(3)
    n, N = 997, 40
    lo3, step3 = np.array([0.0, -3.1, 0.7]), np.array([1.0, 0.03, 0.0371])
    layout = Layout(1, n, lo3, step3, 2)
    st = np.zeros((N, 4))
    st[:, 1:3] = rng.uniform(0.0, 30.0, (N, 2))
    lo = np.zeros((N, 3), np.int64)
    hi = np.ones((N, 3), np.int64)
    lo[:, 1:] = rng.integers(0, n // 2, (N, 2))
    hi[:, 1:] = lo[:, 1:] + rng.integers(1, n // 2, (N, 2))
    lengths = (hi - lo).reshape(-1)
    off = (np.cumsum(lengths) - lengths).reshape(N, 3).astype(np.int64)
    tab, dtab = np.empty(lengths.sum()), np.empty(lengths.sum())
    params = np.zeros(N, dtype=KERNEL_PARAMS)
    for k, v in Gaussian(1.0, 0.7).kernel_params().items():
        params[k] = v
    agents = Agents(np.full(N, 5.0), np.full(N, KIND_GAUSSIAN, np.int64), params)
    gaussian_tables(agents, st, lo, hi, off, layout, tab, dtab)
    # the agents on all threads: the same numbers
    tab2, dtab2 = np.full_like(tab, np.nan), np.full_like(dtab, np.nan)
    gaussian_tables_parallel(agents, st, lo, hi, off, layout, tab2, dtab2)
    assert tab2.tobytes() == tab.tobytes() and dtab2.tobytes() == dtab.tobytes()
    for i in range(N):
        k = np.arange(lo[i, 2], hi[i, 2])
        x = lo3[2] + (k + 0.5) * step3[2]
        got = dtab[off[i, 2] : off[i, 2] + k.size]
        assert np.array_equal(got, x - st[i, 2])


@nb.njit(cache=False)
def _update(e, obst, imp, buf, gfree, gobs, lo, hi, with_imp):
    if with_imp:
        return _vupdate_imp(e[lo:hi], obst[lo:hi], imp[lo:hi], buf[lo:hi], gfree, gobs)
    return _vupdate(e[lo:hi], obst[lo:hi], buf[lo:hi], gfree, gobs)


def _update_reference(e, obst, imp, buf, gfree, gobs):
    """Step (2) of the window pass cell by cell in Python floats, and its sum in
    ``_vupdate``'s order: cell c in lane c mod 8 (two vectors of 4), the two vectors added,
    their lanes as (0 + 1) + (2 + 3), then the cells past the last whole group of 8."""
    n = e.shape[0]
    e, buf, dj = e.copy(), buf.copy(), np.zeros(n)
    for c in range(n):
        g = gobs if obst[c] else gfree
        fo = max(g, e[c])
        ee = e[c] - buf[c]
        fn = max(g, ee)
        e[c] = ee
        dj[c] = (fn * fn - fo * fo) * (1.0 if imp is None else imp[c])
        buf[c] = (2.0 * ee if ee > g else 0.0) * (1.0 if imp is None else imp[c])
    whole = n - n % 8
    acc = [[0.0] * 4 for _ in range(2)]
    for c in range(whole):
        acc[(c % 8) // 4][c % 4] += dj[c]
    v = [acc[0][k] + acc[1][k] for k in range(4)]
    tail = 0.0
    for c in range(whole, n):
        tail += dj[c]
    return e, buf, ((v[0] + v[1]) + (v[2] + v[3])) + tail


@pytest.mark.parametrize("n", [0, 1, 4, 7, 8, 9, 16, 23, 100])
@pytest.mark.parametrize("levels", [(0.0, -np.inf), (-np.inf, -np.inf), (0.25, 0.0)])
@pytest.mark.parametrize("with_imp", [False, True])
def test_row_update_is_the_cell_by_cell_update(n, levels, with_imp):
    """``_vupdate`` / ``_vupdate_imp`` (step (2) of the window pass, explicit vector code): the
    error and weights of the cell-by-cell formulas bit for bit, including cells exactly at the
    clip level and on known obstacles, and the change of sum f in their fixed order, bit for
    bit; on slices at any offset."""
    gfree, gobs = levels
    rng = np.random.default_rng(n + 7 * len(str(levels)) + with_imp)
    off = 3
    e = rng.normal(size=n + off + 2)
    if np.isfinite(gfree):
        e[::5] = gfree  # at the clip level: f_e = 0 there (the comparison is strict)
    obst = rng.random(e.shape[0]) < 0.3
    buf = rng.normal(size=e.shape[0])
    buf[::7] = 0.0
    imp = rng.uniform(0.0, 2.0, e.shape[0])
    s = slice(off, off + n)
    want_e, want_w, want_j = _update_reference(e[s], obst[s], imp[s] if with_imp else None,
                                               buf[s], gfree, gobs)
    E, B = e.copy(), buf.copy()
    got = _update(E, obst, imp, B, gfree, gobs, off, off + n, with_imp)
    assert np.array_equal(E[s], want_e) and np.array_equal(B[s], want_w)
    assert got == want_j
    # cells outside the slice untouched
    assert np.array_equal(E[:off], e[:off]) and np.array_equal(E[off + n:], e[off + n:])
    assert np.array_equal(B[:off], buf[:off]) and np.array_equal(B[off + n:], buf[off + n:])
