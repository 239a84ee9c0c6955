r"""The descriptor-function controller: eq. 10 (task + obstacle terms) and eq. 21
(collision avoidance), with the costs of eqs. 12-15 and 19.

Notation (single-integrator agents, state ``p_i = (position, heading)``,
``S`` selects the position, ``x_i = S p_i``):

* coverage ``D(q) = sum_i d_i(p_i, q)``;
* obstacle descriptor function (eq. 8)
  ``d_obs(q) = sum_k Q_obs^k(q) sum_i h(x_ik)``, ``x_ik = |x_i - c_i^k|``
  (``x_ik = 0`` when the agent is inside obstacle k), with the barrier h of
  eq. 9 (:func:`barrier`);
* error ``e = d* - D - d_obs``, ``d* = 0`` on known obstacle cells;
* ``J_df = sum_c f(e) sigma dV`` with the weight f of eqs. 12-15
  (:func:`weight`), ``f_e = df/de``;
* ``u_task_i = sum_c f_e dd_i/dp_i sigma dV`` and
  ``u_obs_i = sum_k S^T (x_i - c_i^k) h'(x_ik) / x_ik * sum_{c in Q_obs^k} f_e sigma dV``,
  so that ``u_task + u_obs = -dJ_df/dp`` (with c_i^k held fixed, which is the
  derivative of the distance to a set wherever the nearest point is unique);
* collision avoidance (eq. 21) ``u_ca_i = -2 alpha sum_{j != i} f'(x_ij)/x_ij S^T S (p_i - p_j)``
  with the potential f of eq. 20 (:func:`collision_potential`) and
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

The barrier shapes.  Eq. 9 fixes h = M for ``x <= r``, h = 0 with zero slope
for ``x >= R`` and a decreasing, unbounded-towards-r profile in between; we
use the avoidance function of Stipanovic et al.,
``h(x) = min(M, ((R^2 - x^2) / (x^2 - r^2))^2)`` on ``(r, R)``, which is C^1 at R
and reaches the cap M before r.  Eq. 20 mirrors it: repulsive on ``(r, R)``,
zero on ``[R, D]``, attractive ``min(M, ((x^2 - D^2) / (d^2 - x^2))^2)`` on
``(D, d)`` and M outside ``(r, d)``; the slope is zero wherever the cap holds.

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
from .errors import ConfigError, GainWarning, ParameterWarning
from .geometry.base import NearestPoints, ObstacleSet, empty_nearest

__all__ = [
    "CollisionTerm",
    "Controller",
    "ObstacleTerm",
    "Terms",
    "Weight",
    "barrier",
    "clip_levels",
    "collision_potential",
    "gain_matrix",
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
                f"collision: need 0 <= r < R <= D < d (eq. 20), got r={r:g}, R={R:g}, D={D:g}, d={d:g}"
            )
        if self.alpha is not None:
            object.__setattr__(self, "alpha", _finite("collision.alpha", self.alpha, positive=True))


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
def barrier(x, *, r, R, M):
    """Obstacle barrier of eq. (9) and its derivative.

    Parameters
    ----------
    x : ndarray of shape (K,)
        Distances from agents to obstacles.
    r, R : float
        Safety and influence distances, 0 <= r < R.
    M : float
        Value inside the safety distance, M > 0.

    Returns
    -------
    value, slope : ndarray of shape (K,)
        h(x) >= 0 and h'(x) <= 0; both are zero for x >= R, and the slope is
        zero wherever h is capped at M (x <= r and just outside it).

    Examples
    --------
    >>> value, slope = barrier(np.array([3.0, 9.0]), r=2.0, R=8.0, M=1e3)
    >>> bool(slope[0] < 0), float(value[1])
    (True, 0.0)
    """
    x = np.asarray(x, dtype=float)
    value = np.zeros_like(x)
    slope = np.zeros_like(x)
    value[x <= r] = M
    mid = (x > r) & (x < R)
    if np.any(mid):
        xm = x[mid]
        a = R * R - xm * xm
        b = xm * xm - r * r
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            q = a / b
            g = q * q
            gp = -4.0 * xm * q * (R * R - r * r) / (b * b)
        capped = ~(g < M)
        value[mid] = np.where(capped, M, g)
        slope[mid] = np.where(capped, 0.0, gp)
    return value, slope


#: the obstacle barrier of eq. 9 under the paper's name
h = barrier


def collision_potential(x, *, r, R, D, d, M):
    """Collision-avoidance potential f of eq. (20) and its derivative.

    Parameters
    ----------
    x : ndarray of shape (P,)
        Distances between agents.
    r, R, D, d : float
        ``0 <= r < R <= D < d``: repulsive on (r, R), flat zero on [R, D],
        attractive on (D, d).
    M : float
        Value outside (r, d), M > 0.

    Returns
    -------
    value, slope : ndarray of shape (P,)
        ``f' < 0`` on the repulsive band, ``> 0`` on the attractive band,
        zero wherever f is capped at M.

    Examples
    --------
    >>> v, s = collision_potential(np.array([0.5, 2.0, 6.0, 9.0]), r=0.3, R=1.0, D=4.0, d=8.0, M=100.0)
    >>> [bool(s[0] < 0), float(v[1]), bool(s[2] > 0), float(v[3])]
    [True, 0.0, True, 100.0]
    """
    x = np.asarray(x, dtype=float)
    value, slope = barrier(x, r=r, R=R, M=M)
    far = x >= d
    value[far] = M
    band = (x > D) & (x < d)
    if np.any(band):
        xb = x[band]
        a = xb * xb - D * D
        b = d * d - xb * xb
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            q = a / b
            g = q * q
            gp = 4.0 * xb * q * (d * d - D * D) / (b * b)
        capped = ~(g < M)
        value[band] = np.where(capped, M, g)
        slope[band] = np.where(capped, 0.0, gp)
    return value, slope


def clip_levels(kind: str, floor: float = 0.0) -> tuple[float, float]:
    """Clip level g of the weight ``kind`` (eqs. 12-15): ``(on free cells, on known obstacle cells)``.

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
                raise ConfigError(f"agents[{i}].descriptor: expected a Descriptor, got {type(d).__name__}")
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
                raise ConfigError(f"importance: need a number > 0 or a (G,) field >= 0 with G = {grid.size}")
            self.importance = imp
        self.window_tol = _finite("window_tol", window_tol, nonneg=True)
        self._radius = [d.support_radius(self.window_tol) for d in self.descriptors]
        self.gain_warning = None
        if collision is not None:
            self.alpha = collision.alpha if collision.alpha is not None else collision.omega * self.beta
            self.omega = collision.omega
            if not math.isclose(self.alpha, self.omega * self.beta, rel_tol=1e-12, abs_tol=0.0):
                _, eig = gain_matrix(self.alpha, self.beta, self.omega)
                self.gain_warning = (
                    f"collision.alpha = {self.alpha:g} differs from omega * beta = "
                    f"{self.omega * self.beta:g}: W-bar has eigenvalues {eig[0]:.4g}, {eig[1]:.4g}, "
                    "so it is indefinite and the Lyapunov argument of Section III does not cover "
                    "this run (see docs/theory.md)"
                )
                warnings.warn(self.gain_warning, GainWarning, stacklevel=2)
        else:
            self.alpha = 0.0
            self.omega = 0.0
        self.parameter_warning = None
        if obstacle is not None and weight.kind == "clipped" and obstacle.M >= weight.floor:
            self.parameter_warning = (
                f"controller.obstacle.M = {obstacle.M:g} >= controller.weight.floor = {weight.floor:g}: "
                "with the clipped weight the obstacle term switches itself off once the barrier "
                "exceeds floor - D near an agent, so u_obs does not hold agents off obstacles there "
                "(the safety guard still does); use M < floor or the quadratic weight "
                "(docs/theory.md, finding 2)"
            )
            warnings.warn(self.parameter_warning, ParameterWarning, stacklevel=2)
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
        on_obstacle = np.zeros(G, dtype=bool)
        if self.masks.shape[0]:
            on_obstacle[self.masks.indices] = True
        self.on_obstacle = on_obstacle
        self.free = ~on_obstacle
        g_free, g_obstacle = clip_levels(self.weight.kind, self.weight.floor)
        self.g = np.where(on_obstacle, g_obstacle, g_free)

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
        """The grid window of each agent (cells within its support radius), list of :class:`~descswarm_geo.grid.Window`."""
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
        hv, hs = barrier(x, r=ob.r, R=ob.R, M=ob.M)
        H = np.bincount(pairs.obstacle, weights=hv, minlength=H.shape[0])
        return pairs, H, x, hs

    def obstacle_velocity(self, positions, pairs, x, hs, mask_weights):
        """``u_obs (N, n)`` of eq. 10 from :meth:`barrier_sums`' pairs.

        ``mask_weights(ks)`` gives ``sum_{c in Q_obs^k} f_e sigma dV`` for the
        obstacles ``ks`` (only those with an active pair are asked for).
        """
        N, m = positions.shape[0], self.m
        u = np.zeros((N, self.n))
        if not len(pairs):
            return u
        active = (x > 0) & (hs != 0)
        if not np.any(active):
            return u
        ks = np.unique(pairs.obstacle[active]).astype(np.int64)
        wk = np.zeros(self.masks.shape[0])
        wk[ks] = mask_weights(ks)
        coef = np.where(active, hs / np.where(active, x, 1.0), 0.0) * wk[pairs.obstacle]
        vec = positions[pairs.agent] - pairs.point
        for a in range(m):
            u[:, a] = np.bincount(pairs.agent, weights=coef * vec[:, a], minlength=N)
        return u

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
        f, fp = collision_potential(x, r=c.r, R=c.R, D=c.D, d=c.d, M=c.M)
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

        u_obs = self.obstacle_velocity(positions, pairs, x, hs, lambda ks: self.masks[ks] @ w)
        u_ca, J_ca = self.collision_terms(positions)
        u = self.beta * (u_task + u_obs) + u_ca
        J = J_df + self.omega * J_ca
        return Terms(u_task, u_obs, u_ca, u, J_df, J_ca, J, e, D, d_obs, dstar, pairs)

    def cost(self, states, dstar) -> float:
        """J at ``states`` (convenience for finite differences)."""
        return self.evaluate(states, dstar).J
