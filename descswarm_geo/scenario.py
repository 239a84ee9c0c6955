"""A mission, fully built: the grid, the true obstacles, the swarm, the task and
every parameter, as :func:`descswarm_geo.mapfile.load_map` makes it from a map
file (or as a user builds it in Python).

The scenario holds objects, not file text; ``resolved`` keeps the checked map
(:mod:`descswarm_geo.spec`) with every default filled in, which is what
``resolved.yaml`` records.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .controller import CollisionTerm, Controller, ObstacleTerm, Weight
from .errors import ConfigError

__all__ = ["Scenario", "Sensing", "SimulationSettings", "StopWhen"]


@dataclass(frozen=True)
class StopWhen:
    """Early-stop rules.

    ``cost_below``: stop once J < value.  ``speed_below``: stop once every
    agent's position speed stays below the value for ``patience`` steps.
    """

    cost_below: float | None = None
    speed_below: float | None = None
    patience: int = 20


@dataclass(frozen=True)
class SimulationSettings:
    """Explicit Euler integration of the single-integrator swarm.

    ``max_speed`` caps the norm of the position part of each agent's velocity;
    ``guard`` enables the safety guard of :mod:`descswarm_geo.simulation`;
    ``evaluation`` chooses how the controller is evaluated: ``"fast"`` (the numba
    kernels on the agents' windows, compiled once per machine), ``"exact"`` (the NumPy
    reference on the same cells, nothing to compile) or ``"auto"`` (the exact path
    for small missions, :func:`choose_evaluation`).
    """

    dt: float = 0.01
    steps: int = 2000
    max_speed: float | None = None
    guard: bool = True
    stop_when: StopWhen = field(default_factory=StopWhen)
    #: speed under which all agents count as still for deadlock detection
    #: (None: 1e-3 times the largest speed seen so far)
    deadlock_speed: float | None = None
    evaluation: str = "auto"

    def __post_init__(self):
        if self.evaluation not in EVALUATIONS:
            raise ConfigError(
                f"simulation.evaluation: expected one of {', '.join(EVALUATIONS)}, "
                f"got {self.evaluation!r}"
            )
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ConfigError(f"simulation.dt: must be > 0, got {self.dt}")
        if int(self.steps) != self.steps or self.steps < 0:
            raise ConfigError(f"simulation.steps: must be an integer >= 0, got {self.steps}")
        if self.max_speed is not None and not self.max_speed > 0:
            raise ConfigError(f"simulation.max_speed: must be > 0 or null, got {self.max_speed}")


#: the values of ``simulation.evaluation``
EVALUATIONS = ("auto", "fast", "exact")

#: agent-cell steps (steps times the cells of all the agents' windows, :func:`window_cells`)
#: up to which ``evaluation: auto`` takes the exact path.  The exact path costs about 0.25 us
#: per agent-cell step (shipped maps, 2 cores), so such a mission runs in about 5 s with
#: nothing to compile; the fast path would first compile its kernels (about a minute, once
#: per machine) or load them (about 1 s per process) to save at most about 3 s of it
#: (docs/fast-path.md, "Which path a mission takes").
AUTO_EXACT_WORK = 2e7


def window_cells(scenario) -> int:
    """Cells the controller visits per step: the agents' windows (balls of each descriptor's
    support radius, volume / dV each, at most the grid); the step cost grows with it, as
    (support radius / resolution)^dim per agent (docs/fast-path.md, "fine maps")."""
    import inspect

    tol = inspect.signature(Controller).parameters["window_tol"].default
    g = scenario.grid
    total = 0.0
    for d in scenario.descriptors:
        r = d.support_radius(tol)
        ball = math.pi * r * r if g.dim == 2 else 4.0 / 3.0 * math.pi * r**3
        total += min(float(g.size), ball / float(g.dV))
    return round(total)


def choose_evaluation(scenario) -> str:
    """``"fast"`` or ``"exact"``: ``simulation.evaluation``, with ``"auto"`` resolved by the
    mission's size alone (so a mission always takes the same path, whatever numba's cache
    holds): exact when ``steps * window_cells <= AUTO_EXACT_WORK``."""
    mode = scenario.simulation.evaluation
    if mode != "auto":
        return mode
    work = scenario.simulation.steps * window_cells(scenario)
    return "exact" if work <= AUTO_EXACT_WORK else "fast"


@dataclass(frozen=True)
class Sensing:
    """Sensor model (Section II-E): obstacles become known when seen.

    ``threshold`` is tau of the super-level set ``{d_i >= tau}``; ``known``
    gives per obstacle whether it is known at the start.
    """

    detection: bool = False
    threshold: float = 0.5
    occlusion: bool = False


@dataclass(eq=False)
class Scenario:
    """Everything a :class:`~descswarm_geo.simulation.Simulation` needs.

    Attributes
    ----------
    grid : Grid
    obstacles : ObstacleSet
        The true obstacles (all of them, known or not).
    descriptors : list of Descriptor, length N
    initial_states : ndarray of shape (N, n)
    task : Task
    beta : float
    weight : Weight
    obstacle_term : ObstacleTerm or None
    collision_term : CollisionTerm or None
    importance : float or ndarray of shape (G,)
    sensing : Sensing
    known : ndarray of shape (K,), bool
        Which obstacles are known at t = 0.
    simulation : SimulationSettings
    name : str
    source : str or None
        The map file it came from.
    resolved : dict
        The map with every default filled in.
    area : CoverageArea or None
        Where coverage is wanted (an object with ``contains(points) -> (P,) bool``,
        :class:`~descswarm_geo.area.CoverageArea`); None: the whole domain.  The
        task's demand is set to 0 on the cells outside it, so d* is 0 there.
    area_mask : ndarray of shape (G,), bool, or None
        The cells whose centre lies in ``area`` (set from it; None without one).
    kinematics : sequence of SingleIntegrator or Unicycle, length N, or None
        Each agent's model (:mod:`descswarm_geo.kinematics`); None: all single
        integrators, the paper's model.
    motion : sequence of Motion or None, length K, or None
        The pose law of each obstacle (:mod:`descswarm_geo.geometry.motion`; None
        for a static one); None: no obstacle moves.  ``obstacles`` is then the
        geometry at the map pose, and the simulation moves it
        (:class:`~descswarm_geo.geometry.moving.MovingObstacles`).
    """

    grid: object
    obstacles: object
    descriptors: list
    initial_states: np.ndarray
    task: object
    beta: float = 1.0
    weight: Weight = field(default_factory=Weight)
    obstacle_term: ObstacleTerm | None = None
    collision_term: CollisionTerm | None = None
    importance: object = 1.0
    sensing: Sensing = field(default_factory=Sensing)
    known: np.ndarray | None = None
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    name: str = "mission"
    source: str | None = None
    resolved: dict = field(default_factory=dict)
    area: object = None
    area_mask: np.ndarray | None = field(default=None, init=False, repr=False)
    kinematics: tuple | None = None
    motion: tuple | None = None

    def __post_init__(self):
        from .budget import check, grid_bytes

        # a scenario built in Python gets the map loader's first check: fields that cannot fit
        check("scenario", {f"grid fields of {self.grid.size:,} cells": grid_bytes(self.grid.size)},
              advice="coarsen the grid")
        self.initial_states = np.asarray(self.initial_states, dtype=float)
        N = len(self.descriptors)
        n = self.grid.dim + 1
        if self.initial_states.shape != (N, n):
            raise ConfigError(
                f"initial_states: expected ({N}, {n}) for {N} agents in {self.grid.dim}-D, "
                f"got {self.initial_states.shape}"
            )
        if self.kinematics is not None:
            self.kinematics = tuple(self.kinematics)
            if len(self.kinematics) != N:
                raise ConfigError(
                    f"kinematics: expected one model per agent ({N}), got {len(self.kinematics)}"
                )
        K = len(self.obstacles) if self.obstacles is not None else 0
        if self.known is None:
            self.known = np.full(K, not self.sensing.detection)
        self.known = np.asarray(self.known, dtype=bool)
        if self.known.shape != (K,):
            raise ConfigError(f"known: expected {K} flags, got {self.known.shape}")
        if self.motion is not None:
            self.motion = tuple(self.motion)
            if len(self.motion) != K:
                raise ConfigError(f"motion: expected {K} entries (one per obstacle), "
                                  f"got {len(self.motion)}")
            if all(law is None for law in self.motion):
                self.motion = None
        if self.area is not None:
            mask = np.asarray(self.area.contains(self.grid.centres()), dtype=bool)
            if mask.shape != (self.grid.size,):
                raise ConfigError(f"area: expected {self.grid.size} flags, got {mask.shape}")
            self.area_mask = mask
            if not mask.all():  # d* = 0 outside the area, for every kind of task
                demand = np.where(mask, self.task.demand_field(self.grid), 0.0)
                self.task = dataclasses.replace(self.task, demand=demand)

    @property
    def dim(self) -> int:
        return self.grid.dim

    @property
    def moving(self) -> bool:
        """True when some obstacle moves."""
        return self.motion is not None

    def obstacles_at(self, t=0.0):
        """The true obstacles at time ``t`` (a MovingObstacles when some move)."""
        if self.motion is None:
            return self.obstacles
        from .geometry.moving import MovingObstacles

        return MovingObstacles(self.obstacles, self.motion, t=t)

    @property
    def n_agents(self) -> int:
        return len(self.descriptors)

    def controller(self, obstacles=None, *, fast=False, **kw) -> Controller:
        """A controller for this scenario, acting on ``obstacles`` (the known set).

        ``fast=True`` gives a :class:`~descswarm_geo.fast.FastController`
        (same terms, evaluated incrementally); the default is the exact
        :class:`~descswarm_geo.controller.Controller`.
        """
        cls = Controller
        if fast:
            from .fast import FastController as cls
        return cls(
            self.grid,
            self.descriptors,
            beta=self.beta,
            weight=self.weight,
            obstacle=self.obstacle_term,
            collision=self.collision_term,
            obstacles=obstacles,
            importance=self.importance,
            **kw,
        )
