r"""The descriptor-function controller: eq. 10 (task + obstacle terms) and eq. 21
(collision avoidance), with the costs of eqs. 12-15 and 19.

Notation (single-integrator agents, state ``p_i = (position, heading)``,
``S`` selects the position, ``x_i = S p_i``):

* coverage ``D(q) = sum_i d_i(p_i, q)``;
* obstacle descriptor function (eq. 8)
  ``d_obs(q) = sum_k Q_obs^k(q) sum_i h(x_ik)``, ``x_ik = |x_i - c_i^k|``
  (``x_ik = 0`` when the agent is inside obstacle k), with the barrier h of
  eq. 9 (:func:`h`; :meth:`ObstacleTerm.law` selects it or the capped form);
* error ``e = d* - D - d_obs``, ``d* = 0`` on known obstacle cells;
* ``J_df = sum_c f(e) sigma dV`` with the weight f of eqs. 12-15
  (:func:`weight`), ``f_e = df/de``;
* ``u_task_i = sum_c f_e dd_i/dp_i sigma dV`` and
  ``u_obs_i = sum_k S^T (x_i - c_i^k) h'(x_ik) / x_ik * sum_{c in Q_obs^k} f_e sigma dV``,
  so that ``u_task + u_obs = -dJ_df/dp`` (with c_i^k held fixed, which is the
  derivative of the distance to a set wherever the nearest point is unique);
* collision avoidance (eq. 21) ``u_ca_i = -2 alpha sum_{j != i} f'(x_ij)/x_ij S^T S (p_i - p_j)``
  with the potential f of eq. 20 (:func:`collision_potential`, or the capped form) and
  ``J_ca = sum_{i != j} f(x_ij)`` over ordered pairs (eq. 19), so
  ``u_ca = -alpha dJ_ca/dp``;
* applied velocity ``u_i = beta (u_task_i + u_obs_i) + u_ca_i`` and
  ``J = J_df + omega J_ca``.

Gains.  Section III asks for
``W = [[beta, (alpha + omega beta)/2], [(alpha + omega beta)/2, omega alpha]]``
to be positive definite, but ``det W = beta omega alpha - (alpha + omega beta)^2/4
= -(alpha - omega beta)^2 / 4 <= 0`` for every choice of gains, so it never is.
It is positive *semi*-definite exactly when ``alpha = omega beta``; then
``u = -beta grad(J_df + omega J_ca)`` and ``dJ/dt = dJ_df/dt|_task - beta |grad J|^2``,
which is what the Lyapunov argument needs.  ``alpha`` therefore defaults to
``omega beta``; any other value runs, with a :class:`~descswarm_geo.errors.GainWarning`
that prints W's eigenvalues (see ``docs/theory.md``).

The scalar laws.  By default (``barrier: paper``) h is eq. 9 exactly
(:func:`h`) and the collision potential is eq. 20 exactly
(:func:`collision_potential`), both unbounded towards r (and eq. 20 towards d),
with M on their closed branches.  ``barrier: capped`` selects the capped
avoidance functions of Stipanovic et al. (:func:`capped_barrier`,
:func:`capped_collision_potential`), an alternative with its own name
(docs/theory.md compares them).

This module does not import shapely or trimesh: obstacles come in as an
:class:`~descswarm_geo.geometry.base.ObstacleSet`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .descriptors import Descriptor, state_dim
from .errors import ConfigError, GainWarning
from .geometry.base import NearestPoints, ObstacleSet, empty_nearest

__all__ = [
    "BARRIERS",
    "CollisionTerm",
    "Controller",
    "ObstacleTerm",
    "Terms",
    "Weight",
    "capped_barrier",
    "capped_collision_potential",
    "clip_levels",
    "collision_potential",
    "gain_matrix",
    "h",
    "weight",
]


# --------------------------------------------------------------------- params
def _finite(name, v, *, positive=False, nonneg=False):
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: must be a number, got {v!r}") from None
    if not math.isfinite(x):
        raise ConfigError(f"{name}: must be finite, got {v}")
    if positive and not x > 0:
        raise ConfigError(f"{name}: must be > 0, got {v}")
    if nonneg and not x >= 0:
        raise ConfigError(f"{name}: must be >= 0, got {v}")
    return x


#: the scalar laws inside eqs. 8 and 19: the paper's (eqs. 9 and 20) or the capped alternative
BARRIERS = ("paper", "capped")


def _law(name, v):
    if v not in BARRIERS:
        raise ConfigError(f"{name}: must be one of {list(BARRIERS)}, got {v!r}")


@dataclass(frozen=True)
class ObstacleTerm:
    """Parameters of the obstacle barrier h (eq. 9): ``0 <= r < R``, ``M > 0``.

    ``r`` is the safety distance (h = M inside it), ``R`` the influence
    distance (h = 0 beyond it).
    """

    r: float
    R: float
    M: float = 5.0
    barrier: str = "paper"

    def __post_init__(self):
        _law("obstacle.barrier", self.barrier)
        r = _finite("obstacle.r", self.r, nonneg=True)
        R = _finite("obstacle.R", self.R, positive=True)
        M = _finite("obstacle.M", self.M, positive=True)
        if not r < R:
            raise ConfigError(f"obstacle: need 0 <= r < R (eq. 9), got r={r:g}, R={R:g}")
        object.__setattr__(self, "r", r)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "M", M)

    def law(self, x):
        """``(h(x), h'(x))`` of the selected law: eq. 9 (:func:`h`) or :func:`capped_barrier`."""
        fn = h if self.barrier == "paper" else capped_barrier
        return fn(x, r=self.r, R=self.R, M=self.M)


@dataclass(frozen=True)
class CollisionTerm:
    """Parameters of eq. 20/21: ``0 <= r < R <= D < d``, ``M > 0``, ``omega > 0``.

    ``alpha`` (the gain of eq. 21) defaults to ``omega * beta`` when None.
    """

    omega: float = 1.0
    r: float = 0.3
    R: float = 1.0
    D: float = 4.0
    d: float = 8.0
    M: float = 100.0
    alpha: float | None = None
    barrier: str = "paper"

    def __post_init__(self):
        _law("collision.barrier", self.barrier)
        vals = {}
        for key in ("omega", "r", "R", "D", "d", "M"):
            vals[key] = _finite(f"collision.{key}", getattr(self, key), nonneg=(key == "r"),
                                positive=(key != "r"))
            object.__setattr__(self, key, vals[key])
        r, R, D, d = vals["r"], vals["R"], vals["D"], vals["d"]
        if not (0 <= r < R <= D < d):
            raise ConfigError(
                "collision: need 0 <= r < R <= D < d (eq. 20), "
                f"got r={r:g}, R={R:g}, D={D:g}, d={d:g}"
            )
        if self.alpha is not None:
            object.__setattr__(self, "alpha", _finite("collision.alpha", self.alpha, positive=True))

    def law(self, x):
        """``(f(x), f'(x))`` of the selected law: eq. 20 (:func:`collision_potential`) or
        :func:`capped_collision_potential`."""
        fn = collision_potential if self.barrier == "paper" else capped_collision_potential
        return fn(x, r=self.r, R=self.R, D=self.D, d=self.d, M=self.M)


_WEIGHTS = ("quadratic", "positive", "clipped")


@dataclass(frozen=True)
class Weight:
    """Error weight f(e): ``quadratic`` (eq. 12), ``positive`` (eq. 13) or ``clipped`` (eqs. 14-15).

    ``floor`` (clipped only) is the depth -g to which a negative error on
    known obstacle cells still counts.
    """

    kind: str = "clipped"
    floor: float = 10.0

    def __post_init__(self):
        if self.kind not in _WEIGHTS:
            raise ConfigError(f"weight.kind: must be one of {list(_WEIGHTS)}, got {self.kind!r}")
        object.__setattr__(self, "floor", _finite("weight.floor", self.floor, nonneg=True))


# ------------------------------------------------------------------ functions
#: the largest finite double: where a formula's true value lies beyond it (x - r below ~1e-300),
#: the result saturates there instead of becoming inf
_BIG = float(np.finfo(float).max)


def _saturate(v):
    return np.clip(v, -_BIG, _BIG)


def h(x, *, r, R, M):
    """Obstacle barrier h of eq. (9) and its derivative, as printed in the paper.

    ``h(x) = max{0, -(x - R)^3 / (x - r)}`` for ``x > r`` and ``h(x) = M`` for
    ``x <= r``.  On ``(r, R)`` this is ``(R - x)^3 / (x - r)``, which grows
    without bound as ``x -> r+`` (as Proposition 3 asks) and meets zero at R
    with zero value, slope and curvature; ``h = 0`` for ``x >= R``.

    Parameters
    ----------
    x : ndarray of shape (K,)
        Distances from agents to obstacles (0 for an agent inside one).
    r, R : float
        Safety and influence distances, 0 <= r < R.
    M : float
        Value on the closed branch ``x <= r``, M > 0.

    Returns
    -------
    value, slope : ndarray of shape (K,)
        ``h(x) >= 0`` and ``h'(x) = -(R - x)^2 (2x - 3r + R) / (x - r)^2 <= 0``
        on ``(r, R)``; on ``x <= r`` the slope is that of the constant M (0);
        both are 0 for ``x >= R``.  Finite everywhere: where the formula's value
        exceeds the largest double (``x - r`` below ~1e-300) it saturates there.

    Examples
    --------
    >>> value, slope = h(np.array([3.0, 9.0]), r=2.0, R=8.0, M=1e3)
    >>> float(value[0]), float(slope[0]), float(value[1])
    (125.0, -200.0, 0.0)
    """
    x = np.asarray(x, dtype=float)
    value = np.zeros_like(x)
    slope = np.zeros_like(x)
    value[x <= r] = M
    mid = (x > r) & (x < R)
    if np.any(mid):
        xm = x[mid]
        a = R - xm
        b = xm - r
        with np.errstate(over="ignore", under="ignore", divide="ignore"):
            value[mid] = _saturate(a * a * a / b)
            slope[mid] = _saturate(-(a * a) * (2.0 * b + (R - r)) / (b * b))
    return value, slope


def collision_potential(x, *, r, R, D, d, M):
    """Collision-avoidance potential f of eq. (20) and its derivative, as printed.

    ``f(x) = max{0, (R - x)^3 (x - D)^3 / ((x - r)(x - d))}`` for
    ``r <= x <= d`` and ``f(x) = M`` otherwise; the denominator vanishes at r
    and d, so the closed branches ``x <= r`` and ``x >= d`` take M.  f is
    repulsive on ``(r, R)`` (unbounded as ``x -> r+``), zero on ``[R, D]`` and
    attractive on ``(D, d)`` (unbounded as ``x -> d-``).

    Parameters
    ----------
    x : ndarray of shape (P,)
        Distances between agents.
    r, R, D, d : float
        ``0 <= r < R <= D < d``.
    M : float
        Value on the closed branches, M > 0.

    Returns
    -------
    value, slope : ndarray of shape (P,)
        ``f`` and ``f'``: with ``N = (R - x)^3 (x - D)^3`` and
        ``Q = (x - r)(x - d)``, ``f' = (R - x)^2 (x - D)^2 [3 (R + D - 2x) Q
        - (R - x)(x - D)(2x - r - d)] / Q^2`` on ``(r, R)`` and ``(D, d)``;
        ``f' < 0`` on the repulsive band, ``> 0`` on the attractive one, 0 on
        ``[R, D]`` and on the closed branches.  Finite everywhere (saturating at
        the largest double where the formula exceeds it).

    Examples
    --------
    >>> v, s = collision_potential(
    ...     np.array([0.5, 2.0, 6.0, 9.0]), r=0.3, R=1.0, D=4.0, d=8.0, M=100.0)
    >>> [bool(s[0] < 0), float(v[1]), bool(s[2] > 0), float(v[3])]
    [True, 0.0, True, 100.0]
    """
    x = np.asarray(x, dtype=float)
    value = np.zeros_like(x)
    slope = np.zeros_like(x)
    value[(x <= r) | (x >= d)] = M
    band = ((x > r) & (x < R)) | ((x > D) & (x < d))
    if np.any(band):
        xb = x[band]
        a = R - xb
        b = xb - D
        q = (xb - r) * (xb - d)
        with np.errstate(over="ignore", under="ignore", divide="ignore"):
            value[band] = _saturate((a * a * a) * (b * b * b) / q)
            num = (a * a) * (b * b) * (3.0 * (R + D - 2.0 * xb) * q - a * b * (2.0 * xb - r - d))
            slope[band] = _saturate(num / (q * q))
    return value, slope


def capped_barrier(x, *, r, R, M):
    """The capped avoidance function, the ``barrier: capped`` alternative to eq. (9).

    ``min(M, ((R^2 - x^2) / (x^2 - r^2))^2)`` on ``(r, R)``, M for ``x <= r``
    and 0 for ``x >= R``: the avoidance function of Stipanovic, Hokayem, Spong
    and Siljak ("Cooperative avoidance control for multiagent systems",
    J. Dyn. Sys., Meas., Control 129(5), 2007), ``(min{0, (x^2 - R^2)/(x^2 - r^2)})^2``,
    capped at M.  It is C^1 at R but reaches the cap well before r (for r = 0.2,
    R = 2, M = 5 on all of ``(0.2, 1.124]``), where its slope, and so u_obs, is
    zero.  This is *not* the paper's h (see :func:`h` and docs/theory.md).

    Returns
    -------
    value, slope : ndarray of shape (K,)
        Zero slope wherever the cap holds.

    Examples
    --------
    >>> value, slope = capped_barrier(np.array([0.5, 1.5]), r=0.2, R=2.0, M=5.0)
    >>> float(value[0]), bool(slope[1] < 0)
    (5.0, True)
    """
    x = np.asarray(x, dtype=float)
    value = np.zeros_like(x)
    slope = np.zeros_like(x)
    value[x <= r] = M
    mid = (x > r) & (x < R)
    if np.any(mid):
        value[mid], slope[mid] = _capped_band(x[mid], r * r, R * R, M, sign=-1.0)
    return value, slope


def _capped_band(x, lo2, hi2, M, *, sign):
    # ((hi2 - x^2) / (x^2 - lo2))^2 (sign -1: repulsive band) or ((x^2 - lo2) / (hi2 - x^2))^2
    # (sign +1: attractive band), capped at M with zero slope there
    if sign < 0:
        a, b = hi2 - x * x, x * x - lo2
    else:
        a, b = x * x - lo2, hi2 - x * x
    with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
        q = a / b
        g = q * q
        gp = sign * 4.0 * x * q * (hi2 - lo2) / (b * b)
    capped = ~(g < M)
    return np.where(capped, M, g), np.where(capped, 0.0, gp)


def capped_collision_potential(x, *, r, R, D, d, M):
    """The capped collision potential, the ``barrier: capped`` alternative to eq. (20).

    :func:`capped_barrier` on ``(r, R)``, 0 on ``[R, D]``, the mirrored form
    ``min(M, ((x^2 - D^2) / (d^2 - x^2))^2)`` on ``(D, d)`` and M outside
    ``(r, d)``.  Bounded by M, so unlike eq. (20) it never grows without bound;
    for Fig. 8's parameters f(7.5) = 0.669 where eq. (20) gives 69.4.

    Examples
    --------
    >>> v, s = capped_collision_potential(
    ...     np.array([0.5, 2.0, 6.0, 9.0]), r=0.3, R=1.0, D=4.0, d=8.0, M=100.0)
    >>> [bool(s[0] < 0), float(v[1]), bool(s[2] > 0), float(v[3])]
    [True, 0.0, True, 100.0]
    """
    x = np.asarray(x, dtype=float)
    value, slope = capped_barrier(x, r=r, R=R, M=M)
    value[x >= d] = M
    band = (x > D) & (x < d)
    if np.any(band):
        value[band], slope[band] = _capped_band(x[band], D * D, d * d, M, sign=1.0)
    return value, slope


def clip_levels(kind: str, floor: float = 0.0) -> tuple[float, float]:
    """Clip level g of the weight ``kind`` (eqs. 12-15): ``(on free cells, on known obstacle
    cells)``.

    With it every weight is ``f = max(g, e)^2``, ``f_e = 2 e [e > g]``:
    quadratic (eq. 12) ``g = -inf`` everywhere, positive (eq. 13) ``g = 0``
    everywhere, clipped (eqs. 14-15) ``g = 0`` on free cells and ``-floor``
    on known obstacle cells.  The exact controller (:func:`weight`,
    :meth:`Controller.set_obstacles`) and the fast kernels all take their
    levels from here.

    Examples
    --------
    >>> clip_levels("clipped", 3.0), clip_levels("positive", 3.0), clip_levels("quadratic")
    ((0.0, -3.0), (0.0, 0.0), (-inf, -inf))
    """
    if kind == "quadratic":
        return -math.inf, -math.inf
    if kind == "positive":
        return 0.0, 0.0
    if kind != "clipped":
        raise ConfigError(f"weight.kind: must be one of {list(_WEIGHTS)}, got {kind!r}")
    return 0.0, -float(floor)


def weight(e, g, kind="clipped"):
    """Error weight f(e) and its derivative f_e (eqs. 12-15).

    Parameters
    ----------
    e : ndarray of shape (G,)
        Error field ``d* - D - d_obs``.
    g : ndarray of shape (G,) or float
        Clipping level (clipped weight only): ``-floor`` on known obstacle
        cells, 0 elsewhere (:func:`clip_levels`).
    kind : {"quadratic", "positive", "clipped"}

    Returns
    -------
    f, f_e : ndarray of shape (G,)
        quadratic: ``e^2``, ``2e``; positive: ``max(0, e)^2``, ``2 max(0, e)``;
        clipped: ``max(g, e)^2``, ``2e`` where ``e > g`` else 0.
    """
    e = np.asarray(e, dtype=float)
    if kind == "quadratic":
        return e * e, 2.0 * e
    if kind != "clipped":
        g, _ = clip_levels(kind)  # the same level on every cell
    c = np.maximum(g, e)
    return c * c, np.where(e > g, 2.0 * e, 0.0)


def gain_matrix(alpha, beta, omega):
    """The matrix W-bar of Section III and its eigenvalues.

    ``det W = -(alpha - omega beta)^2 / 4 <= 0``: W is never positive
    definite, and positive semi-definite exactly when ``alpha = omega beta``.

    Examples
    --------
    >>> W, eig = gain_matrix(2.0, 1.0, 2.0)
    >>> float(np.linalg.det(W)) == 0.0, bool(eig.min() >= -1e-12)
    (True, True)
    """
    off = 0.5 * (alpha + omega * beta)
    W = np.array([[beta, off], [off, omega * alpha]])
    return W, np.linalg.eigvalsh(W)


# --------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class Terms:
    """Everything one controller evaluation produces, at one swarm state.

    Attributes
    ----------
    u_task, u_obs : ndarray of shape (N, n)
        The two bracket terms of eq. 10, before beta.
    u_ca : ndarray of shape (N, n)
        Eq. 21, alpha included (zero heading column).
    u : ndarray of shape (N, n)
        ``beta (u_task + u_obs) + u_ca`` (before any speed cap or guard).
    J_df, J_ca, J : float
        Costs; ``J = J_df + omega J_ca``.
    e, D, d_obs, dstar : ndarray of shape (G,)
        Error, coverage, obstacle descriptor and target (zeroed on obstacles).
    pairs : NearestPoints
        The (agent, obstacle) pairs within R used by the obstacle term.
    obstacle_switched_off : int
        Pairs within R whose barrier slope is non-zero but whose u_obs is zero
        because the weight clips f_e to 0 on every cell of the obstacle (eq. 13,
        or eq. 15 once ``e <= -floor`` there): the obstacle term is off for them.
    """

    u_task: np.ndarray
    u_obs: np.ndarray
    u_ca: np.ndarray
    u: np.ndarray
    J_df: float
    J_ca: float
    J: float
    e: np.ndarray
    D: np.ndarray
    d_obs: np.ndarray
    dstar: np.ndarray
    pairs: NearestPoints
    obstacle_switched_off: int = 0


# ----------------------------------------------------------------- controller
class Controller:
    """Evaluates eqs. 8-10 and 19-21 for a swarm on a grid.

    Parameters
    ----------
    grid : Grid
        The discretised domain.
    descriptors : sequence of Descriptor, length N
        One descriptor per agent (heterogeneous swarms mix kinds).
    beta : float
        Gain of the task and obstacle terms, > 0.
    weight : Weight
        Error weight (eqs. 12-15); clipped by default.
    obstacle : ObstacleTerm or None
        Barrier parameters; None switches u_obs and d_obs off (obstacle
        cells still get d* = 0).
    collision : CollisionTerm or None
        Collision-avoidance parameters; None switches u_ca and J_ca off.
    obstacles : ObstacleSet or None
        The *known* obstacles; replace them with :meth:`set_obstacles`.
    importance : float or ndarray of shape (G,)
        sigma(q), 1 by default.
    window_tol : float
        Descriptors are evaluated only within their support radius for
        ``window_tol`` (:meth:`~descswarm_geo.descriptors.Descriptor.support_radius`:
        beyond it value and gradient are below ``window_tol * peak``), on the
        cells of the disc or ball :meth:`~descswarm_geo.grid.Grid.ball`
        (0 evaluates them on the whole grid).  The default keeps every term
        within 1e-6 relative of a full-grid evaluation (tested).

    Examples
    --------
    >>> from descswarm_geo import Grid
    >>> from descswarm_geo.descriptors import Gaussian
    >>> g = Grid.from_bounds([[0, 0], [10, 10]], 0.25)
    >>> c = Controller(g, [Gaussian(sigma=1.0)], weight=Weight("quadratic"))
    >>> t = c.evaluate(np.array([[2.0, 5.0, 0.0]]), np.ones(g.size))
    >>> t.u.shape, bool(t.J > 0)
    ((1, 3), True)
    """

    def __init__(
        self,
        grid,
        descriptors,
        *,
        beta: float = 1.0,
        weight: Weight = Weight(),
        obstacle: ObstacleTerm | None = None,
        collision: CollisionTerm | None = None,
        obstacles: ObstacleSet | None = None,
        importance=1.0,
        window_tol: float = 1e-10,
    ):
        self.grid = grid
        self.descriptors = list(descriptors)
        for i, d in enumerate(self.descriptors):
            if not isinstance(d, Descriptor):
                raise ConfigError(
                    f"agents[{i}].descriptor: expected a Descriptor, got {type(d).__name__}"
                )
        self.m = grid.dim
        self.n = state_dim(self.m)
        self.beta = _finite("beta", beta, positive=True)
        if not isinstance(weight, Weight):
            raise ConfigError(f"weight: expected a Weight, got {weight!r}")
        self.weight = weight
        self.obstacle = obstacle
        self.collision = collision
        if np.isscalar(importance):
            self.importance = _finite("importance", importance, positive=True)
        else:
            imp = np.asarray(importance, dtype=float)
            if imp.shape != (grid.size,) or not np.all(np.isfinite(imp)) or np.any(imp < 0):
                raise ConfigError(
                    f"importance: need a number > 0 or a (G,) field >= 0 with G = {grid.size}"
                )
            self.importance = imp
        self.window_tol = _finite("window_tol", window_tol, nonneg=True)
        self._radius = [d.support_radius(self.window_tol) for d in self.descriptors]
        self.gain_warning = None
        if collision is not None:
            self.alpha = (
                collision.alpha if collision.alpha is not None else collision.omega * self.beta
            )
            self.omega = collision.omega
            if not math.isclose(self.alpha, self.omega * self.beta, rel_tol=1e-12, abs_tol=0.0):
                _, eig = gain_matrix(self.alpha, self.beta, self.omega)
                self.gain_warning = (
                    f"collision.alpha = {self.alpha:g} differs from omega * beta = "
                    f"{self.omega * self.beta:g}: W-bar has eigenvalues "
                    f"{eig[0]:.4g}, {eig[1]:.4g}, "
                    "so it is indefinite and the Lyapunov argument of Section III does not cover "
                    "this run (see docs/theory.md)"
                )
                warnings.warn(self.gain_warning, GainWarning, stacklevel=2)
        else:
            self.alpha = 0.0
            self.omega = 0.0
        self.set_obstacles(obstacles)

    # ---------------------------------------------------------- obstacles
    def set_obstacles(self, obstacles: ObstacleSet | None, masks=None):
        """Replace the known obstacle set (and its rasterised masks).

        ``masks`` may be given to reuse a rasterisation; otherwise
        ``obstacles.masks(grid)`` is called.
        """
        self.obstacles = obstacles
        G = self.grid.size
        if obstacles is None or len(obstacles) == 0:
            self.masks = sp.csr_array((0, G))
        else:
            if obstacles.dim != self.m:
                raise ConfigError(
                    f"obstacles: {obstacles.dim}-D obstacles on a {self.m}-D grid"
                )
            self.masks = sp.csr_array(masks if masks is not None else obstacles.masks(self.grid))
        self._mask_cells = np.diff(self.masks.indptr)
        on_obstacle = np.zeros(G, dtype=bool)
        if self.masks.shape[0]:
            on_obstacle[self.masks.indices] = True
        self.on_obstacle = on_obstacle
        self.free = ~on_obstacle
        g_free, g_obstacle = clip_levels(self.weight.kind, self.weight.floor)
        self.g = np.where(on_obstacle, g_obstacle, g_free)
        self._cover = None  # obstacles per cell, counted when an obstacle first moves

    def move_obstacles(self, change) -> np.ndarray:
        """The known obstacles moved: take their new masks, updated on the changed cells only.

        Parameters
        ----------
        change : MaskChange
            From :meth:`MovingObstacles.mask_changes
            <descswarm_geo.geometry.moving.MovingObstacles.mask_changes>`: the
            masks Q_obs^k(t) now and, per obstacle that moved, the cells that
            entered and left its footprint.  The obstacle set itself (already at
            the new time) stays the one :meth:`set_obstacles` gave.

        Returns
        -------
        ndarray of int
            The cells whose obstacle flag (d* = 0 there, the clip level) may have
            changed, sorted and unique.
        """
        if self._cover is None:
            G = self.grid.size
            self._cover = np.bincount(self.masks.indices, minlength=G).astype(np.int64)
        m = change.masks  # a new array at each move: kept as it is when it is one already
        self.masks = m if isinstance(m, sp.csr_array) else sp.csr_array(m)
        self._mask_cells = np.diff(self.masks.indptr)
        for cells_in, cells_out in zip(change.entered, change.left):
            self._cover[cells_in] += 1
            self._cover[cells_out] -= 1
        cells = change.cells
        on = self._cover[cells] > 0
        self.on_obstacle[cells] = on
        self.free[cells] = ~on
        g_free, g_obstacle = clip_levels(self.weight.kind, self.weight.floor)
        self.g[cells] = np.where(on, g_obstacle, g_free)
        return cells

    # ------------------------------------------------------------- pieces
    def _check_states(self, states):
        p = np.asarray(states, dtype=float)
        N = len(self.descriptors)
        if p.shape != (N, self.n):
            raise ConfigError(f"states: expected shape ({N}, {self.n}), got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ConfigError("states: must be finite")
        return p

    def windows(self, states):
        """The grid window of each agent (cells within its support radius), list of
        :class:`~descswarm_geo.grid.Window`."""
        return [self.grid.ball(p[: self.m], r) for p, r in zip(states, self._radius)]

    def coverage(self, states):
        """Coverage D ``(G,)`` and per agent ``(window, grad)`` of its descriptor."""
        p = self._check_states(states)
        D = np.zeros(self.grid.size)
        parts = []
        for i, (desc, win) in enumerate(zip(self.descriptors, self.windows(p))):
            v, grad = desc.value_grad(p[i], win.points)
            D[win.index] += v
            parts.append((win, grad))
        return D, parts

    def obstacle_pairs(self, positions) -> NearestPoints:
        """Pairs within R of the known obstacles (empty when the term is off)."""
        if self.obstacle is None or self.obstacles is None or len(self.obstacles) == 0:
            return empty_nearest(self.m)
        return self.obstacles.nearest(positions, within=self.obstacle.R)

    def barrier_sums(self, positions):
        """``(pairs, H, x, hs)``: the pairs within R, ``H_k = sum_i h(x_ik)`` ``(K,)`` (eqs. 8-9),
        and per pair the distance ``x_ik`` (0 inside) and the slope ``h'(x_ik)``."""
        pairs = self.obstacle_pairs(positions)
        H = np.zeros(self.masks.shape[0])
        if not len(pairs):
            return pairs, H, np.zeros(0), np.zeros(0)
        ob = self.obstacle
        x = np.maximum(pairs.distance, 0.0)
        hv, hs = ob.law(x)
        H = np.bincount(pairs.obstacle, weights=hv, minlength=H.shape[0])
        return pairs, H, x, hs

    def obstacle_velocity(self, positions, pairs, x, hs, mask_weights):
        """``(u_obs (N, n), switched_off)``: eq. 10's obstacle term from :meth:`barrier_sums`'
        pairs.

        ``mask_weights(ks)`` gives ``sum_{c in Q_obs^k} f_e sigma dV`` for the
        obstacles ``ks`` (only those with an active pair are asked for).
        ``switched_off`` counts the active pairs (``x > 0``, ``h'(x) != 0``) whose
        obstacle covers grid cells but whose sum is exactly 0: the weight has
        clipped f_e to 0 on all of them (see :class:`Terms`).
        """
        N, m = positions.shape[0], self.m
        u = np.zeros((N, self.n))
        if not len(pairs):
            return u, 0
        active = (x > 0) & (hs != 0)
        if not np.any(active):
            return u, 0
        ks = np.unique(pairs.obstacle[active]).astype(np.int64)
        wk = np.zeros(self.masks.shape[0])
        wk[ks] = mask_weights(ks)
        k_act = pairs.obstacle[active]
        switched_off = int(np.count_nonzero((wk[k_act] == 0.0) & (self._mask_cells[k_act] > 0)))
        coef = np.where(active, hs / np.where(active, x, 1.0), 0.0) * wk[pairs.obstacle]
        vec = positions[pairs.agent] - pairs.point
        for a in range(m):
            u[:, a] = np.bincount(pairs.agent, weights=coef * vec[:, a], minlength=N)
        return u, switched_off

    def collision_terms(self, positions):
        """``(u_ca (N, n), J_ca)`` of eqs. 19-21."""
        N = positions.shape[0]
        u = np.zeros((N, self.n))
        if self.collision is None or N < 2:
            return u, 0.0
        c = self.collision
        tree = cKDTree(positions)
        pairs = tree.query_pairs(c.d, output_type="ndarray")
        n_all = N * (N - 1) // 2
        if pairs.shape[0] == 0:
            return u, 2.0 * c.M * n_all
        i, j = pairs[:, 0], pairs[:, 1]
        diff = positions[i] - positions[j]
        x = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        f, fp = c.law(x)
        J_ca = 2.0 * (f.sum() + c.M * (n_all - pairs.shape[0]))
        with np.errstate(invalid="ignore", divide="ignore"):
            coef = np.where(x > 0, fp / x, 0.0)
        force = (-2.0 * self.alpha * coef)[:, None] * diff  # on i; -force on j
        np.add.at(u[:, : self.m], i, force)
        np.add.at(u[:, : self.m], j, -force)
        return u, float(J_ca)

    # ------------------------------------------------------------ evaluate
    def evaluate(self, states, dstar) -> Terms:
        """All controller terms at ``states`` for the target ``dstar``.

        Parameters
        ----------
        states : ndarray of shape (N, n)
            Agent states, position then heading (radians).
        dstar : ndarray of shape (G,)
            Task descriptor d* (from the task); zeroed here on known
            obstacle cells.

        Returns
        -------
        Terms
        """
        p = self._check_states(states)
        m, G = self.m, self.grid.size
        dstar = np.asarray(dstar, dtype=float)
        if dstar.shape != (G,):
            raise ConfigError(f"dstar: expected shape ({G},), got {dstar.shape}")
        dstar = np.where(self.on_obstacle, 0.0, dstar)
        D, parts = self.coverage(p)
        positions = p[:, :m]

        # obstacle descriptor function, eq. 8
        pairs, H, x, hs = self.barrier_sums(positions)
        d_obs = self.masks.T @ H if len(pairs) else np.zeros(G)

        e = dstar - D - d_obs
        f, fe = weight(e, self.g, self.weight.kind)
        w = fe * self.importance * self.grid.dV  # (G,)
        J_df = float(np.sum(f * self.importance) * self.grid.dV)

        u_task = np.zeros((len(self.descriptors), self.n))
        for i, (win, grad) in enumerate(parts):
            u_task[i] = w[win.index] @ grad

        u_obs, off = self.obstacle_velocity(positions, pairs, x, hs, lambda ks: self.masks[ks] @ w)
        u_ca, J_ca = self.collision_terms(positions)
        u = self.beta * (u_task + u_obs) + u_ca
        J = J_df + self.omega * J_ca
        return Terms(u_task, u_obs, u_ca, u, J_df, J_ca, J, e, D, d_obs, dstar, pairs,
                     obstacle_switched_off=off)

    def cost(self, states, dstar) -> float:
        """J at ``states`` (convenience for finite differences)."""
        return self.evaluate(states, dstar).J
