"""The scalar laws inside eqs. 8 and 19: h of eq. 9, f of eq. 20, and the capped alternatives.

Exact values come from the printed formulas evaluated by hand (written out in each test), so a
different function under the paper's name fails here.
"""

import math
import warnings

import numpy as np
import pytest

from descswarm_geo.controller import (
    CollisionTerm,
    ObstacleTerm,
    capped_barrier,
    capped_collision_potential,
    collision_potential,
    h,
)

FIG2 = {"r": 2.0, "R": 8.0, "M": 1e3}  # Fig. 2 of the paper
SHIPPED = {"r": 0.2, "R": 2.0, "M": 5.0}  # the shipped maps' obstacle term
FIG8 = {"r": 0.5, "R": 1.5, "D": 6.0, "d": 9.0, "M": 100.0}  # maps/fig8.yaml's collision term


def _h_formula(x, r, R):
    return -((x - R) ** 3) / (x - r)


def _f_formula(x, r, R, D, d):
    return (R - x) ** 3 * (x - D) ** 3 / ((x - r) * (x - d))


# ---------------------------------------------------------------- eq. 9
@pytest.mark.parametrize(
    "x, value, slope",
    [
        # (R - x)^3 / (x - r) and -(R - x)^2 (2x - 3r + R) / (x - r)^2, r = 2, R = 8
        (3.0, 125.0, -200.0),  # 5^3 / 1, -25 * 8 / 1
        (4.0, 32.0, -40.0),  # 4^3 / 2, -16 * 10 / 4
        (6.0, 2.0, -3.5),  # 2^3 / 4, -4 * 14 / 16
        (8.0, 0.0, 0.0),  # x = R
        (9.5, 0.0, 0.0),  # beyond R: max{0, .} = 0
        (2.0, 1e3, 0.0),  # x = r: closed branch, M
        (0.5, 1e3, 0.0),  # x < r
        (0.0, 1e3, 0.0),  # agent inside the obstacle
    ],
)
def test_h_eq9_exact_values_fig2(x, value, slope):
    v, s = h(np.array([x]), **FIG2)
    assert v[0] == pytest.approx(value, rel=1e-15, abs=0.0)
    assert s[0] == pytest.approx(slope, rel=1e-15, abs=0.0)


def test_h_eq9_shipped_parameters_no_dead_band():
    """r = 0.2, R = 2: h grows smoothly across (0.2, 1.124], where the capped form is flat at M."""
    x = np.array([0.6, 1.12, 1.5])
    v, s = h(x, **SHIPPED)
    assert v == pytest.approx(_h_formula(x, 0.2, 2.0), rel=1e-14)
    # 1.4^3 / 0.4 = 6.86, 0.88^3 / 0.92, 0.5^3 / 1.3
    assert v == pytest.approx([6.86, 0.681472 / 0.92, 0.125 / 1.3], rel=1e-12)
    assert np.all(np.diff(v) < 0) and np.all(s < 0)
    cv, cs = capped_barrier(x, **SHIPPED)
    assert cv[:2].tolist() == [5.0, 5.0] and cs[:2].tolist() == [0.0, 0.0]


def test_h_eq9_derivative_matches_central_differences():
    r, R = 0.2, 2.0
    x = np.linspace(r + 0.01, R - 1e-3, 997)
    eps = 1e-6
    _, s = h(x, r=r, R=R, M=5.0)
    num = (h(x + eps, r=r, R=R, M=5.0)[0] - h(x - eps, r=r, R=R, M=5.0)[0]) / (2 * eps)
    assert np.allclose(s, num, rtol=1e-6, atol=1e-9)


def test_h_eq9_limits():
    r, R, M = 2.0, 8.0, 1e3
    # x -> r+: h ~ (R - r)^3 / (x - r) and h' ~ -(R - r)^3 / (x - r)^2, unbounded
    for eps in (1e-3, 1e-6, 1e-9):
        v, s = h(np.array([r + eps]), r=r, R=R, M=M)
        assert v[0] == pytest.approx((R - r - eps) ** 3 / eps, rel=1e-6)
        assert s[0] == pytest.approx(-((R - r) ** 3) / eps**2, rel=1e-5)
    # x -> R-: value, slope and curvature vanish (triple root)
    for eps in (1e-2, 1e-4):
        v, s = h(np.array([R - eps]), r=r, R=R, M=M)
        assert v[0] == pytest.approx(eps**3 / (R - eps - r), rel=1e-9)
        assert abs(s[0]) <= 3 * eps**2 / (R - r - eps) * 1.01
    # the closed branch: exactly M at and below r, with slope 0 (no silent cap anywhere else)
    v, s = h(np.array([r, r - 1e-12, 0.0]), r=r, R=R, M=M)
    assert v.tolist() == [M, M, M] and s.tolist() == [0.0, 0.0, 0.0]
    v, _ = h(np.array([r + 1e-12]), r=r, R=R, M=M)
    assert v[0] > 1e14  # far above M: the paper's h is not capped


# --------------------------------------------------------------- eq. 20
@pytest.mark.parametrize(
    "x, value",
    [
        # (R - x)^3 (x - D)^3 / ((x - r)(x - d)) with r = 0.5, R = 1.5, D = 6, d = 9
        (7.5, (-6.0) ** 3 * 1.5**3 / (7.0 * -1.5)),  # 69.428...
        (1.0, 0.5**3 * (-5.0) ** 3 / (0.5 * -8.0)),  # 3.90625
        (8.0, (-6.5) ** 3 * 2.0**3 / (7.5 * -1.0)),
        (1.5, 0.0),  # x = R
        (3.0, 0.0),  # [R, D]: max{0, .} = 0
        (6.0, 0.0),  # x = D
        (0.5, 100.0),  # x = r: closed branch (the denominator vanishes)
        (0.1, 100.0),  # x < r
        (9.0, 100.0),  # x = d
        (12.0, 100.0),  # x > d
    ],
)
def test_f_eq20_exact_values_fig8(x, value):
    v, _ = collision_potential(np.array([x]), **FIG8)
    assert v[0] == pytest.approx(value, rel=1e-14, abs=0.0)


