"""Controller: eqs. 8-10, 12-15, 19-21, gradient directions and Proposition 1."""

import math
import warnings

import numpy as np
import pytest
from discs import Discs
from hypothesis import assume, example, given
from strategies import agent_states

from descswarm_geo import ConfigError, GainWarning, Grid
from descswarm_geo.controller import (
    CollisionTerm,
    Controller,
    ObstacleTerm,
    Weight,
    gain_matrix,
    weight,
)
from descswarm_geo.descriptors import Gaussian, Sigmoid, SigmoidFOV

GRID = Grid.from_bounds([[0, 0], [12, 8]], 0.2)
DESCS = [
    Gaussian(peak=1.0, sigma=0.9),
    Sigmoid(peak=1.0, range=1.2, steepness=4.0),
    SigmoidFOV(peak=1.0, range=2.0, steepness=4.0, fov=math.radians(90), angular_steepness=6.0),
]
OBST = Discs([[6.0, 4.0], [9.5, 2.0]], [1.2, 0.8])


def fd_grad(fun, p, eps=1e-5):
    g = np.zeros_like(p)
    for idx in np.ndindex(p.shape):
        pp = p.copy()
        pp[idx] += eps
        pm = p.copy()
        pm[idx] -= eps
        g[idx] = (fun(pp) - fun(pm)) / (2 * eps)
    return g


# the scalar laws h (eq. 9) and f (eq. 20) are tested in test_laws.py


def test_weights_eqs12_15():
    """quadratic, positive and clipped weights and their derivatives."""
    e = np.array([-20.0, -5.0, 0.0, 3.0])
    g = np.array([-10.0, -10.0, 0.0, 0.0])
    f, fe = weight(e, g, "quadratic")
    assert f.tolist() == [400, 25, 0, 9] and fe.tolist() == [-40, -10, 0, 6]
    f, fe = weight(e, g, "positive")
    assert f.tolist() == [0, 0, 0, 9] and fe.tolist() == [0, 0, 0, 6]
    f, fe = weight(e, g, "clipped")
    assert f.tolist() == [100, 25, 0, 9] and fe.tolist() == [0, -10, 0, 6]


# -------------------------------------------------------------- gradients
def _controller(kind, *, obstacle=True, collision=None, descs=DESCS, grid=GRID, obstacles=OBST,
                law="paper"):
    return Controller(
        grid,
        descs,
        beta=1.0,
        weight=Weight(kind, floor=3.0),
        obstacle=ObstacleTerm(r=0.3, R=2.0, M=20.0, barrier=law) if obstacle else None,
        collision=collision,
        obstacles=obstacles,
    )


@pytest.mark.parametrize("law", ["paper", "capped"])
@pytest.mark.parametrize("kind", ["quadratic", "clipped"])
@given(states=agent_states(3, [0, 0], [12, 8], margin=0.5))
# inside the capped law's dead band (0.3, 0.897] m of the first disc, and nearer r for eq. 9
@example(states=[(7.8, 4.0, 0.5), (3.1, 6.2, 1.0), (10.3, 5.5, -2.0)])
@example(states=[(6.0, 5.62, 0.0), (9.5, 3.3, 2.0), (2.0, 2.0, 0.0)])
# a cell 1e-6..1e-5 m from the clipped weight's kink: a step of 1e-5 straddled it
@example(states=[(0.5, 0.5, 0.0), (4.86, 1.76, 0.0), (3.51, 4.86, 0.0)])
def test_task_and_obstacle_terms_are_minus_grad_Jdf(law, kind, states):
    """u_task + u_obs = -dJ_df/dp by central differences (eq. 10), heading included."""
    # the field-of-view descriptor is discontinuous at rho = 0 (the angle is
    # undefined there), so keep agents off cell centres
    p = np.array(states) + [0.0037, 0.0041, 0.0]
    c = _controller(kind, law=law)
    # stay clear of the measure-zero set where a nearest point is not unique (agent at a disc
    # centre, i.e. deep inside) and of r, where both laws jump to M
    d = OBST.signed_distance(p[:, :2])
    assume(np.all(d > 0.4))
    if law == "capped":  # and of the capped law's kink where it meets its cap (x = 0.897)
        assume(np.all(np.abs(d - 0.8972) > 1e-3))
    dstar = np.ones(GRID.size)
    t = c.evaluate(p, dstar)
    # J_df has kinks (the clipped weight at e = -floor, the capped law at its cap) on sets of
    # measure zero; a central difference straddles one with a chance proportional to its step,
    # so take a small step (the rounding error of J_df / eps stays ~1e-7 here)
    num = -fd_grad(lambda q: c.evaluate(q, dstar).J_df, p, eps=1e-6)
    scale = max(1.0, np.abs(num).max())
    assert np.allclose(t.u_task + t.u_obs, num, atol=2e-5 * scale, rtol=1e-4)


