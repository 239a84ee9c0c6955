"""Mission runner: explicit Euler for single integrators, exact arcs for unicycles, a guard.

At every recorded index k the controller is evaluated at state k, the speed
cap, the agents' kinematics (:mod:`descswarm_geo.kinematics`) and the guard turn
its velocity into the applied one ``u_k``, and ``p_{k+1} = p_k + dt u_k``
(headings wrapped to (-pi, pi]) for a single integrator, the exact arc of its
applied ``(v_k, omega_k)`` for a unicycle.  The task state advances with the
same step: ``Z_{k+1} = task.advance(Z_k, D_k, dt)``.

The safety guard
----------------
The paper's guarantees hold in continuous time; with a finite dt an agent can
jump past the barrier.  With ``guard`` on, every agent's step is shortened
(never redirected, never teleported) so that

* no recorded position comes within the obstacle term's ``r`` of a *known*
  obstacle, and no step is longer than that ``r``: since both ends of a step
  are at least r away, a step of length at most r cannot cross an obstacle
  in between;
* no two recorded positions come within the collision term's ``r`` of each
  other.

A unicycle's step is its arc, shortened along the arc (v and omega scaled
together), so that every guarded state is one the robot can reach; the rules
are the same, with the arc's length as the step's.
An agent that would break a rule has its step halved until the rules hold
(at most 30 times, then it stays where it is, which is safe because the
previous state was).  Each agent-step shortened counts as one intervention,
reported as ``guard_interventions``.  The guard does not use ``u_obs``, so it
also holds with the clipped weight, where ``u_obs`` switches off near the
barrier (see ``docs/theory.md``).
"""

from __future__ import annotations

import gc
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .cost_parts import obstacle_cost
from .descriptors import wrap_angle
from .errors import ConfigError, DivergenceError
from .geometry.moving import MovingObstacles
from .kinematics import Kinematics
from .limits import MAX_REACH
from .progress import Progress
from .scenario import choose_evaluation
from .task_target import TaskTarget

__all__ = ["Result", "Simulation"]


@dataclass(eq=False)
class Result:
    """A recorded mission.  T = number of recorded states (steps + 1).

    A plain record: :func:`descswarm_geo.rundir.save_run` writes it to a run
    directory and :func:`descswarm_geo.rundir.load_run` reads that back.

    Attributes
    ----------
    t : ndarray of shape (T,)
    p : ndarray of shape (T, N, n)
        States, position then heading (radians).
    u_task, u_obs : ndarray of shape (T, N, n)
        The bracket terms of eq. 10 before beta, at state k.
    u_ca : ndarray of shape (T, N, n)
        Eq. 21 with alpha, at state k.
    u : ndarray of shape (T, N, n)
        Applied velocity at state k (after max_speed, kinematics and guard); a
        unicycle's is ``(v cos theta, v sin theta, [v_z], omega)``.
    v, omega : ndarray of shape (T, N) or None
        Applied forward speed and turn rate of the unicycle agents (NaN for the
        others); None when no agent is a unicycle.
    J_df, J_ca, J : ndarray of shape (T,)
    J_obs : ndarray of shape (T,) or None
        The part of J_df on known obstacle cells
        (:func:`~descswarm_geo.cost_parts.obstacle_cost`); None in runs saved
        before it was recorded.
    detected : ndarray of shape (T, K) or None
        Known fraction of each obstacle (detection on).
    obstacle_pose : ndarray of shape (T, K, m + 1) or None
        ``(dx, dy(, dz), yaw)`` of each of the map's K obstacles at each state
        (zeros for the static ones); None when no obstacle moves.
    task_state : ndarray of shape (G,) or None
        Final accumulated coverage Z (effective / dynamic tasks).
    metrics : dict
    scenario : Scenario
    interrupted : bool
        True when the run was stopped by Ctrl-C (the arrays hold what was
        simulated).
    """

    t: np.ndarray
    p: np.ndarray
    u_task: np.ndarray
    u_obs: np.ndarray
    u_ca: np.ndarray
    u: np.ndarray
    J_df: np.ndarray
    J_ca: np.ndarray
    J: np.ndarray
    scenario: object
    detected: np.ndarray | None = None
    task_state: np.ndarray | None = None
    final_dstar: np.ndarray | None = None
    final_coverage: np.ndarray | None = None
    J_obs: np.ndarray | None = None
    metrics: dict = field(default_factory=dict)
    interrupted: bool = False
    known_geometry: object = None
    #: the sensor of the run (detection on), for looking back at what was known when
    sensor: object = None
    v: np.ndarray | None = None
    omega: np.ndarray | None = None
    #: (T, K, m + 1) pose of each obstacle of the map at each recorded state (some obstacle
    #: moves), else None
    obstacle_pose: np.ndarray | None = None

    @property
    def steps(self) -> int:
        return int(self.t.shape[0]) - 1


