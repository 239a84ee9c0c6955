"""Agent descriptor functions d_i(p_i, q) and their analytic gradients.

An agent's state is ``p = (position, heading)``: ``(x, y, theta)`` in 2-D and
``(x, y, z, psi)`` in 3-D (psi is the yaw; the heading direction is
``(cos psi, sin psi, 0)``).  ``S`` selects the position.  With
``delta = q - S p`` and ``rho = |delta|`` the descriptors are

* :class:`Gaussian`:   ``A exp(-rho^2 / (2 s^2))``
* :class:`Sigmoid`:    ``A sig(k (Rs - rho))``
* :class:`SigmoidFOV`: ``A sig(k (Rs - rho)) sig(k_t (phi/2 - alpha))`` (Fig. 1),
  with alpha the angle between ``delta`` and the heading direction.

``sig(z) = 1 / (1 + exp(-z))`` is evaluated without overflow
(:func:`scipy.special.expit`).  Gradients are with respect to the full state,
heading included (zero for the omnidirectional descriptors).  Where the angle
is not differentiable (alpha = 0 or pi, or rho = 0) the angular part uses the
zero subgradient.

Each descriptor also reports the radius beyond which its value stays below a
tolerance, so that it is evaluated only on a window of the grid around the
agent (:meth:`Descriptor.support_radius`), and the super-level set used by the
sensor model (:meth:`Descriptor.level_set`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from scipy.special import expit

from .errors import ConfigError

__all__ = [
    "KERNEL_PARAMS",
    "KIND_FOV",
    "KIND_GAUSSIAN",
    "KIND_SIGMOID",
    "Descriptor",
    "Gaussian",
    "LevelSet",
    "Sigmoid",
    "SigmoidFOV",
    "state_dim",
    "wrap_angle",
]

# The fast path's kernels (descswarm_geo._kernels) implement the formulas of three
# descriptor classes.  Each class declares the code of its formula (``kernel_kind``) and
# its parameters by name (``kernel_params``, the fields of KERNEL_PARAMS); the kernels
# read those fields.  numba freezes these codes into its cached machine code: never
# renumber them.
KIND_GAUSSIAN = 0
KIND_SIGMOID = 1
KIND_FOV = 2
#: one agent's kernel parameters, by name: peak A; Gaussian sigma^2 and 1 / sigma^2;
#: sigmoid range Rs and steepness k; field of view phi (radians) and angular steepness k_t
KERNEL_PARAMS = np.dtype(
    [
        ("peak", np.float64),
        ("sigma2", np.float64),
        ("inv_sigma2", np.float64),
        ("range", np.float64),
        ("steepness", np.float64),
        ("fov", np.float64),
        ("angular_steepness", np.float64),
    ],
    align=True,
)


def state_dim(m: int) -> int:
    """State size n for position dimension m (one heading angle)."""
    return m + 1


def wrap_angle(a):
    """Wrap angles to ``(-pi, pi]``."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + np.pi, 2 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def _positive(name, value):
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ConfigError(f"{name}: must be > 0, got {value}")
    return v


@dataclass(frozen=True)
class LevelSet:
    """The super-level set ``{q : d_i(p_i, q) >= tau}`` of a descriptor.

    Attributes
    ----------
    radius : float
        Range of the set from the agent (0 if the set is empty).
    half_angle : float
        Half opening angle in radians about the heading; ``pi`` means a full
        disk (2-D) or ball (3-D).
    """

    radius: float
    half_angle: float

    @property
    def empty(self) -> bool:
        return self.radius <= 0.0 or self.half_angle <= 0.0