@given(states=agent_states(4, [0, 0], [12, 8]))
def test_collision_term_is_minus_alpha_grad_Jca(states):
    """u_ca = -alpha dJ_ca/dp (eqs. 19-21)."""
    p = np.array(states)
    # f jumps to M at x = r and x = d (eq. 20): no derivative there, and a central difference
    # straddling the jump is huge (found: a pair exactly 6.0 = d apart)
    x = np.linalg.norm(p[:, None, :2] - p[None, :, :2], axis=-1)
    assume(np.all((np.abs(x - 0.3) > 1e-3) & (np.abs(x - 6.0) > 1e-3)))
    col = CollisionTerm(omega=2.0, r=0.3, R=1.0, D=3.0, d=6.0, M=100.0)
    c = Controller(GRID, [Gaussian(sigma=1.0)] * 4, beta=0.5, collision=col)
    u, _ = c.collision_terms(p[:, :2])
    num = fd_grad(lambda q: c.collision_terms(q[:, :2])[1], p, eps=1e-6)
    assert c.alpha == pytest.approx(1.0)
    assert np.allclose(u, -c.alpha * num, atol=1e-4 * max(1, np.abs(num).max()))
    assert np.all(u[:, 2] == 0)


def test_collision_repulsive_inside_R_attractive_beyond_D():
    """u_ca pushes apart for x < R and pulls together for D < x < d."""
    col = CollisionTerm(omega=1.0, r=0.3, R=1.0, D=3.0, d=6.0, M=100.0)
    c = Controller(GRID, [Gaussian()] * 2, collision=col)
    for x, sign in [(0.6, -1), (0.9, -1), (4.0, 1), (5.5, 1), (2.0, 0)]:
        p = np.array([[5.0, 4.0], [5.0 + x, 4.0]])
        u, _ = c.collision_terms(p)
        along = u[0, 0]  # agent 0 moves towards agent 1 iff along > 0
        assert np.sign(along) == sign, (x, u)
        assert u[1, 0] == pytest.approx(-u[0, 0])


# Propositions 1-4 and the clipped-weight switch-off: test_propositions.py