@contextmanager
def frozen_heap():
    """Leave the objects alive at entry out of the cyclic garbage collector's passes until exit.

    A mission allocates short-lived Python objects every step (shapely points for the range
    queries: 1000 a step with 1000 agents), and every so many of CPython's young-generation
    collections a full one walks the whole heap, ~125 k objects once numba, shapely and
    scipy are loaded: ~70 ms each, 1.9 ms a step on average for agents1000.  ``gc.freeze``
    moves the objects alive now to the permanent generation, so that those passes walk only
    what the run allocated (0.1 ms a step); ``gc.unfreeze`` at exit puts them back (both
    O(1)).  Reference counting frees objects as before; only an object alive at entry that
    ends up in a garbage cycle during the run waits for a collection after exit.

    Does nothing when the collector is off or objects are already frozen: the caller
    manages the collector, and exiting would thaw its objects too."""
    if not gc.isenabled() or gc.get_freeze_count():
        yield
        return
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def _kept(a):
    """``a`` itself when nothing else can change it (a read-only array that owns its data, as the
    fast path's coverage), else a copy."""
    return a if a.base is None and not a.flags.writeable else a.copy()


class _ExactPath:
    """The exact path: :class:`~descswarm_geo.controller.Controller` on every cell of the
    windows, d* recomputed from the task state on the whole grid every step.

    With :class:`_FastPath`, the one place a mission's two paths differ; the
    runner sees only :meth:`evaluate` and :meth:`advance`.
    """

    fast = False

    def __init__(self, scenario, known):
        self.controller = scenario.controller(known, fast=self.fast)
        self.target = TaskTarget(scenario.task, scenario.grid, incremental=self.fast)

    def evaluate(self, states, changed=None):
        """The controller's terms at ``states`` for the current d* (``changed``: where d* may
        have changed since the last call, None: anywhere)."""
        return self.controller.evaluate(states, self.target.dstar)

    def advance(self, terms, dt):
        """Advance the task state one step from ``terms``; returns where d* may have changed."""
        return self.target.advance(terms, dt, None)


class _FastPath(_ExactPath):
    """The fast path: :class:`~descswarm_geo.fast.FastController`, and d* kept by an
    incremental :class:`~descswarm_geo.task_target.TaskTarget` that tells the controller
    where it changed."""

    fast = True

    def evaluate(self, states, changed=None):
        return self.controller.evaluate(states, self.target.dstar, changed=changed)

    def advance(self, terms, dt):
        return self.target.advance(terms, dt, self.controller.support)