class Descriptor(ABC):
    """An agent descriptor function d(p, q) with its gradient in p."""

    peak: float
    #: True when the value does not depend on the heading
    omnidirectional: bool = True
    #: code of the formula the fast kernels implement for this class (``KIND_*``), None when
    #: they implement none; a subclass inherits None unless it declares its own, since it
    #: may change the formula
    kernel_kind: int | None = None

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if "kernel_kind" not in cls.__dict__:
            cls.kernel_kind = None

    def kernel_params(self) -> dict:
        """The parameters the kernels read for this descriptor, by field of
        :data:`KERNEL_PARAMS`."""
        return {}

    @abstractmethod
    def value_grad(self, state, points):
        """Value and state gradient at ``points``.

        Parameters
        ----------
        state : ndarray of shape (n,)
            Agent state, position then heading.
        points : ndarray of shape (W, m)
            Evaluation points q.

        Returns
        -------
        value : ndarray of shape (W,)
        grad : ndarray of shape (W, n)
            d value / d state, heading column included.
        """

    def value(self, state, points):
        """Value only, ``(W,)``."""
        return self.value_grad(state, points)[0]

    @abstractmethod
    def support_radius(self, tol: float) -> float:
        """Distance beyond which value and gradient are below ``tol * peak``.

        ``tol = 0`` gives ``inf`` (evaluate on the whole grid).
        """

    @abstractmethod
    def level_set(self, tau: float) -> LevelSet:
        """Range and half-angle of ``{q : d(p, q) >= tau}`` (sensor model)."""

    @abstractmethod
    def to_dict(self) -> dict:
        """Parameters as written in a map file (angles in degrees)."""


def _delta(state, points):
    state = np.asarray(state, dtype=float)
    points = np.asarray(points, dtype=float)
    m = points.shape[1]
    delta = points - state[:m]
    rho = np.sqrt(np.einsum("ij,ij->i", delta, delta))
    return state, delta, rho, m


def _gaussian_support(tol: float) -> float:
    """Smallest x with ``exp(-x^2/2) <= tol`` and ``x exp(-x^2/2) <= tol`` beyond it.

    With ``x = rho / sigma``: the value is ``A exp(-x^2/2)`` and the gradient's
    norm ``(A / sigma) x exp(-x^2/2)``, which decreases for ``x >= 1``; so
    beyond ``sigma x`` the value is below ``tol * A`` and the gradient below
    ``tol * A / sigma``.  ``x exp(-x^2/2)`` never exceeds ``exp(-1/2)``, so for
    larger ``tol`` only the value bounds ``x``.
    """
    xv = math.sqrt(2.0 * math.log(1.0 / tol)) if tol < 1.0 else 0.0
    if tol >= math.exp(-0.5):
        return xv
    # root of g(x) = x^2/2 - ln x + ln tol on x >= 1 (g convex, decreasing then increasing):
    # Newton from the right of the root, where g > 0, converges monotonically from above
    x = xv + 1.0
    for _ in range(50):
        step = (0.5 * x * x - math.log(x) + math.log(tol)) / (x - 1.0 / x)
        x -= step
        if step < 1e-13 * x:
            break
    return max(xv, x * (1.0 + 1e-12))


@dataclass(frozen=True)
class Gaussian(Descriptor):
    """``A exp(-rho^2 / (2 sigma^2))``.

    Examples
    --------
    >>> d = Gaussian(peak=2.0, sigma=1.0)
    >>> v, g = d.value_grad(np.array([0.0, 0.0, 0.0]), np.array([[0.0, 0.0], [1.0, 0.0]]))
    >>> v.round(4).tolist(), g.shape
    ([2.0, 1.2131], (2, 3))
    """

    peak: float = 1.0
    sigma: float = 1.0
    kernel_kind = KIND_GAUSSIAN

    def __post_init__(self):
        object.__setattr__(self, "peak", _positive("peak", self.peak))
        object.__setattr__(self, "sigma", _positive("sigma", self.sigma))

    def kernel_params(self):
        s2 = self.sigma * self.sigma
        return {"peak": self.peak, "sigma2": s2, "inv_sigma2": 1.0 / s2}

    def value_grad(self, state, points):
        state, delta, rho, m = _delta(state, points)
        s2 = self.sigma**2
        v = self.peak * np.exp(-0.5 * rho**2 / s2)
        grad = np.zeros((points.shape[0], state.shape[0]))
        grad[:, :m] = (v / s2)[:, None] * delta
        return v, grad

    def support_radius(self, tol):
        if tol <= 0:
            return math.inf
        return self.sigma * _gaussian_support(tol)

    def level_set(self, tau):
        if tau >= self.peak:
            return LevelSet(0.0, math.pi)
        if tau <= 0:
            return LevelSet(math.inf, math.pi)
        return LevelSet(self.sigma * math.sqrt(2.0 * math.log(self.peak / tau)), math.pi)

    def to_dict(self):
        return {"type": "gaussian", "peak": self.peak, "sigma": self.sigma}