# ------------------------------------------------------------- windows
def test_window_truncation_within_1e6_of_full_grid():
    """Windowed descriptors change every control term by < 1e-6 relative."""
    rng = np.random.default_rng(3)
    grid = Grid.from_bounds([[0, 0], [30, 20]], 0.1)
    descs = DESCS * 3
    p = np.column_stack([rng.uniform(2, 28, 9), rng.uniform(2, 18, 9), rng.uniform(-3, 3, 9)])
    obst = Discs([[15.0, 10.0], [5.0, 5.0]], [2.0, 1.0])
    col = CollisionTerm(omega=1.0, r=0.2, R=1.0, D=4.0, d=12.0)
    kw = {"weight": Weight("clipped", floor=2.0), "obstacle": ObstacleTerm(0.2, 3.0, 30.0),
              "collision": col, "obstacles": obst}
    fast = Controller(grid, descs, **kw)
    full = Controller(grid, descs, window_tol=0.0, **kw)
    dstar = np.full(grid.size, 1.5)
    a, b = fast.evaluate(p, dstar), full.evaluate(p, dstar)
    assert max(w.size for w in fast.windows(p)) < grid.size / 2
    for name in ("u_task", "u_obs", "u_ca", "u"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.abs(x - y).max() <= 1e-6 * max(np.abs(y).max(), 1e-300), name
    for name in ("J_df", "J_ca", "J"):
        assert abs(getattr(a, name) - getattr(b, name)) <= 1e-6 * abs(getattr(b, name)), name


# ---------------------------------------------------------- obstacles
def test_dstar_zero_on_obstacle_cells_and_dobs_on_masks():
    """d* = 0 on known obstacle cells; d_obs lives on the masks (eq. 8)."""
    c = _controller("clipped")
    p = np.array([[6.0, 6.0, 0.0], [2.0, 2.0, 0.0], [9.5, 3.5, 0.0]])
    t = c.evaluate(p, np.ones(GRID.size))
    inside = OBST.contains(GRID.centres())
    assert np.all(t.dstar[inside] == 0) and np.all(t.dstar[~inside] == 1)
    assert np.all(t.d_obs[~inside] == 0) and np.any(t.d_obs[inside] > 0)


def test_agent_inside_obstacle_gets_full_barrier_and_no_push():
    """x_ik = 0 inside: h = M on the obstacle's cells and u_obs from it is zero."""
    c = _controller("clipped", descs=[Gaussian(sigma=0.5)])
    t = c.evaluate(np.array([[6.0, 4.5, 0.0]]), np.ones(GRID.size))
    inside = OBST.masks(GRID).toarray()[0] > 0
    assert np.allclose(t.d_obs[inside], 20.0)
    assert np.all(t.u_obs == 0)


# -------------------------------------------------------------- config
@pytest.mark.parametrize(
    "make, text",
    [
        (lambda: ObstacleTerm(r=2.0, R=1.0), "0 <= r < R"),
        (lambda: ObstacleTerm(r=-1.0, R=1.0), "obstacle.r: must be >= 0"),
        (lambda: ObstacleTerm(r=0.1, R=1.0, M=0), "obstacle.M: must be > 0"),
        (lambda: CollisionTerm(r=0.3, R=1.0, D=0.5, d=8.0), "0 <= r < R <= D < d"),
        (lambda: CollisionTerm(r=0.3, R=1.0, D=4.0, d=4.0), "0 <= r < R <= D < d"),
        (lambda: CollisionTerm(omega=0.0), "collision.omega: must be > 0"),
        (lambda: CollisionTerm(alpha=-1.0), "collision.alpha: must be > 0"),
        (lambda: Weight("cubic"), "weight.kind"),
        (lambda: Weight("clipped", floor=-1), "weight.floor"),
        (lambda: Controller(GRID, [Gaussian()], beta=0.0), "beta: must be > 0"),
        (lambda: Gaussian(sigma=-1), "sigma: must be > 0"),
        (lambda: SigmoidFOV(fov=0.0), "fov"),
    ],
)
def test_config_errors_name_the_rule(make, text):
    with pytest.raises(ConfigError, match=text.replace("(", r"\(").replace(")", r"\)")):
        make()


def test_states_shape_error():
    c = _controller("clipped")
    with pytest.raises(ConfigError, match=r"states: expected shape \(3, 3\)"):
        c.evaluate(np.zeros((2, 3)), np.ones(GRID.size))


def test_gain_matrix_never_positive_definite():
    """det W-bar = -(alpha - omega beta)^2 / 4 <= 0 for every choice of gains."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b, w = rng.uniform(0.01, 10, 3)
        W, eig = gain_matrix(a, b, w)
        assert np.linalg.det(W) == pytest.approx(
            -((a - w * b) ** 2) / 4, abs=1e-9 * (1 + a * a + w * w * b * b)
        )
        assert eig.min() <= 1e-12
    W, eig = gain_matrix(2.0, 1.0, 2.0)
    assert eig.min() == pytest.approx(0.0, abs=1e-12)


def test_alpha_defaults_to_omega_beta_and_other_alpha_warns():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = Controller(GRID, [Gaussian()], beta=2.0, collision=CollisionTerm(omega=0.5))
    assert c.alpha == 1.0 and c.gain_warning is None
    with pytest.warns(GainWarning, match="eigenvalues"):
        c = Controller(GRID, [Gaussian()], beta=2.0, collision=CollisionTerm(omega=0.5, alpha=3.0))
    assert "Lyapunov" in c.gain_warning


def test_3d_controller_gradient():
    """In 3-D, u_task + u_obs = -dJ_df/dp including the yaw column."""
    grid = Grid.from_bounds([[0, 0, 0], [6, 6, 4]], 0.25)
    descs = [Gaussian(sigma=0.8), SigmoidFOV(range=1.5, steepness=4.0, fov=math.radians(100),
                                             angular_steepness=5.0)]
    obst = Discs([[3.0, 3.0, 2.0]], [0.8])
    c = Controller(grid, descs, weight=Weight("quadratic"), obstacle=ObstacleTerm(0.2, 1.5, 10.0),
                   obstacles=obst)
    p = np.array([[1.5, 2.0, 2.0, 0.3], [4.2, 3.9, 1.6, 2.5]])
    dstar = np.ones(grid.size)
    t = c.evaluate(p, dstar)
    num = -fd_grad(lambda q: c.evaluate(q, dstar).J_df, p)
    assert np.allclose(t.u_task + t.u_obs, num, atol=1e-5 * np.abs(num).max())
    assert abs(t.u_task[1, 3]) > 0  # the field-of-view agent turns


# ----------------------------------------------- with the real backends
def test_gradient_with_shapely_polygons_with_holes():
    """u_task + u_obs = -dJ_df/dp with a non-convex polygon with a hole (shapely backend)."""
    from descswarm_geo.geometry.planar import PolygonObstacles, from_coords

    poly = from_coords(
        [[5, 2], [9, 2], [9, 6], [7, 4.5], [5, 6]], [[[6, 2.5], [7, 2.5], [7, 3.5], [6, 3.5]]]
    )
    obst = PolygonObstacles([poly], ["notched"])
    c = Controller(GRID, DESCS, weight=Weight("quadratic"), obstacle=ObstacleTerm(0.3, 2.0, 50.0),
                   obstacles=obst)
    p = np.array([[4.1037, 3.0041, 0.2], [7.0137, 6.1041, -1.0], [10.3037, 4.2041, 2.5]])
    dstar = np.ones(GRID.size)
    t = c.evaluate(p, dstar)
    assert np.count_nonzero(t.u_obs) > 0
    num = -fd_grad(lambda q: c.evaluate(q, dstar).J_df, p)
    assert np.allclose(t.u_task + t.u_obs, num, atol=2e-5 * np.abs(num).max(), rtol=1e-4)


def test_gradient_with_meshes_3d():
    """u_task + u_obs = -dJ_df/dp against a trimesh sphere and box (FCL backend)."""
    from descswarm_geo.geometry import mesh

    obst = mesh.MeshObstacles(
        [mesh.sphere([3, 3, 2], 0.8), mesh.box([0.5, 4.5, 0.5], [1.5, 5.5, 3.5])]
    )
    grid = Grid.from_bounds([[0, 0, 0], [6, 6, 4]], 0.25)
    c = Controller(grid, [Gaussian(sigma=0.8)] * 2, weight=Weight("quadratic"),
                   obstacle=ObstacleTerm(0.2, 1.5, 10.0), obstacles=obst)
    p = np.array([[1.7037, 2.6041, 2.0, 0.0], [2.2137, 4.9041, 1.7, 0.0]])
    dstar = np.ones(grid.size)
    t = c.evaluate(p, dstar)
    assert np.count_nonzero(t.u_obs) > 0
    num = -fd_grad(lambda q: c.evaluate(q, dstar).J_df, p)
    assert np.allclose(t.u_task + t.u_obs, num, atol=1e-5 * np.abs(num).max(), rtol=1e-4)
