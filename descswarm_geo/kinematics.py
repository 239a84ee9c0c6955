"""Robot kinematics: how each agent follows the descriptor-function command.

The controller (eqs. 10 and 21) gives every agent a command ``u = (u_xy, [u_z], u_theta)``,
the velocity of the paper's single integrator ``p' = u``.  This layer turns it into
the motion of the agent's own model, per agent:

* :class:`SingleIntegrator` -- ``p' = u`` (the paper's model, the default);
* :class:`Unicycle` -- ``x' = v cos(theta)``, ``y' = v sin(theta)``, ``theta' = omega``
  (in 3-D in the horizontal plane, with the yaw psi as theta, and ``z' = v_z`` a
  speed-limited single integrator).  The command is mapped by the near-identity
  (look-ahead point) diffeomorphism of :func:`unicycle_command` and the step is the
  exact arc of :func:`arc` (``docs/theory.md``, "Robot kinematics").

:class:`Kinematics` applies the models of a swarm; the runner
(:mod:`descswarm_geo.simulation`) calls it between the controller and the safety guard.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .descriptors import wrap_angle
from .errors import ConfigError

__all__ = [
    "Kinematics",
    "SingleIntegrator",
    "Unicycle",
    "arc",
    "arc_displacement",
    "sinc",
    "unicycle_command",
]


@dataclass(frozen=True)
class SingleIntegrator:
    """The paper's model ``p' = u``: the agent moves with the command itself."""

    kind: ClassVar[str] = "single_integrator"


def _positive(where, value):
    if isinstance(value, bool) or not (math.isfinite(float(value)) and float(value) > 0):
        raise ConfigError(f"{where}: must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class Unicycle:
    """A unicycle (differential-drive) agent: no sideways motion, bounded speeds.

    Parameters
    ----------
    v_max : float
        Largest forward (and, with ``reverse``, backward) speed, > 0.
    omega_max : float
        Largest turn rate in rad per unit time, > 0.
    lookahead : float
        Distance l > 0 of the look-ahead point ahead of the agent whose velocity the
        mapping makes equal to the command (``docs/theory.md``).
    reverse : bool
        True: ``v`` in ``[-v_max, v_max]``; False: ``v`` in ``[0, v_max]``.
    vz_max : float or None
        3-D only: the limit of the vertical speed ``|v_z|``, > 0 (None in 2-D).
    """

    v_max: float
    omega_max: float
    lookahead: float
    reverse: bool = True
    vz_max: float | None = None

    kind: ClassVar[str] = "unicycle"

    def __post_init__(self):
        for name in ("v_max", "omega_max", "lookahead"):
            _positive(f"kinematics.unicycle.{name}", getattr(self, name))
        if self.vz_max is not None:
            _positive("kinematics.unicycle.vz_max", self.vz_max)
        if not isinstance(self.reverse, bool):
            raise ConfigError(
                f"kinematics.unicycle.reverse: expected true or false, got {self.reverse!r}"
            )


# ------------------------------------------------------------------ formulas
def sinc(a):
    """``sin(a) / a`` with its limit 1 at 0, accurate to rounding for every ``a``.

    Below ``|a| = 1e-4`` the Taylor series ``1 - a^2/6 + a^4/120`` (its next term is
    below 2e-22) replaces the quotient.

    Examples
    --------
    >>> float(sinc(np.array(0.0))), round(float(sinc(np.array(np.pi / 2))), 5)
    (1.0, 0.63662)
    """
    a = np.asarray(a, dtype=float)
    small = np.abs(a) < 1e-4
    safe = np.where(small, 1.0, a)
    a2 = a * a
    return np.where(small, 1.0 - a2 / 6.0 + a2 * a2 / 120.0, np.sin(safe) / safe)


def unicycle_command(theta, u_xy, u_theta, *, lookahead, v_max, omega_max, reverse=True):
    """The unicycle's speeds for a single-integrator command: the look-ahead mapping.

    With ``e = (cos theta, sin theta)`` and ``n = (-sin theta, cos theta)``,

        v = e . u_xy,        omega = (n . u_xy) / l + u_theta,

    then ``v`` clipped to ``[-v_max, v_max]`` (``[0, v_max]`` without ``reverse``) and
    ``omega`` to ``[-omega_max, omega_max]``.  Unclipped, the point ``p + l e`` moves with
    ``u_xy + l u_theta n``: it follows the command (``docs/theory.md``).

    Parameters
    ----------
    theta : ndarray of shape (K,)
        Headings (radians).
    u_xy : ndarray of shape (K, 2)
        Horizontal part of the command.
    u_theta : ndarray of shape (K,)
        Heading part of the command (zero for omnidirectional descriptors).
    lookahead, v_max, omega_max : float or ndarray of shape (K,)
        l > 0 and the limits, > 0.
    reverse : bool or ndarray of shape (K,) of bool
        Whether ``v`` may be negative.

    Returns
    -------
    v, omega : ndarray of shape (K,)

    Examples
    --------
    >>> v, w = unicycle_command(np.array([0.0]), np.array([[3.0, 1.0]]), np.array([0.0]),
    ...                         lookahead=0.5, v_max=2.0, omega_max=1.5)
    >>> float(v[0]), float(w[0])
    (2.0, 1.5)
    """
    theta = np.asarray(theta, dtype=float)
    u_xy = np.asarray(u_xy, dtype=float).reshape(-1, 2)
    c, s = np.cos(theta), np.sin(theta)
    v = c * u_xy[:, 0] + s * u_xy[:, 1]
    omega = (c * u_xy[:, 1] - s * u_xy[:, 0]) / lookahead + np.asarray(u_theta, dtype=float)
    v_max = np.broadcast_to(np.asarray(v_max, dtype=float), v.shape)
    lo = np.where(np.asarray(reverse, dtype=bool), -v_max, 0.0)
    v = np.clip(v, lo, v_max)
    omega = np.clip(omega, -np.asarray(omega_max, dtype=float), omega_max)
    return v, omega


def arc_displacement(theta, v, omega, tau):
    """Displacement ``(dx, dy)`` of a unicycle after time ``tau`` at constant ``v`` and ``omega``.

    The exact solution of ``x' = v cos(theta)``, ``y' = v sin(theta)``, ``theta' = omega``:
    with ``a = omega tau / 2``,

        (dx, dy) = v tau sinc(a) (cos(theta + a), sin(theta + a)),

    the chord of the circular arc (a straight segment when ``omega = 0``), written with
    :func:`sinc` so that it stays accurate as ``omega tau`` goes to 0.

    Parameters
    ----------
    theta, v, omega : ndarray of shape (K,)
        Start headings and the constant speeds.
    tau : float or ndarray of shape (K,)
        Durations.

    Returns
    -------
    ndarray of shape (K, 2)

    Examples
    --------
    >>> d = arc_displacement(np.array([0.0]), np.array([1.0]), np.array([np.pi]), 1.0)
    >>> np.round(d, 5).tolist()  # half a circle of radius 1 / pi: the diameter 2 / pi
    [[0.0, 0.63662]]
    """
    theta = np.asarray(theta, dtype=float)
    a = np.asarray(omega, dtype=float) * tau / 2.0
    length = np.asarray(v, dtype=float) * tau * sinc(a)
    mid = theta + a
    return np.stack([length * np.cos(mid), length * np.sin(mid)], axis=-1)


def arc(states, v, omega, tau, *, vz=None):
    """Unicycle states after time ``tau`` at constant speeds: the exact step.

    Parameters
    ----------
    states : ndarray of shape (K, n)
        ``(x, y, theta)`` in 2-D or ``(x, y, z, psi)`` in 3-D (n = 4).
    v, omega : ndarray of shape (K,)
    tau : float or ndarray of shape (K,)
    vz : ndarray of shape (K,), optional
        Vertical speeds (3-D); z moves by ``vz tau``.

    Returns
    -------
    ndarray of shape (K, n)
        The new states, headings wrapped to (-pi, pi].

    Examples
    --------
    >>> arc(np.array([[0.0, 0.0, 0.0]]), np.array([1.0]), np.array([0.0]), 2.0).tolist()
    [[2.0, 0.0, 0.0]]
    """
    states = np.asarray(states, dtype=float)
    h = states.shape[1] - 1
    out = states.copy()
    theta = states[:, h]
    out[:, :2] += arc_displacement(theta, v, omega, tau)
    if h == 3:
        out[:, 2] += (np.zeros_like(theta) if vz is None else np.asarray(vz, dtype=float)) * tau
    out[:, h] = wrap_angle(theta + np.asarray(omega, dtype=float) * tau)
    return out


# ------------------------------------------------------------------ the swarm
class Kinematics:
    """The kinematic models of a swarm, applied between the controller and the guard.

    Parameters
    ----------
    models : sequence of SingleIntegrator or Unicycle, length N, or None
        One model per agent; None: every agent a single integrator.
    dim : int
        Position dimension m (2 or 3).
    n_agents : int
        N (used when ``models`` is None).

    Notes
    -----
    The runner works with the velocity ``u`` (N, n) of each agent at its current state
    and, for unicycle agents, their body speeds ``body`` (N, 3) = ``(v, omega, v_z)``
    (NaN rows for the other agents; ``v_z`` is 0 in 2-D).  A unicycle agent's ``u`` is
    ``(v cos theta, v sin theta, [v_z], omega)``: its instantaneous velocity, never
    sideways.  Single-integrator rows pass through unchanged, bit for bit.
    """

    def __init__(self, models, dim, n_agents=None):
        self.dim = int(dim)
        if models is None:
            models = (SingleIntegrator(),) * int(n_agents or 0)
        self.models = tuple(models)
        uni = [i for i, mdl in enumerate(self.models) if isinstance(mdl, Unicycle)]
        self.unicycle = np.array(uni, dtype=np.int64)
        chosen = [self.models[i] for i in uni]
        self._lookahead = np.array([mdl.lookahead for mdl in chosen], dtype=float)
        self._v_max = np.array([mdl.v_max for mdl in chosen], dtype=float)
        self._omega_max = np.array([mdl.omega_max for mdl in chosen], dtype=float)
        self._reverse = np.array([mdl.reverse for mdl in chosen], dtype=bool)
        if self.dim == 3:
            missing = [i for i, mdl in zip(uni, chosen) if mdl.vz_max is None]
            if missing:
                raise ConfigError(
                    f"agents {missing}: a 3-D unicycle needs kinematics.unicycle.vz_max"
                )
        self._vz_max = np.array(
            [math.inf if mdl.vz_max is None else mdl.vz_max for mdl in chosen], dtype=float
        )

    @property
    def any_unicycle(self) -> bool:
        """True when some agent is a unicycle (only then are ``v`` and ``omega`` recorded)."""
        return self.unicycle.size > 0

    def _world(self, theta, body):
        """A unicycle's velocity ``u`` rows from its state's heading and ``(v, omega, v_z)``."""
        m = self.dim
        rows = np.zeros((theta.shape[0], m + 1))
        rows[:, 0] = body[:, 0] * np.cos(theta)
        rows[:, 1] = body[:, 0] * np.sin(theta)
        if m == 3:
            rows[:, 2] = body[:, 2]
        rows[:, m] = body[:, 1]
        return rows

    def apply(self, states, u):
        """The velocity each agent's model makes of the command ``u`` at ``states``.

        Parameters
        ----------
        states : ndarray of shape (N, n)
        u : ndarray of shape (N, n)
            The command (after the speed cap).

        Returns
        -------
        u : ndarray of shape (N, n)
            ``u`` itself when no agent is a unicycle, else a copy with the unicycle rows
            replaced by their velocity.
        body : ndarray of shape (N, 3) or None
            ``(v, omega, v_z)`` of the unicycle agents, NaN for the others; None when
            no agent is a unicycle.
        """
        if not self.any_unicycle:
            return u, None
        m = self.dim
        idx = self.unicycle
        theta = states[idx, m]
        v, omega = unicycle_command(
            theta,
            u[idx, :2],
            u[idx, m],
            lookahead=self._lookahead,
            v_max=self._v_max,
            omega_max=self._omega_max,
            reverse=self._reverse,
        )
        body = np.full((u.shape[0], 3), np.nan)
        body[idx, 0] = v
        body[idx, 1] = omega
        body[idx, 2] = np.clip(u[idx, 2], -self._vz_max, self._vz_max) if m == 3 else 0.0
        out = u.copy()
        out[idx] = self._world(theta, body[idx])
        return out, body

    def body_of(self, states, u):
        """``(v, omega, v_z)`` of the unicycle agents read from a velocity ``u`` (None if none).

        For a ``u`` that did not come from :meth:`apply` (a caller's own): a unicycle
        takes the component of ``u_xy`` along its heading as ``v`` and ``u_theta`` as
        ``omega``, without limits; the sideways part is dropped.
        """
        if not self.any_unicycle:
            return None
        m = self.dim
        idx = self.unicycle
        theta = states[idx, m]
        body = np.full((u.shape[0], 3), np.nan)
        body[idx, 0] = np.cos(theta) * u[idx, 0] + np.sin(theta) * u[idx, 1]
        body[idx, 1] = u[idx, m]
        body[idx, 2] = u[idx, 2] if m == 3 else 0.0
        return body

    def mover(self, states, u, body, dt):
        """Where the agents are after a fraction of the step: ``move(idx, frac) -> (K, m)``.

        A single integrator moves to ``x + dt frac u`` (the straight step shortened); a
        unicycle to the point of its arc after ``frac dt`` (the arc shortened, the same
        v / omega ratio), computed as :meth:`advance` computes the step with ``body``
        scaled by ``frac``, so the two agree bit for bit.
        """
        m = self.dim
        base = states[:, :m]
        if not self.any_unicycle:
            return lambda idx, frac: base[idx] + dt * frac[:, None] * u[idx, :m]
        is_uni = np.zeros(u.shape[0], dtype=bool)
        is_uni[self.unicycle] = True

        def move(idx, frac):
            out = base[idx] + dt * frac[:, None] * u[idx, :m]
            sel = is_uni[idx]
            if np.any(sel):
                j, f = idx[sel], frac[sel]
                scaled = body[j] * f[:, None]
                out[sel] = arc(states[j], scaled[:, 0], scaled[:, 1], dt, vz=scaled[:, 2])[:, :m]
            return out

        return move

    def shorten(self, u, body, scale):
        """The velocity after the guard scaled each agent's step by ``scale``.

        ``u`` is the guard's output (position part already scaled); a unicycle's turn
        rate (heading column) is scaled too, and its body speeds in ``body`` are scaled
        in place: the same arc, shortened.
        """
        if body is None:
            return u
        idx = self.unicycle
        body[idx] *= scale[idx, None]
        u[idx, self.dim] *= scale[idx]
        return u

    def advance(self, new, states, body, dt):
        """Overwrite the unicycle rows of ``new`` (the Euler step) with their exact arcs."""
        if body is None:
            return new
        idx = self.unicycle
        b = body[idx]
        new[idx] = arc(states[idx], b[:, 0], b[:, 1], dt, vz=b[:, 2])
        return new
