"""The sigmoid kernels' own arithmetic (``_sigmoid_kernels``): the inline exponential and
arctangent against NumPy's, and a field-of-view row, whose two halves are evaluated side by
side, against the reference formula at every one of its cells."""

import math

import numpy as np
import pytest

from descswarm_geo import _sigmoid_kernels as sk
from descswarm_geo.descriptors import KERNEL_PARAMS, SigmoidFOV


def test_inline_exponential_is_numpys_within_two_ulp():
    rng = np.random.default_rng(3)
    x = np.concatenate([
        -40.0 * rng.random(5000),
        -1e-3 * rng.random(500),
        -np.arange(120) * math.log(2.0) / 2.0,  # the reduction's rounding ties and their sides
        np.nextafter(-np.arange(1, 60) * math.log(2.0) / 2.0, 0.0),
        [0.0, -0.0, -5e-324, -707.9, -708.0],
    ])
    got = np.array([sk.exp_neg(v) for v in x])
    assert np.all(np.abs(got - np.exp(x)) <= 4.5e-16 * np.exp(x))
    assert sk.exp_neg(0.0) == 1.0
    # below -708 (exp < 2.3e-308): 0
    assert [sk.exp_neg(v) for v in (-708.5, -745.2, -1e6, -math.inf)] == [0.0] * 4


def test_inline_angle_is_arctan2_within_two_ulp():
    rng = np.random.default_rng(4)
    a = np.abs(rng.normal(size=5000)) * 10.0 ** rng.integers(-6, 6, 5000)
    b = rng.normal(size=5000) * 10.0 ** rng.integers(-6, 6, 5000)
    a = np.concatenate([a, [0.0, 0.0, 1.0, 1.0, 1.0, 0.66, 2.0]])
    b = np.concatenate([b, [1.0, -1.0, 0.0, 1.0, -1.0, 1.0, 2.0 / 0.66]])
    got = np.array([sk._angle(p, q) for p, q in zip(a, b)])
    assert np.all(np.abs(got - np.arctan2(a, b)) <= 4.5e-16)
    assert sk._angle(0.0, 0.0) == 0.0


def _check_row(n, st, q1, lo2, step2, b0):
    desc = SigmoidFOV(peak=1.3, range=2.0, steepness=4.0, fov=math.radians(90),
                      angular_steepness=8.0)
    params = np.zeros(1, dtype=KERNEL_PARAMS)
    for name, value in desc.kernel_params().items():
        params[0][name] = value
    # params[0]: the record type window_pass passes (a type of the test's own would be
    # compiled and cached beside it, and its pickle would then name this module in the
    # cache index)
    out = [np.full(n, np.nan) for _ in range(4)]
    sk._fov_row2(*out, b0, params[0], st, q1, lo2, step2)
    for c in range(n):
        d2 = (lo2 + (b0 + c + 0.5) * step2) - st[2]
        ref = sk._fov_cell_reference(1.3, 4.0, 2.0, 8.0, 0.5 * math.radians(90), st[3],
                                     q1 - st[1], d2)
        for got, want in zip(out, ref):
            assert abs(got[c] - want) <= 1e-14 * max(1.0, abs(want)), (c, got[c], want)


@pytest.mark.parametrize("n", [0, 1, 2, 3, 4, 7, 8, 9, 61, 540])
@pytest.mark.parametrize("theta", [0.3, -2.0, math.pi / 2])
def test_fov_row_is_the_reference_at_every_cell(n, theta):
    """Every cell of the row is written (the halves and the odd cell at the end), with the
    reference formula's value and gradient (``atan2`` and ``exp``) to rounding."""
    st = np.array([0.0, 5.0, 5.0, theta])
    for q1 in (5.0 + 0.013, 3.2, 6.91):
        _check_row(n, st, q1, -3.0, 0.03, 17)


@pytest.mark.parametrize("theta", [0.0, math.pi, -math.pi / 2, math.pi / 4, -3 * math.pi / 4,
                                   0.1, 1e-13])
@pytest.mark.parametrize("n", [1, 9, 540])
def test_fov_row_cells_on_the_heading_axis_take_the_reference_angle(theta, n):
    """Cells on the heading's axis (the agent's own cell, cells straight ahead or behind)
    take the reference's atan2, whose rounding picks the one-sided derivative: the row
    finds them all although it tests only those near where the axis crosses it."""
    lo2, step2, b0 = 0.0, 0.25, 17
    for j in (0, n // 2, n - 1):  # the agent at the centre of cell j of the row
        y = (lo2 + (b0 + j + 0.5) * step2)
        for x, q1 in ((0.0, 0.0), (0.0, 1.75), (1.0, -3.5), (0.0, y)):
            # q1 = y, agent's x = 0: cell j's diagonal neighbours lie on the 45-degree axes
            _check_row(n, np.array([0.0, x, y if q1 != y else 0.0, theta]), q1, lo2, step2, b0)