@dataclass(frozen=True)
class Sigmoid(Descriptor):
    """``A sig(k (Rs - rho))``: omnidirectional sensor with a sharp range."""

    peak: float = 1.0
    range: float = 1.0
    steepness: float = 5.0
    kernel_kind = KIND_SIGMOID

    def __post_init__(self):
        object.__setattr__(self, "peak", _positive("peak", self.peak))
        object.__setattr__(self, "range", _positive("range", self.range))
        object.__setattr__(self, "steepness", _positive("steepness", self.steepness))

    def kernel_params(self):
        return {"peak": self.peak, "range": self.range, "steepness": self.steepness}

    def _radial(self, rho):
        z = self.steepness * (self.range - rho)
        s = expit(z)
        # d s / d rho = -k s (1 - s), with 1 - s = expit(-z) (no cancellation)
        ds = -self.steepness * s * expit(-z)
        return s, ds

    def value_grad(self, state, points):
        state, delta, rho, m = _delta(state, points)
        s, ds = self._radial(rho)
        v = self.peak * s
        grad = np.zeros((points.shape[0], state.shape[0]))
        with np.errstate(invalid="ignore", divide="ignore"):
            unit = np.where(rho[:, None] > 0, delta / rho[:, None], 0.0)
        # d rho / d x = -delta / rho
        grad[:, :m] = (-self.peak * ds)[:, None] * unit
        return v, grad

    def support_radius(self, tol):
        if tol <= 0:
            return math.inf
        # for rho > Rs: sig(z) <= exp(z) and |ds| <= k exp(z)
        return self.range + math.log(max(1.0, self.steepness) / tol) / self.steepness

    def _radial_level(self, tau):
        """rho at which A sig(k(Rs - rho)) = tau (may be <= 0 when unreachable)."""
        if tau >= self.peak:
            return 0.0
        if tau <= 0:
            return math.inf
        ratio = tau / self.peak
        return self.range - math.log(ratio / (1.0 - ratio)) / self.steepness

    def level_set(self, tau):
        return LevelSet(max(0.0, self._radial_level(tau)), math.pi)

    def to_dict(self):
        return {
            "type": "sigmoid",
            "peak": self.peak,
            "range": self.range,
            "steepness": self.steepness,
        }


