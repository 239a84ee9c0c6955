"""Task descriptor functions d*(t, q): static, effective and dynamic coverage.

A task is a frozen parameter object; its evolving part (the accumulated
coverage Z of eq. 7) is a separate array that the simulation carries and
advances with the same explicit Euler step as the agents:

* :class:`StaticTask`: ``d* = demand``, time invariant.
* :class:`EffectiveTask` (eq. 7): ``Z(0) = 0``, ``Z(t + dt) = Z(t) + dt D``,
  ``d* = max(0, demand - Z)``.
* :class:`DynamicTask` (persistent coverage): ``Z(t + dt) = Z(t) + dt (D - lambda Z)``,
  ``d* = max(0, demand - Z)``, ``decay = lambda >= 0``.

``demand`` is a number or a per-cell field ``(G,)``.  The controller zeroes d*
on the cells of known obstacles (the paper's "area of no interest"), so tasks
need not know about obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

__all__ = ["DynamicTask", "EffectiveTask", "StaticTask", "Task", "make_task"]


def _demand(demand):
    if np.isscalar(demand):
        v = float(demand)
        if not (math.isfinite(v) and v >= 0):
            raise ConfigError(f"demand: must be a finite number >= 0, got {demand}")
        return v
    arr = np.asarray(demand, dtype=float)
    if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ConfigError("demand: a per-cell field must be a finite (G,) array >= 0")
    return arr


@dataclass(frozen=True, eq=False)
class Task:
    """Base class: ``demand`` is a number or a ``(G,)`` field."""

    demand: object = 1.0
    kind = "task"
    #: True when d* depends on an accumulated coverage state
    stateful = False

    def __post_init__(self):
        object.__setattr__(self, "demand", _demand(self.demand))

    def demand_field(self, grid) -> np.ndarray:
        """The demand as a ``(G,)`` field on ``grid``."""
        if np.isscalar(self.demand):
            return np.full(grid.size, float(self.demand))
        if self.demand.shape[0] != grid.size:
            raise ConfigError(
                f"demand: field has {self.demand.shape[0]} cells, the grid has {grid.size}"
            )
        return self.demand

    def initial_state(self, grid):
        """The task state at t = 0: ``Z = 0`` ``(G,)``, or None if stateless."""
        return np.zeros(grid.size) if self.stateful else None

    def target(self, grid, state) -> np.ndarray:
        """d* on the grid, ``(G,)``, before obstacle cells are zeroed."""
        demand = self.demand_field(grid)
        if state is None:
            return demand
        return np.maximum(0.0, demand - state)

    def advance(self, state, coverage, dt):
        """Task state after one explicit Euler step, given ``D`` ``(G,)``."""
        return state

    def to_dict(self) -> dict:
        d = {"type": self.kind}
        d["demand"] = float(self.demand) if np.isscalar(self.demand) else "field"
        return d


@dataclass(frozen=True, eq=False)
class StaticTask(Task):
    """Static coverage: ``d*(q) = demand``."""

    kind = "static"


@dataclass(frozen=True, eq=False)
class EffectiveTask(Task):
    """Effective coverage (eq. 7): ``Z' = D``, ``d* = max(0, demand - Z)``.

    Examples
    --------
    >>> from descswarm_geo import Grid
    >>> g = Grid.from_bounds([[0, 0], [1, 1]], 0.5)
    >>> t = EffectiveTask(demand=1.0)
    >>> z = t.advance(t.initial_state(g), np.full(g.size, 2.0), 0.25)
    >>> t.target(g, z).tolist()
    [0.5, 0.5, 0.5, 0.5]
    """

    kind = "effective"
    stateful = True

    def advance(self, state, coverage, dt):
        return state + dt * coverage


@dataclass(frozen=True, eq=False)
class DynamicTask(Task):
    """Persistent coverage: ``Z' = D - decay Z``, ``d* = max(0, demand - Z)``."""

    decay: float = 0.0
    kind = "dynamic"
    stateful = True

    def __post_init__(self):
        super().__post_init__()
        lam = float(self.decay)
        if not (math.isfinite(lam) and lam >= 0):
            raise ConfigError(f"decay: must be >= 0, got {self.decay}")
        object.__setattr__(self, "decay", lam)

    def advance(self, state, coverage, dt):
        return state + dt * (coverage - self.decay * state)

    def to_dict(self):
        d = super().to_dict()
        d["decay"] = self.decay
        return d


_KINDS = {"static": StaticTask, "effective": EffectiveTask, "dynamic": DynamicTask}


def make_task(kind: str, **params) -> Task:
    """Build a task by name (``static``, ``effective`` or ``dynamic``)."""
    try:
        cls = _KINDS[kind]
    except KeyError:
        raise ConfigError(f"task type: must be one of {sorted(_KINDS)}, got {kind!r}") from None
    if cls is not DynamicTask and "decay" in params:
        raise ConfigError(f"decay: only the dynamic task has a decay, not {kind!r}")
    return cls(**params)