class Simulation:
    """Steps a :class:`~descswarm_geo.scenario.Scenario` forward in time.

    Parameters
    ----------
    scenario : Scenario
    sensor : Sensor, optional
        Obstacle detection (built from the scenario's sensing settings by default).
    fast : bool, optional
        True: the controller is a :class:`~descswarm_geo.fast.FastController`
        and d* a :class:`~descswarm_geo.task_target.TaskTarget`, updated only where
        they change; False: the exact :class:`~descswarm_geo.controller.Controller`
        with d* recomputed from the task state on every step.  None (default): the
        scenario's ``simulation.evaluation``
        (:func:`~descswarm_geo.scenario.choose_evaluation`: ``"auto"`` takes the exact
        path for small missions).  :attr:`evaluation` says which one runs.

    Examples
    --------
    >>> import numpy as np
    >>> from descswarm_geo import Grid
    >>> from descswarm_geo.descriptors import Gaussian
    >>> from descswarm_geo.scenario import Scenario, SimulationSettings
    >>> from descswarm_geo.tasks import StaticTask
    >>> from descswarm_geo.geometry.planar import PolygonObstacles
    >>> sc = Scenario(Grid.from_bounds([[0, 0], [10, 10]], 0.25), PolygonObstacles([]),
    ...               [Gaussian(sigma=1.0)], np.array([[2.0, 5.0, 0.0]]), StaticTask(1.0),
    ...               simulation=SimulationSettings(dt=0.05, steps=20))
    >>> res = Simulation(sc).run(progress=False)
    >>> res.p.shape, bool(res.J[-1] <= res.J[0])
    ((21, 1, 3), True)
    """

    def __init__(self, scenario, *, sensor=None, fast=None):
        self.scenario = sc = scenario
        if fast is None:
            fast = choose_evaluation(sc) == "fast"
        #: ``"fast"`` or ``"exact"``: the path this simulation takes (metrics.json ``evaluation``)
        self.evaluation = "fast" if fast else "exact"
        self.settings = sc.simulation
        self.grid = sc.grid
        self.m = sc.grid.dim
        self.sensor = sensor
        # the true obstacles at the current time (None: none moves)
        self.obstacles = sc.obstacles_at(0.0) if sc.moving else None
        if sensor is None and sc.sensing.detection:
            from .sensing import make_sensor

            # history: the animation shows detection as it happened
            self.sensor = make_sensor(sc, history=True, moving=self.obstacles)
        known = self._known_obstacles()
        # the one place the fast and the exact path are chosen (see _ExactPath, _FastPath)
        self._path = (_FastPath if fast else _ExactPath)(sc, known)
        self.state = sc.initial_states.copy()
        self.kinematics = Kinematics(sc.kinematics, self.m, sc.n_agents)
        self._applied = None  # (u, body) of the last applied_velocity
        self.task_state = self._path.target.state
        self.t = 0.0
        self.k = 0
        self.guard_interventions = 0
        self._pressed = np.zeros(0, dtype=bool)  # agents the last guard call found stuck
        self.unavoidable_contacts = 0
        self._max_speed_seen = 0.0
        self._still_steps = 0
        self._terms = self._evaluate()

    # ----------------------------------------------------------- geometry
    def _known_obstacles(self):
        sc = self.scenario
        if self.sensor is not None:
            return self.sensor.known_obstacles()
        obstacles = sc.obstacles if self.obstacles is None else self.obstacles
        if obstacles is None or len(obstacles) == 0:
            return obstacles
        if np.all(sc.known):
            return obstacles
        return obstacles.subset(np.flatnonzero(sc.known))

    def _move_obstacles(self):
        """Bring the known obstacles to the current time; the controller's masks follow."""
        known = self.controller.obstacles
        if isinstance(known, MovingObstacles):
            known.set_time(self.t)
            self.controller.move_obstacles(known.mask_changes(self.grid))

    @property
    def controller(self):
        """The controller (:class:`~descswarm_geo.fast.FastController` on the fast path)."""
        return self._path.controller

    @controller.setter
    def controller(self, controller):
        self._path.controller = controller

    @property
    def known_obstacles(self):
        """The obstacle set the controller currently acts on."""
        return self.controller.obstacles

    def _evaluate(self, changed=None):
        # the obstacles these terms were evaluated with: the guard trusts their pairs only while
        # the controller still holds the same ones (set_obstacles between steps replaces them)
        self._terms_known = self.controller.obstacles
        return self._path.evaluate(self.state, changed)

    # -------------------------------------------------------------- guard
    def _cap(self, u):
        u = u.copy()
        vmax = self.settings.max_speed
        if vmax is not None:
            speed = np.linalg.norm(u[:, : self.m], axis=1)
            over = speed > vmax
            if np.any(over):
                u[over, : self.m] *= (vmax / speed[over])[:, None]
        return u

    def _obstacle_floor(self, base, pairs=None):
        """Per agent, how close to a known obstacle its next position may come: r, or its
        current distance if it is already closer than r (``None`` when the rule is off).

        ``pairs``: the known obstacles' pairs within R > r of ``base`` (the controller's, of
        the same state), whose signed distances below r are those of a query within r."""
        sc = self.scenario
        known = self.controller.obstacles
        if sc.obstacle_term is None or known is None or not len(known) or not base.shape[0]:
            return None
        r = sc.obstacle_term.r
        floor = np.full(base.shape[0], float(r))
        # an agent within r (a start the map loader did not check, an obstacle the sensor has
        # just revealed) may move along or away from the obstacle, not closer to it
        if r <= 0:
            inside = np.zeros(0, dtype=int)
        elif pairs is not None and sc.obstacle_term.R > r:
            inside = np.unique(pairs.agent[pairs.distance < r])
        else:
            inside = np.unique(known.nearest(base, within=r).agent)
        if inside.size:
            floor[inside] = np.minimum(r, known.signed_distance(base[inside]))
        return floor

    def _obstacle_violations(self, pos, floor, poses=None):
        """Candidates ``pos`` closer to a known obstacle than their agents' ``floor``.

        ``poses``: the moving obstacles' poses to test at (default: now)."""
        sc = self.scenario
        known = self.controller.obstacles
        r = sc.obstacle_term.r
        at = {} if poses is None else {"poses": poses}
        if r <= 0:
            return known.signed_distance(pos, **at) < floor
        bad = np.zeros(pos.shape[0], dtype=bool)
        # signed_distance(pos) < r, i.e. some pair with signed distance < r: the same test on the
        # pairs within r only (a range query instead of every agent's nearest)
        near = np.unique(known.nearest(pos, within=r, **at).agent)
        if near.size:
            full = floor[near] >= r
            bad[near[full]] = True
            rest = near[~full]
            if rest.size:
                bad[rest] = known.signed_distance(pos[rest], **at) < floor[rest]
        return bad

    def _collision_pairs(self, base, reach):
        """Pairs that can break the collision rule, and their current squared distances.

        An agent's candidates lie on the segment from ``base`` of length ``reach``,
        so two agents can come within r only if ``|b_i - b_j| < r + reach_i + reach_j``.
        """
        sc = self.scenario
        N = base.shape[0]
        none = np.zeros((0, 2), dtype=np.int64), np.zeros(0)
        if sc.collision_term is None or N < 2:
            return none
        r = sc.collision_term.r
        pairs = cKDTree(base).query_pairs(
            r + 2.0 * float(reach.max()) + 1e-9 * (1.0 + r), output_type="ndarray"
        )
        if not pairs.shape[0]:
            return none
        diff = base[pairs[:, 0]] - base[pairs[:, 1]]
        d2 = np.einsum("ij,ij->i", diff, diff)
        lim = (r + reach[pairs[:, 0]] + reach[pairs[:, 1]]) * (1.0 + 1e-9) + 1e-12
        keep = d2 < lim * lim
        return pairs[keep], d2[keep]

    def _collision_violations(self, pos, pairs, base_d2):
        """Agents of the ``pairs`` closer than the collision term's r at ``pos``, and closer
        than they are now (two agents already within r may move apart or stay)."""
        bad = np.zeros(pos.shape[0], dtype=bool)
        if pairs.shape[0]:
            diff = pos[pairs[:, 0]] - pos[pairs[:, 1]]
            d2 = np.einsum("ij,ij->i", diff, diff)
            close = (d2 < self.scenario.collision_term.r**2) & (d2 < base_d2)
            bad[pairs[close].reshape(-1)] = True
        return bad

    def _guard(self, u, body=None, pairs=None):
        """Shorten steps so the guard's rules hold; returns the applied velocity.

        ``body``: the unicycle agents' ``(v, omega, v_z)`` (:mod:`descswarm_geo.kinematics`),
        shortened in place with their arcs.  ``pairs``: the controller's obstacle pairs
        within R at the current state, if at hand (saves the floor's range query).

        Rules (``docs/outputs.md``): no agent ends a step within the obstacle
        term's r of a known obstacle, or within the collision term's r of
        another agent, unless it already is, and then not closer than it is;
        with the obstacle rule no step is longer than r.  An agent that breaks
        a rule has its step halved, all such agents at once, until none does
        (after 30 halvings the step is 0, which keeps every rule).
        """
        sc = self.scenario
        dt = self.settings.dt
        if not self.settings.guard or (sc.obstacle_term is None and sc.collision_term is None):
            return u
        m = self.m
        move = self.kinematics.mover(self.state, u, body, dt)
        N = u.shape[0]
        scale = np.ones(N)
        if sc.obstacle_term is not None and sc.obstacle_term.r > 0:
            step = np.linalg.norm(u[:, :m], axis=1) * dt
            long = step > sc.obstacle_term.r
            scale[long] = sc.obstacle_term.r / step[long]
        halvings = np.zeros(N, dtype=int)
        base = self.state[:, :m]
        floor = self._obstacle_floor(base, pairs)
        known = self.controller.obstacles
        # moving obstacles: candidates are checked at t + dt, and swept over the step
        moving = floor is not None and isinstance(known, MovingObstacles) and known.moving.size
        poses_next, subs = None, []
        if moving:
            from .evasion import substeps

            poses_next = known.poses_at(self.t + dt)
            if sc.obstacle_term.r > 0:
                reach = float(np.max(scale * np.linalg.norm(u[:, :m], axis=1))) * dt
                subs = substeps(known, self.t, dt, reach, sc.obstacle_term.r)
        # A lower bound of each agent's signed distance to the known obstacles: the controller's
        # pairs within R list every obstacle closer than R.  The signed distance is 1-Lipschitz,
        # so a candidate no farther from base than lb - r keeps the obstacle rule, and
        # outcomes() answers it without a query (the same answer: a query finds no pair within r)
        lb = None
        if floor is not None and pairs is not None and not moving and sc.obstacle_term.r > 0:
            lb = np.full(N, float(sc.obstacle_term.R))
            np.minimum.at(lb, pairs.agent, pairs.distance)
            lb -= sc.obstacle_term.r + 1e-9 * (1.0 + sc.obstacle_term.r + float(np.abs(base).max()))
        pairs, base_d2 = self._collision_pairs(base, dt * scale * np.linalg.norm(u[:, :m], axis=1))
        # An agent's candidate after h halvings is base + dt (scale0 2^-h) u (h <= 30, exact in
        # binary floating point), or base (h > 30): its obstacle-rule outcome depends on h only,
        # so it is computed once per level, for all the levels an agent still has, in one query.
        levels = np.concatenate([scale[:, None] * 0.5 ** np.arange(31), np.zeros((N, 1))], axis=1)
        known_level = np.zeros((N, 32), dtype=bool)
        obstacle_bad = np.zeros((N, 32), dtype=bool)
        if floor is None:
            known_level[:] = True

        def outcomes(need, width):
            """Outcomes of the agents ``need`` at ``width`` (int or per agent) levels from their
            current one, the levels not known yet, in one query."""
            if floor is None or not need.size:
                return
            width = np.broadcast_to(width, need.shape)
            first = np.minimum(halvings[need], 31)
            ii = np.repeat(need, width)
            start = np.cumsum(width) - width
            hh = np.repeat(first - start, width) + np.arange(ii.size)
            ok = hh < 32
            ii, hh = ii[ok], hh[ok]
            ok = ~known_level[ii, hh]
            ii, hh = ii[ok], hh[ok]
            if not ii.size:
                return
            cand = move(ii, levels[ii, hh])
            if lb is not None:
                far = np.linalg.norm(cand - base[ii], axis=1) < lb[ii]
                known_level[ii[far], hh[far]] = True  # obstacle_bad stays False there
                near = ~far
                ii, hh, cand = ii[near], hh[near], cand[near]
                if not ii.size:
                    return
            bad = self._obstacle_violations(cand, floor[ii], poses_next)
            for s, poses in subs:
                mid = base[ii] + s * (cand - base[ii])
                bad |= self._obstacle_violations(mid, floor[ii], poses)
            obstacle_bad[ii, hh] = bad
            known_level[ii, hh] = True

        # an agent its last guard call found stuck against an obstacle (level 0 broke the
        # rule) most likely is again: its 32 levels go in the first query, not in a second one
        need = np.flatnonzero(~known_level[:, 0])
        pressed = self._pressed if self._pressed.shape == (N,) else np.zeros(N, dtype=bool)
        outcomes(need, np.where(pressed[need], 32, 1))
        # agents in no collision pair do not interact: each takes its first level that keeps the
        # obstacle rule, which is where halving one level at a time would stop it
        free = np.ones(N, dtype=bool)
        free[pairs.reshape(-1)] = False
        stuck = np.flatnonzero(free & obstacle_bad[:, 0])
        if stuck.size:
            outcomes(stuck, 32)
            # level 31 (no move) keeps it unless an obstacle moves into the agent
            h = np.where(obstacle_bad[stuck].all(axis=1), 31,
                         np.argmax(~obstacle_bad[stuck], axis=1))
            halvings[stuck] = h
            scale[stuck] = levels[stuck, h]
        idx = np.arange(N)
        for _ in range(31 * N + 1):
            level = np.minimum(halvings, 31)
            need = np.flatnonzero(~known_level[idx, level])
            if need.size:
                outcomes(need, 32)
            pos = move(idx, scale)
            # standing still breaks the obstacle rule only when an obstacle moves into the agent:
            # the escape below handles those
            ob = obstacle_bad[idx, level] & (level < 31) if moving else obstacle_bad[idx, level]
            bad = ob | self._collision_violations(pos, pairs, base_d2)
            if not np.any(bad):
                break
            halvings[bad] += 1
            scale[bad] = np.where(halvings[bad] > 30, 0.0, scale[bad] * 0.5)
        else:  # pragma: no cover - at 31 halvings every step is 0, which breaks no rule
            raise RuntimeError("guard did not converge")
        self._pressed = obstacle_bad[:, 0].copy()  # set only where its level is known
        changed = scale < 1.0
        self.guard_interventions += int(np.count_nonzero(changed))
        out = u.copy()
        out[:, :m] *= scale[:, None]
        if moving:
            level = np.minimum(halvings, 31)
            cornered = np.flatnonzero((level == 31) & obstacle_bad[idx, 31])
            if cornered.size:
                self._escape(out, scale, cornered, base, floor, poses_next, subs)
        return self.kinematics.shorten(out, body, scale)

    def _escape(self, out, scale, cornered, base, floor, poses_next, subs):
        """Agents an obstacle moves into even if they stand still: move them away (``out``,
        ``scale`` in place); count those that cannot keep the rule (unavoidable contacts)."""
        from .evasion import escape_steps

        sc, dt = self.scenario, self.settings.dt
        r = sc.obstacle_term.r
        vmax = self.settings.max_speed
        if r > 0:  # top speed, and steps of at most r as everywhere in the guard
            length = r if vmax is None else min(vmax * dt, r)
        else:
            length = 0.0 if vmax is None else vmax * dt
        uni = np.zeros(out.shape[0], dtype=bool)
        uni[self.kinematics.unicycle] = True
        free = cornered[~uni[cornered]]  # a unicycle cannot step sideways: it stays
        kept = np.zeros(0, dtype=bool)
        if free.size and length > 0:
            reach = sc.obstacle_term.R + length
            steps, kept = escape_steps(self.controller.obstacles, base[free], floor[free],
                                       poses_next, subs, length, within=reach)
            out[free, : self.m] = steps / dt
            scale[free] = 1.0
        self.unavoidable_contacts += int(cornered.size - np.count_nonzero(kept))

    def applied_velocity(self, terms=None):
        """The velocity applied at the current state: cap, kinematics, then guard."""
        terms = terms or self._terms
        u, body = self.kinematics.apply(self.state, self._cap(terms.u))
        self._check_step(u, reach=1e150)  # the guard's distance queries square these
        # the controller's pairs within R at this state (when they are: terms of this state)
        fresh = terms is self._terms and self.controller.obstacles is self._terms_known
        pairs = terms.pairs if fresh else None
        u = self._guard(u, body, pairs)
        self._applied = (u, body)
        return u

    def _check_step(self, u, reach=MAX_REACH):
        """DivergenceError unless ``state + dt u`` is finite and within ``reach`` (before any
        library
        call sees it: an overflow inside cKDTree or a kernel is no message)."""
        m = self.m
        with np.errstate(over="ignore", invalid="ignore"):
            nxt = self.state[:, :m] + self.settings.dt * u[:, :m]
            ok = np.isfinite(u).all() and np.isfinite(nxt).all() and not (np.abs(nxt) > reach).any()
        if not ok:
            raise DivergenceError(
                f"step {self.k + 1}: the run diverged (the next positions would be non-finite "
                "or beyond "
                f"{reach:g} map units; dt = {self.settings.dt:g}); lower simulation.dt or the gains"
                + ("" if self.settings.guard else ", or turn simulation.guard on")
            )

    # --------------------------------------------------------------- step
    def step(self, u=None):
        """Advance one explicit Euler step; returns the new controller terms."""
        if u is None:
            u = self.applied_velocity()
        self._check_step(u)
        dt = self.settings.dt
        terms = self._terms
        applied = self._applied
        body = applied[1] if applied is not None and u is applied[0] else None
        if body is None:
            body = self.kinematics.body_of(self.state, u)
        new = self.state + dt * u
        new[:, self.m] = wrap_angle(new[:, self.m])
        self.state = self.kinematics.advance(new, self.state, body, dt)
        self._applied = None
        changed = self._path.advance(terms, dt)
        self.task_state = self._path.target.state
        self.t += dt
        self.k += 1
        if self.obstacles is not None:
            self.obstacles.set_time(self.t)
        if self.sensor is not None and self.sensor.update(self.state):
            self.controller.set_obstacles(
                self.sensor.known_obstacles(), masks=self.sensor.known_masks()
            )
        else:
            self._move_obstacles()
        self._terms = self._evaluate(changed)
        return self._terms

    # ---------------------------------------------------------------- run
    def run(self, steps=None, progress=True, *, stop=None) -> Result:
        """Run ``steps`` steps (default: the scenario's) and record everything.

        ``stop`` is an optional callable polled between steps (e.g. the flag of
        :func:`~descswarm_geo.interrupts.stop_on_signals`): once it returns True the
        run ends after the step it is in, with ``interrupted`` True and ``stopped``
        ``"interrupted"``. Without it, Ctrl-C (a ``KeyboardInterrupt``) stops the run
        too, keeping the states fully recorded so far.
        """
        steps = self.settings.steps if steps is None else int(steps)
        if steps < 0:
            raise ConfigError(f"steps: must be >= 0, got {steps}")
        requested = stop
        N, n = self.state.shape
        T = steps + 1
        K = len(self.scenario.obstacles) if self.scenario.obstacles is not None else 0
        rec = {key: np.zeros((T, N, n)) for key in ("p", "u_task", "u_obs", "u_ca", "u")}
        speeds = {key: np.full((T, N), np.nan) for key in ("v", "omega")}
        costs = {key: np.zeros(T) for key in ("J_df", "J_obs", "J_ca", "J")}
        t = np.zeros(T)
        detected = np.zeros((T, K)) if self.sensor is not None else None
        poses = np.zeros((T, K, self.m + 1)) if self.obstacles is not None else None
        stop = self.settings.stop_when
        bar = Progress(steps, enabled=progress, label=self.scenario.name)
        wall0 = time.perf_counter()
        interrupted = False
        diverged = None
        stopped = "steps"
        deadlock = False
        deadlock_step = None
        switched_off = np.zeros(T, dtype=np.int64)  # (agent, obstacle) pairs clipped off, per state
        k = 0
        last_full = -1
        with frozen_heap():  # no full collections over the heap of before the run
            try:
                while True:
                    terms = self._terms
                    u = self.applied_velocity(terms)
                    rec["p"][k] = self.state
                    rec["u_task"][k] = terms.u_task
                    rec["u_obs"][k] = terms.u_obs
                    rec["u_ca"][k] = terms.u_ca
                    rec["u"][k] = u
                    body = self._applied[1]
                    if body is not None:
                        speeds["v"][k], speeds["omega"][k] = body[:, 0], body[:, 1]
                    costs["J_df"][k] = terms.J_df
                    costs["J_obs"][k] = obstacle_cost(self.controller, terms)
                    costs["J_ca"][k] = terms.J_ca
                    costs["J"][k] = terms.J
                    switched_off[k] = terms.obstacle_switched_off
                    t[k] = self.t
                    if detected is not None:
                        detected[k] = self.sensor.fractions()
                    if poses is not None:
                        poses[k] = self.obstacles.poses()
                    speed = float(np.max(np.linalg.norm(u[:, : self.m], axis=1))) if N else 0.0
                    self._max_speed_seen = max(self._max_speed_seen, speed)
                    still_tol = self.settings.deadlock_speed
                    if still_tol is None:
                        still_tol = (
                            stop.speed_below
                            if stop.speed_below is not None
                            else 1e-3 * self._max_speed_seen
                        )
                    self._still_steps = self._still_steps + 1 if speed <= still_tol else 0
                    cost_tol = (
                        stop.cost_below if stop.cost_below is not None else 1e-3 * costs["J"][0]
                    )
                    if (
                        not deadlock
                        and k > 0
                        and self._still_steps >= stop.patience
                        and terms.J > cost_tol
                    ):
                        deadlock = True
                        deadlock_step = k - stop.patience + 1
                    last_full = k
                    bar.update(k, J=terms.J)
                    if k >= steps:
                        break
                    if stop.cost_below is not None and terms.J < stop.cost_below:
                        stopped = "cost_below"
                        break
                    if stop.speed_below is not None and self._still_steps >= stop.patience:
                        stopped = "speed_below"
                        break
                    if requested is not None and requested():
                        interrupted = True
                        stopped = "interrupted"
                        break
                    self.step(u)
                    k += 1
            except KeyboardInterrupt:
                interrupted = True
                stopped = "interrupted"
                # keep only the fully recorded states
                k = max(last_full, 0)
            except DivergenceError as exc:  # the caller saves exc.result, then reports exc
                diverged = exc
                stopped = "diverged"
                if last_full < 0:  # diverged at once: the initial positions are all there is
                    rec["p"][0] = self.state
                k = max(last_full, 0)
        wall = time.perf_counter() - wall0
        bar.close(k, J=float(costs["J"][k]))
        T = k + 1
        result = Result(
            t=t[:T].copy(),
            p=rec["p"][:T].copy(),
            u_task=rec["u_task"][:T].copy(),
            u_obs=rec["u_obs"][:T].copy(),
            u_ca=rec["u_ca"][:T].copy(),
            u=rec["u"][:T].copy(),
            J_df=costs["J_df"][:T].copy(),
            J_ca=costs["J_ca"][:T].copy(),
            J=costs["J"][:T].copy(),
            J_obs=costs["J_obs"][:T].copy(),
            scenario=self.scenario,
            detected=None if detected is None else detected[:T].copy(),
            task_state=None if self.task_state is None else self.task_state.copy(),
            final_dstar=self._terms.dstar.copy(),
            final_coverage=_kept(self._terms.D),
            interrupted=interrupted,
            known_geometry=None if self.sensor is None else self.sensor.known_geometry(),
            sensor=self.sensor,
        )
        if poses is not None:
            result.obstacle_pose = poses[:T].copy()
        if self.kinematics.any_unicycle:
            result.v, result.omega = speeds["v"][:T].copy(), speeds["omega"][:T].copy()
        from .metrics import compute_metrics

        result.metrics = compute_metrics(
            result,
            wall_time_s=wall,
            guard_interventions=self.guard_interventions,
            unavoidable_contacts=self.unavoidable_contacts,
            deadlock=deadlock,
            deadlock_step=deadlock_step,
            stopped=stopped,
            gain_warning=self.controller.gain_warning,
            sensor=self.sensor,
            switched_off=switched_off[:T],
            evaluation=self.evaluation,
        )
        if diverged is not None:
            diverged.result = result
            raise diverged
        return result
