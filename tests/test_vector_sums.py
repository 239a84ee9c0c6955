"""The window pass's row sums (``_kernels._vdot``, ``_vdot2``, ``_vdot3``): explicit vector code
in a fixed lane order, so they must equal the plain sums to rounding for every length (whole
groups of 8 cells and the tail alike), on slices at any offset, and give the same bits for the
same numbers wherever they sit in memory."""

import numba as nb
import numpy as np
import pytest

from descswarm_geo._kernels import _vdot, _vdot2, _vdot3


@nb.njit(cache=False)
def _sums(w, a, b, c, lo, hi):
    x, y = _vdot2(w[lo:hi], a[lo:hi], b[lo:hi])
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
    for got, terms in ((x, W * A), (y, W * A * B), (z, W * A), (p, W * A), (q, W * B),
                       (r, W * C)):
        # a sum of n terms in any order is within n eps sum|terms| of the exact one
        assert abs(got - terms.sum()) <= 2 * (n + 1) * eps * np.abs(terms).sum()
    if n == 0:
        assert (x, y, z, p, q, r) == (0.0,) * 6
    # the same numbers elsewhere in memory (a fresh copy, aligned differently): the same bits
    w2, a2, b2, c2 = (np.concatenate([[9.0] * 2, v[lo:hi], [9.0]]) for v in (w, a, b, c))
    assert _sums(w2, a2, b2, c2, 2, 2 + n) == (x, y, z, p, q, r)
