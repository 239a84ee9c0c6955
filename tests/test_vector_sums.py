"""The window pass's row sums (``_row_kernels._vdot``, ``_vdot2``, ``_vdot3``): explicit vector code
in a fixed lane order, so they must equal the plain sums to rounding for every length (whole
groups of 8 cells and the tail alike), on slices at any offset, and give the same bits for the
same numbers wherever they sit in memory.  ``_vdot2``'s offsets ``x - y`` are the Gaussian
tables' ``dtab`` bit for bit when ``x`` are the cell centres."""

import numba as nb
import numpy as np
import pytest

from descswarm_geo._row_kernels import _vdot, _vdot2, _vdot3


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