@dataclass(frozen=True)
class SigmoidFOV(Sigmoid):
    """``A sig(k (Rs - rho)) sig(k_t (phi/2 - alpha))``: sigmoid with field of view (Fig. 1).

    ``fov`` = phi in radians, ``angular_steepness`` = k_t.  In 2-D
    ``alpha = |wrap(atan2(delta_y, delta_x) - theta)|``; in 3-D alpha is the
    angle between ``delta`` and ``(cos psi, sin psi, 0)``.

    At ``rho = 0`` the angle is undefined; we take alpha = 0 there, so the
    value at the agent's own position is ``A sig(k Rs) sig(k_t phi / 2)``
    and the function is discontinuous at that single point.  Near it the
    angular part of the gradient grows like ``1 / rho`` (the direction to a
    cell turns fast as the agent passes it), so a cell centre a few
    millimetres from the agent gives a large, short-lived kick to
    ``u_task``; it is the true gradient of the discretised cost, and the
    safety guard bounds its effect on the trajectory.
    """

    fov: float = math.pi / 2
    angular_steepness: float = 8.0
    omnidirectional = False
    kernel_kind = KIND_FOV

    def __post_init__(self):
        super().__post_init__()
        fov = float(self.fov)
        if not (math.isfinite(fov) and 0 < fov <= 2 * math.pi):
            raise ConfigError(
                f"fov: must be in (0, 360] degrees, got {math.degrees(fov):g} degrees"
            )
        object.__setattr__(self, "fov", fov)
        object.__setattr__(
            self, "angular_steepness", _positive("angular_steepness", self.angular_steepness)
        )

    def kernel_params(self):
        return dict(super().kernel_params(), fov=self.fov, angular_steepness=self.angular_steepness)

    def value_grad(self, state, points):
        state, delta, rho, m = _delta(state, points)
        n = state.shape[0]
        s, ds = self._radial(rho)
        kt = self.angular_steepness
        pos = rho > 0
        safe_rho = np.where(pos, rho, 1.0)
        heading = state[m]
        # columns one at a time (no (P, m) temporaries): the same operations in the same order
        cols = [delta[:, a] for a in range(m)]
        if m == 2:
            beta = wrap_angle(np.arctan2(cols[1], cols[0]) - heading)
            alpha = np.abs(beta)
            sgn = np.sign(beta)
            sgn[(alpha >= np.pi) | ~pos] = 0.0
            # d atan2(delta)/d x = (delta_y, -delta_x) / rho^2 ; d atan2/d theta = 0
            rho2 = safe_rho**2
            dalpha_dx = [sgn * cols[1] / rho2, sgn * -cols[0] / rho2]
            dalpha_dh = -sgn
        else:
            hdir = np.array([math.cos(heading), math.sin(heading), 0.0])
            hder = np.array([-math.sin(heading), math.cos(heading), 0.0])
            c = np.clip(delta @ hdir / safe_rho, -1.0, 1.0)
            alpha = np.where(pos, np.arccos(c), 0.0)
            sin_a = np.sqrt(np.maximum(0.0, 1.0 - c * c))
            ok = pos & (sin_a > 1e-12)
            inv = np.where(ok, 1.0 / np.where(ok, sin_a, 1.0), 0.0)
            # alpha = arccos(delta.h / rho); d delta / d x = -I
            cr = c / safe_rho**2
            dalpha_dx = [inv * (hdir[a] / safe_rho - cr * cols[a]) for a in range(3)]
            dalpha_dh = -inv * (delta @ hder) / safe_rho
        za = kt * (0.5 * self.fov - alpha)
        sa = expit(za)
        dsa_dalpha = -kt * sa * expit(-za)
        v = self.peak * s * sa
        radial = -ds * sa
        angular = s * dsa_dalpha
        grad = np.empty((points.shape[0], n))
        with np.errstate(invalid="ignore", divide="ignore"):
            for a in range(m):
                unit = np.where(pos, cols[a] / safe_rho, 0.0)
                grad[:, a] = self.peak * (radial * unit + angular * dalpha_dx[a])
        grad[:, m] = self.peak * s * dsa_dalpha * dalpha_dh
        return v, grad

    def level_set(self, tau):
        """Sector approximation of the level set.

        The exact set ``{s(rho) sa(alpha) >= tau / A}`` is not a sector: its
        range shrinks towards the edges of the field of view.  We return the
        sector bounded by the on-axis range (alpha = 0: ``s(rho) sa(0) = tau/A``)
        and the half-angle at rho = 0 where the radial factor is largest
        (``s(0) sa(alpha) = tau/A``), i.e. the smallest sector that contains
        the set.
        """
        if tau <= 0:
            return LevelSet(math.inf, math.pi)
        s0 = float(expit(self.steepness * self.range))
        sa0 = float(expit(self.angular_steepness * 0.5 * self.fov))
        a = self.peak
        if tau >= a * s0 * sa0:
            return LevelSet(0.0, 0.0)
        # on-axis range: s(rho) = tau / (A sa0)
        ratio = tau / (a * sa0)
        radius = self.range - math.log(ratio / (1.0 - ratio)) / self.steepness
        # half-angle at rho = 0: sa(alpha) = tau / (A s0)
        ratio_a = tau / (a * s0)
        half = 0.5 * self.fov - math.log(ratio_a / (1.0 - ratio_a)) / self.angular_steepness
        return LevelSet(max(0.0, radius), float(min(math.pi, max(0.0, half))))

    def to_dict(self):
        d = super().to_dict()
        d.update(
            type="sigmoid_fov",
            fov_deg=math.degrees(self.fov),
            angular_steepness=self.angular_steepness,
        )
        return d
