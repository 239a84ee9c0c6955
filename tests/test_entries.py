"""The entries of an incremental window pass (``_kernels.incremental_entries``, ``entry_order``)
against the NumPy statement of the same rule."""

import numpy as np
import pytest

from descswarm_geo import _kernels as k


def reference_entries(ost, olo, ohi, ooff, ovoff, st3, lo, hi, off, voff):
    """The rule in NumPy, as FastController._incremental stated it before the kernel."""
    N = st3.shape[0]
    moved = ~(np.all(st3 == ost, axis=1) & np.all(lo == olo, axis=1) & np.all(hi == ohi, axis=1))
    meet = np.all(np.maximum(olo, lo) < np.minimum(ohi, hi), axis=1)
    split = np.flatnonzero(moved & ~meet & np.all(ohi > olo, axis=1) & np.all(hi > lo, axis=1))
    keep_old = moved.copy()
    keep_old[split] = False
    none = np.zeros((N, 3), dtype=np.int64)
    kc = keep_old[:, None]
    eag = np.concatenate([np.arange(N, dtype=np.int64), split])
    old = (np.concatenate([np.where(kc, olo, 0), olo[split]]),
           np.concatenate([np.where(kc, ohi, 0), ohi[split]]),
           np.concatenate([ooff, ooff[split]]), np.concatenate([ost, ost[split]]),
           np.concatenate([ovoff, ovoff[split]]))
    new = (np.concatenate([lo, none[split]]), np.concatenate([hi, none[split]]),
           np.concatenate([off, off[split]]), np.concatenate([st3, st3[split]]),
           np.concatenate([voff, voff[split]]))
    skip = np.concatenate([~moved, np.zeros(split.size, dtype=bool)])
    return (eag, skip, *old, *new)


def reference_order(olo, ohi, nlo, nhi):
    empty_o = np.any(ohi <= olo, axis=1)
    empty_n = np.any(nhi <= nlo, axis=1)
    both = np.minimum(olo[:, 2], nlo[:, 2])
    key = np.where(empty_o, nlo[:, 2], np.where(empty_n, olo[:, 2], both))
    return np.argsort(key, kind="stable")


def random_windows(rng, N):
    """Boxes on a 3-axis 40^3 grid: unmoved agents, small moves, far jumps (no overlap), and
    empty boxes (an agent off the grid) on either side."""
    lo = rng.integers(0, 30, (N, 3))
    hi = lo + rng.integers(1, 10, (N, 3))
    st = rng.normal(size=(N, 4))
    nlo, nhi, nst = lo.copy(), hi.copy(), st.copy()
    kind = rng.integers(0, 6, N)
    for i in range(N):
        if kind[i] == 1:  # a small move: the boxes overlap
            d = rng.integers(-1, 2, 3)
            nlo[i] += d
            nhi[i] += d
            nst[i] += 1e-3
        elif kind[i] == 2:  # a far jump
            nlo[i] = (lo[i] + 15) % 30
            nhi[i] = nlo[i] + (hi[i] - lo[i])
            nst[i] += 1.0
        elif kind[i] == 3:  # the state moves, the box does not
            nst[i, 3] += 0.5
        elif kind[i] == 4:  # the new box is empty
            nhi[i, rng.integers(0, 3)] = nlo[i, 0] if rng.random() < 0.5 else 0
            nlo[i] = np.minimum(nlo[i], nhi[i])
            nst[i] += 2.0
        elif kind[i] == 5:  # the old box was empty
            hi[i, 1] = lo[i, 1]
            st[i] -= 2.0
    off = rng.integers(0, 1000, (N, 3))
    noff = rng.integers(0, 1000, (N, 3))
    voff = rng.integers(0, 1000, N)
    nvoff = rng.integers(0, 1000, N)
    return st, lo, hi, off, voff, nst, nlo, nhi, noff, nvoff


@pytest.mark.parametrize("seed", range(12))
def test_entries_are_those_of_the_numpy_rule(seed):
    rng = np.random.default_rng(seed)
    args = random_windows(rng, int(rng.integers(1, 40)))
    got = k.incremental_entries(*args)
    want = reference_entries(*args)
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert g.dtype == w.dtype or (g.dtype.kind == w.dtype.kind == "i")
        assert np.array_equal(g, w)
    eag, skip = got[0], got[1]
    # the cases the rule distinguishes all occur over the seeds (checked in the aggregate below)
    assert eag.shape[0] >= args[0].shape[0] and skip.shape == eag.shape
    olo, ohi, nlo, nhi = got[2], got[3], got[7], got[8]
    assert np.array_equal(k.entry_order(olo, ohi, nlo, nhi), reference_order(olo, ohi, nlo, nhi))


def test_random_windows_hold_every_case_of_the_rule():
    """Far jumps (two entries), unmoved agents (skip) and empty sides all occur, so the test
    above can fail on each branch."""
    splits = skips = empty_new = 0
    for seed in range(12):
        rng = np.random.default_rng(seed)
        args = random_windows(rng, int(rng.integers(1, 40)))
        eag, skip, *_, nlo, nhi, _noff, _nst, _nvoff = k.incremental_entries(*args)
        splits += eag.shape[0] - args[0].shape[0]
        skips += int(skip.sum())
        empty_new += int(np.any(nhi[: args[0].shape[0]] <= nlo[: args[0].shape[0]], axis=1).sum())
    assert splits > 0 and skips > 0 and empty_new > 0
