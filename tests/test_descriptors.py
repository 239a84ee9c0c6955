"""Agent descriptor functions: values, analytic gradients, windows, level sets."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from strategies import headings

from descswarm_geo.descriptors import Gaussian, Sigmoid, SigmoidFOV, wrap_angle

DESCS_2D = [
    Gaussian(peak=1.5, sigma=0.8),
    Sigmoid(peak=1.0, range=1.5, steepness=5.0),
    SigmoidFOV(peak=2.0, range=3.0, steepness=4.0, fov=math.radians(90), angular_steepness=8.0),
]
coord = st.integers(-500, 500).map(lambda c: c / 100.0)


def fd(desc, state, pts, eps=1e-6):
    out = np.zeros((pts.shape[0], state.shape[0]))
    for a in range(state.shape[0]):
        sp, sm = state.copy(), state.copy()
        sp[a] += eps
        sm[a] -= eps
        out[:, a] = (desc.value(sp, pts) - desc.value(sm, pts)) / (2 * eps)
    return out


@pytest.mark.parametrize("desc", DESCS_2D, ids=lambda d: type(d).__name__)
@given(x=coord, y=coord, th=headings())
def test_gradient_matches_finite_differences_2d(desc, x, y, th):
    """The analytic state gradient (heading included) equals central differences."""
    rng = np.random.default_rng(0)
    pts = rng.uniform(-6, 6, (60, 2))
    state = np.array([x, y, th])
    # away from the non-differentiable set: rho ~ 0 and alpha ~ 0 or pi
    delta = pts - state[:2]
    rho = np.linalg.norm(delta, axis=1)
    alpha = np.abs(wrap_angle(np.arctan2(delta[:, 1], delta[:, 0]) - th))
    keep = (rho > 1e-2) & (alpha > 1e-3) & (alpha < np.pi - 1e-3)
    pts = pts[keep]
    v, g = desc.value_grad(state, pts)
    assert v.shape == (pts.shape[0],) and g.shape == (pts.shape[0], 3)
    assert np.allclose(g, fd(desc, state, pts), atol=1e-6 * desc.peak, rtol=1e-5)


@pytest.mark.parametrize(
    "desc",
    [Gaussian(sigma=1.1), Sigmoid(range=1.0, steepness=3.0),
     SigmoidFOV(range=2.0, steepness=3.0, fov=math.radians(120), angular_steepness=5.0)],
    ids=lambda d: type(d).__name__,
)
def test_gradient_matches_finite_differences_3d(desc):
    rng = np.random.default_rng(1)
    for _ in range(5):
        state = np.concatenate([rng.uniform(-2, 2, 3), rng.uniform(-np.pi, np.pi, 1)])
        pts = rng.uniform(-4, 4, (80, 3))
        _v, g = desc.value_grad(state, pts)
        assert g.shape == (80, 4)
        assert np.allclose(g, fd(desc, state, pts), atol=1e-6, rtol=1e-5)


def test_omnidirectional_have_zero_heading_gradient():
    pts = np.random.default_rng(2).uniform(-3, 3, (50, 2))
    for desc in DESCS_2D[:2]:
        _, g = desc.value_grad(np.array([0.2, -0.1, 1.0]), pts)
        assert np.all(g[:, 2] == 0)


def test_sigmoid_does_not_overflow_far_away():
    d = Sigmoid(range=1.0, steepness=50.0)
    with np.errstate(all="raise"):
        v, g = d.value_grad(np.zeros(3), np.array([[1e4, 0.0], [0.0, 0.0]]))
    assert v[0] == 0.0 and np.isfinite(g).all() and v[1] == pytest.approx(1.0)


def test_fov_zero_subgradient_on_axis_and_at_agent():
    d = DESCS_2D[2]
    _, g = d.value_grad(np.array([0.0, 0.0, 0.0]), np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]]))
    assert g[0, 2] == 0.0 and g[1, 2] == 0.0 and np.all(g[2] == 0.0)


@pytest.mark.parametrize("desc", DESCS_2D, ids=lambda d: type(d).__name__)
def test_support_radius_bounds_value(desc):
    tol = 1e-10
    r = desc.support_radius(tol)
    ang = np.linspace(0, 2 * np.pi, 64)
    pts = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    v, _g = desc.value_grad(np.zeros(3), pts)
    assert v.max() <= tol * desc.peak
    assert math.isinf(desc.support_radius(0.0))


@pytest.mark.parametrize("tol", [1e-12, 1e-10, 1e-7, 1e-3, 0.3, 0.7])
def test_gaussian_support_radius_is_the_tight_bound(tol):
    """Beyond r: value <= tol A and |grad| <= tol A / sigma; just inside r one of them is above."""
    d = Gaussian(peak=2.5, sigma=0.8)
    r = d.support_radius(tol)
    rho = r * np.array([1.0, 1.01, 1.5, 3.0])
    v, g = d.value_grad(np.zeros(3), np.column_stack([rho, np.zeros(4)]))
    assert np.all(v <= tol * d.peak)
    assert np.all(np.linalg.norm(g, axis=1) <= tol * d.peak / d.sigma)
    vin, gin = d.value_grad(np.zeros(3), np.array([[0.999 * r, 0.0]]))
    assert vin[0] > tol * d.peak or np.linalg.norm(gin) > tol * d.peak / d.sigma


@pytest.mark.parametrize("desc", DESCS_2D, ids=lambda d: type(d).__name__)
def test_level_set_contains_the_super_level_set(desc):
    """Every point with d >= tau lies inside the reported disk / sector."""
    tau = 0.3
    ls = desc.level_set(tau)
    pts = np.random.default_rng(5).uniform(-6, 6, (20000, 2))
    v = desc.value(np.zeros(3), pts)
    inside = v >= tau
    rho = np.linalg.norm(pts, axis=1)
    alpha = np.abs(np.arctan2(pts[:, 1], pts[:, 0]))
    assert np.all(rho[inside] <= ls.radius + 1e-9)
    assert np.all(alpha[inside] <= ls.half_angle + 1e-9)
    if desc.omnidirectional:  # exact disk
        assert np.all(inside[rho < ls.radius - 1e-6])