def test_f_eq20_fig8_value_the_capped_form_misses():
    v, _ = collision_potential(np.array([7.5]), **FIG8)
    cv, _ = capped_collision_potential(np.array([7.5]), **FIG8)
    assert v[0] == pytest.approx(69.42857142857143, rel=1e-14)
    # the capped form: ((x^2 - D^2) / (d^2 - x^2))^2 = (20.25 / 24.75)^2
    assert cv[0] == pytest.approx((20.25 / 24.75) ** 2, rel=1e-14)


def test_f_eq20_derivative_matches_central_differences():
    c = FIG8
    x = np.concatenate([np.linspace(0.51, 1.499, 400), np.linspace(6.001, 8.99, 400)])
    eps = 1e-7
    _, s = collision_potential(x, **c)
    num = (collision_potential(x + eps, **c)[0] - collision_potential(x - eps, **c)[0]) / (2 * eps)
    assert np.allclose(s, num, rtol=1e-5, atol=1e-7)
    rep, att = x < 1.5, x > 6.0
    assert np.all(s[rep] < 0) and np.all(s[att] > 0)
    # the flat band has zero slope
    _, s0 = collision_potential(np.linspace(1.5, 6.0, 50), **c)
    assert np.all(s0 == 0.0)


def test_f_eq20_limits():
    r, R, D, d, M = (FIG8[k] for k in ("r", "R", "D", "d", "M"))
    for eps in (1e-4, 1e-8):
        v, s = collision_potential(np.array([r + eps, d - eps]), **FIG8)
        assert v[0] == pytest.approx(_f_formula(r + eps, r, R, D, d), rel=1e-9)
        assert v[1] == pytest.approx(_f_formula(d - eps, r, R, D, d), rel=1e-9)
        # unbounded like 1/eps at both ends
        assert v[0] * eps == pytest.approx((R - r) ** 3 * (D - r) ** 3 / (d - r), rel=1e-3)
        assert v[1] * eps == pytest.approx((d - R) ** 3 * (d - D) ** 3 / (d - r), rel=1e-3)
        assert s[0] < 0 < s[1]
    # at R and D the value and slope vanish (triple roots)
    for x0 in (R, D):
        for eps in (1e-3, 1e-5):
            v, s = collision_potential(np.array([x0 - eps, x0 + eps]), **FIG8)
            assert np.all(v <= 1e3 * eps**3) and np.all(np.abs(s) <= 1e3 * eps**2)
    v, s = collision_potential(np.array([r, d, 0.0, 1e9]), **FIG8)
    assert v.tolist() == [M] * 4 and s.tolist() == [0.0] * 4


def test_laws_finite_without_warnings_everywhere():
    """Finite IEEE values for every finite x, no floating-point warnings, r = 0 included."""
    edge = []
    for p in (FIG8["r"], FIG8["R"], FIG8["D"], FIG8["d"]):
        edge += [p, np.nextafter(p, -np.inf), np.nextafter(p, np.inf)]
    x = np.concatenate([np.linspace(-1, 12, 5001), edge, [0.0, 5e-324, 1e-300, 1e300]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            for fn, kw in (
                (h, FIG2),
                (h, {"r": 0.0, "R": 2.0, "M": 5.0}),
                (collision_potential, FIG8),
                (collision_potential, dict(FIG8, r=0.0)),
                (capped_barrier, SHIPPED),
                (capped_collision_potential, FIG8),
            ):
                v, s = fn(x, **kw)
                assert np.all(np.isfinite(v)) and np.all(np.isfinite(s)), fn.__name__
                assert np.all(v >= 0)


# -------------------------------------------------------- capped option
def test_capped_forms_are_stipanovic_capped_at_M():
    x = np.array([0.5, 1.5, 1.99])
    v, s = capped_barrier(x, **SHIPPED)
    raw = ((4.0 - x**2) / (x**2 - 0.04)) ** 2
    assert v == pytest.approx(np.minimum(5.0, raw), rel=1e-14)
    assert s[0] == 0.0 and np.all(s[1:] < 0)
    # dead band of the capped form: flat at M from r to 1.1241 m (the root of raw = M)
    dead = math.sqrt((4.0 + math.sqrt(5.0) * 0.04) / (1.0 + math.sqrt(5.0)))
    assert dead == pytest.approx(1.1241, abs=1e-4)
    v, s = capped_barrier(np.array([dead - 1e-6, dead + 1e-6]), **SHIPPED)
    assert v[0] == 5.0 and s[0] == 0.0 and s[1] < 0


def test_terms_select_their_law():
    x = np.array([1.0])
    assert ObstacleTerm(0.2, 2.0, 5.0).law(x)[0] == pytest.approx(h(x, **SHIPPED)[0])
    assert (
        ObstacleTerm(0.2, 2.0, 5.0, barrier="capped").law(x)[0] == capped_barrier(x, **SHIPPED)[0]
    )
    x = np.array([7.5])
    assert CollisionTerm(**FIG8).law(x)[0] == collision_potential(x, **FIG8)[0]
    assert (
        CollisionTerm(**FIG8, barrier="capped").law(x)[0]
        == capped_collision_potential(x, **FIG8)[0]
    )
    with pytest.raises(ValueError, match=r"obstacle.barrier: must be one of \['paper', 'capped'\]"):
        ObstacleTerm(0.2, 2.0, barrier="eq9")
